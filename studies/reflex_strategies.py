"""Co-optimization against control-only and structure-only with a human that adapts: each strategy
is a joint fit (``codesign fit-human --joint all|control|structure``), the reflex walker's gait
searched together with the device's whole design, its controller only, or its structure only
(protocol 2 of docs/reflex-human.md: the designer's cost is the human's own, so the minimum over
the device of the minimum over the gait is one search).

Every strategy and seed starts from the same walker (``--init``, e.g. one re-fitted wearing the
device) and the device's default design, with the same budget.  Each run's last full CMA
generation's centroid (gait and device together) is then walked on held-out perturbed starts
(``--heldout-trials`` x ``--heldout-seconds``, the adaptation study's starts), and the strategies
are compared per seed (seed k of one strategy against seed k of another, as ``codesign compare``
pairs them) on the held-out cost of transport and net metabolic rate, with falls; each design's
hip and ankle hinge distances from their joints are reported (does the search align them?).
Runs are resumable: a finished run is reused, a cut one resumed; instances started side by side
on the same ``--out`` share the runs (each claims one at a time).  ``--human-options`` fits and
walks another body, ``--objective-options`` changes the fits' cost (e.g. ``w_interaction``: the
straps' force priced beside the metabolic cost).  Writes ``summary.json``, ``table.md`` and
``strategies.png``.

    python studies/reflex_strategies.py --init bench/results/reflex_refit_X0_g40_params.json \\
        --seeds 5 --budget 161 --out runs/reflex_strategies
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from codesign import registry
from codesign.analysis.metabolics import metabolic_rate
from codesign.analysis.statistics import summarize_strategies
from codesign.cli.options import json_object
from codesign.errors import CodesignError
from codesign.sim.jobs import setup_for
from codesign.sim.setup import SetupSpec

sys.path.insert(0, str(Path(__file__).resolve().parent))
from reflexkit import run_main, walk_trials, write_study  # noqa: E402

#: label -> fit-human --joint value (co searches every device dimension)
STRATEGIES = {"co": "all", "control": "control", "structure": "structure"}
REFERENCE = "co"
JOINTS = ("hip_flexion_r", "ankle_angle_r")
#: the command line of the environment this study runs in
CODESIGN = str(Path(sys.executable).with_name("codesign"))


def paired_by_seed(values: dict[str, list[float]]) -> dict:
    """``codesign compare``'s statistics of the reference against each other strategy, over the seeds
    both have a finite value for (a run whose held-out walks all fell has none)."""
    out: dict = {"strategies": summarize_strategies({k: [x for x in v if np.isfinite(x)] for k, v in values.items()},
                                                    reference=REFERENCE)["strategies"], "paired": {}}
    ref = values.get(REFERENCE)
    for k, v in values.items():
        if ref is None or k == REFERENCE:
            continue
        both = [i for i in range(min(len(ref), len(v))) if np.isfinite(ref[i]) and np.isfinite(v[i])]
        if both:
            pair = summarize_strategies({REFERENCE: [ref[i] for i in both], k: [v[i] for i in both]},
                                        reference=REFERENCE)["paired"]
            out["paired"].update(pair)
    return out


def free_of(init: str) -> list[str]:
    """The parameters a walker's own fit searched (its provenance's ``free``, or the ``free`` option
    of its command in files written before provenance kept it), else every one."""
    doc = json.loads(Path(init).read_text())
    if doc.get("provenance", {}).get("free"):
        return list(doc["provenance"]["free"])
    cmd = doc.get("provenance", {}).get("command", "")
    marker = '{"free": '
    if marker in cmd:
        start = cmd.index(marker)
        depth = 0
        for i, ch in enumerate(cmd[start:], start):
            depth += ch == "{"
            depth -= ch == "}"
            if depth == 0:
                return json.loads(cmd[start:i + 1])["free"]
    return list(doc["parameters"])


#: the fits' gait objective options, before --objective-options
OBJECTIVE = {"fall_pays": "effort", "w_cycle": 0}


def fit_command(args, joint: str, seed: int, out: Path, free: list[str]) -> list[str]:
    return [CODESIGN, "fit-human", "--human", args.human, "--human-options", json.dumps(args.human_options),
            "--device", args.device,
            "--device-controller", args.device_controller, "--joint", joint, "--device-step", str(args.device_step),
            "--init", args.init, "--human-controller-options", json.dumps({"free": free}),
            "--budget", str(args.budget), "--duration", str(args.duration), "--warmup", "0.5",
            "--step", str(args.step), "--trials", str(args.trials), "--repeats", "1", "--start-noise", "0.01",
            "--fresh-starts", "--all-trials", "--popsize", str(args.popsize), "--seed", str(seed),
            "--objective-options", json.dumps({**OBJECTIVE, **args.objective_options}), "--workers", "1",
            "--quiet", "--out", str(out)]


def evaluations(run: Path) -> int:
    f = run / "evaluations.jsonl"
    return sum(1 for _ in f.open()) if f.is_file() else 0


def ensure_run(args, label: str, seed: int, free: list[str]) -> Path:
    """The strategy's run for ``seed``: reused when it has the budget, resumed when cut, else started."""
    run = Path(args.out) / f"{label}_seed{seed}"
    n = evaluations(run)
    if n >= args.budget:
        return run
    if (run / "run.json").is_file():
        cmd = [CODESIGN, "fit-human", "--resume", str(run), "--budget", str(args.budget),
               "--quiet"]
    else:
        cmd = fit_command(args, STRATEGIES[label], seed, run, free)
    print(f"[{label} seed {seed}] {'resuming at ' + str(n) if n else 'starting'}", file=sys.stderr, flush=True)
    done = subprocess.run(cmd, capture_output=True, text=True)
    if done.returncode != 0:
        raise CodesignError(f"{label} seed {seed}: fit-human failed: "
                            f"{(done.stderr.strip().splitlines() or ['?'])[-1]}")
    return run


def _lock(run: Path) -> bool:
    """Claim ``run`` for this process (``study.lock`` holding its pid; a dead holder's lock is taken
    over), so that several instances of the study share the runs out between them."""
    run.mkdir(parents=True, exist_ok=True)
    lock = run / "study.lock"
    try:
        fd = os.open(lock, os.O_CREAT | os.O_EXCL | os.O_WRONLY)
    except FileExistsError:
        try:
            holder = int(lock.read_text() or 0)
            os.kill(holder, 0)
            return holder == os.getpid()
        except (ValueError, ProcessLookupError, PermissionError, OSError):
            lock.unlink(missing_ok=True)                  # its holder is gone
            return _lock(run)
    with os.fdopen(fd, "w") as f:
        f.write(str(os.getpid()))
    return True


def each_run(args, labels, free) -> dict:
    """(run, held-out result) per (strategy, seed): each run fitted (or resumed) and walked by
    whichever instance of the study claims it first; the others wait for what they did not claim."""
    pending = [(label, k) for label in labels for k in range(args.seeds)]
    done: dict = {}
    while pending:
        claimed = False
        for label, k in list(pending):
            run = Path(args.out) / f"{label}_seed{k}"
            if not _lock(run):
                continue
            claimed = True
            try:
                ensure_run(args, label, k, free)
                done[(label, k)] = (run, heldout_cached(args, run, f"{label} seed {k} held-out"))
            finally:
                (run / "study.lock").unlink(missing_ok=True)
            pending.remove((label, k))
        if pending and not claimed:
            time.sleep(15)                               # another instance holds the rest
    return done


def centroid_file(run: Path) -> tuple[Path, dict]:
    """The run's last full generation's centroid as a parameter file, and its device design."""
    from codesign.cli.fit_human import write_parameters
    from codesign.optimize.store import read_config
    path = run / "centroid_params.json"
    write_parameters(run, read_config(run), str(path), "centroid", None, own=False)
    doc = json.loads(path.read_text())
    return path, doc["device_design"]


def heldout_cached(args, run: Path, label: str) -> dict:
    """The run's held-out walks, kept in the run (``heldout.json``) and reused while the run and the
    held-out protocol are unchanged (two instances of the study may split the strategies)."""
    key = {"evaluations": evaluations(run), "trials": args.heldout_trials, "seconds": args.heldout_seconds}
    cache = run / "heldout.json"
    if cache.is_file():
        kept = json.loads(cache.read_text())
        if kept.get("key") == key:
            return kept["result"]
    params, design = centroid_file(run)
    result = {"design": design, **heldout(args, params, design, label)}
    cache.write_text(json.dumps({"key": key, "result": result}, default=float))
    return result


def heldout(args, params: Path, design: dict, label: str) -> dict:
    spec = registry.apply_spec_defaults(SetupSpec(
        human=args.human, human_options=dict(args.human_options), device=args.device,
        device_controller=args.device_controller, human_controller="reflex",
        human_controller_options={"params": str(params)}))
    setup = setup_for(spec)
    results = walk_trials(spec, design, args.heldout_trials, args.heldout_seconds, 1.0, 0.01, 0, args.workers, label)
    per = []
    for r, m in results:
        met = metabolic_rate(r, m, warmup=1.0)
        per.append({"fell": bool(m["fell"] or m["diverged"]), "walked_s": float(m["duration_s"]),
                    "net_w_kg": float(met["mean_w_per_kg"]["net"]), "cot_j_kg_m": float(met["net_cost_of_transport"]),
                    "speed_m_s": float(met["speed_m_s"])})
    walked = [p for p in per if not p["fell"]]
    al = setup.device.neutral_alignment(setup.comp.geometry, design)

    def mean(k):
        return float(np.mean([p[k] for p in walked])) if walked else float("nan")
    return {"trials": per, "falls": len(per) - len(walked), **{f"{k}_mean": mean(k) for k in
                                                              ("net_w_kg", "cot_j_kg_m", "speed_m_s")},
            "alignment_mm": {j: 1e3 * float(al[j][0]) for j in JOINTS}}


def table(out: dict) -> str:
    lines = ["| strategy | seed | final-generation cost (median of the walked) | held-out falls | net metabolic (W/kg) "
             "| CoT (J/(kg m)) | speed (m/s) | hip / ankle hinge distance (mm) |", "|---|---|---|---|---|---|---|---|"]
    n = out["protocol"]["heldout_trials"]
    for label, runs in out["runs"].items():
        for r in runs:
            h = r["heldout"]
            lines.append(f"| {label} | {r['seed']} | {r['fit_cost']:.2f} | {h['falls']}/{n} | {h['net_w_kg_mean']:.2f} | "
                         f"{h['cot_j_kg_m_mean']:.2f} | {h['speed_m_s_mean']:.2f} | "
                         f"{h['alignment_mm'][JOINTS[0]]:.1f} / {h['alignment_mm'][JOINTS[1]]:.1f} |")
    d = out["default_alignment_mm"]
    lines.append(f"\n* default design: hip / ankle hinge distance {d[JOINTS[0]]:.1f} / {d[JOINTS[1]]:.1f} mm")
    for metric, stats in out["paired"].items():
        for pair, c in stats["paired"].items():
            lines.append(f"* {metric}, {pair.replace('_vs_', ' - ')} per seed: median {c['median_diff']:+.3f} "
                         f"[{c['ci'][0]:+.3f}, {c['ci'][1]:+.3f}], {c['n_a_better']} of {c['n']} seeds lower, "
                         f"sign p {c['sign_test_p']:.3g}")
    return "\n".join(lines) + "\n"


def plot(out: dict, path: Path) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(1, 2, figsize=(9, 3.6))
    for ax, key, name in ((axes[0], "cot_j_kg_m_mean", "held-out CoT (J/(kg m))"),
                          (axes[1], "net_w_kg_mean", "held-out net metabolic (W/kg)")):
        for i, (label, runs) in enumerate(out["runs"].items()):
            ys = [r["heldout"][key] for r in runs]
            ax.scatter(np.full(len(ys), i) + np.linspace(-0.12, 0.12, len(ys)), ys, s=18)
            ok = [y for y in ys if np.isfinite(y)]
            if ok:
                ax.hlines(np.median(ok), i - 0.25, i + 0.25, color="k")
        ax.set_xticks(range(len(out["runs"])), list(out["runs"]))
        ax.set_ylabel(name)
    fig.suptitle(f"reflex walker + {out['protocol']['device']}: joint fits, {out['protocol']['seeds']} seeds, "
                 f"budget {out['protocol']['budget']}", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def fit_cost(run: Path, popsize: int) -> float:
    """The last full generation's median cost over the candidates that walked every trial through."""
    from codesign.runfiles import centroid, read_evaluations
    rows = read_evaluations(run)
    try:
        _, _, last = centroid(rows, popsize)
    except CodesignError:            # no full generation yet: every row
        last = rows
    walked = [r["total"] for r in last if r.get("survived", 0) >= 0.999]
    return float(np.median(walked)) if walked else float("nan")


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--init", required=True, help="the walker every fit starts from (a reflex parameter file)")
    p.add_argument("--human", default="myolegs")
    p.add_argument("--human-options", default="{}", metavar="JSON",
                   help="the body, e.g. '{\"height_m\": 1.55, \"mass_kg\": 50}' (default: the model's own)")
    p.add_argument("--device", default="openexo")
    p.add_argument("--device-controller", default="zhang_collins")
    p.add_argument("--objective-options", default="{}", metavar="JSON",
                   help="gait objective options over fall_pays effort, w_cycle 0, e.g. '{\"w_interaction\": 10}'")
    p.add_argument("--strategies", default="co,control,structure")
    p.add_argument("--seeds", type=int, default=5)
    p.add_argument("--budget", type=int, default=161, help="evaluations per run, the start included")
    p.add_argument("--popsize", type=int, default=16)
    p.add_argument("--step", type=float, default=0.01, help="the gait's initial CMA step (fraction of range)")
    p.add_argument("--device-step", type=float, default=0.1, help="the device's initial CMA step")
    p.add_argument("--duration", type=float, default=10.0, help="s per fit trial after 0.5 s warm-up")
    p.add_argument("--trials", type=int, default=2, help="starts per fit evaluation (new each generation)")
    p.add_argument("--heldout-trials", type=int, default=10)
    p.add_argument("--heldout-seconds", type=float, default=30.0)
    p.add_argument("--workers", type=int, default=None, help="held-out walks' processes")
    p.add_argument("--out", required=True)
    args = p.parse_args(argv)

    def body():
        args.human_options = json_object(args.human_options, "--human-options")
        args.objective_options = json_object(args.objective_options, "--objective-options")
        labels = [s.strip() for s in args.strategies.split(",") if s.strip()]
        bad = [s for s in labels if s not in STRATEGIES]
        if bad or not labels or len(set(labels)) != len(labels):
            raise CodesignError(f"--strategies: comma-separated, each once, of {', '.join(STRATEGIES)}; "
                                f"got {args.strategies!r}")
        if args.seeds < 1 or args.budget < args.popsize + 1 or args.heldout_trials < 2:
            raise CodesignError("need --seeds >= 1, --budget >= --popsize + 1 and --heldout-trials >= 2")
        if not Path(args.init).is_file():
            raise CodesignError(f"--init {args.init}: no such file")
        free = free_of(args.init)
        out = {"protocol": {k: getattr(args, k) for k in ("init", "human", "human_options", "device",
                                                          "device_controller", "objective_options", "seeds",
                                                          "budget", "popsize", "step", "device_step", "duration",
                                                          "trials", "heldout_trials", "heldout_seconds")},
               "runs": {}}
        out["protocol"].update(free=len(free), fit="fit-human --joint, --fresh-starts --all-trials, gait objective "
                               f"({json.dumps({**OBJECTIVE, **args.objective_options})}); held-out: perturbed "
                               "variant starts, seed 0")
        done = each_run(args, labels, free)
        for label in labels:
            out["runs"][label] = []
            for k in range(args.seeds):
                run, h = done[(label, k)]
                design = h.pop("design")
                out["runs"][label].append({"seed": k, "run": str(run), "fit_cost": fit_cost(run, args.popsize),
                                           "design": design, "heldout": h})
        spec = registry.apply_spec_defaults(SetupSpec(human=args.human, human_options=dict(args.human_options),
                                                      device=args.device, device_controller=args.device_controller))
        s = setup_for(spec)
        al = s.device.neutral_alignment(s.comp.geometry)
        out["default_alignment_mm"] = {j: 1e3 * float(al[j][0]) for j in JOINTS}
        out["paired"] = {m: paired_by_seed({lab: [r["heldout"][m] for r in runs] for lab, runs in out["runs"].items()})
                         for m in ("cot_j_kg_m_mean", "net_w_kg_mean")}
        write_study(args.out, out, table, plot, "strategies.png")
    return run_main(body)


if __name__ == "__main__":
    sys.exit(main())
