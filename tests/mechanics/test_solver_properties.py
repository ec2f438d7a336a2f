"""Patch test, objectivity, quadratic Newton convergence, 3D vs axisymmetric (with controls)."""

from __future__ import annotations

import functools

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

import reference.mechanics.solver as msolver
from reference.mechanics.assembly import MechanicsAssembler
from reference.mechanics.solver import (
    Dirichlet,
    MechanicsProblem,
    MechanicsSolveError,
    MechanicsSolver,
)
from reference.fem.newton import NewtonError
from reference.fem.spaces import box_mesh, rectangle_mesh
from reference.mechanics import TissueModel, WLCCollagen
from reference.mechanics.fbar import ElementTangent, element_stress_and_tangent
from reference.parameters import TENDON
from reference.tensor import rotation

from ..strategies import rotations

def _distorted(mesh, amount=0.15, seed=7):
    """Move interior vertices randomly by ``amount`` of the element size (a real patch)."""
    p = mesh.p.copy()
    lo, hi = p.min(axis=1, keepdims=True), p.max(axis=1, keepdims=True)
    interior = np.all((p > lo + 1e-12) & (p < hi - 1e-12), axis=0)
    h = float(np.min(hi - lo)) / round(mesh.t.shape[1] ** (1 / p.shape[0]))
    rng = np.random.default_rng(seed)
    p[:, interior] += amount * h * rng.uniform(-1, 1, (p.shape[0], interior.sum()))
    return type(mesh)(p, mesh.t)


def _boundary(mesh):
    lo, hi = mesh.p.min(axis=1), mesh.p.max(axis=1)
    return lambda x: np.any(np.isclose(x, lo[:, None]) | np.isclose(x, hi[:, None]), axis=0)


def _patch_error(geometry, order, formulation, assembler=None, fluid="upper"):
    if geometry == "3d":
        mesh = _distorted(box_mesh(3))
        G = np.array([[0.06, 0.02, -0.01], [0.01, -0.04, 0.02], [0.0, 0.03, 0.05]])
        axes = "cartesian"     # a homogeneous F is an equilibrium only with constant axes
    else:
        mesh = _distorted(rectangle_mesh(3, 3, x0=0.5))
        G = np.array([[0.05, 0.0], [0.0, -0.03]])   # u_r = 0.05 R, u_z = -0.03 Z
        axes = "cylindrical"   # constant in (e_r, e_z, e_theta); a = b: P_rr = P_thth
    bnd = _boundary(mesh)
    d = G.shape[0]
    bcs = [Dirichlet(bnd, c, (lambda x, c=c: G[c] @ x)) for c in range(d)]
    model = TissueModel(WLCCollagen(), fluid=fluid, kappa_f=TENDON.kappa_f)
    s = MechanicsSolver(MechanicsProblem(mesh=mesh, geometry=geometry, order=order, model=model,
                                         fields=dict(rho0_c=600.0, rho0_c_ini=500.0,
                                                     rho0_f=500.0, rho0_f_sat=500.0),
                                         axes=axes, dirichlet=bcs, formulation=formulation))
    if assembler is not None:
        s.asm.__class__ = assembler
    sol = s.solve(n_steps=2)
    exact = (G @ s.doflocs).T.ravel()
    return float(np.abs(sol.u - exact).max() / np.abs(exact).max())


@pytest.mark.parametrize("geometry", ["3d", "axisymmetric"])
@pytest.mark.parametrize("order", [1, 2])
@pytest.mark.parametrize("formulation", ["plain", "fbar"])
def test_patch_test_homogeneous_deformation_is_reproduced(geometry, order, formulation):
    """Uniform growth + homogeneous F on a distorted mesh, fluid at 1 GPa: exact to rounding.
    (relative 1e-9: the system is scaled by kappa_f/kappa^c ~ 5e4, rounding ~1e-16 * 5e4 * 1e2)"""
    assert _patch_error(geometry, order, formulation) < 1e-9


def test_patch_test_negative_control_flipped_hoop():
    class Flipped(MechanicsAssembler):
        hoop_sign = -1.0
    assert _patch_error("axisymmetric", 1, "fbar", assembler=Flipped, fluid="lower") > 1e-3


# ----------------------------------------------------------------------- objectivity

class NonObjective:
    """P = mu (F - 1) + lam tr(F - 1) 1: linear in F, not frame indifferent (control)."""

    def first_piola(self, F, *, rho0_c, rho0_c_ini, axes):
        E = F - np.eye(3)
        return 2000.0 * E + 5000.0 * np.einsum("...ii->...", E)[..., None, None] * np.eye(3)

    def tangent(self, F, *, rho0_c, rho0_c_ini, axes):
        I = np.eye(3)
        A = 2000.0 * np.einsum("ik,JL->iJkL", I, I) + 5000.0 * np.einsum("iJ,kL->iJkL", I, I)
        return np.broadcast_to(A, F.shape[:-2] + (3, 3, 3, 3))


def _objectivity_solver(collagen, fluid, order=1, formulation="fbar"):
    mesh = box_mesh(2, origin=(0.5, 0.5, 0.0))
    model = TissueModel(collagen, fluid=fluid, kappa_f=2e4)
    return MechanicsSolver(MechanicsProblem(
        mesh=mesh, geometry="3d", order=order, model=model,
        fields=dict(rho0_c=lambda x: 500 * (1 + 0.1 * x[2]), rho0_c_ini=500.0,
                    rho0_f=lambda x: 500 * (1 + 0.03 * x[0]), rho0_f_sat=500.0),
        formulation=formulation))


@functools.lru_cache(maxsize=8)
def _wlc_solver(fluid, order, formulation="fbar"):
    return _objectivity_solver(WLCCollagen(), fluid, order, formulation)


def _objectivity_error(collagen, fluid, order=1, formulation="fbar", *, solver=None,
                       Q=None, amplitude=0.01, seed=0):
    s = solver or _objectivity_solver(collagen, fluid, order, formulation)
    X = s.doflocs.T
    u = amplitude * np.random.default_rng(seed).standard_normal(X.shape)
    Q = rotation(np.array([0.3, -0.5, 0.8]), 0.7) if Q is None else Q
    u_rot = (X + u) @ Q.T - X          # x' = Q x at every node (exact for the interpolant)
    f = s.internal_force(u.ravel()).reshape(-1, 3)
    f_rot = s.internal_force(u_rot.ravel()).reshape(-1, 3)
    return float(np.abs(f_rot - f @ Q.T).max() / np.abs(f).max())


@pytest.mark.parametrize("fluid", ["upper", "lower"])
@pytest.mark.parametrize("order", [1, 2])
def test_residual_is_objective_under_superposed_rotation(fluid, order):
    """R(Q x) = Q R(x) node by node (axes and concentrations are material)."""
    assert _objectivity_error(WLCCollagen(), fluid, order) < 1e-12   # rounding of O(1) sums


def _rounding_bound(s, amplitude, seed) -> float:
    """What rounding allows of :func:`_objectivity_error`: the rotated coordinates carry
    eps |x| of rounding, which the internal force passes on through its tangent, relative
    eps ||K||_max ||x||_max / ||f||_max (near the chains' locking the WLC tangent is 1e3 times
    the stress: measured errors 2-17 times this), times 1000 for the sums over an element's
    27 nodes and 27 points."""
    X = s.doflocs.T
    x = X + amplitude * np.random.default_rng(seed).standard_normal(X.shape)
    u = (x - X).ravel()
    cond = abs(s.stiffness(u)).max() * np.abs(x).max() / np.abs(s.internal_force(u)).max()
    return 1e3 * np.finfo(float).eps * cond


@settings(max_examples=12, deadline=None)
@given(Q=rotations(), amplitude=st.floats(1e-3, 0.08), seed=st.integers(0, 2**32 - 1),
       case=st.sampled_from([("upper", 1, "fbar"), ("lower", 1, "fbar"), ("upper", 2, "plain"),
                             ("upper", 2, "fbar")]))
def test_residual_is_objective_for_any_rotation_and_state(Q, amplitude, seed, case):
    """R(Q x) = Q R(x) for any rotation in SO(3) and random nodal displacements up to 8 % of
    the mesh size per component (every sample seeded by hypothesis' draw), to what rounding
    allows (:func:`_rounding_bound`: 2e-12 to 5e-10 of max |R| at the states tried; the
    controls below fail it by > 1e-2)."""
    s = _wlc_solver(*case)
    try:
        err = _objectivity_error(None, None, solver=s, Q=Q, amplitude=amplitude, seed=seed)
    except ValueError as exc:                  # a random state may invert or lock an element
        assume(not any(w in str(exc) for w in ("locking", "inverted", "det F")))
        raise
    assert err < _rounding_bound(s, amplitude, seed)


def test_objectivity_negative_control_linear_in_F():
    assert _objectivity_error(NonObjective(), "none") > 1e-2
    s = _objectivity_solver(NonObjective(), "none")
    assert _objectivity_error(None, None, solver=s, Q=rotation(np.array([1.0, 0, 0]), 2.5),
                              amplitude=0.05, seed=3) > 1e-2 > _rounding_bound(s, 0.05, 3)


# ----------------------------------------------------------------------- Newton

def _is_quadratic(r, max_iter=8, floor=1e-9):
    """Reaches floor * r_0 within max_iter iterations, the last order estimate >= 1.7."""
    r = np.asarray(r)
    if len(r) > max_iter + 1 or r[-1] > floor * r[0]:
        return False
    a = r[r > floor * r[0] * 1e-3]
    q = np.log(a[2:] / a[1:-1]) / np.log(a[1:-1] / a[:-2])
    return len(q) > 0 and q[-1] >= 1.7


def _newton_rates(monkeypatch=None, drop_coupling=False):
    from verification.mechanics_studies import manufactured, solve_mms

    if drop_coupling:
        def wrong(*a, **k):
            S, T = element_stress_and_tangent(*a, **k)
            return S, (ElementTangent(T.diag, []) if T is not None else None)
        monkeypatch.setattr(msolver, "element_stress_and_tangent", wrong)
    try:
        _, _, sol, _ = solve_mms("3d", 1, "lower", 3, case=manufactured("3d", "lower"))
        r = np.array(sol.newton[0].residual_norms)
    except (MechanicsSolveError, NewtonError) as exc:   # the inconsistent tangent may fail
        history = getattr(exc, "history", None)
        if not history or len(history) < 3:   # no residual history: not the reason tested
            raise
        r = np.array(history)
    a = r[r > 1e-12 * r[0]]                     # above the rounding floor
    return np.log(a[2:] / a[1:-1]) / np.log(a[1:-1] / a[:-2]), r


def test_newton_converges_quadratically_with_the_consistent_tangent():
    """Lower bound (no cavitation kink), F-bar Q1, WLC with growth, MMS body force: Newton
    reaches 1e-9 r_0 within 8 iterations, and the order estimate
    log(r_k+1/r_k) / log(r_k/r_k-1) of the last one is >= 1.7 (2 in exact arithmetic)."""
    q, r = _newton_rates()
    assert _is_quadratic(r), (q, r)


def test_newton_negative_control_inconsistent_tangent_is_not_quadratic(monkeypatch):
    """Dropping the F-bar couplings between quadrature points (an inconsistent tangent)."""
    q, r = _newton_rates(monkeypatch, drop_coupling=True)
    assert not _is_quadratic(r), (q, r)


# ----------------------------------------------------------------------- 3D vs axisymmetric

def _constriction(geometry, level):
    """A short WLC-lower-bound cylinder (2 mm x 1 mm^2) under the paper's constriction
    profile (section ``enzyme_kinetics_eg``: radial strain 0.1 at mid-height, linear to 0 at
    both faces), bottom held axially: u_z at the centre of the top face."""
    from reference.fem.meshes import axisymmetric_mesh, cylinder_mesh

    length, area = 2.0e-3, 1.0e-6
    radius = np.sqrt(area / np.pi)
    model = TissueModel(WLCCollagen(), fluid="lower")
    eps = lambda z: 0.1 * (1.0 - np.abs(2.0 * z / length - 1.0))
    if geometry == "3d":
        mesh = cylinder_mesh(length, area, n_radial=2 * 2**level, n_axial=4 * 2**level)
        lateral = lambda x: np.isclose(np.hypot(x[0], x[1]), radius, rtol=1e-6)
        bcs = [Dirichlet(lateral, 0, lambda x: -eps(x[2]) * x[0]),
               Dirichlet(lateral, 1, lambda x: -eps(x[2]) * x[1]),
               Dirichlet(lambda x: np.isclose(x[2], 0.0), 2, 0.0)]
        top = np.array([0.0, 0.0, length])
    else:
        mesh = axisymmetric_mesh(2 * 2**level, 4 * 2**level, radius=radius, length=length)
        bcs = [Dirichlet(lambda x: np.isclose(x[0], radius, rtol=1e-6), 0,
                         lambda x: -eps(x[1]) * x[0]),
               Dirichlet(lambda x: np.isclose(x[0], 0.0), 0, 0.0),
               Dirichlet(lambda x: np.isclose(x[1], 0.0), 1, 0.0)]
        top = np.array([0.0, length])
    s = MechanicsSolver(MechanicsProblem(mesh=mesh, geometry=geometry, order=1, model=model,
                                         fields=dict(rho0_c=500.0, rho0_c_ini=500.0),
                                         dirichlet=bcs))
    sol = s.solve(n_steps=1)
    k = int(np.argmin(np.linalg.norm(s.doflocs - top[:, None], axis=0)))
    return sol.u[s.dim * k + s.dim - 1]


def test_3d_agrees_with_axisymmetric_to_discretisation_error():
    """Top-centre u_z: the 3D/axisymmetric difference shrinks with refinement and, on the
    finer pair, is within the size of the 3D discretisation change between levels."""
    ref = _constriction("axisymmetric", 3)                       # fine axisymmetric reference
    d3 = [_constriction("3d", lv) for lv in (0, 1)]
    da = [_constriction("axisymmetric", lv) for lv in (0, 1)]
    gap = [abs(a - b) for a, b in zip(d3, da)]
    assert ref > 0                                              # constriction lengthens it
    assert gap[1] < gap[0]                                      # converging together
    assert abs(d3[1] - ref) < 2 * abs(d3[1] - d3[0]) + 1e-3 * abs(ref)
