"""The lab's OpenSim static-optimisation setup, read (Gait2392's stock ``setup_static_optimization.xml``)."""

from __future__ import annotations

from pathlib import Path

import pytest

from articular.errors import InputError
from articular.musculoskeletal.so_setup import read_so_setup


@pytest.fixture(scope="module")
def stock(opensim_example) -> Path:
    return opensim_example("gait2392") / "setup_static_optimization.xml"


def test_stock_setup(stock: Path) -> None:
    s = read_so_setup(stock)
    assert s.reserves == stock.parent / "gait2392_SO_weak_Residual_Actuators.xml"
    assert s.lowpass_hz is None  # -1: OpenSim does not filter
    assert s.time_range == (0.5, 2.0)
    assert s.to_dict()["reserves"].endswith("gait2392_SO_weak_Residual_Actuators.xml")


@pytest.mark.parametrize(("old", "new", "match"), [
    ("<activation_exponent>       2.00000000 </activation_exponent>",
     "<activation_exponent> 3 </activation_exponent>", r"activation_exponent>3.*exponent 2"),
    ("<use_muscle_physiology> true </use_muscle_physiology>",
     "<use_muscle_physiology> false </use_muscle_physiology>", "use_muscle_physiology>false"),
    ("<replace_force_set> false </replace_force_set>",
     "<replace_force_set> true </replace_force_set>", "replace_force_set>true would replace the model's muscles"),
    ("<force_set_files> gait2392_SO_weak_Residual_Actuators.xml </force_set_files>",
     "<force_set_files> a.xml b.xml </force_set_files>", "names 2 files"),
    ("<force_set_files> gait2392_SO_weak_Residual_Actuators.xml </force_set_files>",
     "<force_set_files> missing.xml </force_set_files>", "missing.xml, which does not exist"),
    ("<StaticOptimization name=\"StaticOptimization\">", "<Kinematics name=\"StaticOptimization\">",
     "no StaticOptimization analysis"),
])
def test_settings_articular_cannot_honour_are_named(stock: Path, tmp_path: Path, old: str, new: str,
                                                    match: str) -> None:
    text = stock.read_text()
    assert old in text, old
    text = text.replace(old, new)
    if new.startswith("<Kinematics"):
        text = text.replace("</StaticOptimization>", "</Kinematics>")
    bad = stock.parent / f"bad_{abs(hash(new))}.xml"
    bad.write_text(text)
    with pytest.raises(InputError, match=match):
        read_so_setup(bad)
