"""Population co-design (``codesign run --humans FILE.json``): every candidate design is evaluated on
each of several bodies, and the bodies' costs are combined into the one the optimizer sees.

A body is a human plugin and its options, as :class:`codesign.sim.spec.SetupSpec` names them
(``{"human": "myolegs", "human_options": {...}}``, optionally a ``label``), and optionally
``task_options`` that update the run's for that body alone (the ground it walks on: ``{"ground":
{"slope_deg": 3}}``), so that a fit can grade one design on several bodies and grounds at once; the
rest of the setup (device, interface, task, controllers) is the run's.  Each body's cost is normalized by that body's
own default-design evaluation (the run's first), then the costs are combined: ``mean`` (default) or
``worst`` (the largest).  A design that fails on any body costs the worst failed body's penalty, so
it ranks below every design that works on all of them, whatever the combination."""
from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from .. import registry
from ..errors import CodesignError
from ..sim.executors import one_line

COMBINE = ("mean", "worst")
ENTRY_KEYS = ("human", "human_options", "task_options", "label")


def combiner(how: str):
    if how == "mean":
        return lambda xs: float(np.mean(xs))
    if how == "worst":
        return lambda xs: float(np.max(xs))
    raise CodesignError(f"--population-combine must be one of {', '.join(COMBINE)}, got {how!r}")


def read_humans(path) -> list[dict]:
    """The body list of a ``--humans`` file (a JSON list of objects), unchecked beyond its shape."""
    p = Path(path)
    if not p.is_file():
        raise CodesignError(f"--humans: no such file {p}")
    try:
        value = json.loads(p.read_text())
    except (OSError, UnicodeDecodeError) as exc:
        raise CodesignError(f"--humans: cannot read {p}: {one_line(exc)}") from None
    except json.JSONDecodeError as exc:
        raise CodesignError(f"--humans: {p} is not valid JSON ({exc.msg} at line {exc.lineno})") from None
    if not isinstance(value, list):
        raise CodesignError(f"--humans: {p} must hold a JSON list of human specs like "
                            f"[{{\"human\": \"myolegs\", \"human_options\": {{}}}}], got {type(value).__name__}")
    return value


def _label(entry: dict) -> str:
    out = entry["human"]
    for key in ("human_options", "task_options"):
        opts = entry.get(key) or {}
        out += json.dumps(opts, sort_keys=True, separators=(",", ":")) if opts else ""
    return out


def check_humans(humans) -> list[dict]:
    """Check a body list (each human known and its options accepted by the plugin) and return it
    normalized: every entry with human, human_options and a unique label."""
    if not isinstance(humans, list) or not humans:
        raise CodesignError("--humans: the population must be a non-empty JSON list of human specs")
    out = []
    for i, e in enumerate(humans, 1):
        if not isinstance(e, dict):
            raise CodesignError(f"--humans entry {i}: expected an object like {{\"human\": \"myolegs\"}}, "
                                f"got {type(e).__name__}")
        unknown = set(e) - set(ENTRY_KEYS)
        if unknown:
            raise CodesignError(f"--humans entry {i}: unknown key(s) {', '.join(sorted(unknown))} "
                                f"(known: {', '.join(ENTRY_KEYS)})")
        name, opts = e.get("human"), e.get("human_options") or {}
        if not isinstance(name, str) or not name:
            raise CodesignError(f"--humans entry {i}: 'human' must name a human plugin, got {name!r}")
        if not isinstance(opts, dict):
            raise CodesignError(f"--humans entry {i}: human_options must be an object, got {type(opts).__name__}")
        task_opts = e.get("task_options") or {}
        if not isinstance(task_opts, dict):
            raise CodesignError(f"--humans entry {i}: task_options must be an object, got {type(task_opts).__name__}")
        label = e.get("label")
        if label is not None and (not isinstance(label, str) or not label):
            raise CodesignError(f"--humans entry {i}: label must be a non-empty string, got {label!r}")
        try:
            registry.create("humans", name, **opts)     # the plugin checks its options (no model built)
        except CodesignError as exc:
            raise CodesignError(f"--humans entry {i}: {exc}") from None
        except Exception as exc:  # noqa: BLE001 - e.g. TypeError for an option the plugin does not take
            raise CodesignError(f"--humans entry {i}: bad human_options for '{name}': {one_line(exc)}") from None
        out.append({"human": name, "human_options": dict(opts), **({"task_options": dict(task_opts)} if task_opts else {}),
                    "label": label or _label(e)})
    labels = [e["label"] for e in out]
    twice = sorted({x for x in labels if labels.count(x) > 1})
    if twice:
        raise CodesignError(f"--humans names the same body twice: {', '.join(twice)}")
    return out


def check_population(pop, spec: dict | None = None) -> None:
    """The population's shape and bodies, and with the run's ``spec`` each body's task options
    against the run's task (its plugin checks them: a bad ground fails here, not in every evaluation)."""
    if pop is None:
        return
    if not isinstance(pop, dict) or "humans" not in pop:
        raise CodesignError(f"population must be an object with humans and combine, got {pop!r}")
    humans = check_humans(pop["humans"])
    combiner(pop.get("combine", "mean"))
    if spec is None:
        return
    for i, (e, s) in enumerate(zip(humans, body_specs(spec, {"humans": humans})), 1):
        if "task_options" not in e:
            continue
        try:
            registry.create("tasks", s.get("task") or registry.default("task"), **(s.get("task_options") or {}))
        except CodesignError as exc:
            raise CodesignError(f"--humans entry {i}: {exc}") from None
        except Exception as exc:  # noqa: BLE001 - e.g. TypeError for an option the task does not take
            raise CodesignError(f"--humans entry {i}: bad task_options: {one_line(exc)}") from None


def body_specs(spec: dict, pop: dict | None) -> list[dict]:
    """The run's spec once per body (human and human_options replaced, task_options updated by the
    body's); the spec alone without one."""
    if not pop:
        return [spec]
    return [{**spec, "human": e["human"], "human_options": dict(e.get("human_options") or {}),
             "task_options": {**(spec.get("task_options") or {}), **(e.get("task_options") or {})}}
            for e in pop["humans"]]


def merged(results: list[dict], labels: list[str]) -> dict:
    """One evaluation's result over the bodies: terms averaged over the bodies (for the progress plot;
    the cost is combined per body, :func:`total`), the first failed body's status and reason, the
    smallest fraction survived, the summed wall time."""
    bad = [(lab, r) for lab, r in zip(labels, results) if r["status"] != "ok"]
    keys = list(dict.fromkeys(k for r in results for k in r.get("terms", {})))
    terms = {}
    for k in keys:
        vals = [r.get("terms", {}).get(k) for r in results]
        fin = [float(v) for v in vals if v is not None and math.isfinite(float(v))]
        terms[k] = float(np.mean(fin)) if fin else float("nan")
    return {"terms": terms, "status": bad[0][1]["status"] if bad else "ok",
            "reason": f"{bad[0][0]}: {bad[0][1]['reason']}" if bad else "",
            "survived": min(float(r.get("survived") or 0.0) for r in results),
            "wall_s": float(sum(r.get("wall_s") or 0.0 for r in results)),
            "worker": ",".join(dict.fromkeys(str(r.get("worker")) for r in results))}


def total(objective, results: list[dict], baselines: list[dict], combine, body_total) -> tuple[float, list[float]]:
    """(combined cost, per-body costs): each body's cost against its own baseline (``body_total``:
    the engine's scalar cost of one result), combined by ``combine`` (from :func:`combiner`); a
    failure on any body: the worst failed body's cost (its penalty)."""
    per = [float(body_total(objective, r, b)) for r, b in zip(results, baselines)]
    failed = [t for r, t in zip(results, per) if r["status"] != "ok"]
    return (max(failed) if failed else float(combine(per))), per


def body_rows(pop: dict, results: list[dict], per_body_totals: list[float]) -> list[dict]:
    """The per-body record of one stored evaluation."""
    return [{"label": e["label"], "human": e["human"], "human_options": e["human_options"],
             **({"task_options": e["task_options"]} if e.get("task_options") else {}), "terms": r["terms"],
             "total": t, "status": r["status"], "reason": r["reason"], "survived": r.get("survived"),
             "wall_s": r.get("wall_s"), "worker": r.get("worker")}
            for e, r, t in zip(pop["humans"], results, per_body_totals)]
