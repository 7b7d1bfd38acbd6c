"""Motion files: TRC, OpenSim .mot/.sto (both headers, round trips, OpenSim 4 reading them),
C3D markers and force plates written with ezc3d, the OpenSim GRF table, and every rejected input.

C3D force-plate tolerances: the file stores float32, so forces agree to ~1e-4 relative and the
centre of pressure (a moment divided by a force) to ~1e-3 mm; we assert 1e-3 N / 1e-2 mm.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from articular.errors import InputError
from articular.io.motion import (
    MarkerSet,
    TimeSeries,
    estimate_rate,
    external_force_identifiers,
    force_plates_from_mot,
    read_c3d,
    read_external_loads,
    read_mot,
    read_sto,
    read_trc,
    write_mot,
    write_sto,
)

GAIT = "opensim_gait10dof18musc"


# --- TRC -------------------------------------------------------------------------------------
def _trc_text(names, rows, *, rate=100.0, n_frames=None, n_markers=None, units="mm"):
    n_frames = len(rows) if n_frames is None else n_frames
    n_markers = len(names) if n_markers is None else n_markers
    lines = [
        "PathFileType\t4\t(X/Y/Z)\ttest.trc",
        "DataRate\tCameraRate\tNumFrames\tNumMarkers\tUnits\tOrigDataRate\tOrigDataStartFrame\tOrigNumFrames",
        f"{rate:.2f}\t{rate:.2f}\t{n_frames}\t{n_markers}\t{units}\t{rate:.2f}\t1\t{n_frames}",
        "Frame#\tTime\t" + "".join(f"{n}\t\t\t" for n in names),
        "\t\t" + "".join(f"X{i + 1}\tY{i + 1}\tZ{i + 1}\t" for i in range(len(names))),
        "",
    ]
    for k, row in enumerate(rows):
        lines.append(f"{k + 1}\t{k / rate:.3f}\t" + "\t".join(row) + "\t")
    return "\n".join(lines) + "\n"


def _rows(n=5, m=2):
    return [[f"{100 * j + 10 * k + c:.3f}" for j in range(m) for c in range(3)] for k in range(n)]


def test_trc_blank_cells_are_nan_and_short_lines_pad(tmp_path):
    rows = _rows()
    rows[1][3:6] = ["", "", ""]  # marker B missing in frame 1
    rows[2][4] = ""  # one blank coordinate blanks the marker
    rows[3] = rows[3][:3]  # trailing marker absent (truncated line)
    p = tmp_path / "gap.trc"
    p.write_text(_trc_text(["A", "B"], rows))
    m = read_trc(p)
    assert m.positions.shape == (5, 2, 3) and m.names == ("A", "B") and m.units == "mm"
    missing = np.isnan(m.positions).any(axis=2)
    np.testing.assert_array_equal(missing[:, 1], [False, True, True, True, False])
    assert not missing[:, 0].any()
    assert np.isnan(m.positions[2, 1]).all()
    assert m.positions[4, 1, 2] == pytest.approx(142.0)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"n_frames": 6}, r"NumFrames=6 but the file holds 5 data rows"),
        ({"n_markers": 3}, r"NumMarkers=3 but line 4 names 2 markers"),
        ({"units": "inch"}, r"Units='inch'"),
    ],
)
def test_trc_header_disagrees_with_body(tmp_path, kwargs, match):
    p = tmp_path / "bad.trc"
    p.write_text(_trc_text(["A", "B"], _rows(), **kwargs))
    with pytest.raises(InputError, match=match):
        read_trc(p)


def test_trc_non_numeric_cell_names_line_and_column(tmp_path):
    rows = _rows()
    rows[2][4] = "12,5"
    p = tmp_path / "bad.trc"
    p.write_text(_trc_text(["A", "B"], rows))
    with pytest.raises(InputError, match=r"line 9, column 'B Y': '12,5' is not a number"):
        read_trc(p)


def test_trc_rejects_duplicates_wrong_header_missing_empty(tmp_path):
    p = tmp_path / "dup.trc"
    p.write_text(_trc_text(["A", "A"], _rows()))
    with pytest.raises(InputError, match=r"duplicated marker name\(s\) \['A'\]"):
        read_trc(p)
    p = tmp_path / "wrong.trc"
    p.write_text("time\tx\n0\t1\n")
    with pytest.raises(InputError, match="PathFileType"):
        read_trc(p)
    with pytest.raises(InputError, match="no such TRC marker file"):
        read_trc(tmp_path / "absent.trc")
    (tmp_path / "empty.trc").write_text("")
    with pytest.raises(InputError, match="empty"):
        read_trc(tmp_path / "empty.trc")


def test_trc_time_must_follow_datarate(tmp_path):
    p = tmp_path / "drop.trc"
    p.write_text(_trc_text(["A", "B"], _rows()).replace("\t0.030\t", "\t0.035\t"))
    with pytest.raises(InputError, match="departs by up to"):
        read_trc(p)


def test_trc_in_metres_converts_to_mm(tmp_path):
    p = tmp_path / "m.trc"
    p.write_text(_trc_text(["A", "B"], [["1.5", "0", "0.25", "0", "0", "0"]] * 3, units="m"))
    m = read_trc(p)
    assert m.units == "m"
    mm = m.to_mm()
    assert mm.units == "mm" and mm.marker("A")[0].tolist() == [1500.0, 0.0, 250.0]


@pytest.mark.realdata
def test_real_trc(shared_data):
    m = read_trc(shared_data / GAIT / "subject01_walk.trc")
    assert m.positions.shape == (151, 41, 3)
    assert m.units == "mm" and m.rate_hz == 60.0
    assert m.names[:3] == ("R.ASIS", "L.ASIS", "V.Sacral") and "R.Heel" in m.names
    assert m.marker("R.ASIS")[0].tolist() == pytest.approx([617.24762, 1055.27502, 170.78198])
    assert not np.isnan(m.positions).any()
    assert m.time_s[1] == 0.017  # the file rounds to 1 ms …
    assert m.uniform_time().time_s[1] == pytest.approx(1 / 60, abs=1e-15)  # … the fix
    with pytest.raises(InputError, match=r"no marker 'R\.heel'; did you mean 'R\.Heel'"):
        m.marker("R.heel")


# --- MOT / STO -------------------------------------------------------------------------------
OLD_HEADER = "walk_grf\nversion=1\nnRows={n}\nnColumns={c}\ninDegrees=yes\nendheader\n"
OS4_HEADER = "inDegrees=no\nDataType=double\nversion=3\nOpenSimVersion=4.6\nendheader\n"


def _table(header, labels=("time", "a", "b"), rows=((0.0, 1.0, 2.0), (0.01, 3.0, 4.0), (0.02, 5.0, 6.0))):
    text = header.format(n=len(rows), c=len(labels)) + "\t".join(labels) + "\n"
    return text + "".join("\t".join(str(v) for v in r) + "\n" for r in rows)


@pytest.mark.parametrize(
    ("header", "in_degrees"),
    [
        (OLD_HEADER, True),
        (OS4_HEADER, False),
        ("Coordinates\nversion=1\ninDegrees=no\n\nUnits are S.I. units\n\nendheader\n", False),  # no nRows
        ("version=1\nendheader\n", None),
    ],
)
def test_mot_header_versions(tmp_path, header, in_degrees):
    p = tmp_path / "t.mot"
    p.write_text(_table(header))
    ts = read_mot(p)
    assert ts.labels == ("a", "b") and ts.in_degrees is in_degrees
    np.testing.assert_array_equal(ts.time_s, [0.0, 0.01, 0.02])
    np.testing.assert_array_equal(ts.column("b"), [2.0, 4.0, 6.0])
    assert ts.rate_hz == 100.0 and ts.unit("a") == "unknown"


def test_mot_time_column_any_case_and_any_position(tmp_path):
    p = tmp_path / "t.sto"
    p.write_text(_table(OS4_HEADER, labels=("a", "Time", "b"), rows=((1.0, 0.0, 2.0), (3.0, 0.5, 4.0))))
    ts = read_sto(p, units={"a": "deg"})
    assert ts.labels == ("a", "b") and ts.time_s.tolist() == [0.0, 0.5] and ts.unit("a") == "deg"


@pytest.mark.parametrize(
    ("text", "match"),
    [
        (_table(OLD_HEADER.replace("nRows={n}", "nRows=4")), r"nRows=4 but the file holds 3 data rows"),
        (_table(OLD_HEADER.replace("nColumns={c}", "nColumns=2")), r"nColumns=2 but line 7 names 3 columns"),
        (_table(OLD_HEADER, rows=((0.0, 1.0, 2.0), (0.01, "1.2.3", 4.0))), r"line 9, column 'a': '1\.2\.3'"),
        (_table(OLD_HEADER, labels=("time", "a", "a")), r"duplicated column name\(s\) \['a'\]"),
        (_table(OLD_HEADER, labels=("t", "a", "b")), r"no 'time' column"),
        (_table(OLD_HEADER.replace("endheader\n", "")), r"no 'endheader' line"),
        (_table(OLD_HEADER.replace("yes", "maybe")), r"inDegrees='maybe'"),
        (_table(OS4_HEADER.replace("double", "Vec3")), r"DataType=Vec3"),
        (_table(OLD_HEADER, rows=((0.0, 1.0, 2.0), (0.01, 4.0))), r"line 9 has 2 values but line 7 names 3"),
        (_table(OLD_HEADER, rows=((0.0, 1.0, 2.0), (0.0, 1.0, 2.0))), r"line 9: time 0 s does not increase"),
        (OLD_HEADER.format(n=0, c=3), r"nothing after 'endheader'"),
        ("  \n\n", r"only blank lines"),
    ],
)
def test_mot_rejects(tmp_path, text, match):
    p = tmp_path / "bad.mot"
    p.write_text(text)
    with pytest.raises(InputError, match=match) as exc:
        read_mot(p)
    assert str(p) in str(exc.value)


def test_mot_missing_and_empty_file(tmp_path):
    with pytest.raises(InputError, match="no such .mot file"):
        read_mot(tmp_path / "absent.mot")
    (tmp_path / "e.sto").write_bytes(b"")
    with pytest.raises(InputError, match="empty"):
        read_sto(tmp_path / "e.sto")


@pytest.mark.realdata
def test_real_mot_and_sto(shared_data):
    grf = read_mot(shared_data / GAIT / "subject01_walk_grf.mot")
    assert grf.data.shape == (1501, 18) and grf.in_degrees is True
    assert grf.labels[:2] == ("ground_force_vx", "ground_force_vy") and grf.rate_hz == 600.0
    assert grf.time_s[1] == 0.0017 and grf.uniform_time().time_s[1] == pytest.approx(1 / 600)
    ik = read_mot(shared_data / GAIT / "reference" / "subject01_walk_IK.mot")
    assert ik.data.shape == (151, 10) and ik.in_degrees is True and ik.labels[3] == "hip_flexion_r"
    assert ik.column("hip_flexion_r")[0] == pytest.approx(-29.10815989)
    inv = read_sto(shared_data / GAIT / "reference" / "subject01_walk_ID.sto")
    assert inv.data.shape == (151, 10) and inv.in_degrees is False and inv.rate_hz == 60.0
    assert inv.time_s[0] == -5e-07  # OpenSim ID shifts and rounds its time column
    with pytest.raises(InputError, match=r"did you mean 'knee_angle_r_moment'"):
        inv.column("knee_angle_r_momnet")


def _ts(n=4, labels=("a", "b"), in_degrees=None):
    rng = np.random.default_rng(1)
    return TimeSeries(np.arange(n) / 100.0, rng.normal(size=(n, len(labels))), labels,
                      source="mem", in_degrees=in_degrees)


@pytest.mark.parametrize("writer", [write_sto, write_mot])
def test_write_round_trip(tmp_path, writer):
    ts = _ts(in_degrees=False)
    p = writer(ts, tmp_path / f"out{'.sto' if writer is write_sto else '.mot'}")
    back = read_sto(p)
    assert back.labels == ts.labels and back.in_degrees is False
    np.testing.assert_array_equal(back.time_s, ts.time_s)
    np.testing.assert_array_equal(back.data, ts.data)


@pytest.mark.parametrize("writer", [write_sto, write_mot])
def test_opensim_reads_what_we_write(tmp_path, writer):
    opensim = pytest.importorskip("opensim")
    ts = _ts(n=6, labels=("hip_flexion_r", "knee_angle_r", "ankle_angle_r"), in_degrees=True)
    p = writer(ts, tmp_path / "coords.sto")
    table = opensim.TimeSeriesTable(str(p))
    assert list(table.getColumnLabels()) == list(ts.labels)
    assert table.getNumRows() == 6
    assert table.getTableMetaDataAsString("inDegrees") == "yes"
    np.testing.assert_allclose(np.array(table.getIndependentColumn()), ts.time_s, rtol=0, atol=1e-15)
    got = np.array([[table.getRowAtIndex(i)[j] for j in range(3)] for i in range(6)])
    np.testing.assert_allclose(got, ts.data, rtol=1e-15)


def test_write_rejects_unwritable_names(tmp_path):
    with pytest.raises(InputError, match="cannot be written"):
        write_sto(_ts(labels=("a", "ti\tme")), tmp_path / "x.sto")
    with pytest.raises(InputError, match="cannot be written"):
        write_sto(_ts(labels=("a", "TIME")), tmp_path / "x.sto")


_label = st.text(alphabet="abcdefghijklmnopqrstuvwxyzABCDEFGHIJ0123456789_.-", min_size=1, max_size=12).filter(
    lambda s: s.lower() != "time")


@settings(max_examples=25, deadline=None)
@given(
    labels=st.lists(_label, min_size=1, max_size=5, unique=True),
    n=st.integers(1, 8),
    values=st.data(),
    in_degrees=st.sampled_from([True, False, None]),
    mot=st.booleans(),
)
def test_round_trip_property(tmp_path_factory, labels, n, values, in_degrees, mot):
    data = values.draw(st.lists(st.lists(st.floats(allow_nan=False, allow_infinity=False, width=64),
                                         min_size=len(labels), max_size=len(labels)), min_size=n, max_size=n))
    steps = values.draw(st.lists(st.floats(1e-6, 10.0), min_size=n, max_size=n))
    ts = TimeSeries(np.cumsum(steps) - 5.0, np.array(data, dtype=float).reshape(n, len(labels)),
                    tuple(labels), in_degrees=in_degrees)
    path = tmp_path_factory.mktemp("rt") / ("t.mot" if mot else "t.sto")
    (write_mot if mot else write_sto)(ts, path)
    back = read_mot(path)
    assert back.labels == ts.labels and back.in_degrees is in_degrees
    np.testing.assert_array_equal(back.time_s, ts.time_s)
    np.testing.assert_array_equal(back.data, ts.data)


# --- TimeSeries ------------------------------------------------------------------------------
def test_timeseries_methods():
    ts = TimeSeries(np.arange(11) / 10.0, np.column_stack([np.arange(11.0), 2 * np.arange(11.0)]),
                    ("x", "y"), units={"x": "mm"}, source="mem")
    assert ts.units == {"x": "mm", "y": "unknown"} and ts.n_frames == 11
    assert ts.select(["y"]).labels == ("y",)
    part = ts.between(0.2, 0.5)
    assert part.time_s.tolist() == pytest.approx([0.2, 0.3, 0.4, 0.5])
    r = ts.resample([0.05, 0.95])
    assert r.column("y").tolist() == pytest.approx([1.0, 19.0])
    with pytest.raises(InputError, match="does not extrapolate"):
        ts.resample([0.5, 1.2])
    with pytest.raises(InputError, match="no column 'z'"):
        ts.column("z")
    with pytest.raises(InputError, match=r"no sample in \[2, 3\] s"):
        ts.between(2, 3)
    assert ts.rate_hz == 10.0
    jittery = TimeSeries([0.0, 0.1, 0.25, 0.3], np.zeros((4, 1)), ("x",), source="j")
    with pytest.raises(InputError, match=r"j: time is not uniformly sampled: max deviation 50 ms"):
        jittery.rate_hz
    rounded = TimeSeries(np.round(np.arange(151) / 60, 3), np.zeros((151, 1)), ("x",))
    exact = rounded.uniform_time()
    assert exact.time_s[1] == 1 / 60 and exact.time_s[-1] == pytest.approx(2.5)
    assert estimate_rate(np.round(np.arange(1501) / 600, 4)) == 600.0


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"time_s": [0.0, 0.0, 1.0]}, "time must increase strictly"),
        ({"labels": ("a", "a")}, r"duplicated column name\(s\) \['a'\]"),
        ({"labels": ("a",)}, "1 labels for 2 data columns"),
        ({"units": {"c": "N"}}, "unknown column"),
    ],
)
def test_timeseries_rejects(kwargs, match):
    args = {"time_s": [0.0, 0.5, 1.0], "data": np.zeros((3, 2)), "labels": ("a", "b")} | kwargs
    with pytest.raises(InputError, match=match):
        TimeSeries(**args)


# --- OpenSim GRF -----------------------------------------------------------------------------
@pytest.mark.realdata
def test_real_grf_to_force_plates(shared_data):
    d = shared_data / GAIT
    bodies = read_external_loads(d / "subject01_walk_grf.xml")
    assert bodies == {"ground_force_v": "calcn_r", "1_ground_force_v": "calcn_l"}
    fp = force_plates_from_mot(d / "subject01_walk_grf.mot")  # metres detected
    assert fp.names == ("ground_force_v", "1_ground_force_v") and fp.vertical_axis == 1
    assert fp.force_N.shape == (1501, 2, 3) and fp.rate_hz == 600.0
    assert fp.force_N[0, 0].tolist() == pytest.approx([101.5119767, 745.4661142, -47.44870554])
    assert fp.cop_mm[0, 0].tolist() == pytest.approx([378.98285, -7.5, 127.74652])  # m → mm
    assert fp.free_moment_Nmm[0, 0, 1] == pytest.approx(13537.83445)  # N·m → N·mm
    unloaded = fp.vertical_force(0) < 10.0
    assert unloaded.any() and np.isnan(fp.cop_mm[unloaded, 0]).all()
    assert np.isfinite(fp.cop_mm[~unloaded, 0]).all()
    same = force_plates_from_mot(read_mot(d / "subject01_walk_grf.mot"), point_units="m")
    np.testing.assert_array_equal(np.nan_to_num(same.cop_mm), np.nan_to_num(fp.cop_mm))


def _grf(px=0.4, drop=None):
    cols = {"ground_force_vx": 1.0, "ground_force_vy": 700.0, "ground_force_vz": 0.0,
            "ground_force_px": px, "ground_force_py": 0.0, "ground_force_pz": 0.1,
            "ground_torque_x": 0.0, "ground_torque_y": 2.0, "ground_torque_z": 0.0}
    cols.pop(drop, None)
    return TimeSeries(np.arange(3) / 100, np.tile(list(cols.values()), (3, 1)), tuple(cols), source="grf")


def test_grf_units_and_columns():
    fp = force_plates_from_mot(_grf(px=400.0))
    assert fp.cop_mm[0, 0, 0] == 400.0 and fp.free_moment_Nmm[0, 0, 1] == 2.0  # already mm
    with pytest.raises(InputError, match="neither metres nor millimetres"):
        force_plates_from_mot(_grf(px=20.0))
    with pytest.raises(InputError, match=r"lacks column\(s\) \['ground_torque_y'\]"):
        force_plates_from_mot(_grf(drop="ground_torque_y"))
    with pytest.raises(InputError, match=r"no '\*ground_force_vx' column"):
        force_plates_from_mot(_grf(drop="ground_force_vx"))


def test_grf_columns_named_by_the_external_loads(tmp_path):
    """Rajagopal 2015's GRF names its plates ground_force_r_v / ground_force_l_v: the columns
    are whatever the ExternalLoads XML's identifiers say, followed by x, y, z."""
    cols = {f"{stem}{a}": v for stem, vals in (("ground_force_r_v", (1.0, 700.0, 0.0)), ("ground_force_r_p", (0.4, 0.0, 0.1)),
                                                ("ground_torque_r_", (0.0, 2.0, 0.0))) for a, v in zip("xyz", vals)}
    ts = TimeSeries(np.arange(3) / 100, np.tile(list(cols.values()), (3, 1)), tuple(cols), source="grf")
    xml = tmp_path / "grf.xml"
    xml.write_text("<OpenSimDocument><ExternalLoads><objects><ExternalForce name='right'>"
                   "<applied_to_body>calcn_r</applied_to_body><force_identifier>ground_force_r_v</force_identifier>"
                   "<point_identifier>ground_force_r_p</point_identifier><torque_identifier>ground_torque_r_"
                   "</torque_identifier></ExternalForce></objects></ExternalLoads></OpenSimDocument>")
    ids = external_force_identifiers(xml)
    assert ids == [("ground_force_r_v", "ground_force_r_p", "ground_torque_r_")]
    fp = force_plates_from_mot(ts, identifiers=ids)
    assert fp.names == ("ground_force_r_v",) and fp.vertical_force(0)[0] == 700.0
    assert fp.cop_mm[0, 0].tolist() == pytest.approx([400.0, 0.0, 100.0])
    with pytest.raises(InputError, match=r"no '\*ground_force_vx' column.*ExternalLoads XML"):
        force_plates_from_mot(ts)  # without the XML the convention of the other examples is assumed
    xml.write_text(xml.read_text().replace("<point_identifier>ground_force_r_p</point_identifier>", ""))
    with pytest.raises(InputError, match="no point_identifier or torque_identifier"):
        external_force_identifiers(xml)


def test_trc_header_values_padded_with_tabs(tmp_path):
    """OpenSim's Rajagopal example writes line 3 as '100.0<TAB><TAB>  100.0<TAB><TAB>    238…'."""
    text = _trc_text(["A", "B"], _rows()).splitlines()
    text[2] = "\t\t".join(text[2].split("\t")[:4]) + "\t\t mm\t100.00\t1\t5"
    p = tmp_path / "padded.trc"
    p.write_text("\n".join(text) + "\n")
    m = read_trc(p)
    assert m.rate_hz == 100.0 and m.n_frames == 5 and m.names == ("A", "B") and m.units == "mm"


# --- C3D -------------------------------------------------------------------------------------
try:
    import ezc3d
except ImportError:  # a dependency of articular: the skip reason shows in the -ra summary
    ezc3d = None
needs_ezc3d = pytest.mark.skipif(ezc3d is None, reason="ezc3d not installed: pip install 'ezc3d>=1.7'")

POINT_RATE, ANALOG_RATE = 100.0, 1000.0
# plate 1: 400 × 600 mm, centre (1000, 500, 0) mm, plate z pointing down (AMTI), lab z up
CORNERS_1 = np.array([[1200, 200, 0], [800, 200, 0], [800, 800, 0], [1200, 800, 0]], float).T
# plate 2: rotated 90° about the vertical, centre (2000, 500, 0) mm
CORNERS_2 = np.array([[1700, 300, 0], [1700, 700, 0], [2300, 700, 0], [2300, 300, 0]], float).T
ORIGIN_MM = np.array([2.0, -3.0, 40.0])  # sensor origin below the surface (spec sign, z > 0)


def _plate_frame(c):
    x, y = c[:, 0] - c[:, 1], c[:, 0] - c[:, 3]
    z = np.cross(x, y)
    y = np.cross(z, x)
    return np.column_stack([v / np.linalg.norm(v) for v in (x, y, z)])


def _channels(corners, grf_lab, cop_lab, free_lab):
    """Fx Fy Fz Mx My Mz (plate frame, about the sensor origin) for a known GRF on the body."""
    R = _plate_frame(corners)
    centre = corners.mean(axis=1)
    F = -grf_lab @ R  # force applied to the plate, plate frame (row vectors: v @ R = Rᵀ v)
    r = (cop_lab - centre) @ R  # centre of pressure, plate frame, on the surface (z = 0)
    T = -free_lab @ R
    M = np.cross(r - ORIGIN_MM, F) + T  # about the sensor origin, at ORIGIN from the surface centre
    return np.column_stack([F, M])


def _load(n):
    s = np.linspace(0, 1, n)
    grf = np.column_stack([50 * np.sin(3 * s), -30 * s, 400 + 300 * np.sin(np.pi * s)])
    cop = np.column_stack([950 + 100 * s, 480 + 40 * s, np.zeros(n)])
    free = np.column_stack([np.zeros(n), np.zeros(n), 2000 * np.cos(2 * s)])
    return grf, cop, free


def _write_c3d(path, *, plate_types=(2, 4), units="mm", scale=(2.0, 0.5), cal=None):
    c = ezc3d.c3d()
    n_frames, n_sub = 20, int(ANALOG_RATE / POINT_RATE)
    n_an = n_frames * n_sub
    c["parameters"]["POINT"]["RATE"]["value"] = [POINT_RATE]
    c["parameters"]["POINT"]["LABELS"]["value"] = ("HEEL", "TOE")
    if units is not None:
        c["parameters"]["POINT"]["UNITS"]["value"] = [units]
    pts = np.ones((4, 2, n_frames))
    t = np.arange(n_frames) / POINT_RATE
    pts[0, 0], pts[1, 0], pts[2, 0] = 1000 + 1200 * t, 500.0, 60 + 10 * t
    pts[0, 1], pts[1, 1], pts[2, 1] = 1200 + 1200 * t, 510.0, 20.0
    pts[:3, 1, 5:8] = np.nan  # a gap
    c["data"]["points"] = pts
    grf1, cop1, free1 = _load(n_an)
    grf2, cop2, free2 = grf1 * [1, 1, 0.5], cop1 + [1000, 0, 0], free1 * 0.5
    ch = [_channels(CORNERS_1, grf1, cop1, free1), _channels(CORNERS_2, grf2, cop2, free2)]
    cal = np.diag([2.0, 2.0, 3.0, 1.5, 1.5, 1.0]) + 0.1 * np.eye(6, k=1) if cal is None else cal
    if plate_types[1] == 4:
        ch[1] = ch[1] @ np.linalg.inv(cal).T  # raw = C⁻¹ · physical
    analogs = np.concatenate(ch, axis=1).T[None]  # (1, 12, n_an)
    c["parameters"]["ANALOG"]["RATE"]["value"] = [ANALOG_RATE]
    c["parameters"]["ANALOG"]["LABELS"]["value"] = tuple(f"{k}{i}" for i in (1, 2) for k in
                                                          ("Fx", "Fy", "Fz", "Mx", "My", "Mz"))
    c["parameters"]["ANALOG"]["UNITS"]["value"] = ("N",) * 3 + ("Nmm",) * 3 + (
        ("V",) * 6 if plate_types[1] == 4 else ("N",) * 3 + ("Nmm",) * 3)
    c["parameters"]["ANALOG"]["SCALE"]["value"] = [scale[0]] * 12
    c["parameters"]["ANALOG"]["GEN_SCALE"]["value"] = [scale[1]]
    c["data"]["analogs"] = analogs
    fp = c["parameters"]["FORCE_PLATFORM"]
    fp["USED"]["value"] = np.array([2])
    fp["TYPE"]["value"] = np.array(plate_types)
    fp["CHANNEL"]["value"] = np.arange(1, 13).reshape(2, 6).T
    fp["CORNERS"]["value"] = np.stack([CORNERS_1, CORNERS_2], axis=2)
    fp["ORIGIN"]["value"] = np.column_stack([ORIGIN_MM, ORIGIN_MM])
    fp["CAL_MATRIX"]["value"] = np.stack([np.eye(6), cal], axis=2)
    c.write(str(path))
    return (grf1, cop1, free1), (grf2, cop2, free2)


@needs_ezc3d
def test_c3d_markers_and_two_plates(tmp_path):
    p = tmp_path / "trial.c3d"
    truth = _write_c3d(p)
    markers, plates = read_c3d(p)
    assert isinstance(markers, MarkerSet) and markers.names == ("HEEL", "TOE")
    assert markers.units == "mm" and markers.rate_hz == POINT_RATE and markers.positions.shape == (20, 2, 3)
    assert markers.marker("HEEL")[10].tolist() == pytest.approx([1120.0, 500.0, 61.0])
    assert np.isnan(markers.marker("TOE")[5:8]).all() and not np.isnan(markers.marker("TOE")[8]).any()
    assert plates.names == ("FP1", "FP2") and plates.rate_hz == ANALOG_RATE and plates.vertical_axis == 2
    assert plates.force_N.shape == (200, 2, 3) and plates.time_s[10] == pytest.approx(0.01)
    for k, (grf, cop, free) in enumerate(truth):
        np.testing.assert_allclose(plates.force_N[:, k], grf, atol=1e-3, rtol=1e-5)
        np.testing.assert_allclose(plates.cop_mm[:, k], cop, atol=1e-2)
        np.testing.assert_allclose(plates.free_moment_Nmm[:, k], free, atol=0.5, rtol=1e-4)
    assert (plates.vertical_force(0) > 0).all()  # reaction on the body points up


@needs_ezc3d
def test_c3d_agrees_with_ezc3d_platform_module(tmp_path):
    p = tmp_path / "trial.c3d"
    _write_c3d(p)
    _, plates = read_c3d(p)
    ref = ezc3d.c3d(str(p), extract_forceplat_data=True)["data"]["platform"]
    for k in range(2):  # ezc3d reports the force on the plate: ours is its opposite
        np.testing.assert_allclose(plates.force_N[:, k], -ref[k]["force"].T, rtol=1e-6, atol=1e-6)
        np.testing.assert_allclose(plates.cop_mm[:, k], ref[k]["center_of_pressure"].T, rtol=1e-6, atol=1e-6)
        np.testing.assert_allclose(plates.free_moment_Nmm[:, k], -ref[k]["Tz"].T, rtol=1e-6, atol=1e-3)


@needs_ezc3d
def test_c3d_analog_scale_is_applied_once(tmp_path):
    # ezc3d stores physical / (SCALE·GEN_SCALE) and multiplies back when reading: with any
    # scale the plates must come out the same (no double scaling by read_c3d).
    a, b = tmp_path / "a.c3d", tmp_path / "b.c3d"
    _write_c3d(a, scale=(1.0, 1.0))
    _write_c3d(b, scale=(-3.0, 0.25))
    assert ezc3d.c3d(str(b))["parameters"]["ANALOG"]["SCALE"]["value"][0] == -3.0
    np.testing.assert_allclose(read_c3d(b)[1].force_N, read_c3d(a)[1].force_N, rtol=1e-6, atol=1e-4)


@needs_ezc3d
def test_c3d_units_and_errors(tmp_path):
    p = tmp_path / "nounits.c3d"
    _write_c3d(p, units=None)
    with pytest.raises(InputError, match="POINT:UNITS is missing; pass point_units="):
        read_c3d(p)
    markers, _ = read_c3d(p, point_units="mm")
    assert markers.units == "mm"
    q = tmp_path / "type3.c3d"
    _write_c3d(q, plate_types=(3, 2))
    with pytest.raises(InputError, match="TYPE=3 for plate 1; only types 2 and 4"):
        read_c3d(q)
    junk = tmp_path / "junk.c3d"
    junk.write_bytes(b"not a c3d file at all" * 30)
    with pytest.raises(InputError, match="not a readable C3D file"):
        read_c3d(junk)
    with pytest.raises(InputError, match="no such C3D file"):
        read_c3d(tmp_path / "absent.c3d")


@needs_ezc3d
def test_c3d_without_force_plates(tmp_path):
    c = ezc3d.c3d()
    c["parameters"]["POINT"]["RATE"]["value"] = [50.0]
    c["parameters"]["POINT"]["LABELS"]["value"] = ("M1",)
    c["parameters"]["POINT"]["UNITS"]["value"] = ["m"]
    pts = np.ones((4, 1, 4))
    pts[:3, 0] = [[1.0, 1.1, 1.2, 1.3], [0.5] * 4, [0.0] * 4]
    c["data"]["points"] = pts
    c.write(str(tmp_path / "m.c3d"))
    markers, plates = read_c3d(tmp_path / "m.c3d")
    assert markers.units == "m" and markers.to_mm().marker("M1")[3].tolist() == pytest.approx([1300.0, 500.0, 0.0])
    assert plates.n_plates == 0 and plates.force_N.shape[1:] == (0, 3)
