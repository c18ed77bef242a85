"""Adapt the built-in gait to a human model: CMA-ES over a few interpretable changes of the textbook
tables (``normative.IDENTITY``: offsets, amplitude scales and delays of hip, knee and ankle; pelvis
tilt and lumbar offsets; arm, frontal and transverse amplitude scales; cadence), with the frozen
human controller walking each candidate in simulation.

Textbook curves are averages of people, not of this model: its rigid feet, shorter legs and soft
spine need a somewhat different gait to walk with its muscles (the textbook tables fall within
1.5-5 s).  The search asks "which nearby gait can this body track without falling, with little
aid and little tracking error", the role a residual-reduction pass plays for measured motion.

    python -m codesign_walk.adapt --out DIR [--budget 160] [--starts 3] [--cycles 2.5] [--workers 2]
                                  [--scheduler tcp://HOST:8786] [--resume]

Cost per candidate: -(mean fraction of the episode walked) + 0.5 * aid force RMS (fraction of body
weight) + 2 * joint RMS (rad), over ``starts`` episodes from evenly spread phases of variant 0.
Writes DIR/log.jsonl (every candidate), DIR/best.json (paste it into ``normative.ADAPTATION``) and
DIR/adapt.png.  nevergrad's CMA is used for the same reason as in ``codesign.optimize``; candidates
run through codesign's executors (local spawned processes or Dask, as ``codesign run``), every row is
fsync'ed as it is written, and ``--resume`` continues a killed search by replaying its log.
"""
from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import matplotlib
import nevergrad as ng
import numpy as np

from codesign.api import (Job, SetupSpec, append_jsonl, make_executor, map_ordered, metrics, read_jsonl,
                          run_job, setup_for, start_time)
from codesign.interfaces import MAJOR_JOINTS
from codesign.progress import Progress

from .normative import IDENTITY

#: Search box per key: (low, high).  Offsets in degrees, delays in cycle fractions.
BOUNDS = {
    "hip_off": (-8, 8), "hip_amp": (0.75, 1.25), "hip_shift": (-0.04, 0.04),
    "knee_off": (-8, 8), "knee_amp": (0.75, 1.25), "knee_shift": (-0.04, 0.04),
    "ankle_off": (-8, 8), "ankle_amp": (0.6, 1.4), "ankle_shift": (-0.04, 0.04),
    "tilt_off": (-8, 8), "lumbar_off": (-10, 10),
    "arm_amp": (0.0, 1.5), "frontal_amp": (0.0, 1.5), "transverse_amp": (0.0, 1.5),
    "period_scale": (0.9, 1.1),
}


def evaluate(adaptation: dict, human: str, starts: int, cycles: float) -> dict:
    """Walk one candidate gait from ``starts`` phases; cost and what it is made of."""
    t_wall = time.perf_counter()
    spec = SetupSpec(human=human, device=None, task_options={"trials": 1, "adaptation": adaptation})
    ref = setup_for(spec).references[0]
    walked, aid, rms = [], [], []
    for k in range(starts):
        rec, meta = run_job(spec, Job(trial=0, t0=start_time(ref, k / starts), duration=cycles * ref.period,
                                      record_every=5))
        joints = [j for j in meta["human_joints"] if j in MAJOR_JOINTS]
        walked.append(meta["duration_s"] / (cycles * ref.period))
        aid.append(metrics.aid_summary(rec, meta)["force_rms_bw"])
        rms.append(metrics.tracking_error(rec, meta, joints=joints)["rms_rad"])
    cost = -float(np.mean(walked)) + 0.5 * float(np.mean(aid)) + 2.0 * float(np.mean(rms))
    return {"cost": cost, "walked": [float(w) for w in walked], "aid_force_rms_bw": float(np.mean(aid)),
            "joint_rms_rad": float(np.mean(rms)), "speed": float(ref.speed), "wall_s": time.perf_counter() - t_wall}


def search(out: Path, budget: int, starts: int, cycles: float, workers: int, human: str, seed: int,
           scheduler: str | None = None, resume: bool = False) -> dict:
    keys = list(BOUNDS)
    lo, hi = np.array([BOUNDS[k][0] for k in keys], float), np.array([BOUNDS[k][1] for k in keys], float)
    u0 = (np.array([IDENTITY[k] for k in keys]) - lo) / (hi - lo)
    param = ng.p.Array(init=u0).set_bounds(0.0, 1.0)
    param.random_state = np.random.RandomState(seed)
    opt = ng.optimizers.ParametrizedCMA(popsize=8)(parametrization=param, budget=budget, num_workers=workers)
    out.mkdir(parents=True, exist_ok=True)
    log = out / "log.jsonl"
    done = read_jsonl(log) if resume else []
    if not resume:
        log.write_text("")
    bar = Progress(budget, "adapt gait", unit="candidate")
    best, n = None, 0
    executor = make_executor(workers, scheduler)
    try:
        while n < budget:
            cands = [opt.ask() for _ in range(min(workers, budget - n))]
            if n == 0:          # the textbook gait is the first candidate: the baseline
                cands[0] = opt.parametrization.spawn_child(new_value=u0)
            ads = [{k: float(v) for k, v in zip(keys, lo + np.clip(c.value, 0, 1) * (hi - lo))} for c in cands]
            replayed = done[n:n + len(cands)]
            if len(replayed) == len(cands):   # logged before a kill: tell what was measured, in order
                results = [{k: v for k, v in r.items() if k not in ("n", "adaptation")} for r in replayed]
            else:
                results = map_ordered(evaluate, [(ad, human, starts, cycles) for ad in ads], executor)
            for c, ad, r in zip(cands, ads, results):
                opt.tell(c, r["cost"])
                n += 1
                row = {"n": n, "adaptation": ad, **r}
                if n > len(done):
                    append_jsonl(log, row)
                if best is None or r["cost"] < best["cost"]:
                    best = row
            bar.set(n, f"best {best['cost']:+.3f} (walked {np.round(best['walked'], 2).tolist()})")
    finally:
        executor.close()
    bar.close()
    (out / "best.json").write_text(json.dumps(best, indent=2))
    _plot(out)
    return best


def _plot(out: Path) -> None:
    matplotlib.use("Agg")     # before pyplot: no display needed
    import matplotlib.pyplot as plt
    rows = [json.loads(ln) for ln in (out / "log.jsonl").read_text().splitlines()]
    n = [r["n"] for r in rows]
    fig, ax = plt.subplots(1, 2, figsize=(10, 3.5))
    ax[0].plot(n, [r["cost"] for r in rows], ".", alpha=0.5, label="candidate")
    ax[0].plot(n, np.minimum.accumulate([r["cost"] for r in rows]), "-", label="best so far")
    ax[0].set(xlabel="candidate", ylabel="cost", title="gait adaptation (CMA-ES)")
    ax[0].legend()
    ax[1].plot(n, [np.mean(r["walked"]) for r in rows], ".", alpha=0.5)
    ax[1].set(xlabel="candidate", ylabel="fraction of episode walked", ylim=(0, 1.05))
    fig.tight_layout()
    fig.savefig(out / "adapt.png", dpi=120)
    plt.close(fig)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--budget", type=int, default=160)
    ap.add_argument("--starts", type=int, default=3)
    ap.add_argument("--cycles", type=float, default=2.5)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--human", default="myofullbody")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--scheduler", default=None, help="Dask scheduler address (tcp://host:port)")
    ap.add_argument("--resume", action="store_true", help="continue the search logged in --out")
    a = ap.parse_args(argv)
    best = search(a.out, a.budget, a.starts, a.cycles, a.workers, a.human, a.seed, a.scheduler, a.resume)
    print(json.dumps(best["adaptation"], indent=1))
    walked = np.round(best["walked"], 2).tolist()
    print(f"best cost {best['cost']:+.3f}: walked {walked}, aid {100 * best['aid_force_rms_bw']:.1f} % BW, "
          f"joint RMS {best['joint_rms_rad']:.3f} rad; wrote {a.out}/best.json, log.jsonl, adapt.png")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
