"""Wall time of `codesign plugins` (start-up cost every command pays before it does anything).

    python bench/bench_cli.py [--repeat 7] [--baseline DIR]

``--baseline DIR``: a checkout of another version of this repository (e.g. `git worktree add DIR
v0.1.0`); its `codesign plugins` is timed in the same run, interleaved with this tree's, through
PYTHONPATH, so both see the same machine load.  Prints best and median wall seconds and the ratio."""
from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

PLUGIN_DIRS = ("", "plugins", "humans", "tasks", "robots")
HERE = Path(__file__).resolve().parents[1]
CMD = [sys.executable, "-c", "import sys; from codesign.cli import main; sys.exit(main(['plugins']))"]


def once(root: Path | None) -> float:
    env = dict(os.environ)
    if root is not None:
        env["PYTHONPATH"] = os.pathsep.join(str(root / d) for d in PLUGIN_DIRS)
    t = time.perf_counter()
    # run from the tree itself: python -c puts the working directory first on sys.path
    subprocess.run(CMD, env=env, cwd=root or HERE, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    return time.perf_counter() - t


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=7)
    ap.add_argument("--baseline", type=Path, default=None)
    a = ap.parse_args(argv)
    cases = {"this tree": HERE} | ({f"baseline {a.baseline}": a.baseline.resolve()} if a.baseline else {})
    times: dict[str, list[float]] = {k: [] for k in cases}
    for _ in range(max(1, a.repeat)):
        for name, root in cases.items():     # interleaved: machine drift hits both alike
            times[name].append(once(root))
    for name, ts in times.items():
        print(f"codesign plugins, {name}: best {min(ts):.3f} s, median {statistics.median(ts):.3f} s "
              f"({len(ts)} runs)")
    if a.baseline:
        (h, b) = (statistics.median(t) for t in times.values())
        print(f"ratio baseline / this tree (median): {b / h:.1f}x")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
