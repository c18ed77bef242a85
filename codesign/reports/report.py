"""``codesign report RUN_DIR``: the paper's figures and a report.md with the numbers behind them.

* optimization progress (Fig. 6 top): joint error, muscle effort and peak strap force of every
  evaluated design vs evaluation index;
* strategies (Fig. 6 bottom): normalized minimum total cost so far vs evaluation for control-only,
  structure-only and co-optimization, from a ``codesign compare`` directory;
* joint-axis alignment (Fig. 7): distance and angle between paired human/device axes over the gait
  cycle, default vs optimized design, mean ± sd over trials with different start phases;
* muscle and strap forces over the gait cycle, default vs optimized, from the held-out trials;
* held-out trials: the default and optimized designs (and, with ``reference_controller``, the
  optimized structure under another device controller, e.g. ``zero``) on ``trials`` start phases
  (all but trial 0 unseen by the optimizer), every objective term per trial and paired changes
  (:mod:`codesign.runners.heldout`);
* tracking validation (Fig. 4) and push recovery (Fig. 5) from ``codesign validate`` directories;
* studies' tables and figures (``study_dirs``: a study's ``summary.json``, ``table.md`` and figures,
  e.g. the human-in-the-loop conditions of ``studies/reflex_adaptation.py``);
* the optimized design beside the default, with units: the best evaluation, or with ``pick``
  "centroid" the last full CMA generation's mean (a ``codesign fit-human --fresh-starts`` run's
  estimate); a run stopped before its end (no best.json) reports its best stored evaluation.
Every number in report.md is also written to report.json (the test recomputes one from the store).
"""
from __future__ import annotations

import json
import shutil
import warnings
from collections.abc import Mapping
from pathlib import Path

import matplotlib
import mujoco
import numpy as np

from .. import registry
from ..errors import CodesignError
from ..interfaces import Controller
from ..runfiles import JOINT_AS, centroid, design_of, read_evaluations
from ..sim.jobs import Job, keep_setups, run_jobs, setup_for
from ..sim.rollout import rollout
from ..sim.setup import SetupSpec
from ..analysis import metrics
from ..runners import heldout
from ..runners.heldout import run_trials

PAIR_TYPES = ("hip", "ankle", "elbow")


def _plt():
    matplotlib.use("Agg")     # before pyplot: no display needed
    import matplotlib.pyplot as plt
    return plt


def load_run(run_dir: Path) -> dict:
    run_dir = Path(run_dir)
    if not (run_dir / "run.json").is_file() or not (run_dir / "evaluations.jsonl").is_file():
        raise CodesignError(f"{run_dir} is not a run directory (no run.json / evaluations.jsonl); "
                            "make one with `codesign run`")
    run = json.loads((run_dir / "run.json").read_text())
    evals = sorted(read_evaluations(run_dir), key=lambda r: r["id"])
    if not evals:
        raise CodesignError(f"{run_dir} holds no finished evaluation yet")
    best = json.loads((run_dir / "best.json").read_text()) if (run_dir / "best.json").is_file() else None
    return {"dir": run_dir, "run": run, "evals": evals, "best": best}


def min_so_far(totals) -> np.ndarray:
    return np.minimum.accumulate(np.asarray(totals, float))


# -- Fig. 6 top -------------------------------------------------------------------------------
def _objective(run_config: dict):
    try:
        return registry.create("objectives", run_config.get("objective") or registry.default("objective"),
                               **(run_config.get("objective_options") or {}))
    except CodesignError:
        return None               # the objective's plugin is not installed here: names only


def term_labels(objective, evals) -> dict[str, tuple[str, str]]:
    """cost term -> (label, unit) from the run's objective (``Objective.term_info``); without it
    (None), every stored term labelled by its name."""
    info = objective.term_info() if objective is not None else {}
    terms = [t for t in evals[0].get("terms", {})] if evals else []
    return {t: info.get(t, (t, "-")) for t in (list(info) or terms)}


def plot_progress(evals, path: Path, labels: dict[str, tuple[str, str]]) -> dict:
    plt = _plt()
    idx = np.array([e["id"] for e in evals])
    ok = np.array([e.get("status") == "ok" for e in evals])
    fig, axes = plt.subplots(len(labels) + 1, 1, figsize=(7, 2 * (len(labels) + 1)), sharex=True)
    numbers = {}
    for ax, (term, (label, unit)) in zip(axes, labels.items()):
        y = np.array([e.get("terms", {}).get(term, np.nan) for e in evals], float)
        ax.plot(idx[ok], y[ok], "o", ms=3, color="C0", label="evaluated design")
        if (~ok).any():
            ax.plot(idx[~ok], y[~ok], "x", ms=4, color="red", label="fell / diverged (penalised)")
        ax.set_ylabel(f"{label}\n({unit})", fontsize=8)
        ax.grid(alpha=0.3)
        numbers[term] = {"default": float(y[0]), "min": float(np.nanmin(y[ok])) if ok.any() else None}
    tot = np.array([e["total"] for e in evals], float)
    axes[-1].plot(idx, tot, "o", ms=3, color="C2", label="total cost")
    axes[-1].plot(idx, min_so_far(tot), "-", color="k", label="best so far")
    axes[-1].set_ylabel("total cost\n(normalized, -)", fontsize=8)
    axes[-1].set_xlabel("evaluation index")
    axes[-1].grid(alpha=0.3)
    for ax in axes:
        ax.legend(fontsize=7, loc="upper right")
    fig.suptitle("Optimization progress: every evaluated design", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return numbers


# -- Fig. 6 bottom ----------------------------------------------------------------------------
def strategy_curves(compare_dir: Path) -> dict[str, list[np.ndarray]]:
    """strategy -> list over seeds of min-cost-so-far normalized by that run's default cost."""
    out: dict[str, list[np.ndarray]] = {}
    for sub in sorted(Path(compare_dir).iterdir()):
        if not (sub / "evaluations.jsonl").is_file():
            continue
        run = load_run(sub)
        strategy = run["run"].get("strategy") or sub.name.split("_")[0]
        strategy = JOINT_AS.get(strategy, strategy)      # a joint fit: the human adapts in the search
        totals = [e["total"] for e in run["evals"]]
        out.setdefault(strategy, []).append(min_so_far(totals) / totals[0])
    if not out:
        raise CodesignError(f"{compare_dir} holds no run directories (make one with `codesign compare`)")
    return out


def plot_strategies(curves, path: Path) -> dict:
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6.5, 3.8))
    numbers = {}
    for k, (strategy, runs) in enumerate(sorted(curves.items())):
        n = min(len(r) for r in runs)
        a = np.stack([r[:n] for r in runs])
        x = np.arange(1, n + 1)
        med = np.median(a, 0)
        ax.fill_between(x, a.min(0), a.max(0), color=f"C{k}", alpha=0.2, lw=0)
        ax.plot(x, med, color=f"C{k}", label=f"{strategy} (median of {len(runs)} seeds, range shaded)")
        numbers[strategy] = {"median_final": float(np.median(a[:, -1])), "finals": a[:, -1].tolist(), "n_evals": n}
    ax.set_xlabel("evaluation")
    ax.set_ylabel("min total cost so far / default (-)")
    ax.set_title("Co-optimization vs optimizing one domain", fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return numbers


# -- Fig. 7 -----------------------------------------------------------------------------------
def alignment_over_cycle(results, n_bins=50) -> dict[str, dict[str, np.ndarray]]:
    """joint type -> {"distance_m"|"angle_rad": (trials, n_bins)} (both sides averaged), binned by
    the reference's gait phase."""
    out: dict[str, dict[str, list]] = {}
    for record, meta in results:
        al = metrics.axis_alignment(record, meta)
        phase = metrics.reference_phase(record, meta)
        bins = np.minimum((phase * n_bins).astype(int), n_bins - 1)
        per_type: dict[str, dict[str, list]] = {}
        for pair, v in al.items():
            jt = metrics.joint_type(pair)
            if jt not in PAIR_TYPES or "adduction" in pair:
                continue
            for key in ("distance_m", "angle_rad"):
                prof = np.array([v[key][bins == b].mean() if (bins == b).any() else np.nan for b in range(n_bins)])
                per_type.setdefault(jt, {}).setdefault(key, []).append(prof)
        for jt, d in per_type.items():
            for key, profs in d.items():
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore", RuntimeWarning)   # phase bins a short trial missed
                    out.setdefault(jt, {}).setdefault(key, []).append(np.nanmean(profs, 0))
    return {jt: {k: np.stack(v) for k, v in d.items()} for jt, d in out.items()}


def plot_alignment(default, optimized, path: Path) -> dict:
    plt = _plt()
    types = [t for t in PAIR_TYPES if t in default]
    fig, axes = plt.subplots(2, len(types), figsize=(3.3 * len(types), 5.2), squeeze=False)
    numbers = {}
    for c, jt in enumerate(types):
        numbers[jt] = {}
        for r, (key, label, scale, unit) in enumerate((("distance_m", "axis distance", 1e3, "mm"),
                                                       ("angle_rad", "axis angle", np.rad2deg(1), "deg"))):
            ax = axes[r, c]
            for k, (name, data) in enumerate((("default", default), ("optimized", optimized))):
                a = data[jt][key] * scale
                x = np.linspace(0, 100, a.shape[1], endpoint=False)
                m, s = np.nanmean(a, 0), np.nanstd(a, 0)
                ax.fill_between(x, m - s, m + s, color=f"C{k}", alpha=0.25, lw=0)
                ax.plot(x, m, color=f"C{k}", label=f"{name} (mean ± sd, {a.shape[0]} trials)")
                numbers[jt].setdefault(name, {})[f"{key}_mean"] = float(np.nanmean(data[jt][key]))
                # the spread between trials: sd of each trial's mean over the cycle
                numbers[jt][name][f"{key}_sd"] = float(np.nanstd(np.nanmean(data[jt][key], 1)))
            ax.set_title(f"{jt}: {label}", fontsize=9)
            ax.set_ylabel(f"{label} ({unit})")
            ax.set_xlabel("gait cycle (%)")
            ax.grid(alpha=0.3)
    axes[0, 0].legend(fontsize=7)
    fig.suptitle("Human-device joint-axis alignment over the gait cycle", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return numbers


class TaskEpisodes(Mapping):
    """Design name -> (record, meta) of one episode of it from t0 = 0 (the run's warmup, cut, and
    episode length), for ``Task.report_figures``: simulated together when one is first read, never
    if none is."""

    def __init__(self, spec: SetupSpec, designs: dict, duration: float, workers=None, scheduler=None,
                 warmup: float = 0.0):
        self.spec, self.designs, self.duration, self.warmup = spec, designs, float(duration), float(warmup)
        self.workers, self.scheduler, self._done = workers, scheduler, None

    def __getitem__(self, name):
        if self._done is None:
            jobs = [Job(duration=self.warmup + self.duration, design=d) for d in self.designs.values()]
            done = run_jobs(self.spec, jobs, self.workers, self.scheduler)
            self._done = {k: (metrics.after_warmup(r, m, self.warmup), m) for k, (r, m) in zip(self.designs, done)}
        return self._done[name]

    def __iter__(self):
        return iter(self.designs)

    def __len__(self):
        return len(self.designs)


# -- image strip ----------------------------------------------------------------------------
def render_strip(spec: SetupSpec, designs: dict[str, dict], path: Path, frames=5, width=320, height=400) -> str:
    """Rows of off-screen renders (one row per design) at evenly spaced instants of one gait cycle.
    Returns "" on success or the reason it was skipped (no OpenGL backend)."""
    setup = setup_for(spec)
    try:
        renderer = mujoco.Renderer(setup.comp.model, height, width)
    except Exception as exc:  # noqa: BLE001 - any GL failure means "no renderer here"
        return f"no OpenGL backend for off-screen rendering ({type(exc).__name__}); set MUJOCO_GL=egl or osmesa"
    plt = _plt()
    ref = setup.references[0]
    fig, axes = plt.subplots(len(designs), frames, figsize=(1.8 * frames, 2.4 * len(designs)), squeeze=False)
    for r, (name, design) in enumerate(designs.items()):
        setup.design(design)
        setup.use_reference(0)
        shots = []
        times = np.linspace(0, ref.period, frames, endpoint=False)

        class Camera(Controller):
            """Device-controller wrapper that grabs a frame at the requested instants."""
            role = "device"

            def __init__(self, inner):
                self.inner, self.k = inner, 0

            def extras(self):
                return self.inner.extras() if self.inner else {}

            def reset(self, ctx, data, t0):
                if self.inner:
                    self.inner.reset(ctx, data, t0)

            def __call__(self, ctx, data, t):
                if self.inner:
                    self.inner(ctx, data, t)
                if self.k < len(times) and t >= times[self.k]:
                    cam = mujoco.MjvCamera()
                    # a task object (a box carried with a robot): frame it and both who hold it
                    held = next(iter(ctx.objects.values()))[1] if ctx.objects else None
                    cam.lookat[:] = data.xpos[ctx.model.body(held or ctx.human.segment_map["pelvis"]).id]
                    cam.distance, cam.azimuth, cam.elevation = (3.4 if held else 2.2), 180.0, -10.0
                    renderer.update_scene(data, cam)
                    shots.append(renderer.render().copy())
                    self.k += 1

        rollout(setup.comp, setup.human_ctrl, Camera(setup.device_ctrl), ref.period, stop_on_fall=False)
        for c in range(frames):
            ax = axes[r, c]
            if c < len(shots):
                ax.imshow(shots[c])
            ax.set_xticks([])
            ax.set_yticks([])
            if r == 0:
                ax.set_title(f"{100 * c / frames:.0f}% cycle", fontsize=8)
        axes[r, 0].set_ylabel(name, fontsize=9)
    setup.design({})
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    renderer.close()
    return ""


# -- the report -------------------------------------------------------------------------------
def _fmt(x) -> str:
    return "n/a" if x is None or not np.isfinite(x) else f"{x:.4g}"


def _design_table(run, best) -> list[str]:
    rows = ["| dimension | unit | default | optimized |", "| --- | --- | --- | --- |"]
    defaults = design_of(run["evals"][0])
    for name, v in best["design"].items():
        value, unit = (v["value"], v.get("unit", "")) if isinstance(v, dict) else (v, "")
        rows.append(f"| {name} | {unit} | {defaults.get(name, float('nan')):.4g} | {value:.4g} |")
    return rows


#: muscle groups the forces figure shows: the right leg's largest by the default design's mean force
FORCE_GROUPS = 6


def force_curves(results, groups=None) -> dict[str, dict[str, np.ndarray]]:
    """Per % gait cycle of the right leg, over every cycle of ``results`` ((record, meta) trials):
    {"muscles": {group: (cycles, 101) N}, "cuffs": {cuff: (cycles, 101) N}} (strap tensions only
    where the episodes record straps); ``groups`` None: the muscle groups of ``metrics.muscle_groups``."""
    out: dict[str, dict[str, list]] = {"muscles": {}, "cuffs": {}}
    for record, meta in results:
        cycles = metrics.gait_cycles(record, meta, "r")
        if not cycles:
            continue
        g = groups if groups is not None else metrics.muscle_groups(meta)
        for name, v in metrics.group_forces(record, meta, g).items():
            if name.endswith("_r"):
                out["muscles"].setdefault(name, []).append(metrics.normalize_to_cycle(v, cycles))
        if np.asarray(record.get("strap_tension", np.zeros((1, 0)))).shape[1]:
            for cuff, c in metrics.strap_force_curve(record, meta, cycles).items():
                out["cuffs"].setdefault(cuff, []).append(c)
    return {k: {n: np.concatenate(v) for n, v in d.items()} for k, d in out.items()}


def plot_forces(default, optimized, path: Path) -> dict:
    """Muscle forces (the right leg's ``FORCE_GROUPS`` largest groups) and strap forces (the right
    leg's cuffs and the belt) over the gait cycle, default vs optimized, mean ± sd over cycles; returns each curve's mean."""
    plt = _plt()
    groups = sorted(default["muscles"], key=lambda g: -float(np.mean(default["muscles"][g])))[:FORCE_GROUPS]
    cuffs = [c for c in sorted(default["cuffs"]) if not c.endswith("_l")]     # the right leg's, and the belt
    panels = [("muscles", g) for g in groups] + [("cuffs", c) for c in cuffs]
    cols = 4
    rows = -(-len(panels) // cols)
    fig, axes = plt.subplots(rows, cols, figsize=(3.2 * cols, 2.6 * rows), squeeze=False)
    numbers: dict = {"muscles": {}, "cuffs": {}}
    for ax, (kind, name) in zip(axes.flat, panels):
        for k, (label, data) in enumerate((("default", default), ("optimized", optimized))):
            a = data[kind].get(name)
            if a is None or not len(a):
                continue
            x = np.linspace(0, 100, a.shape[1])
            m, sd = a.mean(0), a.std(0)
            ax.fill_between(x, m - sd, m + sd, color=f"C{k}", alpha=0.25, lw=0)
            ax.plot(x, m, color=f"C{k}", label=f"{label} ({a.shape[0]} cycles)")
            numbers[kind].setdefault(name, {})[f"{label}_mean_n"] = float(a.mean())
            numbers[kind][name][f"{label}_peak_n"] = float(m.max())
        ax.set_title(f"{'muscle group' if kind == 'muscles' else 'strap, cuff'} {name}", fontsize=8)
        ax.set_xlabel("gait cycle (%)", fontsize=8)
        ax.set_ylabel("force (N)", fontsize=8)
        ax.grid(alpha=0.3)
    for ax in list(axes.flat)[len(panels):]:
        ax.set_visible(False)
    axes.flat[0].legend(fontsize=7)
    fig.suptitle("Muscle and strap forces over the right leg's gait cycle (mean ± sd over cycles)", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return numbers


def picked_design(run: dict, pick: str = "best") -> dict | None:
    """The design a report calls optimized, as best.json lays it out: the run's best.json, else (a
    run stopped before its end) its best stored evaluation, the ``ok`` ones first; or with ``pick``
    "centroid" the mean design of the last full CMA generation (``runfiles.centroid``)."""
    if pick == "centroid":
        popsize = run["run"].get("popsize")
        if not popsize:
            raise CodesignError(f"{run['dir']}: the run has no fixed --popsize, so no generation to average")
        g, design, _ = centroid(run["evals"], int(popsize))
        return {"design": {k: {"value": v} for k, v in design.items()}, "id": None, "status": "centroid",
                "generation": g}
    if pick != "best":
        raise CodesignError(f"pick must be 'best' or 'centroid', got {pick!r}")
    if run["best"] is not None:
        return run["best"]
    best = min([r for r in run["evals"] if r.get("status") == "ok"] or run["evals"], key=lambda r: r["total"])
    return {"design": {k: {"value": v} for k, v in best["design"].items()}, "id": best["id"],
            "status": best.get("status"), "total": best["total"]}


def study_dir(d) -> Path:
    """``d`` as a study's output directory, or a one-line error if it holds no summary.json / table.md."""
    d = Path(d)
    if not (d / "summary.json").is_file() or not (d / "table.md").is_file():
        raise CodesignError(f"{d} is not a study directory (no summary.json / table.md)")
    return d


def study_section(study, out: Path) -> tuple[list[str], dict]:
    """A study's output (``summary.json``, ``table.md``, its figures) as a report section: its table
    and figures, copied beside the report as ``<study>_<figure>``."""
    d = study_dir(study)
    md = [f"## Study: {d.name}", ""]
    for png in sorted(d.glob("*.png")):
        name = f"{d.name}_{png.name}"
        shutil.copy(png, out / name)
        md += [f"![{d.name}]({name})", ""]
    table = (d / "table.md").read_text().strip().splitlines()
    md += [("#" + line) if line.startswith("#") else line for line in table] + [""]
    return md, json.loads((d / "summary.json").read_text())


def make_report(run_dir, out=None, compare_dir=None, tracking_dir=None, push_dir=None, trials=10,
                cycles=1.0, workers=None, render=True, scheduler=None, reference_controller=None,
                reference_controller_options=None, study_dirs=(), pick="best") -> dict:
    run = load_run(run_dir)
    for d in study_dirs:          # checked before anything is simulated
        study_dir(d)
    out = Path(out or Path(run_dir) / "report")
    out.mkdir(parents=True, exist_ok=True)
    md = [f"# codesign report: {Path(run_dir).name}", ""]
    numbers: dict = {"n_evaluations": len(run["evals"])}
    cfg = run["run"]
    md += [f"Setup: human `{cfg.get('spec', {}).get('human')}`, device `{cfg.get('spec', {}).get('device')}`, "
           f"strategy `{cfg.get('strategy')}`, budget {cfg.get('budget')}, {len(run['evals'])} evaluations.", ""]

    objective = _objective(cfg)
    labels = term_labels(objective, run["evals"])
    numbers["progress"] = plot_progress(run["evals"], out / "progress.png", labels)
    totals = [e["total"] for e in run["evals"]]
    numbers["default_cost"], numbers["best_cost"] = float(totals[0]), float(min(totals))
    md += ["## Optimization progress", "", "![progress](progress.png)", "",
           f"Default design total cost {totals[0]:.4f}; best {min(totals):.4f} "
           f"(evaluation {int(np.argmin(totals))}).", ""]
    md += ["| term | default | best seen |", "| --- | --- | --- |"]
    for term, v in numbers["progress"].items():
        md.append(f"| {labels[term][0]} ({labels[term][1]}) | {v['default']:.4g} | "
                  f"{'n/a' if v['min'] is None else format(v['min'], '.4g')} |")
    md.append("")
    diag = objective.diagnostic_info() if objective is not None else {}
    best_row = min(run["evals"], key=lambda e: e["total"])
    shown = {k: v for k, v in diag.items() if k in run["evals"][0].get("terms", {})}
    if shown:
        numbers["diagnostics"] = {k: {"default": run["evals"][0]["terms"].get(k), "best": best_row["terms"].get(k)}
                                  for k in shown}
        md += ["## Diagnostics", "",
               "Quantities the objective records with every evaluation but weighs in no total "
               "(its `diagnostic_info`), in the default design's and the best design's evaluations.", "",
               "| quantity | default | best |", "| --- | --- | --- |"]
        for k, (label, unit) in shown.items():
            d, b = numbers["diagnostics"][k]["default"], numbers["diagnostics"][k]["best"]
            md.append(f"| {label} ({unit}) | {_fmt(d)} | {_fmt(b)} |")
        md.append("")
    if cfg.get("pareto"):                 # a `codesign run --pareto` directory: its front
        from .pareto_plot import pareto_section
        section, numbers["pareto"] = pareto_section(run, out, labels)
        md += section
    if cfg.get("population"):             # a `codesign run --humans` directory: each body's terms
        from .population_section import body_section
        section, numbers["population"] = body_section(run["evals"], cfg, labels)
        md += section

    if compare_dir:
        numbers["strategies"] = plot_strategies(strategy_curves(compare_dir), out / "strategies.png")
        md += ["## Strategies", "", "![strategies](strategies.png)", "",
               "| strategy | median final normalized cost | per seed |", "| --- | --- | --- |"]
        for s, v in numbers["strategies"].items():
            md.append(f"| {s} | {v['median_final']:.4f} | {', '.join(f'{x:.4f}' for x in v['finals'])} |")
        md.append("")

    best = picked_design(run, pick)
    if best is not None and cfg.get("spec"):
        spec = SetupSpec(**cfg["spec"])
        best_design = {k: (v["value"] if isinstance(v, dict) else v) for k, v in best["design"].items()}
        episode = cfg.get("episode") or {}
        warmup = float(episode.get("warmup") or 0.0)     # as the run measured
        # a run graded on perturbed starts of its own initial state (a walker that walks by itself,
        # e.g. a `fit-human` run) is walked from such starts: starting it mid-stride in a
        # reference's pose would be gait initiation from a state it never met
        noise = float(episode.get("start_noise") or 0.0)
        starts = {"same_start": noise > 0, "start_noise": noise}
        has_axes = bool(setup_for(spec).comp.ctx.pairs)   # a device joint meant to sit on a human joint
        if reference_controller:       # built first: a bad name fails before anything is simulated
            keep_setups(2)             # and kept beside the run's own, so neither is built twice
            ref_spec, ref_design = heldout.reference_condition(spec, best_design, reference_controller,
                                                               reference_controller_options)
        episodes = {"default": run_trials(spec, {}, trials, cycles, workers, scheduler, warmup, "report: default",
                                          **starts),
                    "optimized": run_trials(spec, best_design, trials, cycles, workers, scheduler, warmup,
                                            "report: optimized", **starts)}
        if reference_controller:
            episodes[reference_controller] = run_trials(ref_spec, ref_design, trials, cycles, workers,
                                                        scheduler, warmup, f"report: {reference_controller}", **starts)
        default = alignment_over_cycle(episodes["default"]) if has_axes else {}
        optimized = alignment_over_cycle(episodes["optimized"]) if has_axes else {}
        if default:
            numbers["alignment"] = plot_alignment(default, optimized, out / "alignment.png")
            md += ["## Joint-axis alignment", "", "![alignment](alignment.png)", "",
                   "| joint | default distance (mm) | optimized distance (mm) | default angle (deg) | optimized angle (deg) |",
                   "| --- | --- | --- | --- | --- |"]
            for jt, v in numbers["alignment"].items():
                cells = [f"{scale * v[name][key + '_mean']:.2f} ± {scale * v[name][key + '_sd']:.2f}"
                         for key, scale in (("distance_m", 1e3), ("angle_rad", np.rad2deg(1)))
                         for name in ("default", "optimized")]
                md.append(f"| {jt} | " + " | ".join(cells) + " |")
            n = next(iter(default.values()))["distance_m"].shape[0]
            md.append(f"\nMean over the gait cycle ± sd of the {n} trials' means.")
            md.append("")
        forces = {k: force_curves(episodes[k]) for k in ("default", "optimized")}
        if forces["default"]["muscles"] and forces["optimized"]["muscles"]:
            numbers["forces"] = plot_forces(forces["default"], forces["optimized"], out / "forces.png")
            md += ["## Muscle and strap forces", "", "![forces](forces.png)", "",
                   "Over the held-out trials' gait cycles (right leg), mean force over the cycle.", "",
                   "| force | default mean (N) | optimized mean (N) |", "| --- | --- | --- |"]
            for kind in ("muscles", "cuffs"):
                for name, v in numbers["forces"][kind].items():
                    md.append(f"| {'muscle group' if kind == 'muscles' else 'strap, cuff'} {name} | "
                              f"{_fmt(v.get('default_mean_n'))} | {_fmt(v.get('optimized_mean_n'))} |")
            md.append("")
        if objective is not None:
            per = {k: heldout.terms_per_trial(objective, eps) for k, eps in episodes.items()}
            pairs = [("optimized", "default")] + ([("optimized", reference_controller)] if reference_controller else [])
            numbers["heldout"] = heldout.compare_conditions(per, list(labels), pairs)
            md += heldout.section(numbers["heldout"], labels, cycles, warmup, reference_controller,
                                  start_noise=noise)
        what = (f"the mean design of generation {best['generation']} (`--pick centroid`)" if pick == "centroid"
                else f"evaluation {best.get('id')}")
        md += ["## Optimized design", "", f"The optimized design is {what}.", ""] + _design_table(run, best) + [""]
        task = setup_for(spec).task                 # the task's own figures (Task.report_figures)
        duration = (cfg.get("episode") or {}).get("duration") or task.default_duration()
        designs = TaskEpisodes(spec, {"default": {}, "optimized": best_design}, duration, workers, scheduler,
                               warmup)
        for title, file in task.report_figures(designs, out) or ():
            md += [f"## {title}", "", f"![{title}]({file})", ""]
        if render:
            why = render_strip(spec, {"default": {}, "optimized": best_design}, out / "walking.png")
            md += ["## Default vs optimized, walking", ""]
            md += [f"(image strip skipped: {why})", ""] if why else ["![walking](walking.png)", ""]

    for title, d, png, keys in (("Tracking validation", tracking_dir, "tracking.png",
                                 ("trials", "fell_trials", "joint_rms_rad", "balance_aid_force_rms_bw",
                                  "balance_aid_force_peak_bw", "balance_aid_forward_mean_bw",
                                  "balance_aid_power_mean_w", "balance_aid_positive_work_per_cycle_j",
                                  "wall_s_per_sim_s")),
                                ("Push recovery", push_dir, "push_recovery.png", ())):
        if not d:
            continue
        s = json.loads((Path(d) / "summary.json").read_text())
        shutil.copy(Path(d) / png, out / png)
        md += [f"## {title}", "", f"![{title}]({png})", ""]
        if keys:
            present = [k for k in keys if k in s]      # summaries of older versions lack the newer keys
            md += ["| quantity | value |", "| --- | --- |"] + [f"| {k} | {_fmt(s[k])} |" for k in present] + [""]
            numbers["tracking"] = {k: s[k] for k in present}
        else:
            md += ["| force (N) | joints: recovery mean (s) | sd (s) | pelvis speed: recovery mean (s) | "
                   "peak speed deviation (m/s) | aid during push, RMS (N) | falls |",
                   "| --- | --- | --- | --- | --- | --- | --- |"]
            for r in sorted(s["per_force"].values(), key=lambda r: r["force_n"]):
                md.append(f"| {r['force_n']:+.0f} | {_fmt(r['recovery_mean_s'])} | {_fmt(r['recovery_sd_s'])} | "
                          f"{_fmt(r.get('speed_recovery_mean_s'))} | {_fmt(r.get('peak_speed_dev_mps'))} | "
                          f"{_fmt(r.get('aid_force_rms_during_push_n'))} | {r['falls']}/{r['trials']} |")
            md.append("")
            numbers["push"] = s["per_force"]
    for d in study_dirs:
        section, summary = study_section(d, out)
        numbers.setdefault("studies", {})[Path(d).name] = summary
        md += section
    (out / "report.md").write_text("\n".join(md))
    (out / "report.json").write_text(json.dumps(numbers, indent=1, default=float))
    return numbers
