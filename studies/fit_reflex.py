"""The reflex human's fit, stage by stage: ``codesign fit-human`` runs in sequence, each warm-started
from the previous stage's best parameters, with the fitting aid (``fit_aid_nm``: a capped upright
moment on the trunk) lowered to zero and the kinematic curriculum term (``w_track``) dropped before
the last stages.  The last stage is unaided and its cost is the human's own (``gait`` objective at its
defaults plus the distance credit for failures); its ``params.json`` is the result.

A stage that is complete is skipped and an interrupted one resumes (``--resume``), so the whole
sequence continues after a kill.  ``--write FILE`` copies the last stage's parameters (the plugin's
shipped file is ``plugins/codesign_reflex/data/myolegs_walk.json``).

    python studies/fit_reflex.py --out runs/fit_reflex [--workers 2] [--write FILE] [--stages a80,a40,...]
"""
import argparse
import json
import shutil
import subprocess
import sys
from pathlib import Path

#: name, aid cap (N m), budget, measured s, trials, CMA step, objective options
STAGES = (
    ("a80", 80.0, 1300, 6.0, 1, 0.10, {"w_distance": 50, "w_track": 100}),
    ("a40", 40.0, 800, 6.0, 1, 0.05, {"w_distance": 50, "w_track": 100}),
    ("a32", 32.0, 2600, 6.0, 1, 0.05, {"w_distance": 50, "w_track": 100}),
    ("a25", 25.0, 700, 6.0, 1, 0.05, {"w_distance": 50, "w_track": 100}),
    ("a18", 18.0, 700, 8.0, 1, 0.05, {"w_distance": 50, "w_track": 50}),
    ("a12", 12.0, 700, 8.0, 1, 0.05, {"w_distance": 50, "w_track": 50}),
    ("a6", 6.0, 700, 8.0, 1, 0.05, {"w_distance": 50}),
    ("a0", 0.0, 1000, 10.0, 1, 0.05, {"w_distance": 50}),
)


def codesign(*args) -> None:
    exe = Path(sys.executable).with_name("codesign")
    subprocess.run([str(exe), *map(str, args)], check=True)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", required=True)
    ap.add_argument("--workers", type=int, default=None)
    ap.add_argument("--write", default=None)
    ap.add_argument("--stages", default=None, help="comma-separated stage names (default: all)")
    ap.add_argument("--init", default="start", help="parameters of the first stage's start (default: start)")
    a = ap.parse_args(argv)
    root = Path(a.out)
    root.mkdir(parents=True, exist_ok=True)
    wanted = a.stages.split(",") if a.stages else [s[0] for s in STAGES]
    init = a.init
    workers = ["--workers", a.workers] if a.workers else []
    for name, aid, budget, duration, trials, step, opts in STAGES:
        d = root / name
        if name not in wanted:
            if (d / "params.json").exists():
                init = str(d / "params.json")
            continue
        if (d / "run.json").exists():
            codesign("fit-human", "--resume", d, "--budget", budget, *workers, "--quiet")
        else:
            codesign("fit-human", "--init", init, "--human-controller-options", json.dumps({"fit_aid_nm": aid}),
                     "--budget", budget, "--duration", duration, "--warmup", 0.5, "--trials", trials,
                     "--step", step, "--objective-options", json.dumps(opts), *workers, "--quiet", "--out", d)
        init = str(d / "params.json")
        best = json.loads((d / "params.json").read_text())["provenance"]
        print(f"{name}: best cost {best['cost']:.4g} ({best['status']}), {best['evaluations']} evaluations", flush=True)
    if a.write:
        shutil.copyfile(init, a.write)
        print(f"wrote {a.write}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
