"""The transitional (Pe_h ~ 1) solute studies: their Peclet span, and the negative controls
that the same quick studies reject (or, for a wrong tau scale, cannot see, and why).

The quick studies themselves run in ``test_solute_convergence.py::test_spatial_study_quick``
(they are registered in ``solute_studies.SPATIAL_RUNS``).
"""

from __future__ import annotations

import copy

import numpy as np
import pytest
import scipy.sparse as sp

from reference.transport import solute as so
from reference.transport import supg
from verification import solute_studies as st

TRANSITIONAL = sorted(n for n in st.SPATIAL_RUNS if n.endswith("-transitional"))
SPEC = {n: st._SPATIAL[n] for n in TRANSITIONAL}


def test_six_transitional_studies_registered():
    assert {(g, k) for g, k, *_ in SPEC.values()} == {
        (g, k) for g in ("1d", "axisymmetric", "3d") for k in (1, 2)}
    for g, k, regime, quick, _full in SPEC.values():
        assert regime == "transitional" and len(quick) >= 3


@pytest.mark.parametrize("name", TRANSITIONAL)
def test_stated_peclet_span(name):
    """The Pe_h range in the description is the one the levels give (2 significant digits),
    for the quick and the full levels, and it crosses 1. Computed here independently of
    ``peclet_range``: |a| = |m^f / rho^f| at the quadrature points of each mesh, h the
    largest element diameter, Pe_h = |a| h / (2 D)."""
    from reference.fem.spaces import box_mesh, interval_mesh, mesh_size, rectangle_mesh
    from reference.fem.spaces import scalar_basis

    geometry, order, _, quick, full = SPEC[name]
    man, _ = st.compile_case(st.transitional_case(geometry, order))
    D = st.TRANSITIONAL_D[(geometry, order)]
    mesh_of = {"1d": interval_mesh, "axisymmetric": lambda n: rectangle_mesh(n, n),
               "3d": box_mesh}[geometry]
    for levels, stated in zip((quick, full), st.TRANSITIONAL_PE[name]):
        pe = []
        for n in levels:
            mesh = mesh_of(n)
            x = np.asarray(scalar_basis(mesh, order, extra=2).global_coordinates())
            a = np.linalg.norm(man.m_f(x, 0.0) / man.rho_f(x, 0.0), axis=0)
            pe += [a.min() * mesh_size(mesh) / (2 * D), a.max() * mesh_size(mesh) / (2 * D)]
        lo, hi = min(pe), max(pe)
        assert float(f"{lo:.2g}") == stated[0] and float(f"{hi:.2g}") == stated[1], (lo, hi)
        assert lo < 1 < hi


# --------------------------------------------------------------------------- negative controls


class _NoHessianSpace(so.SoluteSpace):
    """The space with every second derivative zero: div[D grad rho_h] drops out of the SUPG
    residual (the P1 habit applied to P2)."""

    def laplacian_basis(self):
        return np.zeros_like(self.N)

    def hessian(self, u):
        return np.zeros((self.dim, self.dim) + self.dx.shape)


class DroppedSUPGDiffusion(so.SoluteProblem):
    """Wrong law: the SUPG diffusive term -tau (a . grad w) div[D grad rho] left out."""

    def __post_init__(self):
        space = copy.copy(self.space)
        space.__class__ = _NoHessianSpace
        space.H = np.zeros_like(self.space.H)
        self.space = space
        super().__post_init__()


class DoubledTau(so.SoluteProblem):
    """Wrong tau: twice the element-matrix tau."""

    def _stabilisation(self, fl, dt):
        return 2.0 * super()._stabilisation(fl, dt)


def _run(name, **kw):
    geometry, order, regime, quick, _ = SPEC[name]
    return st.spatial_study("neg", geometry, order, regime, quick, **kw)


@pytest.mark.parametrize("name", TRANSITIONAL)
def test_wrong_diffusivity_fails_transitional(name):
    """D x 1.1 (in the Galerkin and the SUPG terms alike) is an O(1) consistency error of
    0.1 D div grad rho: the error stops falling and the L2 order and the cap fail."""
    geometry, order, *_ = SPEC[name]
    D = st.TRANSITIONAL_D[(geometry, order)]
    result = _run(name, build_kw={"D": 1.1 * D})
    assert not result.passed, result.table()
    assert "L2" in result.failing_norms(), result.table()


@pytest.mark.parametrize("name", ["solute-1d-p2-transitional", "solute-axi-p2-transitional",
                                  "solute-3d-p2-transitional"])
def test_dropped_supg_diffusion_fails_p2_transitional(name):
    """Without the Hessian term the P2 SUPG residual is inconsistent by tau a.grad w D
    div grad rho, O(h^2) here (tau ~ h^2/D for Pe_h < 1; for Q2 the element-matrix tau is
    near that limit on every level): the L2 order falls from 3 to ~2, below the guaranteed
    k + 1/2 less the slack (2.3), and it is the order that rejects it (in 1D the Cea cap
    too; in 3D the finest error is under its cap). 3D: the quick form goes to n = 12, where
    Pe_h ~ 1 (``solute_studies.TRANSITIONAL_D``; with the former D = 0.13 and n <= 8 the
    L2 order was 2.60, not rejected); it runs the whole quick study, ~11 s."""
    result = _run(name, problem_cls=DroppedSUPGDiffusion)
    assert not result.passed, result.table()
    assert "L2" in result.failing_norms(), result.table()
    low = result.expected_order["L2"] - result.tolerance["L2"]       # k + 1/2 - 0.2
    assert result.observed_order["L2"] < low, result.table()


@pytest.mark.slow
def test_dropped_supg_diffusion_fails_3d_p2_full():
    geometry, order, regime, _, full = SPEC["solute-3d-p2-transitional"]
    result = st.spatial_study("neg", geometry, order, regime, full,
                              problem_cls=DroppedSUPGDiffusion)
    assert not result.passed, result.table()
    assert result.observed_order["L2"] < 2.3, result.table()


@pytest.mark.parametrize("name", ["solute-1d-p1-transitional", "solute-1d-p2-transitional"])
def test_doubled_tau_is_invisible_to_the_order_study(name):
    """A limitation, pinned so that nobody relies on it: SUPG is residual-consistent for
    any tau, and the a-priori bounds hold for any tau ~ min(h/|a|, h^2/D), so doubling tau
    leaves the orders (and the Cea-type cap) intact; the finest L2 error changes by a
    factor < 2.5 (P1: 2.0, P2: 1.03). tau's value is pinned by its closed forms instead
    (``test_supg_tau.py::test_tezduyar_p1_closed_forms``)."""
    good, wrong = _run(name), _run(name, problem_cls=DoubledTau)
    assert good.passed and wrong.passed, wrong.table()
    ratio = wrong.finest_error("L2") / good.finest_error("L2")
    assert 0.9 < ratio < 2.5, ratio
    assert abs(ratio - 1.0) > 0.01, ratio      # the wrong tau is applied: the error moves


# --------------------------------------------------------------------------- options


def _problem(**kw):
    space = st.make_space("1d", 1, 8)
    fl = so.uniform_flow(space.dx.shape, 1, velocity=[1.0])
    return so.SoluteProblem(space=space, D=1e-2, fluid=lambda t: fl,
                            dirichlet_dofs=[0, 8],
                            dirichlet_values=lambda t: np.array([0.0, 1.0]), **kw), fl


def test_tau_transient_option():
    """"paper" (default) combines dt/2; "steady" gives the dt = inf tau in every step."""
    paper, fl = _problem()
    steady, _ = _problem(tau_transient="steady")
    assert paper.tau_transient == "paper"
    np.testing.assert_array_equal(steady.stabilisation(fl, 0.01), paper.stabilisation(fl, np.inf))
    assert np.all(paper.stabilisation(fl, 0.01) < paper.stabilisation(fl, np.inf))
    with pytest.raises(ValueError, match="tau_transient"):
        _problem(tau_transient="space-time")


def test_dc_option_validation():
    with pytest.raises(ValueError, match="dc_reference"):
        _problem(dc="yzbeta")
    with pytest.raises(ValueError, match="dc_beta"):
        _problem(dc="yzbeta", dc_reference=1.0, dc_beta=1.5)
    with pytest.raises(ValueError, match="dc must be"):
        _problem(dc="crosswind")


def test_yzbeta_viscosity_closed_forms():
    """beta = 1: |Z| h / (2 |grad rho|) (Y cancels); beta = 2: |Z| h^2 / (4 Y); zero where
    grad rho = 0."""
    Z = np.array([2.0, -3.0, 1.0])
    g = np.array([[4.0, -1.0, 0.0]])
    h = np.array([0.1, 0.2, 0.3])
    np.testing.assert_allclose(supg.yzbeta_viscosity(Z=Z, grad_rho=g, h=h, Y=7.0, beta=1.0),
                               [2 * 0.1 / 8, 3 * 0.2 / 2, 0.0], rtol=1e-15)
    np.testing.assert_allclose(supg.yzbeta_viscosity(Z=Z, grad_rho=g, h=h, Y=2.0, beta=2.0),
                               [2 * 0.01 / 8, 3 * 0.04 / 8, 0.0], rtol=1e-15)
    with pytest.raises(ValueError):
        supg.yzbeta_viscosity(Z=Z, grad_rho=g, h=h, Y=1.0, beta=3.0)


def test_constrained_rows_equals_lil_elimination():
    """The CSR row elimination is the LIL one entry for entry (same storage order), so
    the Newton solves are bit-for-bit those of the former code."""
    rng = np.random.default_rng(3)
    J = sp.random(60, 60, density=0.15, random_state=rng, format="csr") + sp.eye(60)
    J = J.tocsr()
    J.data[::7] = 0.0                                   # explicit zeros are kept
    dd = np.array([0, 5, 17, 59, 5])
    ref = J.tolil()
    ref[np.unique(dd), :] = 0.0
    ref[np.unique(dd), np.unique(dd)] = 1.0
    ref = ref.tocsr()
    out = so.constrained_rows(J, dd)
    for attr in ("indptr", "indices", "data"):
        np.testing.assert_array_equal(getattr(out, attr), getattr(ref, attr))
