"""The mechanics weak form: F-bar algebra, assembled tangent, kernel vs scikit-fem forms.

Each property has a negative control: a deliberately wrong variant that the same check
rejects.
"""

from __future__ import annotations

import functools

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from reference.mechanics.assembly import (
    MechanicsAssembler,
    reference_residual,
    reference_tangent,
)
from reference.mechanics.solver import MechanicsProblem, MechanicsSolver
from reference.fem.spaces import box_mesh, rectangle_mesh
from reference.mechanics import QuadratureFields, TissueModel, WLCCollagen
from reference.mechanics.fbar import ElementTangent, element_stress_and_tangent, projection_operator
from reference.mechanics.kinematics import fbar

from .standins import CavitatingFluid, NeoHookeanGrowth

def _rng(seed=20261213):
    """A generator per test (a module-level one would make draws depend on test order)."""
    return np.random.default_rng(seed)

FIELDS = QuadratureFields(rho0_c=1.2, rho0_c_ini=1.0, rho0_f=1.1, rho0_f_sat=1.0, axes=None)


def _fd_tangent_error(F, w, model, fields, Pm, tangent_fn=element_stress_and_tangent, h=1e-6):
    """max |dS/dF (analytic) - central difference| / max |dS/dF|."""
    S, T = tangent_fn(F, w, model, fields, Pm=Pm)
    K = T.dense()
    e, q = F.shape[:2]
    err = 0.0
    for p in range(q):
        for i in range(3):
            for j in range(3):
                Fp, Fm = F.copy(), F.copy()
                Fp[:, p, i, j] += h
                Fm[:, p, i, j] -= h
                dS = (element_stress_and_tangent(Fp, w, model, fields, Pm=Pm, tangent=False)[0]
                      - element_stress_and_tangent(Fm, w, model, fields, Pm=Pm,
                                                   tangent=False)[0]) / (2 * h)
                err = max(err, float(np.abs(dS.reshape(e, q, 9) - K[:, :, :, p, 3 * i + j]).max()))
    return err / float(np.abs(K).max())


def _element_data(q=5, modes=3, seed=1):
    rng = _rng(seed)
    F = np.eye(3) + 0.15 * rng.standard_normal((2, q, 3, 3))
    w = rng.uniform(0.5, 1.5, (2, q))
    phi = np.concatenate([np.ones((2, q, 1)), rng.standard_normal((2, q, modes - 1))], axis=-1)
    return F, w, projection_operator(phi, w)


@pytest.mark.parametrize("fluid", ["none", "upper", "lower"])
@pytest.mark.parametrize("projected", [True, False])
def test_element_tangent_matches_finite_differences(fluid, projected):
    F, w, Pm = _element_data()
    model = TissueModel(NeoHookeanGrowth(), fluid=fluid, fluid_law=CavitatingFluid(), kappa_f=3.0,
                        cavitation=False)
    # central differences with h = 1e-6 on O(1) entries: truncation ~1e-12, rounding ~1e-10
    assert _fd_tangent_error(F, w, model, FIELDS, Pm if projected else None) < 1e-7


def test_element_tangent_negative_control_dropped_coupling():
    """Dropping one quadrature-point coupling of the F-bar tangent is caught."""
    F, w, Pm = _element_data()
    model = TissueModel(NeoHookeanGrowth(), fluid="none")

    def wrong(*a, **k):
        S, T = element_stress_and_tangent(*a, **k)
        return S, ElementTangent(T.diag, T.lowrank[:2])
    assert _fd_tangent_error(F, w, model, FIELDS, Pm, tangent_fn=wrong) > 1e-3


def test_fbar_stress_is_the_gradient_of_the_projected_energy():
    """S_p = d/dF_p sum_q w_q W(Fbar_q): the F-bar residual is variational."""
    F, w, Pm = _element_data()
    law = NeoHookeanGrowth()

    def E(F):
        th = np.einsum("epq,eq->ep", Pm, np.linalg.det(F))
        return np.sum(w * law.energy(fbar(F, th), rho0_c=1.2, rho0_c_ini=1.0, axes=None))
    S, _ = element_stress_and_tangent(F, w, TissueModel(law, fluid="none"), FIELDS, Pm=Pm,
                                      tangent=False)
    h, err = 1e-6, 0.0
    for p in range(F.shape[1]):
        for i in range(3):
            for j in range(3):
                Fp, Fm = F.copy(), F.copy()
                Fp[:, p, i, j] += h
                Fm[:, p, i, j] -= h
                err = max(err, abs((E(Fp) - E(Fm)) / (2 * h) - S[:, p, i, j].sum()))
    assert err < 1e-7 * np.abs(S).max()   # central-difference accuracy (as above)


def test_projection_reproduces_its_space_and_is_idempotent():
    F, w, Pm = _element_data(q=8, modes=4)
    assert np.allclose(Pm @ Pm, Pm, atol=1e-13)
    ones = np.ones(w.shape)
    assert np.allclose(np.einsum("epq,eq->ep", Pm, ones), 1.0, atol=1e-13)


# ----------------------------------------------------------------------- assembled

def _solver(geometry, order, formulation, fluid="upper", model=None, n=2):
    mesh = box_mesh(n) if geometry == "3d" else rectangle_mesh(n, n, x0=0.5)
    model = model or TissueModel(WLCCollagen(), fluid=fluid, kappa_f=2e4)
    fields = dict(rho0_c=lambda x: 500 * (1 + 0.1 * x[0]), rho0_c_ini=500.0,
                  rho0_f=lambda x: 500 * (1 + 0.02 * np.cos(3 * x[1])), rho0_f_sat=500.0)
    return MechanicsSolver(MechanicsProblem(mesh=mesh, geometry=geometry, order=order,
                                            model=model, fields=fields,
                                            formulation=formulation))


def _assembled_fd_error(solver, u, h=1e-7):
    K = solver.stiffness(u).toarray()
    Kfd = np.zeros_like(K)
    for j in range(solver.n_dofs):
        e = np.zeros(solver.n_dofs)
        e[j] = h
        Kfd[:, j] = (solver.internal_force(u + e) - solver.internal_force(u - e)) / (2 * h)
    return float(np.abs(K - Kfd).max() / np.abs(K).max())


CASES = [(g, k, f, fl) for g in ("3d", "axisymmetric") for k in (1, 2)
         for f in ("plain", "fbar") for fl in ("upper", "lower")]


@pytest.mark.parametrize("geometry,order,formulation,fluid", CASES)
def test_assembled_tangent_matches_finite_differences(geometry, order, formulation, fluid):
    """WLC collagen with growth + paper fluid: K = dR/du at a random admissible state."""
    s = _solver(geometry, order, formulation, fluid, n=1 if (geometry, order) == ("3d", 2) else 2)
    u = 0.01 * _rng(2).standard_normal(s.n_dofs)
    # h = 1e-7 on u ~ 1e-2: truncation ~1e-14 relative, rounding ~1e-9 relative
    assert _assembled_fd_error(s, u) < 1e-6


@settings(max_examples=10, deadline=None)
@given(case=st.sampled_from(CASES), amplitude=st.floats(1e-3, 0.08),
       seed=st.integers(0, 2**32 - 1))
def test_tangent_is_the_directional_derivative_of_the_residual(case, amplitude, seed):
    """K(u) v = (R(u + h v) - R(u - h v)) / 2h for random states u (up to 8 % of the mesh
    size per dof) and directions v, every case of the element, formulation and fluid bound.
    h = 1e-7 |u|-relative: truncation ~1e-14, rounding ~1e-9 of |K v|; 1e-6 allows both, a
    wrong term is >= 1e-2 (the control below)."""
    geometry, order, formulation, fluid = case
    s = _kernel_solver(geometry, order, formulation, fluid)
    rng = np.random.default_rng(seed)
    u, v = amplitude * rng.standard_normal(s.n_dofs), rng.standard_normal(s.n_dofs)
    try:
        err = _directional_error(s, u, v)
    except ValueError as exc:                 # a random state may lock or invert an element
        assume(not any(w in str(exc) for w in ("locking", "inverted", "det F")))
        raise
    assert err < 1e-6


def _directional_error(s, u, v):
    """max |K(u) v - central difference of R along v| / max |K(u) v|."""
    h = 1e-7 / np.abs(v).max()
    Kv = s.stiffness(u) @ v
    fd = (s.internal_force(u + h * v) - s.internal_force(u - h * v)) / (2 * h)
    return float(np.abs(Kv - fd).max() / np.abs(Kv).max())


@functools.lru_cache(maxsize=len(CASES))
def _kernel_solver(geometry, order, formulation, fluid):
    return _solver(geometry, order, formulation, fluid,
                   n=1 if (geometry, order) == ("3d", 2) else 2)


def test_assembled_tangent_negative_control_flipped_hoop_in_B_only():
    """A hoop term with the wrong sign in dF/du (but not in F) breaks the FD check."""
    s = _solver("axisymmetric", 1, "fbar")

    class WrongB(MechanicsAssembler):
        def B(self, sl=slice(None)):
            self.hoop_sign = -1.0
            try:
                return MechanicsAssembler.B(self, sl)
            finally:
                self.hoop_sign = 1.0
    s.asm.__class__ = WrongB
    u = 0.01 * _rng(3).standard_normal(s.n_dofs)
    assert _assembled_fd_error(s, u) > 1e-2
    v = _rng(99).standard_normal(s.n_dofs)
    assert _directional_error(s, u, v) > 1e-2      # the directional check sees it too


def _fields_at(x):
    return QuadratureFields(rho0_c=500 * (1 + 0.1 * x[0]), rho0_c_ini=500.0,
                            rho0_f=500 * (1 + 0.02 * np.cos(3 * x[1])), rho0_f_sat=500.0,
                            axes=None)


@pytest.mark.parametrize("geometry", ["3d", "axisymmetric"])
@pytest.mark.parametrize("order,fbar_", [(1, False), (2, False), (1, True)])
def test_kernel_equals_scikit_fem_forms(geometry, order, fbar_):
    """The batched kernel and the readable LinearForm/BilinearForm agree to rounding."""
    model = TissueModel(NeoHookeanGrowth(), fluid="upper", fluid_law=CavitatingFluid(),
                        kappa_f=3.0)
    mesh = box_mesh(2) if geometry == "3d" else rectangle_mesh(3, 2, x0=0.5)
    s = MechanicsSolver(MechanicsProblem(
        mesh=mesh, geometry=geometry, order=order, model=model,
        fields=dict(rho0_c=lambda x: 500 * (1 + 0.1 * x[0]), rho0_c_ini=500.0,
                    rho0_f=lambda x: 500 * (1 + 0.02 * np.cos(3 * x[1])), rho0_f_sat=500.0),
        axes="cartesian" if geometry == "3d" else "cylindrical",
        formulation="fbar" if fbar_ else "plain"))
    axes = s.fields().axes

    def fields_at(x):
        f = _fields_at(x)
        return QuadratureFields(f.rho0_c, f.rho0_c_ini, f.rho0_f, f.rho0_f_sat, axes)
    u = 0.02 * _rng(4).standard_normal(s.n_dofs)
    R_ref = reference_residual(mesh, geometry, order, model, fields_at, u, fbar=fbar_)
    R = s.internal_force(u)
    assert np.abs(R - R_ref).max() < 1e-12 * np.abs(R_ref).max()
    if not fbar_:
        K_ref = reference_tangent(mesh, geometry, order, model, fields_at, u)
        K = s.stiffness(u)
        assert abs(K - K_ref).max() < 1e-12 * abs(K_ref).max()
