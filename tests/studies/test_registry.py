"""Study files name evaluators from a registry; anything else is refused before it is imported."""

from __future__ import annotations

import subprocess
import sys

import pytest

from articular.errors import InputError
from articular.studies import parse_study, registry, run_study
from articular.studies.registry import register_evaluator, registered_evaluators, resolve_evaluator

STUDY = '[study]\nevaluator = "{ev}"\n[parameters]\nx = {{ uniform = [0.0, 1.0] }}\n[design]\ntype = "sobol"\nn = 4\n'


@pytest.fixture(autouse=True)
def clean_registry(monkeypatch):
    monkeypatch.setattr(registry, "_REGISTERED", {})


@pytest.mark.parametrize("target", [
    "subprocess:run", "subprocess:check_call", "subprocess:Popen", "os:system", "os:popen",
    "builtins:eval", "builtins:exec", "shutil:rmtree", "pty:spawn",
    "articular.studies.examples:nope",  # right module, unregistered attribute
])
def test_unregistered_callables_are_refused(target):
    module = target.partition(":")[0]
    fresh = module not in sys.modules
    with pytest.raises(InputError, match=r"is not a registered evaluator.*entry-points"):
        parse_study(STUDY.format(ev=target), source="hostile.toml")
    assert not fresh or module not in sys.modules  # refused without importing its module


def test_module_with_import_side_effects_is_not_imported(tmp_path, monkeypatch):
    marker = tmp_path / "imported.txt"
    (tmp_path / "evil_mod_xyz.py").write_text(
        f"from pathlib import Path\nPath({str(marker)!r}).write_text('ran')\ndef f(p):\n    return {{'y': 1.0}}\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    with pytest.raises(InputError, match="not a registered evaluator"):
        parse_study(STUDY.format(ev="evil_mod_xyz:f"), source="hostile.toml")
    with pytest.raises(InputError, match="is not registered, so the study cannot be run"):  # read for a report
        run_study(parse_study(STUDY.format(ev="evil_mod_xyz:f"), check_evaluator=False), tmp_path / "s.sqlite",
                  workers=1, progress=False)
    assert not marker.exists() and "evil_mod_xyz" not in sys.modules
    assert not (tmp_path / "s.sqlite").exists()


def test_cli_refuses_and_leaves_no_trace(tmp_path):
    (tmp_path / "s.toml").write_text(STUDY.format(ev="os:system"))
    r = subprocess.run([sys.executable, "-m", "articular.cli.main", "study", "run", str(tmp_path / "s.toml"),
                        "--out", str(tmp_path / "out"), "--workers", "1"], capture_output=True, text=True, timeout=120)
    assert r.returncode != 0 and "not a registered evaluator" in r.stderr + r.stdout
    assert "Traceback" not in r.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.toml"]


def test_builtin_names_and_their_paths_resolve():
    assert resolve_evaluator("linear") == "articular.studies.examples:linear"
    assert resolve_evaluator("articular.studies.examples:linear") == "articular.studies.examples:linear"
    s = parse_study(STUDY.format(ev="ishigami"))
    assert s.evaluator_path == "articular.studies.examples:ishigami"


def test_registered_in_process(tmp_path):
    from articular.studies import examples

    register_evaluator("my_linear", examples.linear)
    assert registered_evaluators()["my_linear"] == "articular.studies.examples:linear"
    summary = run_study(parse_study(STUDY.format(ev="my_linear")), tmp_path / "s.sqlite", workers=1, progress=False)
    assert summary.rows_done == 4
    with pytest.raises(InputError, match="one of articular's own"):
        register_evaluator("linear", examples.linear)
    with pytest.raises(InputError, match="module:function"):
        register_evaluator("bad", "no_colon")


def test_entry_point_of_an_installed_package(tmp_path, monkeypatch):
    """A package declares an evaluator in its metadata; listing it imports nothing."""
    pkg = tmp_path / "lab_models_xyz"
    pkg.mkdir()
    marker = tmp_path / "imported.txt"
    (pkg / "__init__.py").write_text(
        f"from pathlib import Path\nPath({str(marker)!r}).write_text('ran')\n"
        "def evaluate(p):\n    return {'y': 2.0 * float(p['x'])}\n")
    dist = tmp_path / "lab_models_xyz-1.0.dist-info"
    dist.mkdir()
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: lab-models-xyz\nVersion: 1.0\n")
    (dist / "entry_points.txt").write_text("[articular.evaluators]\nlab_knee = lab_models_xyz:evaluate\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    assert registered_evaluators()["lab_knee"] == "lab_models_xyz:evaluate"
    assert not marker.exists()  # metadata only
    s = parse_study(STUDY.format(ev="lab_knee"))
    assert s.evaluator_path == "lab_models_xyz:evaluate" and marker.exists()  # registered: imported to check
    summary = run_study(s, tmp_path / "s.sqlite", workers=1, progress=False)
    assert summary.rows_done == 4
