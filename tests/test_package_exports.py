"""The main verbs and result types are reachable from the sub-packages, without loading OpenSim."""

import importlib
import subprocess
import sys

import pytest

PACKAGES = ["articular.contact", "articular.geometry", "articular.fe", "articular.musculoskeletal",
            "articular.multibody", "articular.pipelines", "articular.studies"]


@pytest.mark.parametrize("name", PACKAGES)
def test_every_exported_name_resolves(name):
    pkg = importlib.import_module(name)
    assert pkg.__all__, f"{name} exports nothing"
    for attr in pkg.__all__:
        assert getattr(pkg, attr) is not None, f"{name}.{attr}"


def test_importing_the_packages_loads_no_opensim():
    code = ("import sys, " + ", ".join(PACKAGES) + "\n"
            "import articular.pipelines as p, articular.musculoskeletal as m\n"
            "p.run_gait, m.run_inverse_kinematics\n"
            "print('opensim' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0 and out.stdout.strip() == "False", out.stderr
