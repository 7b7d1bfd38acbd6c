"""load_model parses a file once per process and hands every caller its own copy."""

import shutil

import pytest

from articular.musculoskeletal.opensim_session import load_model

pytestmark = pytest.mark.realdata


def test_copies_are_independent_and_a_changed_file_is_parsed_again(gait, tmp_path):
    shutil.copy(gait / "subject01.osim", tmp_path / "m.osim")
    a, b = load_model(tmp_path / "m.osim"), load_model(tmp_path / "m.osim")
    assert a is not b and a.getName() == b.getName() == "walk_subject01"
    a.setName("changed_by_a_caller")
    assert load_model(tmp_path / "m.osim").getName() == "walk_subject01"
    text = (tmp_path / "m.osim").read_text().replace('<Model name="walk_subject01">', '<Model name="renamed">')
    (tmp_path / "m.osim").write_text(text)  # new size and mtime
    assert load_model(tmp_path / "m.osim").getName() == "renamed"
