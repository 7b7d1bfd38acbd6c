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


#: OpenSim's example models and trials kept in the repository (see its README).
OPENSIM_MODELS = REPO / "tests" / "data" / "opensim_models"
#: Model folder → folder of the trial it shares (Gait2354 and Gait2392 walk the same trial).
_SHARED_TRIAL = {"gait2354": "subject01_walk1", "gait2392": "subject01_walk1"}


def _unpack(src: Path, dst: Path) -> None:
    import gzip
    import shutil

    for f in src.iterdir():
        if f.name.endswith(".gz"):
            with gzip.open(f, "rb") as fin, open(dst / f.name[:-3], "wb") as fout:
                shutil.copyfileobj(fin, fout)
        else:
            shutil.copy(f, dst / f.name)


@pytest.fixture(scope="session")
def opensim_example(tmp_path_factory: pytest.TempPathFactory):
    """``f(name)`` → a private folder holding that model, its setups and its trial side by side
    (decompressed), laid out as OpenSim's Pipelines folders; skips when the data are absent."""
    made: dict[str, Path] = {}

    def unpack(name: str) -> Path:
        if name not in made:
            if not (OPENSIM_MODELS / name).is_dir():
                pytest.skip(f"{OPENSIM_MODELS / name} is absent (see tests/data/opensim_models/README.md)")
            d = tmp_path_factory.mktemp(name)
            _unpack(OPENSIM_MODELS / name, d)
            if name in _SHARED_TRIAL:
                _unpack(OPENSIM_MODELS / _SHARED_TRIAL[name], d)
            made[name] = d
        return made[name]

    return unpack
