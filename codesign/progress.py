"""Progress for long work: a tqdm bar on a terminal, periodic one-line reports with ETA otherwise
(logs and CI).  tqdm is used because it is the standard, well-kept bar."""
from __future__ import annotations

import sys
import time

from tqdm import tqdm


class Progress:
    def __init__(self, total: float, desc: str, unit: str = "it", every_s: float = 10.0, stream=None):
        self.total, self.desc, self.unit, self.every_s = total, desc, unit, every_s
        self.stream = stream or sys.stderr
        self.t0 = self._last = time.perf_counter()
        self.done = 0.0
        self.postfix = ""
        self.bar = tqdm(total=total, desc=desc, unit=unit, file=self.stream, leave=False) \
            if self.stream.isatty() else None

    def set(self, done: float, postfix: str = "") -> None:
        if self.bar is not None:
            self.bar.update(done - self.bar.n)
            if postfix:
                self.bar.set_postfix_str(postfix)
        self.done, self.postfix = done, postfix or self.postfix
        now = time.perf_counter()
        if self.bar is None and now - self._last >= self.every_s:
            self._last = now
            print(self.line(), file=self.stream, flush=True)

    def line(self) -> str:
        el = time.perf_counter() - self.t0
        rate = self.done / el if el > 0 else 0.0
        eta = (self.total - self.done) / rate if rate > 0 else float("nan")
        frac = self.done / self.total if self.total else 1.0
        return (f"[{self.desc}] {self.done:g}/{self.total:g} {self.unit} ({100 * frac:.0f}%) "
                f"{rate:.3g} {self.unit}/s, elapsed {el:.0f} s, ETA {eta:.0f} s {self.postfix}").rstrip()

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()
