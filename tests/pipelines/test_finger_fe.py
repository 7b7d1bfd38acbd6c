"""The finger joints in the FE tier and the bone-model study: the decks are built from the EF case
and the joints file's [bone]; the CalculiX runs are slow (tolerances stated there)."""

from __future__ import annotations

from importlib import resources

import numpy as np
import pytest

from articular.errors import InputError
from articular.musculoskeletal.index_finger import pinch_statics
from articular.pipelines.finger import base_pose_and_load, read_finger_inputs


@pytest.fixture(scope="module")
def case():
    inp = read_finger_inputs()
    return inp, pinch_statics(inp.finger, inp.posture, inp.forces_N)


def _card_E(card: list[str]) -> float:
    assert card[0] == "*ELASTIC"
    return float(card[1].split(",")[0])


def test_bone_models_share_one_mesh_and_differ_in_their_materials(case):
    from articular.pipelines.finger_fe import finger_fe_model

    inp, st = case
    built = {b: finger_fe_model(inp, st, "dip", bone=b) for b in ("rigid", "homogeneous", "cortical_cancellous")}
    (m_r, i_r), (m_h, i_h), (m_c, i_c) = built.values()
    assert [p.name for p in m_r.parts] == ["head", "base"]
    # rigid: cartilage only, its bone side tied; elastic: the same cortical and cancellous strata below it
    assert all([s.name for s in p.sections] == ["cartilage"] for p in m_r.parts)
    for a, b in zip(m_h.parts, m_c.parts):
        assert np.array_equal(a.nodes_mm, b.nodes_mm) and np.array_equal(a.elements, b.elements)
        assert [s.name for s in b.sections] == ["cartilage", "cortical", "cancellous"]
        h, c = ({s.name: s.material for s in p.sections} for p in (a, b))
        assert _card_E(h["cortical"]) == _card_E(h["cancellous"]) == inp.bone.homogeneous_E_MPa
        assert (_card_E(c["cortical"]), _card_E(c["cancellous"])) == (inp.bone.cortical_E_MPa, inp.bone.cancellous_E_MPa)
        assert h["cartilage"][0].startswith("*HYPERELASTIC, OGDEN, N=3")
    # the bone reaches depth_mm below the cartilage (less where the strata were unfolded)
    mesh = i_c["_meshes"]["base"]
    depth = np.linalg.norm(mesh.nodes_mm[mesh.node_sets["bone"]] - mesh.nodes_mm[mesh.node_sets["subchondral"]], axis=1)
    assert depth.max() == pytest.approx(inp.bone.depth_mm, rel=1e-6)
    # the load is the statics' DIP reaction; the approach moves the base along it; the EF balances it
    _, load = base_pose_and_load(st, "dip")
    assert i_r["load_N"] == pytest.approx(load.tolist())
    assert np.dot(i_r["approach_mm"], load) > 0
    # a displacement step to the approach, then the force (the default); or the base placed there in the deck
    # (elastic bone too: the whole part moves), one step
    assert [s.name for s in m_r.steps] == ["approach", "load"] and not m_r.start_pose
    for b in ("rigid", "cortical_cancellous"):
        placed, _ = finger_fe_model(inp, st, "dip", bone=b, start="placed")
        assert [s.name for s in placed.steps] == ["load"]
        assert placed.start_pose["base"].translation_mm == pytest.approx(tuple(i_r["approach_mm"]), abs=0.0)
    # (the EF's pressure integrated on the head, the FE's slave: its faces, not the base's, so 0.5 % off the
    # base's force-controlled balance — measured — within 1 %)
    assert i_r["ef"]["force_N"] == pytest.approx(np.linalg.norm(load), rel=1e-2)
    assert m_r.contacts[0].friction == 0.0
    assert finger_fe_model(inp, st, "dip", friction=0.02)[0].contacts[0].friction == 0.02
    assert i_r["cartilage"]["G0_MPa"] == pytest.approx(inp.cartilage.G0_MPa)


def test_bad_requests_are_refused(case, tmp_path):
    from dataclasses import replace

    from articular.pipelines.finger_fe import finger_fe_model

    inp, st = case
    for kwargs, match in (({"joint": "cmc"}, "joint"), ({"bone": "titanium"}, "bone"), ({"friction": 1.5}, "friction"),
                          ({"layers": 0}, "layers"), ({"start": "approach"}, "dip FE: start is")):
        with pytest.raises(InputError, match=match):
            finger_fe_model(inp, st, **{"joint": "dip", **kwargs})
    with pytest.raises(InputError, match=r"\[bone\] table"):
        finger_fe_model(replace(inp, bone=None), st, "dip", bone="homogeneous")
    deep = replace(inp, bone=replace(inp.bone, depth_mm=9.0))
    with pytest.raises(InputError, match="less depth"):
        finger_fe_model(deep, st, "dip", bone="homogeneous")
    text = resources.files("articular.geometry").joinpath("data", "index_finger_joints.toml").read_text("utf-8")
    bad = tmp_path / "joints.toml"
    bad.write_text(text.replace('cortical_thickness_mm = { value = 0.3', 'cortical_thickness_mm = { value = 3.0'), "utf-8")
    with pytest.raises(InputError, match="cortical_thickness_mm"):
        read_finger_inputs(joints_file=bad)


@pytest.mark.slow
def test_dip_fe_against_ef_and_under_elastic_bone(case):
    """The DIP in CalculiX, rigid and cortical + cancellous bone (≈ 3 + 7 min).

    Measured (session 13, frictionless, 0.36 mm wedges): rigid FE contact area 16.24 mm² against the
    EF's 14.47 (11.6 %), peak 30.1 against 32.2 MPa (6.6 %), mean 13.3 against 16.1 MPa; with cortical +
    cancellous bone (1 mm deep) the area grows 4.3 % and the peak falls 7.4 %. Tolerances: force balance to the solver's
    1 %; FE against EF within 25 % on area and 15 % on peak (the all-corners area rule alone spans 16–25
    mm² here, and the EF's ν is 0.45 against the FE's 0.495); the elastic bone must spread the contact and
    lower the peak (the sign is the physics; the size is the estimate of [bone]).
    """
    from articular.pipelines.finger_fe import finger_fe_vs_ef

    inp, st = case
    rigid = finger_fe_vs_ef(inp, st, "dip", bone="rigid", timeout_s=1500)
    elastic = finger_fe_vs_ef(inp, st, "dip", bone="cortical_cancellous", timeout_s=2400)
    for r in (rigid, elastic):
        assert r["converged"], r["message"]
        assert r["fe"]["force_N"] == pytest.approx(np.linalg.norm(r["load_N"]), rel=1e-2)
    d = rigid["percent_difference_to_ef"]
    assert d["contact_area_mm2"] < 25.0 and d["peak_pressure_MPa"] < 15.0
    assert elastic["fe"]["contact_area_mm2"] > rigid["fe"]["contact_area_mm2"]
    assert elastic["fe"]["peak_pressure_MPa"] < rigid["fe"]["peak_pressure_MPa"]
    assert elastic["fe"]["head_bone_von_mises_MPa"] > elastic["fe"]["head_cartilage_von_mises_MPa"]


def test_a_run_that_cannot_be_built_is_recorded_and_the_study_goes_on(case, monkeypatch):
    """A joint whose model fails (here: every elastic-bone model) keeps its message; each result is handed to
    ``on_result`` as it finishes, so a caller can save it before the next run."""
    import articular.pipelines.finger_fe as ff

    inp, st = case

    def fake(inputs, statics, joint, *, bone="rigid", **kw):
        if bone != "rigid":
            raise InputError(f"{joint} {bone}: the bone strata fold")
        return {"converged": True, "wall_s": 1.0, "fe": {q: 2.0 for q in ff.QUANTITIES}}

    monkeypatch.setattr(ff, "finger_fe_vs_ef", fake)
    monkeypatch.setattr("articular.fe.calculix.ccx_executable", lambda: "ccx")
    seen = []
    r = ff.bone_model_study(inp, st, joints=("dip",), on_result=lambda j, b, x: seen.append((j, b, x["converged"])))
    assert seen == [("dip", "rigid", True), ("dip", "homogeneous", False), ("dip", "cortical_cancellous", False)]
    assert "strata fold" in r["runs"]["dip"]["homogeneous"]["message"]
    assert r["change_percent"] == {"dip": {"rigid": {q: 0.0 for q in ff.QUANTITIES}}}
    with pytest.raises(InputError, match="rigid"):
        ff.bone_model_study(inp, st, bones=("homogeneous",))
