"""Shared fixtures: where the real data lives (../shared/data beside the repository)."""

from __future__ import annotations

from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
SHARED_DATA = REPO.parent / "shared" / "data"


@pytest.fixture(scope="session")
def shared_data() -> Path:
    """The real data folder; tests that need it skip only when it is absent."""
    if not SHARED_DATA.is_dir():
        pytest.skip(f"real data not found at {SHARED_DATA}")
    return SHARED_DATA


@pytest.fixture(scope="session")
def knee_labels(shared_data) -> Path:
    """The shared knee MRI's label map (cartilage, bones, menisci, fibula)."""
    return shared_data / "knee_mri" / "SAG_3D_DESS_RIGHT_bones_cart_men_fib-label.nrrd"


#: OpenSim's example models and trials kept in the repository (see its README).
OPENSIM_MODELS = REPO / "tests" / "data" / "opensim_models"
#: Gait2354 and Gait2392 walk the trial of ../shared/data/opensim_gait10dof18musc (byte for byte
#: the markers and plates of their Pipelines folders; their ExternalLoads file differs only in
#: format and whitespace). The markers go under the name the IK setups use.
_SHARED_TRIAL = {"subject01_walk1.trc": "subject01_walk.trc", "subject01_walk_grf.mot": "subject01_walk_grf.mot",
                 "subject01_walk_grf.xml": "subject01_walk_grf.xml"}
_USES_SHARED_TRIAL = ("gait2354", "gait2392")


def unpack_opensim_example(name: str, dst: Path) -> Path:
    """Lay out OpenSim example ``name`` in ``dst`` as its Pipelines folder is: model, setups and
    trial side by side (gzipped files decompressed; the shared trial copied from ../shared/data)."""
    import gzip
    import shutil

    src = OPENSIM_MODELS / name
    for f in src.iterdir():
        if f.name.endswith(".gz"):
            with gzip.open(f, "rb") as fin, open(dst / f.name[:-3], "wb") as fout:
                shutil.copyfileobj(fin, fout)
        elif f.is_file():
            shutil.copy(f, dst / f.name)
    if name in _USES_SHARED_TRIAL:
        for ours, shared in _SHARED_TRIAL.items():
            shutil.copy(SHARED_DATA / "opensim_gait10dof18musc" / shared, dst / ours)
    return dst


@pytest.fixture(scope="session")
def opensim_example(tmp_path_factory: pytest.TempPathFactory):
    """``f(name)`` → a private folder holding that model, its setups and its trial side by side,
    laid out as OpenSim's Pipelines folders; skips when the data are absent."""
    made: dict[str, Path] = {}

    def unpack(name: str) -> Path:
        if name not in made:
            if not (OPENSIM_MODELS / name).is_dir():
                pytest.skip(f"{OPENSIM_MODELS / name} is absent (see tests/data/opensim_models/README.md)")
            if name in _USES_SHARED_TRIAL and not SHARED_DATA.is_dir():
                pytest.skip(f"real data not found at {SHARED_DATA}")
            made[name] = unpack_opensim_example(name, tmp_path_factory.mktemp(name))
        return made[name]

    return unpack


@pytest.fixture(scope="session", autouse=True)
def _no_opensim_log_file():
    """Remove OpenSim's ``opensim.log`` file sink before any test runs: tests that import
    ``opensim`` themselves would otherwise have it opened by their first message, in whatever
    folder OpenSim is working in then — a model's own folder while it loads, i.e. the data."""
    try:
        from articular.musculoskeletal.opensim_session import opensim_module

        opensim_module()
    except ImportError:  # OpenSim (or articular's extra) absent: nothing to remove
        pass
    yield


@pytest.fixture(scope="session")
def opensim_ik_tool():
    """``f(setup, model, trc, out, time_range=None)`` → the ``.mot`` of OpenSim's own IK tool."""
    return _opensim_ik_tool


def _opensim_ik_tool(setup: Path, model: Path, trc: Path, out: Path, time_range=None) -> Path:
    """OpenSim alone: its InverseKinematicsTool built from the user's setup file, as a user of
    OpenSim runs it (the model and markers given explicitly: setups name folders that do not
    survive copying); returns the ``.mot`` it wrote in ``out``."""
    import opensim as osim

    from articular.musculoskeletal.opensim_session import opensim_log

    out.mkdir(parents=True, exist_ok=True)
    tool = osim.InverseKinematicsTool(str(setup))
    osim_model = osim.Model(str(model))
    tool.setModel(osim_model)  # the tool does not own it: keep the model alive until run() returns
    tool.setMarkerDataFileName(str(trc))
    if time_range is not None:
        tool.setStartTime(time_range[0])
        tool.setEndTime(time_range[1])
    tool.setResultsDir(str(out))
    tool.setOutputMotionFileName(str(out / "opensim_ik.mot"))
    with opensim_log():
        assert tool.run()
    del tool, osim_model
    return out / "opensim_ik.mot"

