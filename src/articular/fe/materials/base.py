"""The constitutive-law contract shared by every material of the finite-element tier.

Every law is a function of the right Cauchy–Green tensor ``C = FᵀF`` only, so it is
objective by construction. A law implements three private methods on ``C`` (energy, second
Piola–Kirchhoff stress, stress and material tangent); :class:`Material` turns them into the
public API on the deformation gradient ``F`` and adds the first Piola–Kirchhoff and Cauchy
stresses and the two-point tangent that a total-Lagrangian solver assembles.

Conventions
-----------
Units: MPa for stresses, moduli and energy densities (MPa = mJ/mm³), 1/MPa for the
compressibility constants ``D_i``. All methods are vectorised over the leading axes:
``F`` has shape ``(..., 3, 3)``. In the axisymmetric solver tensor index 0 is radial ``r``,
1 axial ``z`` (the contact direction) and 2 hoop ``θ``; only the orthotropic laws care.

``CC = ∂S/∂E = 2 ∂S/∂C`` (``E = ½(C − I)``) with minor and major symmetry;
``A_iJkL = ∂P_iJ/∂F_kL = δ_ik S_JL + F_iM CC_MJNL F_kN``.
"""

from __future__ import annotations

import abc
from typing import Any

import numpy as np

from articular.errors import InputError

__all__ = ["AXISYMMETRIC_COMPONENTS", "AXI_FLAT", "AXI_I", "AXI_J", "Material", "axisymmetric_block"]

#: Identity and the fourth-order tensors built from it (shape (3, 3) and (3, 3, 3, 3)).
EYE = np.eye(3)
#: ``I ⊗ I``: ``δ_ij δ_kl``.
EYE_X_EYE = np.einsum("ij,kl->ijkl", EYE, EYE)
#: Symmetric fourth-order identity ``½(δ_ik δ_jl + δ_il δ_jk)``.
EYE_SYM = 0.5 * (np.einsum("ik,jl->ijkl", EYE, EYE) + np.einsum("il,jk->ijkl", EYE, EYE))

#: ``(i, J)`` of the five deformation-gradient components of torsion-free axisymmetry in
#: ``(r, z, θ)`` order: F_rr, F_rz, F_zr, F_zz, F_θθ (the other four are zero).
AXISYMMETRIC_COMPONENTS = ((0, 0), (0, 1), (1, 0), (1, 1), (2, 2))
#: Row index i, column index J and row-major flat position 3i + J of each of those components.
AXI_I = np.array([c[0] for c in AXISYMMETRIC_COMPONENTS])
AXI_J = np.array([c[1] for c in AXISYMMETRIC_COMPONENTS])
AXI_FLAT = 3 * AXI_I + AXI_J
#: The four entries of F that vanish in torsion-free axisymmetry (r–θ and z–θ couplings).
_OFF_BLOCK_ROWS, _OFF_BLOCK_COLS = np.array([0, 1, 2, 2]), np.array([2, 2, 0, 1])
_SAME_I = (AXI_I[:, None] == AXI_I[None, :]).astype(float)
_SAME_J = (AXI_J[:, None] == AXI_J[None, :]).astype(float)


def axisymmetric_block(T: np.ndarray) -> np.ndarray:
    """The (..., 5, 5) block of a (..., 3, 3, 3, 3) tensor on ``AXISYMMETRIC_COMPONENTS``."""
    return T.reshape(T.shape[:-4] + (9, 9))[..., AXI_FLAT[:, None], AXI_FLAT[None, :]]


#: CalculiX reads every number of a data line with the Fortran format ``f20.0``: at most 20
#: characters per field.
_CALCULIX_FIELD_CHARS = 20


def outer(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """``(A ⊗ B)_ijkl = A_ij B_kl`` over leading axes."""
    return np.einsum("...ij,...kl->...ijkl", A, B)


def odot(A: np.ndarray) -> np.ndarray:
    """``(A ⊙ A)_ijkl = ½(A_ik A_jl + A_il A_jk)`` over leading axes (A symmetric)."""
    return 0.5 * (np.einsum("...ik,...jl->...ijkl", A, A) + np.einsum("...il,...jk->...ijkl", A, A))


def calculix_number(value: float) -> str:
    """Shortest text that reads back as ``value`` and fits a CalculiX field (≤ 20 characters).

    ``repr`` round-trips exactly; a longer repr (e.g. ``-0.0014716703458425313``) is cut to
    the most significant digits that fit, which changes the value by < 1e-15 relative.
    """
    v = float(value)
    text = repr(v)
    if len(text) <= _CALCULIX_FIELD_CHARS:
        return text
    for digits in range(16, 5, -1):
        text = format(v, f".{digits}g")
        if len(text) <= _CALCULIX_FIELD_CHARS:
            return text
    raise AssertionError(f"cannot format {v!r} in {_CALCULIX_FIELD_CHARS} characters")  # pragma: no cover


def calculix_lines(values: list[float], per_line: int = 8) -> list[str]:
    """Data lines of at most ``per_line`` comma-separated numbers (CalculiX: 8 per line)."""
    text = [calculix_number(v) for v in values]
    return [", ".join(text[i : i + per_line]) for i in range(0, len(text), per_line)]


def raise_problems(law: str, problems: list[str]) -> None:
    """Raise one :class:`InputError` listing every problem (one line each), if any."""
    if problems:
        raise InputError("\n".join(f"{law}: {p}" for p in problems))


def check_stretch_range(law: str, stretches: Any) -> tuple[float, float]:
    """Validate the ``(lo, hi)`` stretch interval of a stability check."""
    try:
        lo, hi = (float(s) for s in stretches)
    except (TypeError, ValueError):
        raise InputError(
            f"{law}: check_stability stretches must be two numbers (lo, hi), got {stretches!r}"
        ) from None
    if not (np.isfinite(lo) and np.isfinite(hi) and 0.0 < lo < hi):
        raise InputError(
            f"{law}: check_stability stretches (lo, hi) = ({lo:g}, {hi:g}) must satisfy 0 < lo < hi"
        )
    return lo, hi


class Material(abc.ABC):
    """A hyperelastic constitutive law for the total-Lagrangian solver (see module docstring).

    Subclasses set :attr:`name` and implement ``_energy_C``, ``_pk2_C``, ``_pk2_tangent_C``,
    :meth:`constants`, the two initial moduli, :meth:`calculix_material` and
    :meth:`check_stability`.
    """

    #: Short identifier of the law (``"yeoh"``, ``"ogden"``, ...).
    name: str = "material"

    @property
    def label(self) -> str:
        """The law's class name, used to start error messages (``"Ogden"``, ``"Yeoh"``)."""
        return type(self).__name__

    # ----------------------------------------------------------------- law interface
    @abc.abstractmethod
    def _energy_C(self, C: np.ndarray) -> np.ndarray:
        """Strain-energy density W (...) in MPa from C (..., 3, 3)."""

    @abc.abstractmethod
    def _pk2_C(self, C: np.ndarray) -> np.ndarray:
        """S (..., 3, 3) in MPa from C."""

    @abc.abstractmethod
    def _pk2_tangent_C(self, C: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(S, CC = 2 ∂S/∂C) from C."""

    def _pk2_tangent5_C(self, C: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(S, CC₅)``: S (..., 3, 3) and ``CC`` on the axisymmetric components (..., 5, 5).

        This default restricts the full ``CC``; a law may compute the 25 entries directly.
        """
        S, CC = self._pk2_tangent_C(C)
        return S, axisymmetric_block(CC)

    @abc.abstractmethod
    def constants(self) -> dict[str, float]:
        """The constants that define the law, by their TOML key (MPa, 1/MPa or dimensionless)."""

    @property
    @abc.abstractmethod
    def initial_shear_modulus_MPa(self) -> float:
        """Shear modulus of the law linearised at F = I (MPa)."""

    @property
    @abc.abstractmethod
    def initial_bulk_modulus_MPa(self) -> float:
        """Bulk modulus of the law linearised at F = I (MPa)."""

    @property
    def initial_confined_modulus_MPa(self) -> float:
        """K + 4G/3 of the law linearised at F = I (MPa): the stiffness of a laterally confined layer
        (for a linear law the aggregate modulus (1 − ν)E/((1 + ν)(1 − 2ν)))."""
        return float(self.initial_bulk_modulus_MPa + 4.0 * self.initial_shear_modulus_MPa / 3.0)

    @abc.abstractmethod
    def calculix_material(self) -> list[str]:
        """CalculiX input lines (keyword line, then data lines) defining exactly this law."""

    @abc.abstractmethod
    def check_stability(self, stretches: tuple[float, float] = (0.5, 2.0)) -> None:
        """Raise :class:`InputError` if the law is not stable over the stretch range."""

    # ----------------------------------------------------------------- public API
    def energy(self, F: Any) -> np.ndarray:
        """Strain-energy density ``W`` (...) in MPa (= mJ/mm³) for ``F`` (..., 3, 3)."""
        return self._energy_C(self._right_cauchy_green(F)[1])

    def pk2(self, F: Any) -> np.ndarray:
        """Second Piola–Kirchhoff stress ``S`` (..., 3, 3) in MPa."""
        return self._pk2_C(self._right_cauchy_green(F)[1])

    def pk2_tangent(self, F: Any) -> tuple[np.ndarray, np.ndarray]:
        """``(S, CC)``: S (..., 3, 3) and ``CC = ∂S/∂E`` (..., 3, 3, 3, 3), both MPa."""
        return self._pk2_tangent_C(self._right_cauchy_green(F)[1])

    def pk1(self, F: Any) -> np.ndarray:
        """First Piola–Kirchhoff stress ``P = F S`` (..., 3, 3) in MPa."""
        F, C = self._right_cauchy_green(F)
        return F @ self._pk2_C(C)

    def pk1_tangent(self, F: Any) -> tuple[np.ndarray, np.ndarray]:
        """``(P, A)`` with ``A_iJkL = ∂P_iJ/∂F_kL = δ_ik S_JL + F_iM CC_MJNL F_kN`` (MPa)."""
        F, C = self._right_cauchy_green(F)
        S, CC = self._pk2_tangent_C(C)
        shape = F.shape[:-2]
        Ff = F.reshape(-1, 3, 3)
        n = Ff.shape[0]
        # F_iM CC_MJNL F_kN as two batched matrix products (no einsum path search per call).
        T = (Ff @ CC.reshape(n, 3, 27)).reshape(n, 3, 3, 3, 3)  # iJNL
        T = T.transpose(0, 1, 2, 4, 3).reshape(n, 27, 3) @ np.swapaxes(Ff, 1, 2)  # (iJL) k
        A = T.reshape(n, 3, 3, 3, 3).transpose(0, 1, 2, 4, 3).reshape(shape + (3, 3, 3, 3))
        A = A + EYE[:, None, :, None] * S[..., None, :, None, :]  # δ_ik S_JL
        return F @ S, A

    def pk1_tangent_axisymmetric(self, F: Any) -> tuple[np.ndarray, np.ndarray]:
        """``P`` and ``∂P/∂F`` on the five components of an axisymmetric ``F`` (MPa).

        ``F`` (..., 3, 3) must have the torsion-free axisymmetric structure of
        :mod:`articular.fe.elements` (an ``(r, z)`` block and ``F_θθ``; the other four
        entries zero). Returns ``p (..., 5)``, ``p_a = P_{i_a J_a}``, and ``A (..., 5, 5)``,
        ``A_ab = ∂P_{i_a J_a}/∂F_{i_b J_b}``, for the components ``AXISYMMETRIC_COMPONENTS``
        — the block of :meth:`pk1_tangent`, computed without its 81 entries: with the 5
        components as a basis, ``F_iM CC_MJNL F_kN`` is ``Φ CC₅ Φᵀ`` with
        ``Φ_{(iJ),(MJ')} = F_iM δ_JJ'`` (nonzero only inside the block structure).
        """
        F, C = self._right_cauchy_green(F)
        off = F[..., _OFF_BLOCK_ROWS, _OFF_BLOCK_COLS]
        if np.any(off != 0.0):
            raise InputError(
                f"{self.label}: pk1_tangent_axisymmetric needs torsion-free axisymmetric F "
                f"(F_rθ = F_zθ = F_θr = F_θz = 0); largest such entry {float(np.abs(off).max()):.3g} — "
                "use pk1_tangent for a general F"
            )
        S, CC5 = self._pk2_tangent5_C(C)
        Phi = F[..., AXI_I[:, None], AXI_I[None, :]] * _SAME_J  # Φ_ab = F_{i_a i_b} δ_{J_a J_b}
        A = Phi @ CC5 @ np.swapaxes(Phi, -1, -2)
        A += _SAME_I * S[..., AXI_J[:, None], AXI_J[None, :]]
        P = F @ S
        return P[..., AXI_I, AXI_J], A

    def cauchy(self, F: Any) -> np.ndarray:
        """Cauchy stress ``σ = F S Fᵀ / J`` (..., 3, 3) in MPa."""
        F, C = self._right_cauchy_green(F)
        S = self._pk2_C(C)
        J = np.linalg.det(F)
        return F @ S @ np.swapaxes(F, -1, -2) / J[..., None, None]

    # ----------------------------------------------------------------- helpers
    def _right_cauchy_green(self, F: Any) -> tuple[np.ndarray, np.ndarray]:
        """Validate ``F`` (shape (..., 3, 3), finite, det F > 0) and return ``(F, C)``."""
        try:
            F = np.asarray(F, dtype=float)
        except (TypeError, ValueError) as exc:
            raise InputError(f"{self.label}: deformation gradient F must be numeric ({exc})") from None
        if F.ndim < 2 or F.shape[-2:] != (3, 3):
            raise InputError(
                f"{self.label}: deformation gradient F must have shape (..., 3, 3), got {F.shape}"
            )
        if not np.all(np.isfinite(F)):
            bad = int(np.count_nonzero(~np.all(np.isfinite(F), axis=(-2, -1))))
            raise InputError(f"{self.label}: F is NaN or infinite at {bad} point(s); every entry must be finite")
        J = np.linalg.det(F)
        if np.any(J <= 0.0):
            bad = int(np.count_nonzero(J <= 0.0))
            raise InputError(
                f"{self.label}: det F = J ≤ 0 at {bad} of {J.size} point(s) (minimum J = {J.min():.3g}); "
                "the deformation is inverted or degenerate there — check the mesh or reduce the load step"
            )
        C = np.einsum("...ki,...kj->...ij", F, F)
        return F, C

    def _constants_text(self) -> str:
        return ", ".join(f"{k}={v:g}" for k, v in self.constants().items())

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self._constants_text()})"
