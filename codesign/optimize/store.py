"""Append-only run store: ``run.json`` (the configuration, written at start) and ``evaluations.jsonl``
(one JSON line per finished evaluation, flushed and fsync'ed as soon as it is written).

Reading tolerates a truncated last line (a run killed mid-write); reopening for append cuts that
partial line off first so the file stays one valid JSON object per line."""
from __future__ import annotations

import os
from pathlib import Path

from ..errors import CodesignError
from ..runfiles import (EVAL_FILE, RUN_FILE, append_jsonl, code_version, coords_of, design_of,  # noqa: F401
                        read_config, read_evaluations, read_jsonl, write_json_atomic, write_study)


class Store:
    def __init__(self, run_dir: Path):
        self.dir = Path(run_dir)
        self.path = self.dir / EVAL_FILE

    def create(self, config: dict) -> None:
        self.dir.mkdir(parents=True, exist_ok=True)
        write_json_atomic(self.dir / RUN_FILE, config)
        self.path.touch()

    def repair(self) -> None:
        """Cut a partial trailing line (from a kill mid-write) so appends start on a fresh line."""
        if not self.path.exists():
            return
        data = self.path.read_bytes()
        if not data or data.endswith(b"\n"):
            return
        cut = data.rfind(b"\n") + 1
        with open(self.path, "r+b") as fh:
            fh.truncate(cut)
            fh.flush()
            os.fsync(fh.fileno())

    def append(self, row: dict) -> None:
        append_jsonl(self.path, row)

    def read(self) -> list[dict]:
        return read_evaluations(self.dir)
