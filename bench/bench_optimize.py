"""Optimization throughput, side by side in one run: the same budget with 1 worker and with N
workers (speed-up), evaluations per second, and the wall time a 300-evaluation run would take.
Pass --full for the product setting (myofullbody + openexo + tracking human controller), which is
what the 300-evaluation target is about; the default is the quick myolegs + torso-support setting.

    python bench/bench_optimize.py [--full] [--budget 8] [--workers 2] [--duration S]
"""
import argparse
import os
import tempfile
import time
import warnings
from pathlib import Path

warnings.filterwarnings("ignore")
from codesign.optimize.engine import run_optimization  # noqa: E402


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--full", action="store_true", help="myofullbody + tracking human controller")
    ap.add_argument("--budget", type=int, default=8)
    ap.add_argument("--workers", type=int, default=os.cpu_count() or 2)
    ap.add_argument("--duration", type=float, default=None, help="episode s (default: 1 gait cycle)")
    ap.add_argument("--trials", type=int, default=1)
    a = ap.parse_args()
    spec = ({"human": "myofullbody", "human_controller": "tracking"} if a.full
            else {"human": "myolegs", "human_controller": "support"})
    spec.update(device="openexo", interface="straps", task="walk", task_options={"trials": a.trials})
    # no warmup: evaluations per second of the stored rows count the measured episode only
    episode = {"duration": a.duration, "cycles": None if a.duration else 1.0, "warmup": 0.0, "t0": 0.0,
               "trials": a.trials}
    rates = {}
    for workers in (1, a.workers):
        with tempfile.TemporaryDirectory() as tmp:
            cfg = {"spec": spec, "strategy": "co", "budget": a.budget, "workers": workers, "scheduler": None,
                   "seed": 0, "episode": episode}
            t = time.perf_counter()
            run_optimization(Path(tmp) / "run", cfg, show_progress=False)
            wall = time.perf_counter() - t
            rates[workers] = a.budget / wall
            print(f"workers={workers}: {a.budget} evaluations in {wall:.1f} s  ->  {rates[workers]:.3f} evals/s "
                  f"(incl. worker start-up and model build)", flush=True)
    w = a.workers
    print(f"speed-up {w} workers vs 1: {rates[w] / rates[1]:.2f}x")
    print(f"300 evaluations at {w} workers: ~{300 / rates[w] / 60:.1f} min (extrapolated from this budget)")


if __name__ == "__main__":
    main()
