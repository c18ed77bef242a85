"""The design vector: named, bounded structural and control dimensions with units and defaults."""
from __future__ import annotations

import json
from pathlib import Path
from typing import Mapping, Sequence

import numpy as np

from .errors import CodesignError
from .interfaces import Dimension


class DesignSpace:
    """Structure dimensions (from the device) followed by control dimensions (from its controller)."""

    def __init__(self, dims: Sequence[Dimension]):
        names = [d.name for d in dims]
        if len(set(names)) != len(names):
            raise CodesignError(f"duplicate design dimension names: {names}")
        self.dims = tuple(dims)
        self.names = tuple(names)
        self.lower = np.array([d.lower for d in dims], float)
        self.upper = np.array([d.upper for d in dims], float)
        self.default = np.array([d.default for d in dims], float)

    def __len__(self):
        return len(self.dims)

    def subset(self, kind: str) -> list[str]:
        return [d.name for d in self.dims if d.kind == kind]

    def validate(self, values: Mapping[str, float]) -> dict[str, float]:
        """Full named design from partial ``values`` (others at default); refuses unknown names and
        out-of-bounds values with a one-line error naming the dimension and its bounds."""
        out = dict(zip(self.names, self.default.tolist()))
        for name, value in values.items():
            if name not in out:
                raise CodesignError(f"unknown design dimension '{name}' (known: {', '.join(self.names)})")
            try:
                v = float(value)
            except (TypeError, ValueError):
                raise CodesignError(f"design dimension '{name}' must be a number, got {value!r}") from None
            d = self.dims[self.names.index(name)]
            if not np.isfinite(v) or not (d.lower <= v <= d.upper):
                raise CodesignError(f"design dimension '{name}' = {v:g} {d.unit} is outside its bounds "
                                    f"[{d.lower:g}, {d.upper:g}] {d.unit}")
            out[name] = v
        return out

    def normalize(self, x) -> np.ndarray:
        return (np.asarray(x, float) - self.lower) / (self.upper - self.lower)

    def denormalize(self, u) -> np.ndarray:
        return self.lower + np.clip(np.asarray(u, float), 0.0, 1.0) * (self.upper - self.lower)

    def table(self, values: Mapping[str, float] | None = None) -> list[dict]:
        values = self.validate(values or {})
        return [{"name": d.name, "kind": d.kind, "unit": d.unit, "value": values[d.name], "default": d.default,
                 "lower": d.lower, "upper": d.upper} for d in self.dims]


def load_params(path: str | Path) -> dict[str, float]:
    """Read a design JSON: {"name": value, ...} or best.json's {"design": {...}} shape."""
    try:
        data = json.loads(Path(path).read_text())
    except FileNotFoundError:
        raise CodesignError(f"params file not found: {path}") from None
    except json.JSONDecodeError as exc:
        raise CodesignError(f"params file {path} is not valid JSON: {exc.msg} at line {exc.lineno}") from None
    if isinstance(data, dict) and isinstance(data.get("design"), dict):
        data = {k: (v["value"] if isinstance(v, dict) else v) for k, v in data["design"].items()}
    if not isinstance(data, dict):
        raise CodesignError(f"params file {path} must hold a JSON object of name: value")
    return data
