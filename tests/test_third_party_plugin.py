"""A device from a separate distribution, written with dm_control.mjcf, is found through its entry
point, contributes its own command-line option and is simulated; the core is not touched.  This is
the README's plugin guide, followed step by step."""
import json
import subprocess
import sys
import textwrap

import pytest

from conftest import list_plugins_in_fresh_process, run_cli

DIST = "codesign-testdevice"

PLUGIN = '''
from codesign import hookimpl
from codesign.interfaces import Attachment, Device, Dimension, JointPair


class Brace(Device):
    """A knee-less thigh brace: one free cuff body strapped to the right thigh, built with
    dm_control.mjcf and handed to the core as MJCF text."""
    name = "brace"

    def __init__(self, cuff_mass=0.3):
        self.cuff_mass = float(cuff_mass)

    def build(self, geometry, structure):
        from dm_control import mjcf
        root = mjcf.RootElement(model="brace")
        root.compiler.angle = "radian"
        cuff = root.worldbody.add("body", name="cuff")
        cuff.add("freejoint", name="cuff_free")
        cuff.add("geom", type="cylinder", size=[0.08, 0.04], mass=self.cuff_mass, contype=0, conaffinity=0)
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


@hookimpl
def codesign_addoption(parser):
    parser.add_argument("--brace-mass", type=float, default=None, help="brace: cuff mass, kg")


@hookimpl
def codesign_configure_spec(args, spec):
    if args.brace_mass is not None:
        spec.device_options["cuff_mass"] = args.brace_mass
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
    # Installed into a folder of its own, seen only by this file's commands through PYTHONPATH: an
    # install into the shared environment would show the plugin to tests running beside these.
    site = tmp_path_factory.mktemp("site")
    subprocess.run([sys.executable, "-m", "pip", "install", "-q", "--no-deps", "--no-build-isolation",
                    "--no-index", "--target", str(site), str(d)], check=True, capture_output=True)
    return {"PYTHONPATH": str(site)}


@pytest.mark.slow
def test_listed_with_its_distribution(installed):
    out = json.loads(run_cli("plugins", "--json", env=installed).stdout)
    assert out["devices"]["brace"]["distribution"] == f"{DIST} 0.0.1"


@pytest.mark.slow
def test_listing_it_loads_no_simulator(installed):
    """The guide's plugin module imports codesign.interfaces at its top: listing must stay cheap."""
    listed, heavy = list_plugins_in_fresh_process(installed)
    assert "brace" in listed["devices"] and heavy == [], heavy


@pytest.mark.slow
def test_simulate_uses_it(installed, tmp_path):
    run_cli("simulate", "--human", "myolegs", "--device", "brace", "--human-controller", "support",
            "--duration", "0.3", "--out", tmp_path, env=installed)
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert not summary["diverged"]
    assert summary["peak_strap_force_n/brace"] > 0


@pytest.mark.slow
def test_its_own_option_reaches_the_device(installed, tmp_path):
    """--brace-mass is the plugin's option (codesign_addoption), copied into the device's options by
    codesign_configure_spec: a heavier cuff hangs harder on its straps."""
    assert "--brace-mass" in run_cli("simulate", "--help", env=installed).stdout
    peaks = []
    for mass, d in ((0.3, tmp_path / "light"), (3.0, tmp_path / "heavy")):
        run_cli("simulate", "--human", "myolegs", "--device", "brace", "--human-controller", "support",
                "--brace-mass", str(mass), "--duration", "0.3", "--out", d, env=installed)
        peaks.append(json.loads((d / "summary.json").read_text())["peak_strap_force_n/brace"])
    assert peaks[1] > peaks[0] + 5.0, peaks
