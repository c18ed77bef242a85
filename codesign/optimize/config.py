"""The run configuration (run.json), typed: what one optimization is, checked in one place.

``RunConfig.from_dict`` reads run.json (or a command's options) into typed fields and checks them;
``to_dict`` writes it back in run.json's layout, so runs stored before this type existed resume as
they were.  Entries a run adds when it starts (``code_version``, ``design_names``, ``optimized``,
``stages``) and any other key are kept in ``fixed``, untouched."""
from __future__ import annotations

import dataclasses
import math
from typing import Any

from ..errors import CodesignError
from .strategies import JOINT, STRATEGIES

#: evaluations of ``codesign run`` / ``compare`` when no --budget is given (the default design included)
DEFAULT_BUDGET = 300
#: evaluations of ``codesign fit-human`` when no --budget is given (the start included)
FIT_HUMAN_BUDGET = 2000


def _positive_int(v, what: str) -> None:
    if not isinstance(v, int) or isinstance(v, bool) or v <= 0:
        raise CodesignError(f"{what} must be a positive integer, got {v!r}")


def _number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def check_start_noise(v) -> None:
    """A start perturbation's SD (rad/s, m/s; fits' and validation's ``--start-noise``): 0-1."""
    if not (_number(v) and 0 <= v <= 1):
        raise CodesignError(f"--start-noise must be within 0-1 (rad/s, m/s), got {v!r}")


PUSH_KEYS = ("force_n", "duration_s", "every_s")


def check_pushes(v) -> None:
    """A fit's push train (``EpisodeConfig.pushes``): force 0-1000 N, duration 0-1 s, every > duration."""
    if not isinstance(v, dict) or sorted(v) != sorted(PUSH_KEYS):
        raise CodesignError(f"episode pushes: expected an object with {', '.join(PUSH_KEYS)}, got {v!r}")
    f, d, e = (v[k] for k in PUSH_KEYS)
    if not (_number(f) and 0 < f <= 1000):
        raise CodesignError(f"--pushes must be a force within 0-1000 N, got {f!r}")
    if not (_number(d) and 0 < d <= 1):
        raise CodesignError(f"--push-duration must be within 0-1 s, got {d!r}")
    if not (_number(e) and e > d):
        raise CodesignError(f"--push-every must be longer than a push ({d:g} s), got {e!r}")


@dataclasses.dataclass
class EpisodeConfig:
    """One evaluation's episodes: ``duration`` measured seconds per trial (None: ``cycles`` gait
    cycles, else the task's default), after ``warmup`` simulated seconds left out of the cost (None:
    the task's), from reference time ``t0`` (None: each reference's mid-stance), over ``trials``
    reference variants; ``all_trials``: walk every trial even after one fails (the failure is then
    graded over all of them: robustness to the start state, not one start's walk)."""
    duration: float | None = None
    cycles: float | None = None
    warmup: float | None = None
    t0: float | None = 0.0
    trials: int | None = 1
    record_every: int | None = None
    all_trials: bool = False
    #: each trial walked ``repeats`` times, the repeats after the first with normal noise of SD
    #: ``start_noise`` (rad/s, m/s) on the start's joint speeds; terms averaged over every walk
    repeats: int | None = None
    start_noise: float | None = None
    #: every walk perturbed (``start_noise``), with new draws for each generation of the optimizer
    #: (the same within one, so its candidates are ranked on the same starts): a fit cannot select
    #: a gait that happens to survive a few fixed starts
    fresh_starts: bool = False
    #: pelvis pushes during every walk (SCONE's perturbed gait): {"force_n": F, "duration_s": d,
    #: "every_s": T}, one push of +-F N along the walking direction in each T s after the warmup's
    #: end plus 1 s, at a random time within it (``jobs.push_train``); None: no pushes
    pushes: dict | None = None

    def check(self) -> None:
        d, c, w = self.duration, self.cycles, self.warmup
        if d is not None and not (_number(d) and d > 0):
            raise CodesignError(f"episode duration must be > 0 s, got {d!r}")
        if c is not None and not (_number(c) and c > 0):
            raise CodesignError(f"--cycles must be > 0, got {c!r}")
        if w is not None and not (_number(w) and w >= 0):
            raise CodesignError(f"--warmup must be >= 0 s, got {w!r}")
        if self.t0 is not None and not (_number(self.t0) and self.t0 >= 0):
            raise CodesignError(f"episode t0 must be >= 0 s or null (mid-stance), got {self.t0!r}")
        if self.trials is not None:
            _positive_int(self.trials, "--trials")
        if self.record_every is not None:
            _positive_int(self.record_every, "--record-every")
        if self.repeats is not None:
            _positive_int(self.repeats, "--repeats")
        if self.start_noise is not None:
            check_start_noise(self.start_noise)
        if not isinstance(self.all_trials, bool):
            raise CodesignError(f"all_trials must be true or false, got {self.all_trials!r}")
        if not isinstance(self.fresh_starts, bool):
            raise CodesignError(f"fresh_starts must be true or false, got {self.fresh_starts!r}")
        if self.fresh_starts and not self.start_noise:
            raise CodesignError("--fresh-starts needs --start-noise (the perturbation drawn anew)")
        if self.pushes is not None:
            check_pushes(self.pushes)


_EPISODE_KEYS = ("duration", "cycles", "warmup", "t0", "trials", "record_every", "all_trials", "repeats",
                 "start_noise", "fresh_starts", "pushes")


@dataclasses.dataclass
class RunConfig:
    """One optimization: the setup (``spec``, a SetupSpec as a dict), the search (``strategy``,
    ``budget``, ``seed``, ``step0``, ``popsize``, ``cma_diagonal``, ``stage1_budget``), the execution
    (``workers``, ``scheduler``), the episodes, the objective, and the optional ``pareto`` / ``population`` variants."""
    spec: dict
    strategy: str = "co"
    budget: int = DEFAULT_BUDGET
    workers: int | None = None
    scheduler: str | None = None
    seed: int = 0
    episode: EpisodeConfig = dataclasses.field(default_factory=EpisodeConfig)
    objective: str | None = None
    objective_options: dict = dataclasses.field(default_factory=dict)
    step0: float | None = None
    #: joint strategy only: the device dimensions' initial step (fraction of each range), where the
    #: human's tens of gains take small steps (``step0``) and a profile's four parameters must move
    device_step0: float | None = None
    #: CMA's population (candidates per generation); None: nevergrad's 4 + 3 ln(dimensions)
    popsize: int | None = None
    #: separable (diagonal) CMA instead of the full covariance (engine._make_optimizer)
    cma_diagonal: bool | None = None
    stage1_budget: int | None = None
    pareto: dict | None = None
    population: dict | None = None
    command: str | None = None
    #: entries fixed when the run started, and any other key of run.json, kept as they are
    fixed: dict = dataclasses.field(default_factory=dict)

    _OPTIONAL = ("step0", "device_step0", "popsize", "cma_diagonal", "stage1_budget", "pareto", "population", "command")

    @classmethod
    def from_dict(cls, d: dict) -> "RunConfig":
        if not isinstance(d, dict) or not isinstance(d.get("spec"), dict):
            raise CodesignError("run configuration: expected an object with a 'spec' (the setup)")
        known = {f.name for f in dataclasses.fields(cls)} - {"fixed", "episode"}
        ep = d.get("episode") or {}
        extra_ep = sorted(set(ep) - set(_EPISODE_KEYS))
        if extra_ep:
            raise CodesignError(f"run configuration: unknown episode entr{'y' if len(extra_ep) == 1 else 'ies'} "
                                f"{', '.join(extra_ep)} (known: {', '.join(_EPISODE_KEYS)})")
        kw = {k: d[k] for k in known if k in d}
        kw["objective_options"] = dict(kw.get("objective_options") or {})
        cfg = cls(**kw, episode=EpisodeConfig(**ep),
                  fixed={k: v for k, v in d.items() if k not in known and k != "episode"})
        cfg.check()
        return cfg

    def to_dict(self) -> dict:
        """run.json's layout: the optional entries only when set, the episode as an object."""
        out: dict[str, Any] = {"spec": self.spec, "strategy": self.strategy, "budget": self.budget,
                               "workers": self.workers, "scheduler": self.scheduler, "seed": self.seed,
                               "episode": dataclasses.asdict(self.episode), "objective": self.objective,
                               "objective_options": self.objective_options}
        for k in ("record_every", "all_trials", "repeats", "start_noise", "fresh_starts", "pushes"):   # left out when unset
            if out["episode"][k] is None or out["episode"][k] is False:
                del out["episode"][k]
        for k in self._OPTIONAL:
            if getattr(self, k) is not None:
                out[k] = getattr(self, k)
        out.update(self.fixed)
        return out

    def check(self) -> None:
        """Every entry valid (one-line CodesignError otherwise); the plugins named are checked when the
        setup is built."""
        if self.strategy not in STRATEGIES:
            raise CodesignError(f"unknown strategy '{self.strategy}' (known: {', '.join(STRATEGIES)})")
        _positive_int(self.budget, "--budget")
        if self.stage1_budget is not None:
            if self.strategy != "staged":
                raise CodesignError("stage1_budget applies to the staged strategy only")
            _positive_int(self.stage1_budget, "stage1_budget")
        if self.workers is not None:
            _positive_int(self.workers, "--workers")
        if self.step0 is not None and not (_number(self.step0) and 0 < self.step0 <= 0.5):
            raise CodesignError(f"step0 must be within (0, 0.5] of each dimension's range, got {self.step0!r}")
        if self.device_step0 is not None:
            if self.strategy not in JOINT:
                raise CodesignError("device_step0 (--device-step) applies to the joint strategies only")
            if not (_number(self.device_step0) and 0 < self.device_step0 <= 0.5):
                raise CodesignError(f"--device-step must be within (0, 0.5] of each dimension's range, "
                                    f"got {self.device_step0!r}")
        if self.popsize is not None and not (isinstance(self.popsize, int) and not isinstance(self.popsize, bool)
                                             and 4 <= self.popsize <= 10000):
            raise CodesignError(f"--popsize must be an integer within 4-10000, got {self.popsize!r}")
        if self.cma_diagonal is not None and not isinstance(self.cma_diagonal, bool):
            raise CodesignError(f"cma_diagonal must be true or false, got {self.cma_diagonal!r}")
        if not isinstance(self.seed, int) or isinstance(self.seed, bool):
            raise CodesignError(f"--seed must be an integer, got {self.seed!r}")
        self.episode.check()
        if self.pareto is not None and self.strategy == "staged":
            raise CodesignError("--pareto cannot be combined with --strategy staged (its second stage starts "
                                "from the single best design of the first); use co, control or structure")
