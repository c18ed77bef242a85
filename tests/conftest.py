import ast
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SHARED = ROOT.parent / "shared"


def load_study(name: str):
    """Import ``studies/<name>.py`` (scripts, not a package) as a module."""
    import importlib.util
    spec = importlib.util.spec_from_file_location(name, ROOT / "studies" / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def run_cli(*args, check=True, timeout=600, env=None):
    """Run the installed ``codesign`` CLI in a subprocess (what a user runs)."""
    exe = Path(sys.executable).with_name("codesign")
    proc = subprocess.run([str(exe), *map(str, args)], capture_output=True, text=True, timeout=timeout,
                          env={**os.environ, **(env or {})})
    if check and proc.returncode != 0:
        raise AssertionError(f"codesign {' '.join(map(str, args))} -> {proc.returncode}\n{proc.stderr[-3000:]}")
    return proc


#: what listing the plugins must not import
HEAVY = ("torch", "mujoco", "nevergrad", "matplotlib", "distributed")


def list_plugins_in_fresh_process(env=None) -> tuple[dict, list[str]]:
    """``codesign plugins --json`` in a new interpreter: the listing, and which of :data:`HEAVY`
    that process had imported by then."""
    code = ("import sys; from codesign.cli import main; main(['plugins', '--json']); "
            f"print('HEAVY', sorted(m for m in {HEAVY!r} if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                         env={**os.environ, **(env or {})}).stdout
    cut = out.rindex("HEAVY")
    return json.loads(out[:cut]), ast.literal_eval(out[cut + len("HEAVY"):].strip())


def run_cli_killed_at(run_dir, rows: int, *args, timeout=300) -> int:
    """Start ``codesign ARGS`` (a run writing ``run_dir``) and SIGKILL it, with its worker processes,
    once ``run_dir/evaluations.jsonl`` holds at least ``rows`` evaluations; returns how many it held
    then.  Fails if the run ends first."""
    import signal
    import time

    from codesign.optimize.store import read_evaluations
    exe = Path(sys.executable).with_name("codesign")
    proc = subprocess.Popen([str(exe), *map(str, args)], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            start_new_session=True)
    store = Path(run_dir) / "evaluations.jsonl"
    deadline = time.time() + timeout
    while time.time() < deadline and proc.poll() is None:
        if store.is_file() and len(read_evaluations(run_dir)) >= rows:
            break
        time.sleep(0.1)
    assert proc.poll() is None, "the run finished before it could be killed"
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    return len(read_evaluations(run_dir))


def refused(capsys, *argv) -> str:
    """Run ``codesign ARGV`` in-process; assert exit 2 with a one-line ``codesign: error:`` on
    stderr, and return that line."""
    from codesign import cli
    code = cli.main(list(argv))
    err = capsys.readouterr().err.strip()
    assert code == 2, err
    assert err.startswith("codesign: error:") and len(err.splitlines()) == 1, err
    return err


@pytest.fixture(scope="session")
def legs_exo():
    """myolegs + openexo + straps, composed once for the session."""
    from codesign import registry
    from codesign.sim.compose import Composition
    h = registry.create("humans", "myolegs")
    return Composition(h, registry.create("devices", "openexo"), registry.create("interfaces", "straps"))


@pytest.fixture(scope="session")
def full_exo():
    from codesign import registry
    from codesign.sim.compose import Composition
    h = registry.create("humans", "myofullbody")
    return Composition(h, registry.create("devices", "openexo"), registry.create("interfaces", "straps"))
