"""The layout's rules, checked on the source: imports between the core's subpackages go one way,
the core imports no plugin, listing plugins loads no heavy dependency, and the repository describes
the project rather than its development history."""
import ast
import re
import subprocess
import tomllib
from pathlib import Path

from conftest import list_plugins_in_fresh_process

ROOT = Path(__file__).resolve().parents[1]
CORE = ROOT / "codesign"
#: layers of the core, lowest first; a module may import its own layer or lower ones only
LAYERS = {"contracts": 0, "sim": 1, "analysis": 2, "runners": 3, "rl": 4, "optimize": 5, "reports": 6, "cli": 7, "api": 8}


def _layer(module: str) -> str:
    parts = module.split(".")
    return parts[1] if len(parts) > 2 and parts[1] in LAYERS else "contracts"


def _imports(path: Path) -> set[str]:
    """Every codesign module imported anywhere in ``path`` (function bodies included)."""
    mod = ".".join(path.relative_to(ROOT).with_suffix("").parts)
    package = mod if path.name == "__init__.py" else mod.rsplit(".", 1)[0]
    if path.name == "__init__.py":
        mod = package
    out = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            out |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package.split(".")[: len(package.split(".")) - (node.level - 1)]
                base = ".".join(anchor + ([base] if base else []))
            out.add(base)
            out |= {f"{base}.{a.name}" for a in node.names}
    return out


def _core_graph():
    graph = {}
    for path in CORE.rglob("*.py"):
        parts = path.relative_to(ROOT).with_suffix("").parts
        mod = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
        graph[mod] = _imports(path)
    return graph


def _plugin_packages() -> set[str]:
    cfg = tomllib.loads((ROOT / "pyproject.toml").read_text())
    return {v.split(".")[0] for v in cfg["project"]["entry-points"]["codesign"].values()}


def test_core_imports_no_plugin():
    plugins = _plugin_packages()
    assert plugins >= {"codesign_walk", "codesign_tracking", "codesign_openexo"}
    bad = {(m, i) for m, imps in _core_graph().items() for i in imps if i.split(".")[0] in plugins}
    assert not bad, bad


def _upward(graph) -> list[tuple[str, str]]:
    """(module, import) pairs that import a higher layer."""
    known = set(graph)
    return [(mod, imp) for mod, imps in graph.items() for imp in imps
            if imp in known and LAYERS[_layer(imp)] > LAYERS[_layer(mod)]]


def test_core_layers_import_downwards_only():
    assert not _upward(_core_graph())


def test_layer_check_fails_on_an_upward_import():
    """The check above is not vacuous: an analysis module importing the optimizer, or the simulation
    importing the command line, is caught."""
    graph = _core_graph()
    broken = {**graph, "codesign.analysis.metrics": graph["codesign.analysis.metrics"] | {"codesign.optimize.store"},
              "codesign.sim.rollout": graph["codesign.sim.rollout"] | {"codesign.cli.run"}}
    assert set(_upward(broken)) == {("codesign.analysis.metrics", "codesign.optimize.store"),
                                    ("codesign.sim.rollout", "codesign.cli.run")}


def test_report_and_optimizer_read_runs_through_runfiles():
    """The report reads runs through ``codesign.runfiles``, not the optimizer; ``analysis`` is pure
    (it imports no simulation), and ``optimize`` imports none of the simulating runners."""
    graph = _core_graph()
    assert not [i for m, imps in graph.items() if m.startswith("codesign.reports") for i in imps
                if i.startswith("codesign.optimize")]
    assert not [i for m, imps in graph.items() if m.startswith("codesign.optimize") for i in imps
                if i.startswith("codesign.runners")]
    # analysis is pure: functions of a record, nothing that simulates
    assert not [i for m, imps in graph.items() if m.startswith("codesign.analysis") for i in imps
                if i.startswith(("codesign.sim", "codesign.runners", "codesign.optimize"))]


def test_no_import_cycles_between_core_modules():
    full = _core_graph()
    graph = {m: {i for i in imps if i in full} - {m} for m, imps in full.items()}
    # a package's __init__ importing its own submodules is not a cycle of the graph we care about
    for m in list(graph):
        graph[m] = {i for i in graph[m] if not (i.startswith(m + ".") or m.startswith(i + "."))}
    state, stack, cycles = {}, [], []

    def visit(n):
        state[n] = 1
        stack.append(n)
        for k in graph[n]:
            if state.get(k) == 1:
                cycles.append(stack[stack.index(k):] + [k])
            elif k not in state:
                visit(k)
        stack.pop()
        state[n] = 2

    for n in graph:
        if n not in state:
            visit(n)
    assert not cycles, cycles


def test_listing_plugins_loads_no_heavy_dependency():
    listed, heavy = list_plugins_in_fresh_process()
    assert "policy" in listed["controllers"] and "walk" in listed["tasks"]
    assert heavy == [], heavy


def _repo_text_files():
    """The repository's own text files: git's tracked and untracked-but-not-ignored ones."""
    try:
        names = subprocess.run(["git", "ls-files", "--cached", "--others", "--exclude-standard"], cwd=ROOT,
                               capture_output=True, text=True, check=True).stdout.splitlines()
    except (OSError, subprocess.CalledProcessError):       # not a git checkout: everything but builds
        names = [str(p.relative_to(ROOT)) for p in ROOT.rglob("*")
                 if not {".git", ".venv", "runs", "__pycache__"} & set(p.relative_to(ROOT).parts)
                 and ".egg-info" not in str(p)]
    for name in names:
        path = ROOT / name
        if path.is_file() and path.suffix in {".md", ".py", ".toml", ".json", ".txt", ""} \
                and path.stat().st_size < 2_000_000:
            yield path


def test_no_development_history_in_the_repository():
    """"session" only as the Setup's old module name or pytest's fixture scope, never as a period of work."""
    history = re.compile(r"\bsessions?\s*\d|\bsession-\d|\b(this|last|next|previous|earlier) session\b", re.I)
    hits = [f"{p.relative_to(ROOT)}:{i + 1}" for p in _repo_text_files()
            for i, line in enumerate(p.read_text(errors="ignore").splitlines()) if history.search(line)]
    assert not hits, hits


def test_nothing_points_outside_the_repository():
    """Docs and non-test code do not send the reader to ../shared (tests may look there for data)."""
    hits = []
    for p in _repo_text_files():
        rel = p.relative_to(ROOT)
        if rel.parts[0] in ("tests", "bench") and p.suffix == ".py":
            continue
        hits += [f"{rel}:{i + 1}" for i, line in enumerate(p.read_text(errors="ignore").splitlines())
                 if "../shared" in line or "shared/notes" in line]
    assert not hits, hits


def test_one_physics_step_path_in_the_core():
    """Only ``sim/stepper.py`` calls ``mj_step`` in the core: rollout and the RL env step through it."""
    calls = []
    for path in CORE.rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute) and node.func.attr == "mj_step":
                calls.append(str(path.relative_to(ROOT)))
    assert calls == ["codesign/sim/stepper.py"], calls


def test_core_names_no_plugin():
    """No plugin's name is a string in the core: defaults come from the plugins (hook
    ``codesign_defaults``).  Allowed: words that are also a plugin's name but mean something else."""
    from codesign import registry
    names = {n for kind in registry.catalogue().values() for n in kind}
    allowed = {("codesign/interfaces.py", "straps"), ("codesign/sim/compose.py", "straps"),   # Coupling.kind
               ("codesign/sim/compose.py", "weld"),                                          # equality kind
               ("codesign/cli/validate.py", "tracking"), ("codesign/reports/report.py", "tracking"),
               ("codesign/cli/validate.py", "gait"), ("codesign/runners/validate.py", "gait"),  # summary keys
               ("codesign/rl/env.py", "policy"), ("codesign/rl/train.py", "policy")}       # rsl-rl's obs group
    found = set()
    for path in CORE.rglob("*.py"):
        rel = str(path.relative_to(ROOT))
        tree = ast.parse(path.read_text())
        docs = {id(n.body[0].value) for n in ast.walk(tree)
                if isinstance(n, (ast.Module, ast.FunctionDef, ast.ClassDef, ast.AsyncFunctionDef))
                and n.body and isinstance(n.body[0], ast.Expr) and isinstance(n.body[0].value, ast.Constant)}
        for node in ast.walk(tree):
            if isinstance(node, ast.Constant) and isinstance(node.value, str) and id(node) not in docs \
                    and node.value in names and (rel, node.value) not in allowed:
                found.add((rel, node.value))
    assert not found, sorted(found)


def test_defaults_come_from_the_plugins():
    from codesign import registry
    from codesign.sim.spec import SetupSpec
    d = registry.defaults()
    s = SetupSpec()
    assert (s.human, s.device, s.interface, s.task, s.human_controller) == \
        (d["human"], d["device"], d["interface"], d["task"], d["human_controller"])
    assert SetupSpec(device=None).device is None                 # None stays "no device"
    for role in registry.DEFAULT_ROLES:
        assert role in d


#: what a plugin may import from the core (codesign/api/__init__.py's docstring)
PLUGIN_API = {"codesign", "codesign.interfaces", "codesign.errors", "codesign.humankit", "codesign.modeltools",
              "codesign.progress", "codesign.registry", "codesign.objectivekit", "codesign.runfiles", "codesign.api"}


def test_plugins_use_only_the_plugin_api():
    """Built-in plugins import the contracts, the kits and ``codesign.api``, never the core's
    internals; the core does not import ``codesign.api`` (it is for plugins)."""
    from codesign import api
    bad = _plugin_api_violations([p for folder in ("humans", "robots", "tasks", "plugins")
                                  for p in (ROOT / folder).rglob("*.py")], api)
    assert not bad, bad
    assert not [m for m, imps in _core_graph().items() if m != "codesign.api" and "codesign.api" in imps]


def test_plugin_api_check_fails_on_an_internal_import(tmp_path):
    """The plugin-API check is not vacuous: a plugin module importing the core's internals is caught."""
    from codesign import api
    bad = tmp_path / "plugin.py"
    bad.write_text("from codesign.sim.rollout import muscle_meta\nimport codesign.optimize.engine\n"
                   "from codesign.api import metrics\n")
    found = _plugin_api_violations([bad], api, root=tmp_path)
    assert found == [("plugin.py", "codesign.sim.rollout"), ("plugin.py", "codesign.optimize.engine")]


def _plugin_api_violations(paths, api, root=ROOT) -> list[tuple[str, str]]:
    bad = []
    for path in paths:
        for node in ast.walk(ast.parse(path.read_text())):
            mods = []
            if isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                mods = [node.module]
            elif isinstance(node, ast.Import):
                mods = [a.name for a in node.names]
            for mod in mods:
                if mod.split(".")[0] == "codesign" and mod not in PLUGIN_API:
                    bad.append((str(path.relative_to(root)), mod))
            if isinstance(node, ast.ImportFrom) and node.module == "codesign.api":
                for a in node.names:
                    assert hasattr(api, a.name), (path, a.name)       # every name it asks for exists
    return bad
