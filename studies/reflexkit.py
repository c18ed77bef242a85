"""Helpers the reflex studies share: a ``--set`` JSON object of parameter changes, CMA-ES (nevergrad)
over some reflex parameters scaled to their bounds, and the one-line-error exit."""
from __future__ import annotations

import json
import sys

import numpy as np

from codesign.errors import CodesignError


def parse_changes(text: str) -> dict:
    """``--set``: a JSON object of parameter values (checked against the parameters' bounds later)."""
    try:
        changes = json.loads(text)
    except json.JSONDecodeError:
        raise CodesignError("--set: not a JSON object") from None
    if not isinstance(changes, dict):
        raise CodesignError("--set: not a JSON object")
    return changes


def walker_command(sub, name: str, changes: bool = True):
    """A sub-command of a reflex study that walks a parameter file: ``--params`` and, with
    ``changes``, ``--set`` (parameters to change first, a JSON object)."""
    p = sub.add_parser(name)
    p.add_argument("--params", required=True)
    if changes:
        p.add_argument("--set", default="{}", help="parameters to change first, a JSON object")
    return p


def walk_arguments(p, trials: int, seconds: float) -> None:
    """The held-out walks' arguments every reflex study that walks trials shares: ``--params``,
    ``--human``, ``--trials``, ``--seconds``, ``--warmup``, ``--start-noise``, ``--seed``,
    ``--workers`` and ``--out``."""
    p.add_argument("--params", default="shipped", help="a reflex parameter file (default: the shipped one)")
    p.add_argument("--human", default="myolegs")
    p.add_argument("--trials", type=int, default=trials)
    p.add_argument("--seconds", type=float, default=seconds)
    p.add_argument("--warmup", type=float, default=1.0)
    p.add_argument("--start-noise", type=float, default=0.01)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--workers", type=int, default=None)
    p.add_argument("--out", required=True)


def shipped_file(human: str) -> str:
    """The parameter file the reflex controller walks ``human`` with when given none: the one the
    plugin ships for that human, else myolegs'."""
    from codesign_reflex.controller import SHIPPED, ReflexController
    return str(ReflexController.own_file(human) or SHIPPED)


def reflex_spec(human: str, params="shipped"):
    """The unassisted reflex walker on ``human``: ``params`` a parameter file, "shipped" for the
    controller's own (the human's own file where the plugin ships one), or a dict of values."""
    from pathlib import Path
    from codesign import registry
    from codesign.sim.setup import SetupSpec
    if isinstance(params, str) and params != "shipped" and not Path(params).is_file():
        raise CodesignError(f"--params {params}: no such file")
    hco = {} if params == "shipped" else {"params": params}
    return registry.apply_spec_defaults(SetupSpec(human=human, device=None, human_controller="reflex",
                                                  human_controller_options=hco))


def bounded_cma(names, base: dict, budget: int, step: float, popsize: int | None = None, seed: int = 0):
    """(optimizer, decode): CMA-ES over ``names`` scaled to [0, 1] by their bounds, started at
    ``base``; ``decode(candidate)`` gives ``base`` with those names set."""
    import nevergrad as ng
    from codesign_reflex import params as P
    dims = {d.name: d for d in P.dimensions(base)}
    lo = np.array([dims[n].lower for n in names])
    hi = np.array([dims[n].upper for n in names])
    x0 = (np.array([base[n] for n in names]) - lo) / (hi - lo)
    par = ng.p.Array(init=x0).set_bounds(0.0, 1.0).set_mutation(sigma=step)
    cma = ng.optimizers.ParametrizedCMA(popsize=popsize) if popsize else ng.optimizers.CMA
    opt = cma(parametrization=par, budget=budget)
    opt.parametrization.random_state = np.random.RandomState(seed)

    def decode(cand) -> dict:
        return {**base, **dict(zip(names, (lo + (hi - lo) * np.clip(cand.value, 0.0, 1.0)).tolist()))}
    return opt, decode


def walk_trials(spec, design: dict, trials: int, seconds: float, warmup: float, start_noise: float,
                seed: int, workers, label: str) -> list:
    """(record, meta) of ``trials`` held-out walks of ``seconds`` after ``warmup`` s, each from its
    reference variant's own start with its joint speeds perturbed by ``start_noise`` (validate's
    seeds for ``seed``): the starts every reflex study pairs its conditions on."""
    from codesign.progress import Progress
    from codesign.runners.validate import trial_jobs
    from codesign.sim.jobs import run_jobs, setup_for
    refs = setup_for(spec).references
    jobs = trial_jobs(refs, design, trials, seconds / float(refs[0].period), warmup=warmup,
                      same_start=True, start_noise=start_noise, seed=seed)
    bar, done = Progress(len(jobs), label, unit="trial"), []
    results = run_jobs(spec, jobs, workers, None, on_done=lambda i, m: (done.append(i), bar.set(len(done))))
    bar.close()
    return results


def write_study(out_dir, out: dict, table, plot, figure: str) -> None:
    """A study's ``summary.json``, ``table.md`` (``table(out)``, also printed) and figure
    (``plot(out, path)``) in ``out_dir``."""
    from pathlib import Path
    d = Path(out_dir)
    d.mkdir(parents=True, exist_ok=True)
    (d / "summary.json").write_text(json.dumps(out, indent=1, default=float))
    (d / "table.md").write_text(table(out))
    plot(out, d / figure)
    print(table(out))
    print(f"wrote {d / 'summary.json'}, table.md, {figure}")


def run_main(body) -> int:
    """``body()``'s exit status, a CodesignError as one line on stderr and exit 2."""
    try:
        return int(body() or 0)
    except CodesignError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
