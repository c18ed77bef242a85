"""The optimization engine: a CMA-ES loop over the normalized design space (ask/tell in batches of
the executor's workers), evaluating designs with :func:`codesign.optimize.evaluate.evaluate`.

Run directory layout (:mod:`codesign.optimize.store`): run.json (config), evaluations.jsonl (one line per finished
evaluation), best.json, summary.json.  The first evaluation is always the default design; its terms
are the objective's normalization baseline.  Resuming re-tells the stored evaluations to a fresh
optimizer (replaying its asks batch by batch, so a deterministic run continues exactly where it
stopped) and continues until ``budget`` evaluations exist.

The ``staged`` strategy is two searches in one run directory, evaluations numbered on: first
``structure`` (from the default design) for the first ``stage1_budget`` evaluations (default: half the
budget, rounded up, the default design included; fixed in run.json when the run starts), then ``co``
over every dimension with CMA's mean at the best stage-1 design (its control gains still at their
defaults) and the same initial step (``STEP0``).  The stage boundary is an evaluation index and the
stage-2 start is the best stored stage-1 row, so resuming rebuilds either stage from the store alone
(replaying only that stage's rows) and continues exactly as an uninterrupted run would.

Two options change what one evaluation is (both stored in run.json, so a resume keeps them):
``pareto`` (:mod:`codesign.optimize.pareto`) tells the optimizer a vector of normalized cost terms,
each row keeping it as ``losses``, and writes the non-dominated set to pareto.json; ``population``
(:mod:`codesign.optimize.population`) evaluates each design on several bodies, each row keeping the
bodies' own terms and costs under ``bodies``.  Replaying re-tells the same losses as the run told."""
from __future__ import annotations

import math
import time
from pathlib import Path

import nevergrad as ng
import numpy as np

from .. import registry
from ..errors import CodesignError
from ..progress import Progress
from ..sim.executors import make_executor, one_line
from . import pareto as mo
from . import population as pop
from .config import RunConfig
from .evaluate import evaluate, get_objective, get_setup
from .strategies import JOINT
from .store import Store, code_version, coords_of, design_of, read_config, write_json_atomic


def check_config(cfg) -> RunConfig:
    """The configuration typed and checked (:class:`RunConfig`), then what needs the plugins: the
    population's bodies and the Pareto terms against the objective."""
    rc = cfg if isinstance(cfg, RunConfig) else RunConfig.from_dict(cfg)
    pop.check_population(rc.population, rc.spec)
    if rc.pareto is not None:
        name = rc.objective or registry.default("objective")
        mo.resolve(rc.pareto, get_objective(name, rc.objective_options), name)
    return rc


def dims_for(space, strategy: str) -> list[str]:
    """The dimensions a strategy searches (staged: every device dimension, over its two stages)."""
    if strategy in ("co", "staged"):
        return [d.name for d in space.dims if d.kind != "human"]
    if strategy == "joint":
        return list(space.names)
    if strategy in JOINT:                       # joint_control / joint_structure: the human and one device kind
        kind = strategy.split("_", 1)[1]
        return [d.name for d in space.dims if d.kind in ("human", kind)]
    return space.subset(strategy)


def _vec_key(u) -> tuple:
    return tuple(np.round(np.asarray(u, float), 12).tolist())


def _make_optimizer(k: int, seed: int, workers: int, init=None, step0: float | None = None,
                    popsize: int | None = None, diagonal: bool = False, stds=None):
    """CMA over the unit box, its mean starting at ``init`` (the default design, normalized).  Left at
    nevergrad's default, the mean started at the box centre: the gains (defaults at 0.2 of their
    ranges) were searched around 2.5x their defaults, so control-only and co started off the design
    they were compared with.  ``diagonal``: separable CMA (pycma's ``CMA_diagonal``), which learns
    each dimension's own step from the first generations, where the full covariance of k dimensions
    learns at a rate of about 1 / k^2 per generation (Ros & Hansen 2008): for fits of tens of
    dimensions on budgets of a few hundred generations.  ``stds``: per-coordinate multipliers of the
    initial step (pycma's ``CMA_stds``), for a joint search whose device dimensions step further
    than the human's."""
    x0 = np.full(k, 0.5) if init is None else np.clip(np.asarray(init, float), 0.0, 1.0)
    param = ng.p.Array(init=x0, lower=0.0, upper=1.0)
    param.random_state = np.random.RandomState(seed)
    inopts = None if stds is None else {"CMA_stds": [float(x) for x in stds]}
    return ng.optimizers.ParametrizedCMA(scale=_cma_scale(k, step0), popsize=popsize, diagonal=bool(diagonal),
                                         inopts=inopts)(
        parametrization=param, budget=None, num_workers=max(1, workers))


#: initial CMA step per coordinate, as a fraction of each dimension's range (every strategy alike)
STEP0 = 0.05


def _cma_scale(k: int, step0: float | None = None) -> float:
    """nevergrad's CMA on a fully bounded Array starts at sigma = scale * m / 6 per coordinate with
    m = 0.3 below 18 dimensions and 0.15 from 18 on (nevergrad 1.0.12, optimizerlib._CMA).  Left at
    scale 1, the 21-dim co search stepped half as far per coordinate (0.025 of the range) as the
    9-dim structure and 12-dim control searches (0.05); this keeps every strategy at ``STEP0`` (or a
    run's ``step0``)."""
    m = 0.3 if k < 18 else 0.15
    return (STEP0 if step0 is None else float(step0)) * 6.0 / m


def _loss(loss):
    """What the optimizer is told: a float, or an array for a Pareto run's loss vector."""
    return np.asarray(loss, float) if isinstance(loss, (list, tuple, np.ndarray)) else float(loss)


def _tell_value(opt, x, loss):
    opt.tell(opt.parametrization.spawn_child(new_value=np.asarray(x, float)), _loss(loss))


def _told(row: dict):
    """The loss a stored row was told: its loss vector in a Pareto run, else its total."""
    return row["losses"] if "losses" in row else row["total"]


def _replay(opt, rows: list[dict]) -> int:
    """Rebuild the optimizer state from stored rows: per batch, the asks in order then the tells in
    completion order (each told what the run told it, :func:`_told`).  Returns the next ask index."""
    next_ask = 0
    batches: dict[int, list[dict]] = {}
    for r in rows:
        batches.setdefault(int(r.get("batch", 0)), []).append(r)
    for b in sorted(batches):
        group = batches[b]
        asked = {}
        idx = [int(r["ask_index"]) for r in group if r.get("ask_index") is not None]
        if idx:
            while next_ask <= max(idx):
                asked[next_ask] = opt.ask()
                next_ask += 1
        for r in sorted(group, key=lambda r: r["id"]):
            c = asked.get(r.get("ask_index"))
            x = np.asarray(coords_of(r), float)
            if c is not None and np.allclose(c.value, x, rtol=0, atol=1e-12):
                opt.tell(c, _loss(_told(r)))
            else:
                _tell_value(opt, x, _told(r))
    return next_ask


def _total(objective, res: dict, baseline: dict | None) -> float:
    if res["status"] != "ok":
        return float(objective.failure_total(res.get("terms") or {}, res.get("survived", 0.0)))
    t = float(objective.total(res["terms"], baseline))
    return t if math.isfinite(t) else float(objective.penalty(0.0))


def run_optimization(out_dir, config: RunConfig | dict | None = None, *, resume: bool = False,
                     overrides: dict | None = None, show_progress: bool = True,
                     stream=None) -> dict:
    """Run (or resume) one optimization into ``out_dir``; returns the summary dict.

    ``config``: a :class:`RunConfig` (:mod:`codesign.optimize.config`) or its run.json dict; pareto
    is :mod:`codesign.optimize.pareto`'s, population :mod:`codesign.optimize.population`'s.  With
    ``resume`` the config is read from out_dir/run.json and ``overrides`` (budget, workers,
    scheduler) replace its entries."""
    out_dir = Path(out_dir)
    if resume:
        cfg = read_config(out_dir)
        for k, v in (overrides or {}).items():
            if v is not None:
                cfg[k] = v
    else:
        if config is None:
            raise CodesignError("run_optimization needs a config or resume=True")
        if (out_dir / "run.json").exists() or (out_dir / "evaluations.jsonl").exists():
            raise CodesignError(f"{out_dir} already holds a run; use --resume {out_dir} to continue it "
                                "or choose another --out")
        cfg = config.to_dict() if isinstance(config, RunConfig) else dict(config)
    if not cfg.get("objective"):          # a run.json written before runs stored it
        cfg["objective"] = registry.default("objective")
    cfg = check_config(cfg).to_dict()
    executor = make_executor(cfg.get("workers"), cfg.get("scheduler"))   # fails fast on a bad scheduler
    try:
        return _run(out_dir, cfg, executor, resume, show_progress, stream)
    finally:
        executor.close()


def stage_plan(cfg: dict) -> list[tuple[str, int]]:
    """The stages of a run as (dimension set, end): evaluations with ``id < end`` (and from the previous
    stage's end on) belong to that stage.  One stage for co/control/structure; ``staged`` is
    structure for the first ``stage1_budget`` evaluations (the default design included), then co."""
    budget = int(cfg["budget"])
    if cfg["strategy"] != "staged":
        return [(cfg["strategy"], budget)]
    return [("structure", int(cfg["stage1_budget"])), ("co", max(budget, int(cfg["stage1_budget"])))]


def _stage_seed(seed: int, stage_no: int) -> int:
    """The CMA seed of a stage: the run's seed for the first (staged's structure stage samples exactly
    as a structure run of the same seed), a derived one after it.  With the same seed, stage 2's
    first draws would repeat stage 1's in the structure coordinates (same mean, same step)."""
    if stage_no == 0:
        return int(seed)
    return int(np.random.SeedSequence([int(seed), int(stage_no)]).generate_state(1)[0] % (2 ** 31))


def default_stage1_budget(budget: int) -> int:
    """staged: the first half of the budget, rounded up (it includes the default design)."""
    return (int(budget) + 1) // 2


def _fix_episode(cfg: dict, setup, objective, resume: bool) -> dict:
    """Fix in ``cfg`` (so run.json keeps them, and a resume too) what the run's start decides: the
    episode's duration and warmup from the task, staged's stage-1 budget, the Pareto and population
    defaults.  Returns the episode the workers run (the objective added)."""
    episode = dict(cfg["episode"])
    episode.update(objective=cfg["objective"], objective_options=cfg["objective_options"])
    if not episode.get("duration"):
        cycles = episode.get("cycles")
        period = getattr(setup.references[0], "period", None)
        episode["duration"] = float(cycles * period) if cycles and period else float(setup.task.default_duration())
        cfg["episode"]["duration"] = episode["duration"]
    if episode.get("warmup") is None:
        # fixed in run.json; a run stored before warmups existed resumes without one
        episode["warmup"] = 0.0 if resume else float(setup.task.default_warmup())
        cfg["episode"]["warmup"] = episode["warmup"]
    if cfg["strategy"] == "staged" and cfg.get("stage1_budget") is None:
        cfg["stage1_budget"] = default_stage1_budget(cfg["budget"])    # fixed in run.json: resume keeps it
    if not resume and cfg.get("pareto") is not None:
        cfg["pareto"] = mo.resolve(cfg["pareto"], objective, cfg["objective"])     # defaults fixed in run.json
    if not resume and cfg.get("population"):
        cfg["population"] = {"humans": pop.check_humans(cfg["population"]["humans"]),
                             "combine": cfg["population"].get("combine", "mean")}
    if cfg.get("population"):
        episode["bodies"] = len(cfg["population"]["humans"])        # a worker keeps every body's setup
    return episode


def _run(out_dir: Path, cfg: dict, executor, resume: bool, show_progress: bool, stream) -> dict:
    return _Search(out_dir, cfg, executor, resume, show_progress, stream).run()


class _Search:
    """One run: its setup and store (``__init__``), each stage's optimizer rebuilt from the store
    (``_open_stage``, ``_replayed``), the ask-tell loop (``_ask_tell``), and each finished evaluation
    stored and told (``_record``)."""

    def __init__(self, out_dir: Path, cfg: dict, executor, resume: bool, show_progress: bool, stream):
        self.wall0 = time.perf_counter()
        self.out_dir, self.cfg, self.executor = out_dir, cfg, executor
        setup = get_setup(cfg["spec"])                    # names and bounds; unknown plugins fail here
        self.objective = get_objective(cfg["objective"], cfg["objective_options"])
        self.space = space = setup.space
        self.episode = _fix_episode(cfg, setup, self.objective, resume)
        population = self.population = cfg.get("population")
        self.pareto = cfg.get("pareto")
        self.bodies = pop.body_specs(cfg["spec"], population)
        self.labels = [e["label"] for e in population["humans"]] if population else []
        self.combine = pop.combiner(population.get("combine", "mean")) if population else (lambda xs: xs[0])
        self.plan = plan = stage_plan(cfg)
        for name, _end in plan:
            if not dims_for(space, name):
                raise CodesignError(f"strategy '{cfg['strategy']}' has no design dimensions on this device"
                                    + (f" (stage '{name}')" if len(plan) > 1 else ""))
        self.u_default = space.normalize(space.default)
        self.seed, self.budget = int(cfg["seed"]), int(cfg["budget"])
        self.workers = executor.n_workers
        self.version = code_version()
        self.store = store = Store(out_dir)
        if resume:
            store.repair()
            self.rows = store.read()
            write_json_atomic(out_dir / "run.json", {**cfg, "code_version": cfg.get("code_version", self.version)})
        else:
            cfg["code_version"] = self.version
            cfg["design_names"] = list(space.names)
            cfg["optimized"] = [n for n in space.names if any(n in dims_for(space, name) for name, _ in plan)]
            if len(plan) > 1:
                cfg["stages"] = [{"dims": name, "optimized": dims_for(space, name)} for name, _ in plan]
            store.create(cfg)
            self.rows = []
        rows = self.rows
        self.seen = {_vec_key(list(r["normalized"].values())) for r in rows}
        self.next_id = max((r["id"] for r in rows), default=-1) + 1
        self.batch = max((int(r.get("batch", 0)) for r in rows), default=-1) + 1
        self.best = min(rows, key=lambda r: r["total"]) if rows else None
        # the normalization baselines: the default design's terms, per body in a population run
        self.baselines = ([b["terms"] for b in rows[0]["bodies"]] if population else [rows[0]["terms"]]) \
            if rows else None
        self.done_here = 0
        self.bar = Progress(self.budget, f"run {cfg['strategy']}", unit="eval", stream=stream) \
            if show_progress else None
        self.stage_no = 0
        self.stage_info: list[dict] = []
        self.opt = None

    # -- one evaluation -------------------------------------------------------------------------
    def _submit(self, design, ask_index: int | None = None) -> list:
        """One design's episodes: one job per body. With ``fresh_starts`` the episode names the
        optimizer's generation the ask belongs to (its starts are drawn for it)."""
        episode = self.episode
        if episode.get("fresh_starts"):
            pop = self.cfg.get("popsize") or getattr(self.opt, "_popsize", None) or self.workers
            gen = 0 if ask_index is None else 1 + ask_index // int(pop)
            episode = dict(episode, generation=1_000_000 * self.stage_no + gen)
        return [self.executor.submit(evaluate, s, design, episode) for s in self.bodies]

    def _record(self, results, coords, unit, design, ask_index, b):
        """Store one finished evaluation (``results``: one per body): ``coords`` the optimizer's point
        (its dimensions only), ``unit`` the whole design in the normalized box, ``design`` the named
        values.  Returns what the optimizer is told: the total, or a Pareto run's loss vector."""
        cfg, objective, population = self.cfg, self.objective, self.population
        if self.baselines is None:
            self.baselines = [r["terms"] for r in results]
        baselines = self.baselines
        if population:
            res = pop.merged(results, self.labels)
            total, per_body = pop.total(objective, results, baselines, self.combine, _total)
        else:
            res = results[0]
            total = _total(objective, res, baselines[0])
        row = {"id": self.next_id, "design": design, "normalized": dict(zip(self.space.names, unit.tolist())),
               "coords": list(map(float, coords)), "terms": res["terms"], "total": total, "status": res["status"],
               "reason": res["reason"], "survived": res.get("survived"), "wall_s": res["wall_s"],
               "worker": res["worker"], "seed": self.seed, "strategy": cfg["strategy"], "batch": b,
               "ask_index": ask_index, "code_version": self.version}
        if len(self.plan) > 1:
            row["stage"] = self.stage_no + 1
        if population:
            row["bodies"] = pop.body_rows(population, results, per_body)
        if self.pareto:
            row["losses"] = mo.loss_vector(objective, results, baselines, self.pareto["terms"], self.combine)
        self.store.append(row)
        self.rows.append(row)
        self.next_id += 1
        self.done_here += 1
        if self.best is None or total < self.best["total"]:
            self.best = row
        if self.bar is not None:
            el = time.perf_counter() - self.wall0
            self.bar.set(len(self.rows), f"best={self.best['total']:.4g} "
                                         f"evals/s={self.done_here / el if el > 0 else 0:.3g}")
        return _told(row)

    # -- a stage: its optimizer rebuilt from the store, then asked and told ----------------------
    def _open_stage(self, start: int):
        """(the stage's dimension indices, CMA's mean in the whole normalized box, the row it starts
        from: None in stage 1) of the current stage."""
        names = dims_for(self.space, self.plan[self.stage_no][0])
        idx = np.array([self.space.names.index(n) for n in names], int)
        if self.stage_no == 0:
            return idx, self.u_default, None                # CMA's mean: the default design
        # CMA's mean: the best design of the earlier stages (rows with id < start; ties: the first).
        # Rebuilt from the stored rows on resume, exactly as in an uninterrupted run.
        prev = min((r for r in self.rows if r["id"] < start), key=lambda r: (r["total"], r["id"]))
        centre = np.array([prev["normalized"][n] for n in self.space.names], float)
        self.stage_info.append({"start_id": start, "from_id": prev["id"], "from_cost": prev["total"]})
        return idx, centre, prev

    def _step_multipliers(self, idx):
        """None, or (joint runs with ``device_step0``) each searched dimension's initial step relative to
        ``step0``: the device's dimensions ``device_step0 / step0``, the human's 1."""
        dev = self.cfg.get("device_step0")
        if dev is None:
            return None
        ratio = float(dev) / float(self.cfg.get("step0") or STEP0)
        return [1.0 if self.space.dims[i].kind == "human" else ratio for i in idx]

    def _replayed(self, idx, centre, prev, mine: list[dict]) -> int:
        """A fresh optimizer for the stage, told what the store holds of it (the asks replayed batch by
        batch); returns the next ask's index."""
        opt = self.opt = _make_optimizer(len(idx), _stage_seed(self.seed, self.stage_no), self.workers,
                                         init=centre[idx], step0=self.cfg.get("step0"),
                                         popsize=self.cfg.get("popsize"),
                                         diagonal=bool(self.cfg.get("cma_diagonal")),
                                         stds=self._step_multipliers(idx))
        if self.pareto:
            mo.tell_reference(opt, len(self.pareto["terms"]), self.pareto["reference"])
        if self.stage_no == 0:
            if self.rows:
                _tell_value(opt, coords_of(self.rows[0]), _told(self.rows[0]))
            return _replay(opt, mine[1:]) if len(mine) > 1 else 0
        _tell_value(opt, centre[idx], prev["total"])
        return _replay(opt, mine) if mine else 0

    def _decode(self, idx, coords):
        """Optimizer coordinates -> (whole design normalized, named design); frozen dims at default."""
        space = self.space
        unit = self.u_default.copy()
        unit[idx] = np.clip(np.asarray(coords, float), 0.0, 1.0)
        v = np.clip(space.denormalize(unit), space.lower, space.upper)
        return unit, dict(zip(space.names, v.tolist()))

    def _ask_tell(self, idx, next_ask: int, stop: int) -> None:
        """Batches of ``workers`` new designs (a design already evaluated is asked again), evaluated
        in parallel and told as they finish, until ``stop`` evaluations are stored."""
        opt, bodies = self.opt, self.bodies
        while len(self.rows) < stop:
            n = min(self.workers, stop - len(self.rows))
            pending = {}
            for _ in range(n):
                for _try in range(50):
                    c = opt.ask()
                    ai = next_ask
                    next_ask += 1
                    unit, design = self._decode(idx, c.value)
                    if _vec_key(unit) not in self.seen:
                        break
                else:
                    raise CodesignError("the optimizer keeps proposing evaluated designs; stopping")
                self.seen.add(_vec_key(unit))
                slot = {"c": c, "unit": unit, "design": design, "ai": ai, "results": [None] * len(bodies),
                        "left": len(bodies)}
                for i, fut in enumerate(self._submit(design, ai)):
                    pending[fut] = (slot, i)
            for fut in self.executor.as_completed(list(pending)):
                slot, i = pending[fut]
                slot["results"][i] = _result(fut)
                slot["left"] -= 1
                if slot["left"]:
                    continue                           # a body of this design still runs
                c = slot["c"]
                told = self._record(slot["results"], c.value, slot["unit"], slot["design"], slot["ai"], self.batch)
                opt.tell(c, _loss(told))
            self.batch += 1

    def run(self) -> dict:
        start = 0
        plan, rows = self.plan, self.rows
        for self.stage_no, (_dims, end) in enumerate(plan):
            last = self.stage_no == len(plan) - 1
            stop = self.budget if last else min(end, self.budget)   # a budget below the boundary ends in stage 1
            idx, centre, prev = self._open_stage(start)
            mine = [r for r in rows if r["id"] >= start and (last or r["id"] < end)]
            if len(rows) >= stop and not self.pareto:    # done earlier (a resumed run): no optimizer needed
                start = end
                if len(rows) < end:
                    break
                continue
            # (a finished Pareto run is replayed all the same: its front is the optimizer's)
            next_ask = self._replayed(idx, centre, prev, mine)
            if not rows:                                   # the baseline: the default design
                x0 = self.u_default[idx]
                unit, design = self._decode(idx, x0)
                told = self._record([_result(f) for f in self._submit(design)], x0, unit, design, None, 0)
                self.seen.add(_vec_key(unit))
                _tell_value(self.opt, x0, told)
                self.batch = 1
            self._ask_tell(idx, next_ask, stop)
            start = end
            if len(rows) < end:
                break                                   # the budget ended inside this stage
        if self.bar is not None:
            self.bar.close()
        wall = time.perf_counter() - self.wall0
        return _write_results(self.out_dir, self.cfg, self.space, rows, self.best, plan, self.stage_info, self.opt,
                              {"wall_s": wall, "workers": self.workers, "evaluations_this_call": self.done_here,
                               "evaluations_per_s": self.done_here / wall if wall > 0 else None})


def _write_results(out_dir: Path, cfg: dict, space, rows: list[dict], best: dict, plan, stage_info: list,
                   opt, timing: dict) -> dict:
    """best.json, pareto.json (a Pareto run) and summary.json; returns the summary."""
    population, pareto = cfg.get("population"), cfg.get("pareto")
    units = {d.name: d.unit for d in space.dims}
    write_json_atomic(out_dir / "best.json", {
        "design": {k: {"value": v, "unit": units[k]} for k, v in design_of(best).items()},
        "total": best["total"], "terms": best["terms"], "id": best["id"], "status": best["status"]})
    summary = {"n_evaluations": len(rows), "best_cost": best["total"], "default_cost": rows[0]["total"],
               "best_id": best["id"], "wall_s": timing["wall_s"], "strategy": cfg["strategy"],
               "budget": int(cfg["budget"]), "workers": timing["workers"],
               "evaluations_this_call": timing["evaluations_this_call"],
               "evaluations_per_s": timing["evaluations_per_s"], "seed": int(cfg["seed"]),
               "failed": sum(r["status"] != "ok" for r in rows)}
    if len(plan) > 1:
        summary["stage1_budget"] = plan[0][1]
        summary["stages"] = stage_info
    if population:
        summary["bodies"] = [e["label"] for e in population["humans"]]
        summary["population_combine"] = population.get("combine", "mean")
    if pareto:
        front = mo.front_rows(opt, rows)
        write_json_atomic(out_dir / "pareto.json", mo.front_document(cfg, rows, front))
        summary["pareto_terms"] = pareto["terms"]
        summary["pareto_front_size"] = len(front)
        summary["pareto_front_ids"] = [r["id"] for r in front]
    write_json_atomic(out_dir / "summary.json", summary)
    return summary


def _result(fut) -> dict:
    """A finished job's result; a lost worker becomes an error result (recorded, the run goes on)."""
    try:
        return fut.result()
    except Exception as exc:  # noqa: BLE001 - a lost worker: record it, keep going
        return {"terms": {}, "status": "error", "reason": one_line(exc), "survived": 0.0,
                "wall_s": float("nan"), "worker": "?"}


def cost_curve(rows: list[dict]) -> list[float]:
    """Min-cost-so-far, normalized by the default design's cost (the first evaluation)."""
    if not rows:
        return []
    d = rows[0]["total"] or 1.0
    out, best = [], math.inf
    for r in sorted(rows, key=lambda r: r["id"]):
        best = min(best, r["total"])
        out.append(best / d)
    return out
