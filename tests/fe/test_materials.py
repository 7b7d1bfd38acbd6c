"""Constitutive laws of the FE tier: closed forms, tangents, objectivity, validation, CalculiX lines."""

import warnings

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.optimize import brentq
from scipy.spatial.transform import Rotation

from articular.errors import InputError
from articular.fe.materials import (
    DefaultBulkModulusWarning,
    LinearElastic,
    Material,
    MooneyRivlin,
    NeoHookean,
    Ogden,
    OrthotropicElastic,
    TransverselyIsotropicElastic,
    Yeoh,
    material_from_dict,
)

FINGER_MU = (-4527.0, 2228.0, 2300.0)
FINGER_ALPHA = (-4.98, 5.43, 4.55)

LAWS = {
    "linear": lambda: LinearElastic(10.0, 0.45),
    "orthotropic": lambda: OrthotropicElastic(12.0, 5.0, 4.0, 0.3, 0.2, 0.25, 3.0, 2.0, 1.5),
    "trans_iso": lambda: TransverselyIsotropicElastic(20.0, 5.0, 0.3, 0.35, 2.5),
    "neo_hookean": lambda: NeoHookean.from_G_K(13.6, 1359.0),
    "mooney_rivlin": lambda: MooneyRivlin(3.0, 1.0, K=80.0),
    "yeoh": lambda: Yeoh(1.4, 3.65, 0.2, D1=0.05, D2=0.01, D3=0.002),
    "ogden_finger": lambda: Ogden(FINGER_MU, FINGER_ALPHA, K=100.0),
    "ogden_2": lambda: Ogden([1.2, 0.3], [3.0, -2.5], [0.02, 0.004]),
    "ogden_3": lambda: Ogden([1.0, 0.05, 0.1], [1.3, 5.0, -2.0], K=300.0),
}
HYPER_LAWS = ["neo_hookean", "mooney_rivlin", "yeoh", "ogden_2", "ogden_3"]

RNG = np.random.default_rng(20240611)


def _random_F(scale: float, rng=RNG) -> np.ndarray:
    while True:
        F = np.eye(3) + scale * rng.standard_normal((3, 3)) / 3.0
        if np.linalg.det(F) > 0.3:
            return F


F_CASES = {
    "identity": np.eye(3),
    "near_identity": np.eye(3) + 1e-3 * RNG.standard_normal((3, 3)),
    "finite": _random_F(0.3),
    "finite_b": _random_F(0.3),
    "equibiaxial": np.diag([1.2, 0.72, 1.2]),
    "near_equibiaxial": Rotation.from_rotvec([0.3, -0.2, 0.5]).as_matrix() @ np.diag([1.2, 0.72, 1.2 + 1e-9]),
    "uniaxial": np.diag([0.93, 1.15, 0.93]),
}


def _sym_sqrt(C: np.ndarray) -> np.ndarray:
    c, V = np.linalg.eigh(C)
    return (V * np.sqrt(c)) @ V.T


def _rel(a, b) -> float:
    return float(np.max(np.abs(a - b)) / max(np.max(np.abs(b)), 1e-300))


# ============================================================ closed-form responses
def _iso_stretches(lam):
    lam = np.asarray(lam, float)
    J = np.prod(lam)
    return J, J ** (-1.0 / 3.0) * lam


def _tau_bar(law, lb):
    """Isochoric principal Kirchhoff stresses λ̄_a ∂Ψ/∂λ̄_a (up to a common pressure)."""
    if isinstance(law, Ogden):
        return sum(2 * m / a * lb**a for m, a in zip(law.mu, law.alpha))
    if isinstance(law, Yeoh):
        x = np.sum(lb**2) - 3.0
        psi1 = law.C10 + 2 * law.C20 * x + 3 * law.C30 * x**2
        return 2 * psi1 * lb**2
    if isinstance(law, MooneyRivlin):
        return 2 * law.C10 * lb**2 - 2 * law.C01 * lb**-2.0
    if isinstance(law, NeoHookean):
        return 2 * law.C10 * lb**2
    raise AssertionError(law)


def _free_lateral(law, lam, mode):
    """Homogeneous state with the free stretch solved so its Cauchy stress vanishes."""

    def stretches(t):
        return np.array([t, lam, t]) if mode == "uniaxial" else np.array([lam, lam, t])

    free = 0 if mode == "uniaxial" else 2

    def lateral(t):
        return law.cauchy(np.diag(stretches(t)))[free, free]

    t0 = lam**-0.5 if mode == "uniaxial" else lam**-2.0
    t = brentq(lateral, 0.7 * t0, 1.4 * t0, xtol=1e-15, rtol=4 * np.finfo(float).eps, maxiter=200)
    return stretches(t), free


@pytest.mark.parametrize("name", HYPER_LAWS)
@pytest.mark.parametrize("mode", ["uniaxial", "equibiaxial"])
@pytest.mark.parametrize("lam", [0.7, 1.05, 1.4])
def test_homogeneous_closed_form(name, mode, lam):
    law = LAWS[name]()
    stretch, free = _free_lateral(law, lam, mode)
    sigma = law.cauchy(np.diag(stretch))
    axial = 1
    J, lb = _iso_stretches(stretch)
    tau = _tau_bar(law, lb)
    expected = (tau[axial] - tau[free]) / J
    assert sigma[axial, axial] - sigma[free, free] == pytest.approx(expected, rel=1e-8)
    assert abs(sigma[free, free]) <= 1e-9 * abs(sigma[axial, axial])
    assert sigma[axial, axial] == pytest.approx(expected, rel=1e-8)
    np.testing.assert_allclose(sigma - np.diag(np.diag(sigma)), 0.0, atol=1e-12 * abs(expected))


@pytest.mark.parametrize("stretch", [(1.02, 0.97, 1.01), (0.9, 1.1, 1.0), (1.3, 0.8, 0.95)])
def test_finger_ogden_principal_stress_differences(stretch):
    # the finger set is not stable enough for a free-lateral root solve: check σ_a − σ_b directly
    law = LAWS["ogden_finger"]()
    sigma = law.cauchy(np.diag(stretch))
    J, lb = _iso_stretches(stretch)
    tau = _tau_bar(law, lb)
    for a, b in ((0, 1), (1, 2), (0, 2)):
        assert sigma[a, a] - sigma[b, b] == pytest.approx((tau[a] - tau[b]) / J, rel=1e-8)


def test_incompressible_limit_uniaxial_neo_hookean():
    # K/G = 1e5: σ → 2 C10 (λ² − 1/λ) of the incompressible law
    law = NeoHookean(1.0, K=2e5)
    for lam in (0.8, 1.3):
        stretch, _ = _free_lateral(law, lam, "uniaxial")
        assert law.cauchy(np.diag(stretch))[1, 1] == pytest.approx(2.0 * (lam**2 - 1 / lam), rel=2e-5)


def _simple_shear_sigma12(law, g):
    if isinstance(law, Ogden):
        lam = g / 2 + np.sqrt(1 + g**2 / 4)
        d = sum(2 * m / a * (lam**a - lam**-a) for m, a in zip(law.mu, law.alpha))
        return d / (lam + 1 / lam)
    if isinstance(law, Yeoh):
        return 2 * g * (law.C10 + 2 * law.C20 * g**2 + 3 * law.C30 * g**4)
    if isinstance(law, MooneyRivlin):
        return 2 * (law.C10 + law.C01) * g
    return 2 * law.C10 * g


@pytest.mark.parametrize("name", HYPER_LAWS + ["ogden_finger"])
@pytest.mark.parametrize("g", [0.01, 0.3, 1.0])
def test_simple_shear(name, g):
    law = LAWS[name]()
    if name == "ogden_finger":
        g = g / 10
    F = np.array([[1.0, g, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])
    sigma = law.cauchy(F)
    assert sigma[0, 1] == pytest.approx(_simple_shear_sigma12(law, g), rel=1e-8)
    assert sigma[1, 0] == pytest.approx(sigma[0, 1], rel=1e-13)
    if isinstance(law, NeoHookean):
        assert sigma[0, 0] - sigma[1, 1] == pytest.approx(2 * law.C10 * g**2, rel=1e-8)


@pytest.mark.parametrize(
    "other",
    [
        lambda: Ogden([3.0], [2.0], 0.01),  # μ = 2 C10, α = 2
        lambda: MooneyRivlin(1.5, 0.0, 0.01),
        lambda: Yeoh(1.5, 0.0, 0.0, D1=0.01),
    ],
    ids=["ogden_alpha2", "mooney_C01_0", "yeoh_C20_C30_0"],
)
def test_reduces_to_neo_hookean(other):
    neo, law = NeoHookean(1.5, 0.01), other()
    F = np.stack([F_CASES[k] for k in F_CASES])
    np.testing.assert_allclose(law.energy(F), neo.energy(F), rtol=1e-11, atol=1e-13)
    S1, CC1 = law.pk2_tangent(F)
    S0, CC0 = neo.pk2_tangent(F)
    assert _rel(S1, S0) < 1e-11
    assert _rel(CC1, CC0) < 1e-11
    assert law.initial_shear_modulus_MPa == pytest.approx(neo.initial_shear_modulus_MPa)
    assert law.initial_bulk_modulus_MPa == pytest.approx(neo.initial_bulk_modulus_MPa)


def test_linear_uniaxial_stress_svk_exact_and_small_strain():
    E, nu = 10.0, 0.45
    law = LinearElastic(E, nu)
    for Ea in (1e-6, 0.05, -0.1):
        El = -nu * Ea
        F = np.diag(np.sqrt(1 + 2 * np.array([El, Ea, El])))
        S = law.pk2(F)
        np.testing.assert_allclose(S, np.diag([0.0, E * Ea, 0.0]), atol=1e-13 * E)
    eps = 1e-6
    F = np.diag([1 - nu * eps, 1 + eps, 1 - nu * eps])
    assert law.cauchy(F)[1, 1] == pytest.approx(E * eps, rel=1e-5)
    assert law.initial_shear_modulus_MPa == pytest.approx(E / 2.9)
    assert law.initial_bulk_modulus_MPa == pytest.approx(E / (3 * 0.1))


@pytest.mark.parametrize("direction", [1, 2, 3])
def test_orthotropic_uniaxial_each_material_direction(direction):
    E = {1: 12.0, 2: 5.0, 3: 4.0}
    nu = {(1, 2): 0.3, (1, 3): 0.2, (2, 3): 0.25}
    law = OrthotropicElastic(E[1], E[2], E[3], nu[1, 2], nu[1, 3], nu[2, 3], 3.0, 2.0, 1.5)
    index = {1: 1, 2: 0, 3: 2}  # material direction -> tensor index (1 = contact = z)

    def nu_ij(i, j):
        return nu[i, j] if (i, j) in nu else nu[j, i] * E[i] / E[j]

    s = 0.04  # MPa along the direction
    strain = np.zeros(3)
    strain[index[direction]] = s / E[direction]
    for j in (1, 2, 3):
        if j != direction:
            strain[index[j]] = -nu_ij(direction, j) * s / E[direction]
    S = law.pk2(np.diag(np.sqrt(1 + 2 * strain)))
    expected = np.zeros((3, 3))
    expected[index[direction], index[direction]] = s
    np.testing.assert_allclose(S, expected, atol=1e-13)


def test_orthotropic_calculix_constants_reproduce_the_stiffness():
    law = OrthotropicElastic(12.0, 5.0, 4.0, 0.3, 0.2, 0.25, 3.0, 2.0, 1.5)
    lines = law.calculix_material()
    assert lines[0] == "*ELASTIC, TYPE=ENGINEERING CONSTANTS"
    vals = [float(v) for line in lines[1:] for v in line.split(",")]
    assert len(lines[1].split(",")) == 8 and len(vals) == 9
    Ex, Ey, Ez, nxy, nxz, nyz, Gxy, Gxz, Gyz = vals
    # CalculiX convention: nu_ij / E_i = nu_ji / E_j, compliance in global x, y, z
    s = np.array(
        [[1 / Ex, -nxy / Ex, -nxz / Ex], [-nxy / Ex, 1 / Ey, -nyz / Ey], [-nxz / Ex, -nyz / Ey, 1 / Ez]]
    )
    CC = law.stiffness
    np.testing.assert_allclose(CC[[0, 1, 2], [0, 1, 2]][:, [0, 1, 2], [0, 1, 2]], np.linalg.inv(s), rtol=1e-12)
    assert (CC[0, 1, 0, 1], CC[0, 2, 0, 2], CC[1, 2, 1, 2]) == pytest.approx((Gxy, Gxz, Gyz))
    assert (Ex, Ey, Ez) == (5.0, 12.0, 4.0)  # x = r (material 2), y = z (material 1), z = θ (material 3)
    assert nxy == pytest.approx(0.3 * 5.0 / 12.0) and nxz == 0.25 and nyz == 0.2
    assert (Gxy, Gxz, Gyz) == (3.0, 1.5, 2.0)


def test_transversely_isotropic_is_orthotropic_and_isotropic_in_plane():
    law = TransverselyIsotropicElastic(20.0, 5.0, 0.3, 0.35, 2.5)
    assert isinstance(law, OrthotropicElastic)
    c = law.global_engineering_constants()
    assert c["G_xz"] == pytest.approx(5.0 / (2 * 1.35))
    assert c["Ex"] == c["Ez"] == 5.0 and c["Ey"] == 20.0
    Q = Rotation.from_rotvec([0.0, 0.7, 0.0]).as_matrix()  # about the contact axis (index 1)
    CC = law.stiffness
    rotated = np.einsum("ia,jb,kc,ld,abcd->ijkl", Q, Q, Q, Q, CC)
    np.testing.assert_allclose(rotated, CC, atol=1e-12 * np.abs(CC).max())


def test_orthotropic_equivalent_moduli_reduce_to_isotropic():
    E, nu = 10.0, 0.3
    G = E / (2 * (1 + nu))
    ortho = OrthotropicElastic(E, E, E, nu, nu, nu, G, G, G)
    iso = LinearElastic(E, nu)
    assert ortho.initial_bulk_modulus_MPa == pytest.approx(iso.initial_bulk_modulus_MPa, rel=1e-12)
    assert ortho.initial_shear_modulus_MPa == pytest.approx(iso.initial_shear_modulus_MPa, rel=1e-12)
    np.testing.assert_allclose(ortho.stiffness, iso.stiffness, atol=1e-12)


# ============================================================ tangents, energy, symmetry
def _fd_CC(law, F, h=1e-6):
    C = F.T @ F
    out = np.zeros((3, 3, 3, 3))
    for k in range(3):
        for l in range(3):
            dE = np.zeros((3, 3))
            dE[k, l] += h / 2
            dE[l, k] += h / 2
            Sp = law.pk2(_sym_sqrt(C + 2 * dE))
            Sm = law.pk2(_sym_sqrt(C - 2 * dE))
            out[:, :, k, l] = (Sp - Sm) / (2 * h)
    return out


def _fd_A(law, F, h=1e-6):
    out = np.zeros((3, 3, 3, 3))
    for k in range(3):
        for l in range(3):
            dF = np.zeros((3, 3))
            dF[k, l] = h
            out[:, :, k, l] = (law.pk1(F + dF) - law.pk1(F - dF)) / (2 * h)
    return out


@pytest.mark.parametrize("case", list(F_CASES))
@pytest.mark.parametrize("name", list(LAWS))
def test_tangents_match_finite_differences(name, case):
    law, F = LAWS[name](), F_CASES[case]
    S, CC = law.pk2_tangent(F)
    np.testing.assert_allclose(S, law.pk2(F), rtol=1e-13, atol=1e-13 * max(1.0, np.abs(S).max()))
    assert _rel(CC, _fd_CC(law, F)) < 1e-6
    P, A = law.pk1_tangent(F)
    np.testing.assert_allclose(P, F @ S, rtol=1e-13, atol=1e-13 * max(1.0, np.abs(P).max()))
    assert _rel(A, _fd_A(law, F)) < 1e-6


@pytest.mark.parametrize("name", list(LAWS))
def test_axisymmetric_tangent_is_the_block_of_the_full_tangent(name):
    """The solver's 5-component P and ∂P/∂F equal the matching entries of the 81-entry tangent
    (to round-off) for torsion-free axisymmetric F: finite (r, z) shear and stretch plus hoop."""
    law = LAWS[name]()
    rng = np.random.default_rng(11)
    F = np.zeros((40, 3, 3))
    F[:, :2, :2] = np.eye(2) + 0.3 * rng.uniform(-1, 1, (40, 2, 2))
    F[:, 2, 2] = 1 + 0.3 * rng.uniform(-1, 1, 40)
    F = F[np.linalg.det(F) > 0.2]
    P, A = law.pk1_tangent(F)
    p5, A5 = law.pk1_tangent_axisymmetric(F)
    rows, cols = np.array([0, 0, 1, 1, 2]), np.array([0, 1, 0, 1, 2])
    scale = np.abs(A).max()
    np.testing.assert_allclose(p5, P[:, rows, cols], rtol=0, atol=1e-13 * np.abs(P).max())
    np.testing.assert_allclose(A5, A[:, rows[:, None], cols[:, None], rows[None, :], cols[None, :]], rtol=0, atol=1e-12 * scale)
    twisted = F.copy()
    twisted[0, 0, 2] = 0.01  # an r–θ coupling: not the axisymmetric structure
    with pytest.raises(InputError, match="torsion-free"):
        law.pk1_tangent_axisymmetric(twisted)


@pytest.mark.parametrize("case", ["near_identity", "finite", "equibiaxial"])
@pytest.mark.parametrize("name", list(LAWS))
def test_pk1_is_energy_gradient(name, case):
    law, F = LAWS[name](), F_CASES[case]
    h = 1e-6
    dW = np.zeros((3, 3))
    for k in range(3):
        for l in range(3):
            dF = np.zeros((3, 3))
            dF[k, l] = h
            dW[k, l] = (law.energy(F + dF) - law.energy(F - dF)) / (2 * h)
    P = law.pk1(F)
    assert np.max(np.abs(dW - P)) < 1e-6 * max(np.abs(P).max(), law.initial_shear_modulus_MPa)
    assert law.energy(np.eye(3)) == pytest.approx(0.0, abs=1e-12 * law.initial_shear_modulus_MPa)


@pytest.mark.parametrize("name", list(LAWS))
def test_tangent_symmetries(name):
    law = LAWS[name]()
    F = np.stack([F_CASES[k] for k in F_CASES])
    _, CC = law.pk2_tangent(F)
    tol = 1e-11 * np.abs(CC).max()
    np.testing.assert_allclose(CC, np.swapaxes(CC, -4, -3), atol=tol)  # ij
    np.testing.assert_allclose(CC, np.swapaxes(CC, -2, -1), atol=tol)  # kl
    np.testing.assert_allclose(CC, np.moveaxis(CC, (-4, -3), (-2, -1)), atol=tol)  # major
    _, A = law.pk1_tangent(F)
    np.testing.assert_allclose(A, np.moveaxis(A, (-4, -3), (-2, -1)), atol=1e-11 * np.abs(A).max())


@pytest.mark.parametrize("name", list(LAWS))
def test_objectivity(name):
    law = LAWS[name]()
    F = np.stack([F_CASES[k] for k in ("finite", "finite_b", "equibiaxial", "near_identity")])
    Q = Rotation.random(len(F), random_state=7).as_matrix()
    QF = Q @ F
    scale = np.abs(law.pk2(F)).max() + law.initial_shear_modulus_MPa
    np.testing.assert_allclose(law.energy(QF), law.energy(F), rtol=1e-10, atol=1e-12 * scale)
    np.testing.assert_allclose(law.pk2(QF), law.pk2(F), atol=1e-10 * scale)
    sigma = law.cauchy(F)
    np.testing.assert_allclose(law.cauchy(QF), Q @ sigma @ np.swapaxes(Q, -1, -2), atol=1e-10 * scale)


@pytest.mark.parametrize("name", ["linear", "yeoh", "ogden_2"])
def test_vectorised_over_leading_axes(name):
    law = LAWS[name]()
    rng = np.random.default_rng(375)  # its own stream: the same F whatever the test order
    F = np.stack([_random_F(0.3, rng) for _ in range(6)]).reshape(2, 3, 3, 3)
    W = law.energy(F)
    P, A = law.pk1_tangent(F)
    assert W.shape == (2, 3) and P.shape == (2, 3, 3, 3) and A.shape == (2, 3, 3, 3, 3, 3)
    assert law.cauchy(F).shape == (2, 3, 3, 3)
    P01, A01 = law.pk1_tangent(F[0, 1])
    np.testing.assert_allclose(P[0, 1], P01, rtol=1e-14)
    np.testing.assert_allclose(A[0, 1], A01, rtol=1e-14, atol=1e-14 * np.abs(A01).max())


rotations = st.tuples(*[st.floats(-3.0, 3.0)] * 3)
stretch_matrices = st.lists(st.floats(-0.4, 0.4), min_size=9, max_size=9)


@settings(max_examples=50, deadline=None)
@given(perturb=stretch_matrices, rotvec=rotations, which=st.sampled_from(["neo_hookean", "yeoh", "ogden_2"]))
def test_objectivity_property(perturb, rotvec, which):
    F = np.eye(3) + np.array(perturb).reshape(3, 3)
    if np.linalg.det(F) < 0.2:
        F = F.T @ F + 0.2 * np.eye(3)  # any F with det > 0
    law = LAWS[which]()
    Q = Rotation.from_rotvec(rotvec).as_matrix()
    S, CC = law.pk2_tangent(F)
    S2, CC2 = law.pk2_tangent(Q @ F)
    assert _rel(S2, S) < 1e-8 or np.abs(S2 - S).max() < 1e-9
    assert _rel(CC2, CC) < 1e-8


# ============================================================ volumetric term, defaults
def test_bulk_modulus_and_defaults():
    neo = NeoHookean.from_G_K(13.6, 1359.0)
    assert neo.C10 == pytest.approx(6.8) and neo.D[0] == pytest.approx(2 / 1359.0)
    assert neo.initial_bulk_modulus_MPa == pytest.approx(1359.0) and not neo.default_bulk_used
    default = Yeoh(1.4, 3.65)
    assert default.default_bulk_used and default.initial_bulk_modulus_MPa == pytest.approx(100 * 2.8)
    assert Yeoh(1.4, D1=0.1, D2=0.02).D == (0.1, 0.02, 0.0)
    # U(J) = Σ (J − 1)^{2i}/D_i exactly
    law = Yeoh(1.0, D1=0.1, D2=0.02, D3=0.5)
    J = 1.1
    F = np.diag([J ** (1 / 3)] * 3)
    assert law.energy(F) == pytest.approx(0.1**2 / 0.1 + 0.1**4 / 0.02 + 0.1**6 / 0.5, rel=1e-12)


def test_finger_ogden_D0_uses_default_bulk_with_warning():
    with pytest.warns(DefaultBulkModulusWarning, match="D1 = 0.*default bulk modulus"):
        law = Ogden(FINGER_MU, FINGER_ALPHA, D=0.0)
    assert law.default_bulk_used
    assert law.initial_shear_modulus_MPa == pytest.approx(1.0)
    assert law.initial_bulk_modulus_MPa == pytest.approx(100.0)
    with pytest.warns(DefaultBulkModulusWarning):
        from_toml = material_from_dict(
            "ogden", {"mu1": -4527, "alpha1": -4.98, "mu2": 2228, "alpha2": 5.43, "mu3": 2300, "alpha3": 4.55, "D1": 0}
        )
    assert from_toml.initial_bulk_modulus_MPa == pytest.approx(100.0)


# ============================================================ stability
def test_knee_yeoh_ranges_are_stable():
    for C10 in (0.3, 0.6, 1.2, 2.2, 2.8):
        for C20 in (0.0, 1.8, 4.1, 7.3):
            Yeoh(C10, C20).check_stability((0.5, 2.0))


@pytest.mark.parametrize("name", ["neo_hookean", "mooney_rivlin", "yeoh", "ogden_2", "ogden_3"])
def test_standard_sets_are_stable(name):
    LAWS[name]().check_stability()


def test_unstable_yeoh_fails_naming_constants_mode_and_stretch():
    law = Yeoh(1.0, -5.0)
    with pytest.raises(InputError) as err:
        law.check_stability((0.5, 2.0))
    msg = str(err.value)
    assert msg.startswith("Yeoh:") and "C20=-5" in msg and "C10=1" in msg
    assert "uniaxial" in msg and "equibiaxial" in msg and "planar" in msg and "stretch λ =" in msg
    Yeoh(1.0, -5.0).check_stability((0.99, 1.01))  # stable close to the reference state


def test_unstable_mooney_rivlin_and_finger_ogden_are_reported():
    with pytest.raises(InputError, match="MooneyRivlin: not Drucker-stable"):
        MooneyRivlin(-1.0, 2.0).check_stability()
    # Abaqus form: a term with μ_i < 0 is concave in log strain even when μ_i·α_i > 0
    with pytest.raises(InputError, match="Ogden: not Drucker-stable.*mu2=-0.3"):
        Ogden([1.2, -0.3], [3.0, -2.5]).check_stability()
    # The SPEC finger set is Drucker-unstable immediately off λ = 1 (huge cancelling μ_i).
    with pytest.raises(InputError, match="Ogden: not Drucker-stable.*mu1=-4527"):
        LAWS["ogden_finger"]().check_stability()


def test_stability_range_validated():
    with pytest.raises(InputError, match="0 < lo < hi"):
        NeoHookean(1.0).check_stability((2.0, 0.5))
    LinearElastic(10.0, 0.45).check_stability()
    LAWS["orthotropic"]().check_stability()


# ============================================================ invalid input
@pytest.mark.parametrize(
    "build, match",
    [
        (lambda: Ogden([-3.0], [2.0]), r"Ogden: initial shear modulus sum\(mu_i\) = -3 MPa must be > 0"),
        (lambda: Ogden([1.0, -4.0], [2.0, 3.0]), r"sum\(mu_i\) = 1 \+ -4 = -3 MPa"),
        (lambda: Ogden([1.0], [0.0]), "alpha1 = 0.0"),
        (lambda: NeoHookean(1.0, K=0.0), "bulk modulus K = 0 MPa must be > 0"),
        (lambda: NeoHookean(1.0, K=-5.0), "K = -5 MPa"),
        (lambda: Yeoh(1.0, D1=-0.1), "D1 = -0.1 1/MPa must be ≥ 0"),
        (lambda: Yeoh(1.0, D1=0.1, D3=-1.0), "D3 = -1"),
        (lambda: Yeoh(1.0, D1=0.0, D2=0.1), "D1 = 0.*requires every D_i = 0"),
        (lambda: Yeoh(-1.0, 2.0), r"Yeoh: initial shear modulus 2·C10 = -2 MPa must be > 0 \(C10 = -1\)"),
        (lambda: NeoHookean(1.0, 0.1, K=10.0), "either the compressibility constants D_i or the bulk modulus K"),
        (lambda: NeoHookean(1.0, K=1e12), "CalculiX would replace it"),
        (lambda: MooneyRivlin(-2.0, 1.0), r"2·\(C10 \+ C01\) = -2 MPa"),
        (lambda: LinearElastic(-10.0, 0.3), "Young's modulus E = -10 MPa must be > 0"),
        (lambda: LinearElastic(10.0, 0.5), "nu = 0.5 must satisfy -1 < nu < 0.5"),
        (lambda: LinearElastic(10.0, -1.0), "nu = -1"),
        (lambda: OrthotropicElastic(1.0, 4.0, 1.0, 0.6, 0.1, 0.1, 1.0, 1.0, 1.0), r"1 - nu12\*nu21"),
        (lambda: OrthotropicElastic(1, 1, 1, 0.5, 0.5, 0.5, 1, 1, 1), r"2\*nu21\*nu32\*nu13 = 0 must be > 0"),
        (lambda: OrthotropicElastic(1, -1, 1, 0.3, 0.3, 0.3, 1, 1, 1), "E2 = -1 MPa must be > 0"),
        (lambda: TransverselyIsotropicElastic(1, 1, 0.3, 1.2, 1), "nu23 = 1.2"),
    ],
)
def test_invalid_constants(build, match):
    with pytest.raises(InputError, match=match):
        build()


def test_all_problems_in_one_message():
    with pytest.raises(InputError) as err:
        Yeoh(float("nan"), float("inf"), D1=-1.0)
    lines = str(err.value).splitlines()
    assert len(lines) == 3 and all(line.startswith("Yeoh: ") for line in lines)


def test_deformation_gradient_validation():
    law = NeoHookean(1.0)
    with pytest.raises(InputError, match=r"shape \(\.\.\., 3, 3\)"):
        law.pk2(np.eye(2))
    F = np.stack([np.eye(3), np.diag([1.0, 1.0, -1.0]), np.zeros((3, 3))])
    with pytest.raises(InputError, match="J ≤ 0 at 2 of 3 point"):
        law.pk1_tangent(F)
    with pytest.raises(InputError, match="NaN or infinite at 1 point"):
        law.energy(np.full((3, 3), np.nan))


# ============================================================ CalculiX lines
def test_calculix_lines():
    assert LinearElastic(10.0, 0.45).calculix_material() == ["*ELASTIC", "10.0, 0.45"]
    neo = NeoHookean.from_G_K(13.6, 1359.0).calculix_material()
    assert neo[0] == "*HYPERELASTIC, NEO HOOKE"
    c10, d1 = (float(v) for v in neo[1].split(","))
    assert c10 == 6.8 and d1 == pytest.approx(2 / 1359.0, rel=1e-15)
    assert MooneyRivlin(3.0, 1.0, K=80.0).calculix_material() == ["*HYPERELASTIC, MOONEY-RIVLIN", "3.0, 1.0, 0.025"]
    yeoh = Yeoh(1.4, 3.65, K=200.0).calculix_material()
    # CalculiX replaces a zero D_i by its own default, so an absent term is written as 1e30
    assert yeoh == ["*HYPERELASTIC, YEOH", "1.4, 3.65, 0.0, 0.01, 1e+30, 1e+30"]
    og = Ogden([1.0, 0.5, 0.2], [2.0, -2.0, 4.0], [0.01, 0.002, 0.0001]).calculix_material()
    assert og == ["*HYPERELASTIC, OGDEN, N=3", "1.0, 2.0, 0.5, -2.0, 0.2, 4.0, 0.01, 0.002", "0.0001"]
    assert Ogden([1.0], [2.0], K=50.0).calculix_material() == ["*HYPERELASTIC, OGDEN, N=1", "1.0, 2.0, 0.04"]
    for name in LAWS:
        for line in LAWS[name]().calculix_material()[1:]:
            fields = [f.strip() for f in line.split(",")]
            assert len(fields) <= 8 and all(len(f) <= 20 for f in fields)  # CalculiX reads f20.0


# ============================================================ factory
def test_factory_builds_every_law():
    assert isinstance(material_from_dict("linear_elastic", {"E": 10, "nu": 0.45}), LinearElastic)
    neo_gk = material_from_dict("neo_hookean", {"G": 13.6, "K": 1359.0})
    neo_cd = material_from_dict("Neo-Hookean", {"C10": 6.8, "D1": 2 / 1359.0})
    assert neo_gk.constants() == pytest.approx(neo_cd.constants())
    ortho = material_from_dict(
        "orthotropic",
        {"E1": 12, "E2": 5, "E3": 4, "nu12": 0.3, "nu13": 0.2, "nu23": 0.25, "G12": 3, "G13": 2, "G23": 1.5},
    )
    np.testing.assert_allclose(ortho.stiffness, LAWS["orthotropic"]().stiffness)
    ti = material_from_dict("transversely_isotropic", {"E1": 20, "E2": 5, "nu12": 0.3, "nu23": 0.35, "G12": 2.5})
    assert isinstance(ti, OrthotropicElastic)
    mr = material_from_dict("mooney_rivlin", {"C10": 3.0, "C01": 1.0, "K": 80.0})
    assert mr.calculix_material() == MooneyRivlin(3.0, 1.0, K=80.0).calculix_material()
    yeoh = material_from_dict("yeoh", {"C10": 1.4, "C20": 3.65}, stability_stretches=(0.5, 2.0))
    assert yeoh.default_bulk_used and isinstance(yeoh, Material)
    og = material_from_dict("ogden", {"mu1": 1.2, "alpha1": 3.0, "mu2": 0.3, "alpha2": -2.5, "D1": 0.02, "D2": 0.004})
    assert og.calculix_material() == LAWS["ogden_2"]().calculix_material()


@pytest.mark.parametrize("name", list(LAWS))
def test_factory_round_trips_name_and_constants(name):
    law = LAWS[name]()
    again = material_from_dict(law.name, law.constants())
    assert type(again) is type(law)
    assert again.calculix_material() == law.calculix_material()
    F = F_CASES["finite"]
    np.testing.assert_allclose(again.pk2(F), law.pk2(F), rtol=1e-14, atol=1e-14)


@pytest.mark.parametrize(
    "law, constants, match",
    [
        ("yeohh", {"C10": 1.0}, "unknown material law 'yeohh'; valid laws:"),
        ("yeoh", {"C10": 1.0, "C40": 1.0}, "knee.toml \\[materials.femur\\]: unknown key 'C40'"),
        ("yeoh", {"c10": 1.0}, "unknown key 'c10'.*did you mean 'C10'"),
        ("yeoh", {"C20": 1.0}, "missing key 'C10'"),
        ("linear_elastic", {"E": 10.0}, "missing key 'nu'"),
        ("yeoh", {"C10": "1.4"}, "key 'C10' must be a number, got str"),
        ("linear", {"E": True, "nu": 0.3}, "key 'E' must be a number, got bool"),
        ("neo_hookean", {"C10": 1.0, "G": 2.0}, "'C10' and 'G'"),
        ("neo_hookean", {"K": 2.0}, "missing key 'C10' \\(or 'G'"),
        ("ogden", {"mu1": 1.0, "alpha1": 2.0, "mu2": 1.0}, "key 'mu2' needs 'alpha2'"),
        ("ogden", {"mu1": 1.0, "alpha1": 2.0, "D2": 0.1}, "key 'D2'"),
        ("yeoh", {"C10": -1.0}, "knee.toml \\[materials.femur\\]: Yeoh: initial shear modulus"),
        ("yeoh", {"C10": 1.0, "C20": -5.0}, "knee.toml \\[materials.femur\\]: Yeoh: not Drucker-stable"),
    ],
)
def test_factory_errors_name_where_and_key(law, constants, match):
    with pytest.raises(InputError, match=match):
        material_from_dict(law, constants, where="knee.toml [materials.femur]", stability_stretches=(0.5, 2.0))


def test_factory_collects_all_problems():
    with pytest.raises(InputError) as err:
        material_from_dict("mooney_rivlin", {"C10": "x", "C02": 1.0, "K": float("nan")}, where="[m]")
    lines = str(err.value).splitlines()
    assert len(lines) == 4 and all(line.startswith("[m]: ") for line in lines)
    text = str(err.value)
    for key in ("'C10'", "'C02'", "'K'", "'C01'"):
        assert key in text


def test_factory_default_skips_stability_so_published_sets_load():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        law = material_from_dict("yeoh", {"C10": 1.0, "C20": -5.0})
    assert isinstance(law, Yeoh)
