import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SHARED = ROOT.parent / "shared"


def run_cli(*args, check=True, timeout=600, env=None):
    """Run the installed ``codesign`` CLI in a subprocess (what a user runs)."""
    exe = Path(sys.executable).with_name("codesign")
    proc = subprocess.run([str(exe), *map(str, args)], capture_output=True, text=True, timeout=timeout,
                          env={**os.environ, **(env or {})})
    if check and proc.returncode != 0:
        raise AssertionError(f"codesign {' '.join(map(str, args))} -> {proc.returncode}\n{proc.stderr[-3000:]}")
    return proc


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
