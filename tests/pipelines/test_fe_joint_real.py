"""``articular fe3d`` on two real joints it was not built on: the shared knee MRI (cartilage from
``articular segment``'s surfaces, as a user makes them) and a total knee replacement (OpenSim-JAM's implant
surfaces, in metres). The fast tests build the FE models and solve the EF; the slow ones run CalculiX.
"""

import shutil

import numpy as np
import pytest

from pathlib import Path

needs_ccx = pytest.mark.skipif(shutil.which("ccx") is None, reason="CalculiX (ccx) not installed")
EXAMPLES = Path(__file__).resolve().parents[2] / "docs" / "examples"


@pytest.fixture(scope="module")
def knee_joint_file(knee_labels, tmp_path_factory):
    """The docs examples next to the surfaces `articular segment -l 1 -l 2 -l 3 -l 5 -l 6 -l 10` writes."""
    from articular.geometry.segmentation import extract_label
    from articular.io.labelmap import read_label_map

    d = tmp_path_factory.mktemp("knee_joint")
    (d / "surf").mkdir()
    lm = read_label_map(knee_labels)
    for lab in (1, 2, 3, 5, 6, 10):
        extract_label(lm, lab).surface.to_trimesh().export(d / "surf" / f"label{lab}.ply")
    shutil.copy(EXAMPLES / "fe_joint_knee_medial.toml", d / "joint.toml")
    return d / "joint.toml"


@pytest.fixture(scope="module")
def knee_both_joint_file(knee_joint_file):
    """Both compartments (labels 2 and 3 beside the same femoral cartilage), varus–valgus free."""
    shutil.copy(EXAMPLES / "fe_joint_knee_both.toml", knee_joint_file.parent / "both.toml")
    return knee_joint_file.parent / "both.toml"


@pytest.fixture(scope="module")
def knee_menisci_joint_file(knee_joint_file):
    """One compartment with its meniscus (label 10 over label 2) as a layer of the tibia."""
    shutil.copy(EXAMPLES / "fe_joint_knee_medial_menisci.toml", knee_joint_file.parent / "menisci.toml")
    return knee_joint_file.parent / "menisci.toml"


@pytest.fixture(scope="module")
def tka_joint_file(shared_data, tmp_path_factory):
    """The docs example beside the component as shipped and the insert seated under it (in metres, as the
    files come): the insert moved to where EF balances 2 kN with every translation free, then 0.31 mm down."""
    from articular.contact import ElasticFoundation, Layer, solve_equilibrium
    from articular.geometry.surface import Surface
    from articular.geometry.transforms import translation
    from articular.io.surfaces import read_surface

    d = tmp_path_factory.mktemp("tka_joint")
    src = shared_data / "tka_dm"
    fem = read_surface(src / "femoral_component_contact.stl", units="m")
    ins = read_surface(src / "tibial_insert_contact.stl", units="m")
    gap = ins.vertices[:, 1].max() - fem.vertices[:, 1].min()
    ins = ins.transformed(translation([0.0, -gap - 3.0, 0.0]))
    eq = solve_equilibrium(ElasticFoundation(fem, ins, layer_a=None, layer_b=Layer(6.0, 463.0, 0.46)), [0, -2000.0, 0])
    seated = ins.transformed(translation(-eq.pose_a[:3, 3] + np.array([0.0, -0.31, 0.0])))
    shutil.copy(src / "femoral_component_contact.stl", d / "femoral_component_contact.stl")
    Surface(seated.vertices / 1000.0, seated.faces).to_trimesh().export(d / "tibial_insert_seated.stl")
    shutil.copy(EXAMPLES / "fe_joint_tka.toml", d / "joint.toml")
    return d / "joint.toml"


def test_the_mri_knee_from_segmented_surfaces_meshes_with_three_wedges_through_the_cartilage(knee_joint_file):
    from articular.fe.solid3d.joint import joint_ef, joint_model
    from articular.pipelines.fe_joint_file import read_joint

    j = read_joint(knee_joint_file)
    _, fem = j.layer("femoral_cartilage")
    _, tib = j.layer("tibial_cartilage")
    # the articular sides split off the closed volumes and cut to the compartment (docs/fe3d.md)
    assert 1000 < fem.surface.n_faces < 4000 and 1000 < tib.surface.n_faces < 4000
    for lay in (fem, tib):
        assert 1.5 < np.median(lay.thickness_mm) < 3.0          # knee cartilage, mm
    model, info = joint_model(j, j.instants[0])
    assert info["element_layers"] == {"femoral_cartilage": 3, "tibial_cartilage": 3}
    assert [p.element_type for p in model.parts] == ["C3D15", "C3D15"]
    for name in ("femoral_cartilage", "tibial_cartilage"):
        assert info["quality"][name]["elements"] == info["wedges"][name]
        assert info["dropped_faces"][name] <= 0.01 * info["wedges"][name] / 3
    # the approach: down along z, a fraction of a millimetre past first touch
    a = info["approach_mm"]
    assert a[0] == a[1] == 0.0 and -2.0 < a[2] < 0.0
    ef = joint_ef(j, j.instants[0])
    # the femur's side balances the load (solver tolerance); the tibial side reported here differs from it by
    # the two meshes' discretisation (EquilibriumResult.primary): 0.8 % measured
    assert ef["residual_N"] < 0.1
    assert ef["contact_force_on_loaded_bone_N"][2] == pytest.approx(700.0, rel=0.02)
    assert 100.0 < ef["contact_area_mm2"] < 600.0 and 2.0 < ef["peak_pressure_2mm2_MPa"] < 15.0


def test_the_tka_in_metres_is_read_in_mm_and_its_ef_lies_in_the_published_range(tka_joint_file):
    from articular.fe.solid3d.joint import joint_ef, joint_model
    from articular.pipelines.fe_joint_file import read_joint

    j = read_joint(tka_joint_file)
    _, ins = j.layer("uhmwpe_insert")
    # in mm, and both condyles kept by the cut: its pieces span 40–80 mm medio-laterally (OpenSim's z)
    assert 40.0 < np.ptp(ins.surface.vertices[:, 2]) < 80.0
    ef = joint_ef(j, j.instants[0])
    # both condyles carry load (the cut keeps both pieces), 100–600 mm² and 10–40 MPa at 2 kN (test_implants)
    # the insert's resultant differs from the balanced component's by 3 % (curved faces of unequal area)
    assert ef["residual_N"] < 0.1 and ef["contact_force_on_loaded_bone_N"][1] == pytest.approx(2000.0, rel=0.05)
    assert 100.0 < ef["contact_area_mm2"] < 600.0 and 10.0 < ef["peak_pressure_MPa"] < 40.0
    _, info = joint_model(j, j.instants[0])
    assert info["element_layers"] == {"cocr_component": 1, "uhmwpe_insert": 3}


def _solved(joint_file, out) -> dict:
    """The first instant of a joint file through CalculiX and EF, checked to have converged."""
    from articular.pipelines.fe_joint import run_joint
    from articular.pipelines.fe_joint_file import read_joint

    case = run_joint(read_joint(joint_file), out)["instants"][0]
    assert case["converged"], case["message"]
    return case


@pytest.mark.slow
@needs_ccx
def test_the_mri_knee_compartment_in_calculix_balances_and_is_softer_than_the_confined_ef(knee_joint_file, tmp_path):
    case = _solved(knee_joint_file, tmp_path / "out")
    reaction = np.asarray(case["fe"]["reference_force_N"])
    assert reaction[2] == pytest.approx(-700.0, rel=5e-3)       # the load (RF along a loaded direction), CalculiX's tolerance
    fe = case["fe"]["layers"]["tibial_cartilage"]
    # the recovered pressure's resultant against the reaction (the load and the held directions' shear):
    # nodal stresses on a curved 1.2 mm mesh, +3.8 % measured (docs/fe3d.md)
    assert fe["force_N"] == pytest.approx(np.linalg.norm(reaction), rel=0.06)
    # EF with the confined modulus is stiffer than FE on a thin bulging layer: FE spreads the load wider
    comp = case["comparison"]["tibial_cartilage"]
    assert comp["contact_area_mm2"]["fe"] > comp["contact_area_mm2"]["ef"]
    assert comp["peak_pressure_2mm2_MPa"]["fe"] < comp["peak_pressure_2mm2_MPa"]["ef"]


@pytest.mark.slow
@needs_ccx
def test_the_tka_in_calculix_balances_in_the_published_range(tka_joint_file, tmp_path):
    case = _solved(tka_joint_file, tmp_path / "out")
    reaction = np.asarray(case["fe"]["reference_force_N"])
    assert reaction[1] == pytest.approx(-2000.0, rel=5e-3)
    fe = case["fe"]["layers"]["uhmwpe_insert"]
    assert fe["force_N"] == pytest.approx(np.linalg.norm(reaction), rel=0.06)
    assert 100.0 < fe["contact_area_mm2"] < 600.0 and 10.0 < fe["peak_pressure_MPa"] < 40.0


def test_both_compartments_with_varus_valgus_free_balance_in_ef(knee_both_joint_file):
    from articular.fe.solid3d.joint import joint_ef
    from articular.pipelines.fe_joint import _ef_layer_metrics
    from articular.pipelines.fe_joint_file import read_joint

    j = read_joint(knee_both_joint_file)
    ef = joint_ef(j, j.instants[0])
    assert ef["residual_N"] < 0.5 and ef["residual_Nmm"] < 50.0
    layers = _ef_layer_metrics(j, ef["state"], ef["pose"])
    a, b = layers["tibial_cartilage_a"]["force_N"], layers["tibial_cartilage_b"]["force_N"]
    # label 2 lies at larger x (LPS: towards the body's left, the medial side of a right knee): 0.56 measured
    assert 0.4 < a / (a + b) < 0.7
    assert ef["rotation_rad"][1] != 0.0 and ef["rotation_rad"][0] == ef["rotation_rad"][2] == 0.0


@pytest.mark.slow
@needs_ccx
def test_both_compartments_in_calculix_share_the_load_with_varus_valgus_free(knee_both_joint_file, tmp_path):
    case = _solved(knee_both_joint_file, tmp_path / "out")
    fe = case["fe"]
    assert fe["reference_force_N"][2] == pytest.approx(-1400.0, rel=5e-3)
    assert abs(fe["reference_moment_Nmm"][1]) < 1.0          # the free rotation carries no moment (CalculiX's residual)
    a = fe["layers"]["tibial_cartilage_a"]["force_N"]
    b = fe["layers"]["tibial_cartilage_b"]["force_N"]
    assert 0.3 < a / (a + b) < 0.8


def test_the_mri_knee_meniscus_is_a_tibial_layer_of_straight_columns_that_carries_most_of_the_ef_load(
        knee_menisci_joint_file):
    from articular.fe.solid3d.joint import joint_ef, joint_model
    from articular.pipelines.fe_joint import _ef_layer_metrics
    from articular.pipelines.fe_joint_file import read_joint

    j = read_joint(knee_menisci_joint_file)
    _, men = j.layer("meniscus")
    # its femoral side, and its wedge height: a knee meniscus, clamped at cartilage's 10 mm where a ray leaves the
    # rim obliquely (the count is in the layer's source)
    assert 1000 < men.surface.n_faces < 5000 and np.all(men.surface.face_normals[:, 2] > np.cos(np.radians(70.0)))
    assert 3.0 < np.median(men.thickness_mm) < 8.0 and np.max(men.thickness_mm) <= 10.0
    assert "clamped to [0.1, 10] mm" in men.source
    assert men.extrusion_direction.tolist() == [0.0, 0.0, -1.0]
    # straight down it is no longer than along the sloped top's normals
    assert np.median(men.column_mm) <= np.median(men.thickness_mm)
    _, info = joint_model(j, j.instants[0])
    # the columns straight down neither fold nor need thinning (along the normals 942 vertices were thinned)
    assert info["thinned_vertices"]["meniscus"] == 0 and info["dropped_faces"]["meniscus"] == 0
    assert info["quality"]["meniscus"]["summary"]["scaled_jacobian"]["min"] > 0.01
    ef = joint_ef(j, j.instants[0])
    layers = _ef_layer_metrics(j, ef["state"], ef["pose"])
    m, c = layers["meniscus"]["force_N"], layers["tibial_cartilage"]["force_N"]
    # the meniscus takes most of the compartment's load: 0.80 measured (in vivo 0.5–0.7 in extension; its base
    # is tied to the tibia here)
    assert 0.6 < m / (m + c) < 0.95


@pytest.mark.slow
@needs_ccx
def test_the_mri_knee_with_its_meniscus_in_calculix_agrees_with_its_ef_on_the_meniscus(knee_menisci_joint_file,
                                                                                          tmp_path):
    case = _solved(knee_menisci_joint_file, tmp_path / "out")     # ≈ 11 min
    assert case["fe"]["reference_force_N"][2] == pytest.approx(-700.0, rel=5e-3)
    fe, comp = case["fe"]["layers"], case["comparison"]["meniscus"]
    share = fe["meniscus"]["force_N"] / (fe["meniscus"]["force_N"] + fe["tibial_cartilage"]["force_N"])
    assert 0.6 < share < 0.9                                        # 0.74 measured
    # on the meniscus FE and EF agree in force, area and mean pressure (7, 5, 2 % measured)
    for q in ("force_N", "contact_area_mm2", "mean_pressure_MPa"):
        assert comp[q]["percent"] < 15.0, q
