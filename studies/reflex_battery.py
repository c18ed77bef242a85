"""The held-out battery a reflex parameter file is judged on before it may ship: perturbed starts
over three seeds, five times the perturbation, uneven ground, two scaled bodies and pelvis pushes,
each a ``codesign validate`` run, with the aid read back (docs/reflex-human.md, "Thirteenth round"
onwards, grades every candidate file on it).

    python studies/reflex_battery.py --params FILE --out DIR [--workers N] [--quick]

Writes ``DIR/battery.json`` (every check's command, falls, walked seconds, aid and gait summary;
the push summary) and prints one line per check.  ``--quick`` walks 3 trials per check instead of
10 (a look, not a verdict)."""
from __future__ import annotations

import argparse
import datetime
import json
import shlex
import sys
from pathlib import Path

from reflexkit import run_main

#: (name, validate options): the battery every shipped file has been judged on since G5
CHECKS = [
    ("val_seed0", "tracking --trials {n} --cycles 27 --same-start --start-noise 0.01 --seed 0"),
    ("val_seed1", "tracking --trials {n} --cycles 27 --same-start --start-noise 0.01 --seed 1"),
    ("val_seed2", "tracking --trials {n} --cycles 27 --same-start --start-noise 0.01 --seed 2"),
    ("val_noise05", "tracking --trials {n} --cycles 27 --same-start --start-noise 0.05 --seed 0"),
    ("ground_flat", "tracking --task-options '{{\"ground\": {{}}}}' --trials {n} --cycles 11 --same-start --start-noise 0.01"),
    ("ground_down3", "tracking --task-options '{{\"ground\": {{\"at_m\": 2, \"step_m\": -0.03}}}}' --trials {n} --cycles 11 "
                     "--same-start --start-noise 0.01"),
    ("ground_up2", "tracking --task-options '{{\"ground\": {{\"at_m\": 2, \"step_m\": 0.02}}}}' --trials {n} --cycles 11 "
                   "--same-start --start-noise 0.01"),
    ("ground_slope+3", "tracking --task-options '{{\"ground\": {{\"at_m\": 1.5, \"slope_deg\": 3}}}}' --trials {n} "
                       "--cycles 11 --same-start --start-noise 0.01"),
    ("ground_slope-3", "tracking --task-options '{{\"ground\": {{\"at_m\": 1.5, \"slope_deg\": -3}}}}' --trials {n} "
                       "--cycles 11 --same-start --start-noise 0.01"),
    ("body_small", "tracking --human-options '{{\"height_m\": 1.60, \"mass_kg\": 58}}' --trials {n} --cycles 11 "
                   "--same-start --start-noise 0.01"),
    ("body_tall", "tracking --human-options '{{\"height_m\": 1.85, \"mass_kg\": 85}}' --trials {n} --cycles 11 "
                  "--same-start --start-noise 0.01"),
]
PUSH = "push --trials {p} --phases 4 --forces 100,-100 --duration 0.2"
BASE = "--human myolegs --device none --human-controller reflex"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--params", required=True, help="the reflex parameter file to judge")
    ap.add_argument("--out", required=True, help="output directory")
    ap.add_argument("--workers", type=int, default=None, help="parallel processes (default: all cores)")
    ap.add_argument("--quick", action="store_true", help="3 trials per check (20 pushes otherwise 4)")
    ap.add_argument("--only", default=None, help="comma-separated check names (and 'push'): run these only")
    a = ap.parse_args(argv)

    def body():
        import codesign
        from codesign import cli
        from codesign.errors import CodesignError
        if not Path(a.params).is_file():
            raise CodesignError(f"--params: no such file {a.params}")
        out = Path(a.out)
        out.mkdir(parents=True, exist_ok=True)
        n, p = (3, 4) if a.quick else (10, 20)
        only = None if a.only is None else {s.strip() for s in a.only.split(",") if s.strip()}
        opts = f"{BASE} --human-controller-options {shlex.quote(json.dumps({'params': a.params}))}"
        workers = [] if a.workers is None else ["--workers", str(a.workers)]
        result = {"params": a.params, "measured": f"{datetime.date.today()}, codesign {codesign.__version__}",
                  "command": "codesign validate tracking|push " + BASE + " --human-controller-options "
                             "'{\"params\": FILE}' ...; per entry", "validations": {}, "push": None}
        for name, check in CHECKS:
            if only is not None and name not in only:
                continue
            options = check.format(n=n)
            d = out / name
            argv = ["validate", *shlex.split(options), *shlex.split(opts), *workers, "--out", str(d)]
            if cli.main(argv) != 0:
                raise CodesignError(f"{name}: validate failed (see above)")
            s = json.loads((d / "summary.json").read_text())
            walked = [round(float(t["duration_s"]), 2) for t in s["per_trial"]]
            result["validations"][name] = {
                "options": "validate " + options, "fell": s["fell_trials"], "trials": s["trials"], "walked_s": walked,
                "aid_force_rms_n": s["balance_aid_force_rms_n"], "aid_moment_rms_nm": s["balance_aid_moment_rms_nm"],
                "gait": s.get("gait", {})}
            g = s.get("gait", {})
            print(f"{name:15s} {s['trials'] - s['fell_trials']} of {s['trials']} walk; "
                  f"{g.get('speed_m_s', float('nan')):.2f} m/s, {g.get('net_metabolic_w_per_kg', float('nan')):.1f} W/kg",
                  flush=True)
            (out / "battery.json").write_text(json.dumps(result, indent=1, default=float))
        if only is None or "push" in only:
            options = PUSH.format(p=p)
            d = out / "push"
            if cli.main(["validate", *shlex.split(options), *shlex.split(opts), *workers, "--out", str(d)]) != 0:
                raise CodesignError("push: validate failed (see above)")
            s = json.loads((d / "summary.json").read_text())
            result["push"] = {"options": "validate " + options, "summary": s}
            for f, v in s["per_force"].items():
                print(f"push {float(f):+.0f} N      {v['trials'] - v['falls']} of {v['trials']} walk on; speed back "
                      f"within 10 % in {v.get('speed_recovered_trials')}", flush=True)
        (out / "battery.json").write_text(json.dumps(result, indent=1, default=float))
        print(f"wrote {out / 'battery.json'}")
    return run_main(body)


if __name__ == "__main__":
    sys.exit(main())
