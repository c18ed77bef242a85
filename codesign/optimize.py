"""The optimization engine: one picklable evaluation function, a CMA-ES loop over the normalized
design space (ask/tell in batches of ``workers``), and local / Dask executors.

Run directory layout (codesign.store): run.json (config), evaluations.jsonl (one line per finished
evaluation), best.json, summary.json.  The first evaluation is always the default design; its terms
are the objective's normalization baseline.  Resuming re-tells the stored evaluations to a fresh
optimizer (replaying its asks batch by batch, so a deterministic run continues exactly where it
stopped) and continues until ``budget`` evaluations exist."""
from __future__ import annotations

import concurrent.futures as cf
import json
import math
import multiprocessing
import os
import socket
import time
import traceback
import warnings
from pathlib import Path
from typing import Any

import numpy as np

from .interfaces import CodesignError
from .store import Store, code_version, read_config, write_json_atomic

STRATEGIES = ("co", "control", "structure")

_OBJECTIVES: dict[str, Any] = {}


def _key(d) -> str:
    return json.dumps(d, sort_keys=True, default=str)


def get_setup(spec: dict):
    """The Setup for ``spec`` (a SetupSpec as dict), built once per process (episodes.setup_for)."""
    from .episodes import setup_for
    from .session import SetupSpec
    warnings.filterwarnings("ignore", message=".*empty prefix.*")
    return setup_for(SetupSpec(**spec))


def get_objective(name: str, options: dict | None = None):
    k = _key([name, options or {}])
    if k not in _OBJECTIVES:
        from . import registry
        _OBJECTIVES[k] = registry.create("objectives", name, **(options or {}))
    return _OBJECTIVES[k]


def _one_line(exc: BaseException) -> str:
    msg = str(exc).strip().splitlines()
    return f"{type(exc).__name__}: {msg[0] if msg else ''}".strip()


def evaluate(spec: dict, design: dict, episode: dict) -> dict:
    """Simulate ``design`` on the setup ``spec`` and return its objective terms.  Never raises.

    ``episode``: duration (s), t0 (s, default 0), trials (how many of the task's references to
    average over; default all), objective, objective_options.  Returns terms, status ("ok", "fell",
    "diverged", "error"), reason, survived (fraction of the simulated time survived), wall_s, worker."""
    from .rollout import rollout
    wall0 = time.perf_counter()
    out = {"terms": {}, "status": "ok", "reason": "", "survived": 1.0,
           "worker": f"{socket.gethostname()}:{os.getpid()}"}
    try:
        setup = get_setup(spec)
        objective = get_objective(episode.get("objective", "human_centric"), episode.get("objective_options"))
        setup.design(design)
        duration = float(episode["duration"])
        n = len(setup.references)
        if episode.get("trials"):
            n = max(1, min(n, int(episode["trials"])))
        per, sim = [], 0.0
        for i in range(n):
            setup.use_reference(i)
            record, meta = rollout(setup.comp, setup.human_ctrl, setup.device_ctrl, duration,
                                   t0=float(episode.get("t0", 0.0)))
            sim += float(meta["duration_s"])
            per.append(objective.terms(record, meta))
            if meta["fell"] or meta["diverged"]:
                out["status"] = "diverged" if meta["diverged"] else "fell"
                out["reason"] = f"trial {i}: {meta['reason']}"
                break
        out["survived"] = sim / (n * duration) if duration > 0 else 0.0
        out["terms"] = {k: float(np.nanmean([p.get(k, np.nan) for p in per])) if any(
            np.isfinite(p.get(k, np.nan)) for p in per) else float("nan") for k in per[0]} if per else {}
    except Exception as exc:  # noqa: BLE001 - an evaluation must never take the optimizer down
        out.update(status="error", reason=_one_line(exc), survived=0.0)
        if os.environ.get("CODESIGN_DEBUG"):
            out["traceback"] = traceback.format_exc()
    out["wall_s"] = time.perf_counter() - wall0
    return out


# ----------------------------------------------------------------------------------- executors
class InlineExecutor:
    """workers=1: evaluate in this process, in order (deterministic)."""
    n_workers = 1

    def submit(self, fn, *args):
        f = cf.Future()
        f.set_result(fn(*args))
        return f

    @staticmethod
    def as_completed(futures):
        return list(futures)

    def close(self):
        pass


class PoolExecutor:
    def __init__(self, workers: int):
        self.n_workers = workers
        self.pool = cf.ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("spawn"))

    def submit(self, fn, *args):
        return self.pool.submit(fn, *args)

    @staticmethod
    def as_completed(futures):
        return cf.as_completed(futures)

    def close(self):
        self.pool.shutdown(wait=True, cancel_futures=True)


class DaskExecutor:
    def __init__(self, address: str, workers: int | None):
        try:
            from distributed import Client
        except ImportError:  # pragma: no cover - a declared dependency
            raise CodesignError("--scheduler needs dask.distributed (pip install 'dask[distributed]')") from None
        try:
            self.client = Client(address, timeout="5s")
        except Exception as exc:  # noqa: BLE001 - OSError, TimeoutError, ValueError for a bad address
            raise CodesignError(f"cannot reach Dask scheduler at {address}: {_one_line(exc)}") from None
        n = sum(self.client.nthreads().values())
        self.n_workers = int(workers) if workers else max(1, n)

    def submit(self, fn, *args):
        return self.client.submit(fn, *args, pure=False)

    @staticmethod
    def as_completed(futures):
        from distributed import as_completed
        return as_completed(futures)

    def close(self):
        self.client.close()


def make_executor(workers: int | None, scheduler: str | None):
    if scheduler:
        return DaskExecutor(scheduler, workers)
    workers = int(workers or os.cpu_count() or 1)
    return InlineExecutor() if workers <= 1 else PoolExecutor(workers)


# ----------------------------------------------------------------------------------- engine
def check_config(cfg: dict) -> None:
    if cfg.get("strategy") not in STRATEGIES:
        raise CodesignError(f"unknown strategy '{cfg.get('strategy')}' (known: {', '.join(STRATEGIES)})")
    b = cfg.get("budget")
    if not isinstance(b, int) or isinstance(b, bool) or b <= 0:
        raise CodesignError(f"--budget must be a positive integer, got {b!r}")
    w = cfg.get("workers")
    if w is not None and (not isinstance(w, int) or w <= 0):
        raise CodesignError(f"--workers must be a positive integer, got {w!r}")
    d = cfg.get("episode", {}).get("duration")
    if d is not None and not (isinstance(d, (int, float)) and math.isfinite(d) and d > 0):
        raise CodesignError(f"episode duration must be > 0 s, got {d!r}")


def dims_for(space, strategy: str) -> list[str]:
    if strategy == "co":
        return list(space.names)
    return space.subset(strategy)


def _vec_key(u) -> tuple:
    return tuple(np.round(np.asarray(u, float), 12).tolist())


def _make_optimizer(k: int, seed: int, workers: int, init=None):
    """CMA over the unit box, its mean starting at ``init`` (the default design, normalized).  Left at
    nevergrad's default, the mean started at the box centre: the gains (defaults at 0.2 of their
    ranges) were searched around 2.5x their defaults, so control-only and co started off the design
    they were compared with."""
    import nevergrad as ng
    x0 = np.full(k, 0.5) if init is None else np.clip(np.asarray(init, float), 0.0, 1.0)
    param = ng.p.Array(init=x0, lower=0.0, upper=1.0)
    param.random_state = np.random.RandomState(seed)
    return ng.optimizers.ParametrizedCMA(scale=_cma_scale(k))(parametrization=param, budget=None,
                                                              num_workers=max(1, workers))


#: initial CMA step per coordinate, as a fraction of each dimension's range (every strategy alike)
STEP0 = 0.05


def _cma_scale(k: int) -> float:
    """nevergrad's CMA on a fully bounded Array starts at sigma = scale * m / 6 per coordinate with
    m = 0.3 below 18 dimensions and 0.15 from 18 on (nevergrad 1.0.12, optimizerlib._CMA).  Left at
    scale 1, the 21-dim co search stepped half as far per coordinate (0.025 of the range) as the
    9-dim structure and 12-dim control searches (0.05); this keeps every strategy at ``STEP0``."""
    m = 0.3 if k < 18 else 0.15
    return STEP0 * 6.0 / m


def _tell_value(opt, x, loss):
    opt.tell(opt.parametrization.spawn_child(new_value=np.asarray(x, float)), float(loss))


def _replay(opt, rows: list[dict]) -> int:
    """Rebuild the optimizer state from stored rows: per batch, the asks in order then the tells in
    completion order.  Returns the next ask index."""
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
            x = np.asarray(r["x"], float)
            if c is not None and np.allclose(c.value, x, rtol=0, atol=1e-12):
                opt.tell(c, float(r["total"]))
            else:
                _tell_value(opt, x, r["total"])
    return next_ask


def _total(objective, res: dict, baseline: dict | None) -> float:
    if res["status"] != "ok":
        pen = getattr(objective, "penalty", None)
        return float(pen(res.get("survived", 0.0))) if pen else 1e3
    t = float(objective.total(res["terms"], baseline))
    return t if math.isfinite(t) else (float(objective.penalty(0.0)) if hasattr(objective, "penalty") else 1e3)


def run_optimization(out_dir, config: dict | None = None, *, resume: bool = False,
                     overrides: dict | None = None, show_progress: bool = True,
                     stream=None) -> dict:
    """Run (or resume) one optimization into ``out_dir``; returns the summary dict.

    ``config``: spec (SetupSpec as dict), strategy, budget, workers, scheduler, seed, episode
    (duration, t0, trials), objective, objective_options.  With ``resume`` the config is read from
    out_dir/run.json and ``overrides`` (budget, workers, scheduler) replace its entries."""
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
        cfg = dict(config)
    cfg.setdefault("objective", "human_centric")
    cfg.setdefault("objective_options", {})
    cfg.setdefault("seed", 0)
    check_config(cfg)
    executor = make_executor(cfg.get("workers"), cfg.get("scheduler"))   # fails fast on a bad scheduler
    try:
        return _run(out_dir, cfg, executor, resume, show_progress, stream)
    finally:
        executor.close()


def _run(out_dir: Path, cfg: dict, executor, resume: bool, show_progress: bool, stream) -> dict:
    from .progress import Progress
    wall0 = time.perf_counter()
    spec = cfg["spec"]
    setup = get_setup(spec)                    # names and bounds; unknown plugins fail here
    objective = get_objective(cfg["objective"], cfg["objective_options"])
    space = setup.space
    episode = dict(cfg["episode"])
    episode.update(objective=cfg["objective"], objective_options=cfg["objective_options"])
    if not episode.get("duration"):
        cycles = episode.get("cycles")
        period = getattr(setup.references[0], "period", None)
        episode["duration"] = float(cycles * period) if cycles and period else float(setup.task.default_duration())
        cfg["episode"]["duration"] = episode["duration"]
    opt_names = dims_for(space, cfg["strategy"])
    if not opt_names:
        raise CodesignError(f"strategy '{cfg['strategy']}' has no design dimensions on this device")
    idx = np.array([space.names.index(n) for n in opt_names], int)
    u_default = space.normalize(space.default)
    seed, budget = int(cfg["seed"]), int(cfg["budget"])
    workers = executor.n_workers
    version = code_version()

    store = Store(out_dir)
    if resume:
        store.repair()
        rows = store.read()
        write_json_atomic(out_dir / "run.json", {**cfg, "code_version": cfg.get("code_version", version)})
    else:
        cfg["code_version"] = version
        cfg["design_names"] = list(space.names)
        cfg["optimized"] = opt_names
        store.create(cfg)
        rows = []

    opt = _make_optimizer(len(opt_names), seed, workers, init=u_default[idx])
    baseline = rows[0]["terms"] if rows else None
    if rows:
        _tell_value(opt, rows[0]["x"], rows[0]["total"])
    next_ask = _replay(opt, rows[1:]) if len(rows) > 1 else 0
    seen = {_vec_key(list(r["normalized"].values())) for r in rows}
    next_id = max((r["id"] for r in rows), default=-1) + 1
    batch = max((int(r.get("batch", 0)) for r in rows), default=-1) + 1
    best = min(rows, key=lambda r: r["total"]) if rows else None
    done_here = 0
    bar = Progress(budget, f"run {cfg['strategy']}", unit="eval", stream=stream) if show_progress else None

    def record(res, x, u, values, ask_index, b):
        nonlocal next_id, best, baseline, done_here
        if baseline is None:
            baseline = res["terms"]
        total = _total(objective, res, baseline)
        row = {"id": next_id, "vector": values, "normalized": dict(zip(space.names, u.tolist())),
               "x": list(map(float, x)), "terms": res["terms"], "total": total, "status": res["status"],
               "reason": res["reason"], "survived": res.get("survived"), "wall_s": res["wall_s"],
               "worker": res["worker"], "seed": seed, "strategy": cfg["strategy"], "batch": b,
               "ask_index": ask_index, "code_version": version}
        store.append(row)
        rows.append(row)
        next_id += 1
        done_here += 1
        if best is None or total < best["total"]:
            best = row
        if bar is not None:
            el = time.perf_counter() - wall0
            bar.set(len(rows), f"best={best['total']:.4g} evals/s={done_here / el if el > 0 else 0:.3g}")
        return total

    def design_of(x):
        u = u_default.copy()
        u[idx] = np.clip(np.asarray(x, float), 0.0, 1.0)
        v = np.clip(space.denormalize(u), space.lower, space.upper)
        return u, dict(zip(space.names, v.tolist()))

    if not rows:                                   # the baseline: the default design
        x0 = u_default[idx]
        u, values = design_of(x0)
        fut = executor.submit(evaluate, spec, values, episode)
        total = record(fut.result(), x0, u, values, None, 0)
        seen.add(_vec_key(u))
        _tell_value(opt, x0, total)
        batch = 1

    while len(rows) < budget:
        n = min(workers, budget - len(rows))
        pending = {}
        for _ in range(n):
            for _try in range(50):
                c = opt.ask()
                ai = next_ask
                next_ask += 1
                u, values = design_of(c.value)
                if _vec_key(u) not in seen:
                    break
            else:
                raise CodesignError("the optimizer keeps proposing evaluated designs; stopping")
            seen.add(_vec_key(u))
            fut = executor.submit(evaluate, spec, values, episode)
            pending[fut] = (c, u, values, ai)
        for fut in executor.as_completed(list(pending)):
            c, u, values, ai = pending[fut]
            try:
                res = fut.result()
            except Exception as exc:  # noqa: BLE001 - a lost worker: record it, keep going
                res = {"terms": {}, "status": "error", "reason": _one_line(exc), "survived": 0.0,
                       "wall_s": float("nan"), "worker": "?"}
            total = record(res, c.value, u, values, ai, batch)
            opt.tell(c, total)
        batch += 1
    if bar is not None:
        bar.close()

    wall = time.perf_counter() - wall0
    units = {d.name: d.unit for d in space.dims}
    write_json_atomic(out_dir / "best.json", {
        "design": {k: {"value": v, "unit": units[k]} for k, v in best["vector"].items()},
        "total": best["total"], "terms": best["terms"], "id": best["id"], "status": best["status"]})
    summary = {"n_evaluations": len(rows), "best_cost": best["total"], "default_cost": rows[0]["total"],
               "best_id": best["id"], "wall_s": wall, "strategy": cfg["strategy"], "budget": budget,
               "workers": workers, "evaluations_this_call": done_here,
               "evaluations_per_s": done_here / wall if wall > 0 else None, "seed": seed,
               "failed": sum(r["status"] != "ok" for r in rows)}
    write_json_atomic(out_dir / "summary.json", summary)
    return summary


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
