"""Finite-strain biphasic cartilage (neo-Hookean solid): its small-strain limit is the linear solver,
its drained and undrained limits the finite-strain closed forms, its tangent exact.

Closed forms (homogeneous states between smooth platens, neo-Hookean W = μ/2 (I₁ − 3) − μ ln J +
λ/2 (ln J)², axial stretch λ_z):
- undrained (sealed, incompressible mixture J = 1): nominal stress μ(λ_z − λ_z⁻²), and the fluid
  carries p·(current area) with p = μ(1/λ_z − 1);
- drained unconfined: the lateral stretch λ_r from μ(λ_r − 1/λ_r) + λ ln J/λ_r = 0, J = λ_z λ_r²,
  then the nominal stress μ(λ_z − 1/λ_z) + λ ln J/λ_z;
- drained confined: the nominal stress μ(λ_z − 1/λ_z) + λ ln λ_z/λ_z.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from scipy.optimize import brentq
from typer.testing import CliRunner

from articular.cli.main import app
from articular.errors import InputError
from articular.fe.biphasic import BiphasicMaterial, cylinder_mesh, geometric_times, solve_cylinder
from articular.fe.biphasic_finite import _assemble, _geometry

LINEAR = BiphasicMaterial(E_MPa=0.5, nu=0.1, permeability_mm4_per_Ns=1e-3)
NH = BiphasicMaterial(E_MPa=0.5, nu=0.1, permeability_mm4_per_Ns=1e-3, solid="neo_hookean")
LAM, MU = NH.lame_MPa
A = 1.5


@pytest.fixture(scope="module")
def disc():
    return cylinder_mesh(A, 1.0, 8, 2, refine_side=1.25)


def _relax(mesh, material, times, strain, drained=("side",)):
    return solve_cylinder(mesh, material, times, load=lambda s: strain if s > 0 else 0.0, mode="relaxation",
                          confined=False, drained=drained)


def test_small_strain_limit_is_the_linear_solver(disc):
    """At a 1e-4 strain the whole unconfined relaxation (60 steps, three gel times) is the linear
    solver's to 5e-4 of its drained force (measured 1.4e-4: the finite-strain terms are of the order of
    the strain), the fluid's share at first to 1e-3."""
    t = geometric_times(3 * LINEAR.consolidation_time_s(A), 0.01, 60)
    lin, fin = _relax(disc, LINEAR, t, 1e-4), _relax(disc, NH, t, 1e-4)
    assert np.max(np.abs(fin.platen_force_N - lin.platen_force_N)) < 5e-4 * lin.platen_force_N[-1]
    assert fin.fluid_load_support[1] == pytest.approx(lin.fluid_load_support[1], abs=1e-3)
    assert not [w for w in fin.warnings if "Newton" in w]


def test_undrained_limit_is_the_incompressible_neo_hookean(disc):
    """A sealed disc compressed 10 %: the incompressible closed form to 1e-6 (measured 1e-9: a
    homogeneous isochoric state the elements represent exactly), 11.5 % above the linear 3μ·ε; the fluid
    carries p·a·(current area) — 0.369 of the load, not the linear third."""
    fin = _relax(disc, NH, [0.0, 1.0], 0.1, drained=())
    lz = 0.9
    closed = -MU * (lz - lz ** -2) * np.pi * A ** 2
    assert fin.platen_force_N[-1] == pytest.approx(closed, rel=1e-6)
    fluid = MU * (1 / lz - 1) * np.pi * A ** 2 / lz
    assert fin.fluid_load_support[-1] == pytest.approx(fluid / closed, rel=1e-6)
    assert fin.platen_force_N[-1] > 1.1 * 3 * MU * np.pi * A ** 2 * 0.1


def test_drained_unconfined_limit(disc):
    """One huge step: the drained neo-Hookean closed form to 1e-5 (measured 4e-7), 6.6 % above the linear
    Eπa²ε₀."""
    fin = _relax(disc, NH, [0.0, 1e9], 0.1)
    lz = 0.9
    lr = brentq(lambda x: MU * (x - 1 / x) + LAM * np.log(lz * x ** 2) / x, 0.5, 2.0)
    closed = -(MU * (lz - 1 / lz) + LAM * np.log(lz * lr ** 2) / lz) * np.pi * A ** 2
    assert fin.platen_force_N[-1] == pytest.approx(closed, rel=1e-5)
    assert fin.platen_force_N[-1] > 1.05 * NH.E_MPa * np.pi * A ** 2 * 0.1


def test_confined_creep_settles_at_the_finite_strain_equilibrium():
    """0.15 MPa on a 1 mm layer through a porous platen: the settlement at eight gel times is the drained
    closed form's to 1e-5 (measured 7e-9) — 0.244 mm, where the linear theory says σ₀h/H_A = 0.293 mm — and
    it gets there faster (half the settlement at 259 s against 393 s); every step settles."""
    mesh = cylinder_mesh(1.0, 1.0, 1, 12, refine_top=1.2)
    t = geometric_times(8 * NH.consolidation_time_s(1.0), 0.5, 60)
    force = 0.15 * np.pi
    fin = solve_cylinder(mesh, NH, t, load=lambda s: force if s > 0 else 0.0, mode="creep", confined=True,
                         drained=("top",))
    lz = brentq(lambda x: MU * (x - 1 / x) + LAM * np.log(x) / x + 0.15, 0.3, 1.0)
    assert fin.platen_displacement_mm[-1] == pytest.approx(1 - lz, rel=1e-5)
    assert np.all(np.diff(fin.platen_displacement_mm[1:]) >= -1e-12)
    lin = solve_cylinder(mesh, LINEAR, t, load=lambda s: force if s > 0 else 0.0, mode="creep", confined=True,
                         drained=("top",))
    half = [np.interp(0.5 * h.platen_displacement_mm[-1], h.platen_displacement_mm, t) for h in (fin, lin)]
    assert half[0] < 0.8 * half[1]
    assert not fin.warnings


def test_the_complex_step_tangent_is_the_residuals_derivative(disc):
    """The assembled tangent against central differences of the assembled residual at a strained,
    pressurised state (1e-6 of its largest entry: what central differences resolve)."""
    corners = np.unique(disc.elements[:, :4])
    p_index = -np.ones(disc.n_nodes, dtype=np.int64)
    p_index[corners] = np.arange(corners.size)
    g = _geometry(disc, p_index)
    rng = np.random.default_rng(3)
    n_u, n_p = 2 * disc.n_nodes, corners.size
    u = 0.05 * rng.standard_normal(n_u) * 0.1
    u[1::2] -= 0.1 * disc.nodes_mm[:, 1]  # compressed 10 % and rumpled
    p = 0.02 * rng.standard_normal(n_p)
    J_prev = np.ones_like(g.radius)
    R0, K = _assemble(g, NH, u, p, J_prev, 5.0, n_u, n_p)
    x = np.r_[u, p]
    cols = rng.choice(n_u + n_p, 12, replace=False)
    for j in cols:
        h = 1e-6
        xp, xm = x.copy(), x.copy()
        xp[j] += h
        xm[j] -= h
        fd = (_assemble(g, NH, xp[:n_u], xp[n_u:], J_prev, 5.0, n_u, n_p)[0]
              - _assemble(g, NH, xm[:n_u], xm[n_u:], J_prev, 5.0, n_u, n_p)[0]) / (2 * h)
        col = K[:, j].toarray().ravel()
        assert np.max(np.abs(col - fd)) < 1e-6 * max(np.max(np.abs(col)), 1e-12)


def test_neo_hookean_sample_file_and_its_guards(tmp_path):
    """`articular biphasic` with [material] solid = "neo_hookean": the summary names the law, no linear
    closed form is compared; two layers refuse it; a mistyped law names the key."""
    text = """[sample]
radius = 1.5
height = 1.0
configuration = "unconfined"
[material]
E = 0.5
nu = 0.1
permeability = 1.0e-3
solid = "neo_hookean"
[loading]
control = "displacement"
history = "step"
magnitude = 0.1
end = 2000.0
[time]
first_step = 2.0
steps = 20
[mesh]
n_r = 8
n_z = 2
grading = 1.25
"""
    (tmp_path / "s.toml").write_text(text)
    res = CliRunner().invoke(app, ["biphasic", str(tmp_path / "s.toml"), "--json"])
    assert res.exit_code == 0, res.output
    s = json.loads(res.stdout)
    assert s["solid"] == "neo-Hookean, finite strain" and "closed_form" not in s
    (tmp_path / "b.toml").write_text(text.replace('"neo_hookean"', '"neohookean"'))
    res = CliRunner().invoke(app, ["biphasic", str(tmp_path / "b.toml")])
    assert res.exit_code == 2 and "[material] solid" in " ".join(res.output.split())
    sphere = text.replace('configuration = "unconfined"', 'configuration = "sphere"\nsphere_radius = 40.0\n'
                          'femoral_cartilage = 1.0').replace("radius = 1.5", "radius = 10.0").replace(
        'control = "displacement"', 'control = "force"').replace("magnitude = 0.1", "magnitude = 1.0").replace(
        "n_r = 8\n", "")
    (tmp_path / "sp.toml").write_text(sphere)
    res = CliRunner().invoke(app, ["biphasic", str(tmp_path / "sp.toml")])
    assert res.exit_code == 2 and "two biphasic layers are solved in small strain" in " ".join(res.output.split())
    with pytest.raises(InputError, match="solid"):
        BiphasicMaterial(E_MPa=0.5, nu=0.1, permeability_mm4_per_Ns=1e-3, solid="ogden")
