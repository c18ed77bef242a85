"""A device from a separate distribution, written with dm_control.mjcf, is found through its entry
point and simulated; the core is not touched."""
import json
import subprocess
import sys
import textwrap

import pytest

from conftest import run_cli

DIST = "codesign-testdevice"

PLUGIN = '''
from codesign import hookimpl
from codesign.interfaces import Attachment, Device, Dimension, JointPair


class Brace(Device):
    """A knee-less thigh brace: one free cuff body strapped to the right thigh, built with
    dm_control.mjcf and handed to the core as MJCF text."""
    name = "brace"

    def __init__(self, **_):
        pass

    def build(self, geometry, structure):
        from dm_control import mjcf
        root = mjcf.RootElement(model="brace")
        root.compiler.angle = "radian"
        cuff = root.worldbody.add("body", name="cuff")
        cuff.add("freejoint", name="cuff_free")
        cuff.add("geom", type="cylinder", size=[0.08, 0.04], mass=0.3, contype=0, conaffinity=0)
        for i, (x, y) in enumerate([(0.08, 0), (0, 0.08), (-0.08, 0), (0, -0.08)]):
            cuff.add("site", name=f"s{i}", pos=[x, y, structure.get("height", 0.0)], size=[0.005])
        return root.to_xml_string()

    def structure_space(self):
        return (Dimension("height", "m", -0.02, 0.02, 0.0, "structure"),)

    def mounts(self):
        return {"cuff": "femur_r"}

    def attachments(self):
        return (Attachment("brace", "cuff", "femur_r", tuple(f"s{i}" for i in range(4))),)


@hookimpl
def codesign_devices():
    return {"brace": Brace}
'''


@pytest.fixture(scope="module")
def installed(tmp_path_factory):
    d = tmp_path_factory.mktemp("dist")
    pkg = d / "codesign_testdevice"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("")
    (pkg / "plugin.py").write_text(PLUGIN)
    (d / "pyproject.toml").write_text(textwrap.dedent(f"""
        [build-system]
        requires = ["setuptools"]
        build-backend = "setuptools.build_meta"
        [project]
        name = "{DIST}"
        version = "0.0.1"
        [project.entry-points.codesign]
        brace = "codesign_testdevice.plugin"
        [tool.setuptools]
        packages = ["codesign_testdevice"]
    """))
    pip = [sys.executable, "-m", "pip"]
    subprocess.run(pip + ["install", "-q", "--no-deps", "--no-build-isolation", "--no-index", str(d)],
                   check=True, capture_output=True)
    yield
    subprocess.run(pip + ["uninstall", "-y", "-q", DIST], check=True, capture_output=True)


def test_listed_with_its_distribution(installed):
    out = json.loads(run_cli("plugins", "--json").stdout)
    assert out["devices"]["brace"]["distribution"] == f"{DIST} 0.0.1"


def test_simulate_uses_it(installed, tmp_path):
    run_cli("simulate", "--human", "myolegs", "--device", "brace", "--human-controller", "support",
            "--duration", "0.3", "--out", tmp_path)
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert not summary["diverged"]
    assert summary["peak_strap_force_n/brace"] > 0
