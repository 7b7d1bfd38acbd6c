"""The HTML report in a real headless browser (Debian's Chromium, driven by Playwright).

The page must load from a file with no network and no console error, draw the 3-D view (a
non-blank canvas that changes when a frame is stepped), report the value of a picked face as the
VTP file holds it, and show the summary's numbers in its table.
"""

from __future__ import annotations

import hashlib
import io
import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from articular.examples.hip_gait import run_hip_gait
from articular.io.surfaces import read_pvd, read_vtp_fields
from articular.reports.html import summary_rows, write_html_report

CHROMIUM_FLAGS = ["--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                  "--disable-background-networking", "--disable-component-update", "--disable-sync"]


def _chromium() -> str:
    exe = shutil.which("chromium") or shutil.which("chromium-browser")
    if exe is None:  # the README's test command installs it: a missing browser is a failure, not a skip
        pytest.fail("Chromium not found: apt-get install chromium (the README's test command does)")
    return exe


@pytest.fixture(scope="module")
def example(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("example")
    run_hip_gait(out, n_frames=11, series_every=2)  # 6 frames in the series
    write_html_report(out)
    return out


@pytest.fixture(scope="module")
def browser():
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=_chromium(), args=CHROMIUM_FLAGS)
        yield b
        b.close()


def _open(browser, path: Path):
    page = browser.new_page(viewport={"width": 1280, "height": 1000})
    errors: list[str] = []
    page.on("console", lambda m: errors.append(f"{m.type}: {m.text}") if m.type == "error" else None)
    page.on("pageerror", lambda e: errors.append(f"pageerror: {e}"))
    page.on("request", lambda r: errors.append(f"network request: {r.url}") if not r.url.startswith(("file:", "data:")) else None)
    page.goto(path.as_uri())
    page.wait_for_function("document.body.dataset.ready === '1'", timeout=60_000)
    return page, errors


def _pixels(png: bytes) -> np.ndarray:
    from PIL import Image

    return np.asarray(Image.open(io.BytesIO(png)).convert("RGB"), dtype=np.int16)


def test_page_loads_offline_and_the_view_renders_and_steps(browser, example):
    page, errors = _open(browser, example / "report.html")
    a = _pixels(page.locator("#canvas").screenshot())
    coloured = np.any(np.abs(a - 255) > 8, axis=2).mean()
    assert coloured > 0.05, f"only {coloured:.1%} of the canvas is drawn"
    assert len(np.unique(a.reshape(-1, 3), axis=0)) > 50  # shaded, colour-mapped faces, not a flat fill
    page.click("#next")
    assert page.evaluate("window.articularReport.viewer.frame") == 1
    b = _pixels(page.locator("#canvas").screenshot())
    assert np.any(np.abs(a - b) > 8, axis=2).mean() > 0.002  # the contact patch moved with the load
    assert page.locator("#frame-label").text_content().startswith("2 / 6")
    assert errors == [], errors
    page.close()


def test_picked_face_reads_the_value_in_the_vtp_file(browser, example):
    page, errors = _open(browser, example / "report.html")
    page.evaluate("window.articularReport.viewer.setFrame(3)")
    box = page.locator("#canvas").bounding_box()
    picked = None
    for dx, dy in ((0, 0), (-40, -40), (40, -40), (-40, 40), (40, 40), (0, -80)):  # some point on a loaded face
        page.mouse.click(box["x"] + box["width"] / 2 + dx, box["y"] + box["height"] / 2 + dy)
        picked = page.evaluate("window.articularReport.viewer.lastPick")
        if picked and picked["value"] > 0:
            break
    assert picked is not None and picked["value"] > 0, picked
    entries = read_pvd(example / f"{picked['surface']}_series.pvd")
    _, fields = read_vtp_fields(entries[3][1])
    expected = fields["pressure_MPa"][picked["face"]]
    vmax = page.evaluate("window.articularReport.data.scene.vmax.pressure_MPa")
    assert picked["value"] == pytest.approx(expected, abs=vmax / 65534)  # the 16-bit storage step
    text = page.locator("#readout").text_content()
    assert f"face {picked['face']}" in text and f"{picked['value']:.5g}"[:4] in text
    assert errors == [], errors
    page.close()


def test_tables_hold_the_summary_numbers_and_provenance(browser, example):
    summary = json.loads((example / "summary.json").read_text())
    page, errors = _open(browser, example / "report.html")
    for key in ("peak_pressure_MPa", "contact_area_at_peak_mm2", "body_weight_N", "peak_load_BW", "max_residual_N"):
        cell = page.locator(f'#summary tr[data-key="{key}"] td.num').text_content()
        assert float(cell) == pytest.approx(summary[key], rel=1e-5)  # 6 significant digits shown
    assert page.locator('#summary tr[data-key="frames"] td.num').text_content() == "11"
    prov = page.locator("#provenance").text_content()
    assert "articular_version" in prov and "articular example" in prov and "parameter modulus_MPa" in prov
    assert page.locator("#figures img").count() == len(list(example.glob("*.png")))
    assert page.locator("#tables details").count() == len(list(example.glob("*.csv")))
    assert errors == [], errors
    page.close()


def test_contact_report_records_input_checksums(browser, tmp_path):
    from articular.geometry.primitives import plane_grid, spherical_cap
    from articular.geometry.transforms import rotation_matrix, translation
    from articular.pipelines.contact_analysis import analyse_contact

    ball = spherical_cap(20.0, 25.0, 30).transformed(translation([0, 0, 20.0]) @ rotation_matrix([1, 0, 0], np.pi))
    ball.to_trimesh().export(tmp_path / "ball.stl")
    plane_grid(30.0, 40).to_trimesh().export(tmp_path / "plane.ply")
    analyse_contact(tmp_path / "ball.stl", tmp_path / "plane.ply", rigid_a=True, thickness_b_mm=2.0,
                    translate_a_mm=[0, 0, -0.3], out_dir=tmp_path / "out")
    write_html_report(tmp_path / "out")
    page, errors = _open(browser, tmp_path / "out" / "report.html")
    sha = hashlib.sha256((tmp_path / "ball.stl").read_bytes()).hexdigest()
    assert sha in page.locator("#provenance").text_content()
    assert page.evaluate("window.articularReport.viewer.nFrames") == 1
    assert sorted(page.evaluate("window.articularReport.viewer.surfaces")) == ["surface_a", "surface_b"]
    assert errors == [], errors
    page.close()


def test_a_folder_without_surfaces_still_reports(browser, tmp_path):
    (tmp_path / "summary.json").write_text(json.dumps({"force_N": 12.5, "files": {}}))
    write_html_report(tmp_path)
    page, errors = _open(browser, tmp_path / "report.html")
    assert "no surface results" in page.locator("#view-note").text_content()
    assert errors == [], errors
    page.close()


def test_summary_rows_flatten_with_units():
    rows = summary_rows({"peak_pressure_MPa": 2.345678912, "a": {"area_mm2": 3.0, "n": 4}, "files": {"x": "y"},
                         "v_mm": [1.0, 2.0, 3.0], "nan_N": float("nan")})
    assert rows == [("peak_pressure_MPa", "2.34568", "MPa"), ("a.area_mm2", "3", "mm²"), ("a.n", "4", ""),
                    ("v_mm", "1, 2, 3", "mm"), ("nan_N", "–", "N")]


def test_report_of_an_empty_or_missing_folder_is_refused(tmp_path):
    from articular.errors import InputError

    with pytest.raises(InputError, match="no such results folder"):
        write_html_report(tmp_path / "nope")
    with pytest.raises(InputError, match="holds none of"):
        write_html_report(tmp_path)


def test_cli_report_command_and_report_flag(tmp_path):
    from typer.testing import CliRunner

    from articular.cli.main import app

    r = CliRunner().invoke(app, ["example", "--frames", "3", "--out", str(tmp_path / "ex"), "--report", "--json"])
    assert r.exit_code == 0, r.output
    summary = json.loads(r.stdout[r.stdout.index("{"):])
    assert Path(summary["files"]["report_html"]).is_file()
    r = CliRunner().invoke(app, ["report", str(tmp_path / "ex"), "--out", str(tmp_path / "copy.html")])
    assert r.exit_code == 0 and (tmp_path / "copy.html").stat().st_size > 100_000, r.output
    r = CliRunner().invoke(app, ["contact", "a.stl", "b.stl", "--report", "--translate-a", "0,0,0"])
    assert r.exit_code == 2 and "--report needs --out" in r.output


def test_strings_cannot_break_out_of_the_data_block(browser, tmp_path):
    nasty = "<!--<script> </script><img src=x onerror=alert(1)> & __DATA__ __TITLE__"
    (tmp_path / "summary.json").write_text(json.dumps({"warnings": [nasty], "example": nasty, "note": nasty,
                                                       "provenance": {"command": nasty, "x_N": float("nan")}}))
    write_html_report(tmp_path)
    page, errors = _open(browser, tmp_path / "report.html")  # waits for the script to finish
    assert page.locator("#warnings li").text_content() == nasty
    assert page.locator("#title").text_content() == nasty
    assert page.locator("img[src=x]").count() == 0 and errors == [], errors
    page.close()


def test_signed_fields_keep_their_sign(browser, tmp_path):
    """A field of both signs (a stress component) is stored over [min, max] and read back signed."""
    from articular.geometry.primitives import plane_grid
    from articular.io.surfaces import write_vtp

    surf = plane_grid(20.0, 20)
    stress = np.linspace(-3.0, 1.5, surf.n_faces)
    write_vtp(tmp_path / "plate.vtp", surf, {"stress_xx_MPa": stress})
    write_html_report(tmp_path)
    page, errors = _open(browser, tmp_path / "report.html")
    step = 4.5 / 65534
    for face in (0, surf.n_faces // 3, surf.n_faces - 1):
        got = page.evaluate(f"window.articularReport.viewer.value(0, {face}, 0)")
        assert got == pytest.approx(stress[face], abs=step)
    assert page.evaluate("window.articularReport.data.scene.vmin.stress_xx_MPa") == pytest.approx(-3.0)
    assert errors == [], errors
    page.close()
