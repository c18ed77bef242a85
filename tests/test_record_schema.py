"""The episode record keeps to its declared schema (codesign/sim/record.py): every key rollout writes
is declared (or a controller's extra), every "always" key is there, and the shapes agree with the
meta's column names."""
import numpy as np

from codesign.sim.record import RECORD, declared
from codesign.sim.rollout import rollout
from codesign.sim.setup import Setup, SetupSpec


def test_rollout_writes_exactly_the_declared_keys():
    s = Setup(SetupSpec(human="myolegs", device="openexo", interface="straps", task="walk",
                        human_controller="tracking", task_options={"trials": 1}))
    rec, meta = rollout(s.comp, s.human_ctrl, s.device_ctrl, 0.05, record_every=5)
    undeclared = [k for k in rec if not declared(k)]
    assert not undeclared, undeclared
    always = [k for k, (_, _, _, when) in RECORD.items() if when == "always"]
    assert set(always) <= set(rec), set(always) - set(rec)
    assert {"device_q", "axis_human", "strap_tension", "ref_q"} <= set(rec)     # a worn device, a reference
    T = len(rec["t"])
    J, M, P = len(meta["human_joints"]), len(meta["muscles"]), len(meta["pairs"])
    K = len(meta["load_joints"])
    expect = {"human_q": (T, J), "act": (T, M), "muscle_force": (T, M), "grf": (T, 2, 3), "aid": (T, 6),
              "joint_load": (T, K, 6), "device_q": (T, P), "axis_human": (T, P, 3),
              "strap_tension": (T, len(meta["strap_groups"])), "limit_torque": (T, J)}
    for k, shape in expect.items():
        assert np.shape(rec[k]) == shape, (k, np.shape(rec[k]), shape)
    # every declared shape names T first
    assert all(shape.startswith("(T") for shape, *_ in RECORD.values())


def _record_reads(path) -> list[str]:
    """String keys read from a variable named ``record`` / ``rec``: ``record["k"]``,
    ``record.get("k")``, ``"k" in record``."""
    import ast
    from pathlib import Path
    out = []
    for n in ast.walk(ast.parse(Path(path).read_text())):
        if isinstance(n, ast.Subscript) and isinstance(n.value, ast.Name) and n.value.id in ("record", "rec") \
                and isinstance(n.slice, ast.Constant) and isinstance(n.slice.value, str):
            out.append(n.slice.value)
        elif isinstance(n, ast.Call) and isinstance(n.func, ast.Attribute) and n.func.attr == "get" \
                and isinstance(n.func.value, ast.Name) and n.func.value.id in ("record", "rec") \
                and n.args and isinstance(n.args[0], ast.Constant):
            out.append(n.args[0].value)
        elif isinstance(n, ast.Compare) and len(n.ops) == 1 and isinstance(n.ops[0], (ast.In, ast.NotIn)) \
                and isinstance(n.left, ast.Constant) and isinstance(n.comparators[0], ast.Name) \
                and n.comparators[0].id in ("record", "rec"):
            out.append(n.left.value)
    return out


def test_metrics_and_objectives_read_only_declared_keys():
    from pathlib import Path
    root = Path(__file__).resolve().parents[1]
    files = [*(root / "codesign" / "analysis").glob("*.py"),
             *[p for d in ("plugins", "tasks", "robots", "humans") for p in (root / d).rglob("*.py")]]
    reads = {str(p.relative_to(root)): _record_reads(p) for p in files}
    assert sum(map(len, reads.values())) > 50                 # the scan sees the metrics' reads
    bad = {p: sorted({k for k in ks if not declared(k)}) for p, ks in reads.items()}
    assert not {p: ks for p, ks in bad.items() if ks}


def test_undeclared_key_is_caught(tmp_path):
    f = tmp_path / "objective.py"
    f.write_text('def terms(record, meta):\n    return record["grf"].sum() + record.get("hip_power", 0)\n')
    assert [k for k in _record_reads(f) if not declared(k)] == ["hip_power"]
