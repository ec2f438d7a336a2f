"""The block-preconditioned solve of the coupled Jacobian (``reference.coupling.blocksolve``).

A small 3D constriction (``constriction_problem_3d(n_radial=2, n_axial=6)``: 288 hexahedra,
595 unknowns, cavitation off) at the state of ``verification.bench_coupled --size large``
(one accelerated step 0 -> 0.1 s from rest, the Jacobian of the next step): the
fixed-stress preconditioner clusters the spectrum of P^-1 K at 1 (negative controls: the
coupling withheld from the bath's p rows, as the split pass must, and no coupling, the
undrained split), FGMRES solves K x = r to its tolerance in a few iterations and agrees
with a direct solve, a solve that cannot converge raises naming the iterations, matrices
other than the whole Jacobian go to the base solver, and the monolithic solver takes the
same Newton steps with it as with a direct solver.
"""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp

from reference.coupling.blocksolve import BlockSolver, coupled_linear_solver, fgmres
from reference.coupling.problem import NETWORK_BULK_MODULUS
from reference.coupling.solvers import ProjectedFixedStress, solve_step
from reference.fem.field import StepContext
from reference.fem.linsolve import LinearSolveError, make_superlu, pardiso_available
from verification.constriction import constriction_problem_3d

BASES = ["superlu"] + (["pardiso"] if pardiso_available() else [])


@pytest.fixture(scope="module")
def state3d():
    """(problem, x, ctx, K, C, r) of the small 3D constriction (module docstring)."""
    pb = constriction_problem_3d(n_radial=2, n_axial=6)
    pb.model.cavitation = False
    x0 = pb.initial_state(rho0_f=500.0)
    ctx1 = StepContext(t=0.1, dt=0.1, scheme="be", step=1, history=(x0,))
    rec = solve_step("accelerated", pb, x0.copy(), ctx1)
    assert rec.converged
    ctx = StepContext(t=0.2, dt=0.1, scheme="be", step=1, history=(rec.x,))
    out: dict = {}
    K = pb.jacobian(rec.x, ctx, fixed_stress_out=out)
    R = pb.residual(rec.x, ctx)
    return pb, rec.x, ctx, K, out["C"], -np.concatenate([R[n] for n in pb.names])


def _spectrum_deviation(solver, K, C) -> float:
    """max |lambda - 1| over the eigenvalues of P^-1 K (dense; a small problem)."""
    apply = solver.preconditioner(K.tocsr(), C)
    n = K.shape[0]
    Pinv = np.stack([apply(e) for e in np.eye(n)], axis=1)
    return float(np.max(np.abs(np.linalg.eigvals(Pinv @ K.toarray()) - 1.0)))


def test_fixed_stress_preconditioner_clusters_the_spectrum_at_one(state3d):
    """Every eigenvalue of P^-1 K within 1e-4 of 1 (measured 7e-6: the deviation is
    K / M ~ 2e-5, the solid's against the fluid's slope). Negative controls: withheld from
    the bath's p rows (``ProjectedFixedStress``'s rows) or left out, the coupling leaves
    eigenvalues 0.6-0.7 from 1 (measured 0.68 and 0.65)."""
    pb, x, ctx, K, C, _ = state3d
    s = BlockSolver(pb, base="superlu")
    assert _spectrum_deviation(s, K, C) < 1e-4
    masked = C.tolil()
    masked[pb.bath, :] = 0.0
    assert _spectrum_deviation(s, K, masked.tocsr()) > 0.3
    assert _spectrum_deviation(s, K, None) > 0.3


def test_fixed_stress_coupling_is_the_projected_law_with_the_network_modulus(state3d):
    """C of the Jacobian's pass equals -int c N_a Pm[N_b] with c = M^2 / (M + K_0 theta /
    rho0^f), M = -dp^/drho0^f, assembled independently from ``fluid_slopes`` (which has
    the same M); on the rows that are not the bath's it differs from
    ``ProjectedFixedStress`` only through K (the collagen's K^c there): below 1e-3
    relative. Negative control: on the bath's rows the split's coupling is zero and C is
    not."""
    pb, x, ctx, K, C, _ = state3d
    a = pb.asm
    M, _ = pb.fluid_slopes(x)
    pts = list(pb._points(x))
    theta = np.concatenate([t for _, t, _, _ in pts])
    rho = np.concatenate([r for r, _, _, _ in pts])
    c = M * M / (M + NETWORK_BULK_MODULUS * theta / rho)
    Ke = -np.einsum("eq,eqa,eqb->eab", a.w * c, a.N, np.einsum("eqr,erb->eqb", a.Pm, a.N))
    n = pb.n_scalar
    rows = np.repeat(pb.sdofs, pb.sdofs.shape[1], axis=1).ravel()
    cols = np.tile(pb.sdofs, (1, pb.sdofs.shape[1])).ravel()
    ref = sp.csr_matrix((Ke.ravel(), (rows, cols)), shape=(n, n))
    scale = abs(ref).max()
    assert abs(C - ref).max() <= 1e-12 * scale
    split = ProjectedFixedStress(pb, ctx, x).C
    free = np.setdiff1d(np.arange(n), pb.bath)
    assert abs((C - split)[free]).max() <= 1e-3 * scale
    assert abs(split[pb.bath]).max() == 0.0 and abs(C[pb.bath]).max() > 0.1 * scale


@pytest.mark.parametrize("base", BASES)
def test_block_solve_agrees_with_a_direct_solve_in_a_few_iterations(state3d, base):
    """Row-scaled residual <= 1e-10 in <= 4 FGMRES iterations (measured 3), and the
    solution within 1e-8 of the equilibrated direct solve per block (both are backward
    stable; K's condition number limits the agreement). Negative control: the undrained
    preconditioner (no coupling) needs at least twice the iterations (measured 8-9)."""
    pb, x, ctx, K, C, r = state3d
    s = BlockSolver(pb, base=base, reuse=False)
    dx = s(K, r, fixed_stress=C)
    assert s.path == "block" and s.relative_residual <= 1e-10 and s.iterations <= 4
    ref = make_superlu(equilibrate=True)(K, r)
    for b, v in pb.layout.split(dx).items():
        w = pb.layout.split(ref)[b]
        assert np.abs(v - w).max() <= 1e-8 * np.abs(w).max(), b
    fast = s.iterations
    s(K, r)
    assert s.iterations >= 2 * fast


def test_kept_factors_serve_a_nearby_jacobian_and_give_way_for_a_far_one(state3d):
    """``reuse`` (the default): the factors of K serve the Jacobian of a state 1e-6 away
    (no new factorization, <= 4 iterations); the Jacobian of a 100x shorter step (the
    transport block scales with 1/dt) is not served by them within ``keep_iterations``
    and gets its own, and the solve still meets rtol; ``forget`` makes the next solve
    factorize. Negative control: with ``reuse=False`` the nearby Jacobian is factorized."""
    pb, x, ctx, K, C, r = state3d

    def system(y, c):
        out: dict = {}
        Ky = pb.jacobian(y, c, fixed_stress_out=out)
        R = pb.residual(y, c)
        return Ky, -np.concatenate([R[n] for n in pb.names]), out["C"]
    near = system(x * (1 + 1e-6), ctx)
    far = system(x, StepContext(t=ctx.t, dt=1e-3, scheme="be", step=1, history=ctx.history))
    s = BlockSolver(pb, base="superlu")
    s(K, r, fixed_stress=C)
    assert s.factorizations == 1
    s(near[0], near[1], fixed_stress=near[2])
    assert s.reused and s.factorizations == 1 and s.iterations <= 4
    assert s.relative_residual <= 1e-10
    s(far[0], far[1], fixed_stress=far[2])
    assert not s.reused and s.factorizations == 2 and s.iterations > s.keep_iterations
    assert s.relative_residual <= 1e-10 or s.relative_residual <= 10 * s.floor
    s.forget()
    s(K, r, fixed_stress=C)
    assert s.factorizations == 3
    fresh = BlockSolver(pb, base="superlu", reuse=False)
    fresh(K, r, fixed_stress=C)
    fresh(near[0], near[1], fixed_stress=near[2])
    assert fresh.factorizations == 2 and not fresh.reused


def test_a_solve_that_cannot_converge_raises_naming_it(state3d):
    """One iteration of FGMRES does not reach 1e-10: LinearSolveError naming the
    iterations, the residual and the preconditioner; the same solver with its default
    iteration budget passes (the error is the budget's, not the method's)."""
    pb, x, ctx, K, C, r = state3d
    with pytest.raises(LinearSolveError, match=r"did not converge.*after 1 iterations"):
        BlockSolver(pb, base="superlu", maxiter=1)(K, r, fixed_stress=C)
    BlockSolver(pb, base="superlu")(K, r, fixed_stress=C)


def test_other_matrices_go_to_the_base_solver(state3d):
    """A sub-block (the split passes' mechanics or transport) is solved by ``base``;
    ``coupled_linear_solver`` resolves "block", registry names and callables."""
    pb, x, ctx, K, C, r = state3d
    s = coupled_linear_solver("block", pb, base="superlu")
    assert isinstance(s, BlockSolver) and coupled_linear_solver("block", pb, base="superlu") is s
    assert coupled_linear_solver("block", pb, base="superlu", rtol=1e-9) is not s
    i = pb.layout.indices(("u",))
    Kuu = K[i][:, i].tocsr()
    du = s(Kuu, r[i])
    assert s.path == "superlu"
    assert np.allclose(Kuu @ du, r[i], rtol=0, atol=1e-12 * np.abs(r[i]).max())
    assert coupled_linear_solver("superlu", pb) is not None
    f = lambda K, r: r                                             # noqa: E731
    assert coupled_linear_solver(f, pb) is f


def test_fgmres_solves_a_nonsymmetric_system_with_restarts():
    """A random nonsymmetric system (condition ~10) with a Jacobi preconditioner: the true
    residual reaches rtol with restarts of 5, the estimates fall monotonically within a
    cycle. Negative control: with too few iterations the returned true residual says so
    (the caller's check cannot be fooled by the estimate)."""
    rng = np.random.default_rng(3)
    n = 60
    A = np.eye(n) * 4 + rng.standard_normal((n, n)) * 0.3
    b = rng.standard_normal(n)
    d = np.diag(A).copy()
    x, its, est, true = fgmres(lambda z: A @ z, b, lambda v: v / d, rtol=1e-12,
                               restart=5, maxiter=200)
    assert np.linalg.norm(A @ x - b) <= 1e-12 * np.linalg.norm(b) * 1.01
    assert true[-1] <= 1e-12 and np.all(np.diff(est[1:6]) <= 0)
    x, its, est, true = fgmres(lambda z: A @ z, b, lambda v: v / d, rtol=1e-12,
                               restart=5, maxiter=3)
    assert its == 3 and true[-1] > 1e-6
    assert np.isclose(true[-1], np.linalg.norm(A @ x - b) / np.linalg.norm(b))


def test_monolithic_takes_the_same_newton_steps_with_the_block_solver(state3d):
    """The monolithic step from the state: the same iterations and notes as with the
    equilibrated direct solve, and the states within the Newton-correction estimate of
    their errors, per block |x_b - x_d| <= 2 (|dx_b| + |dx_d|) + 8 eps |x_d| (as
    ``tests/coupling/test_solvers.py``: the estimate is first order; 8 eps the
    representation of both). Negative control: the record is sensitive to the step: a
    linear solve that returns half the Newton step changes it."""
    pb, x, ctx, K, C, r = state3d
    exact = make_superlu(equilibrate=True)
    direct = solve_step("monolithic", pb, x.copy(), ctx, linear_solver=exact)
    block = solve_step("monolithic", pb, x.copy(), ctx,
                       linear_solver=BlockSolver(pb, base="superlu"))
    assert direct.converged and block.converged
    assert block.iterations == direct.iterations and block.notes == direct.notes

    def correction(y):
        R = pb.residual(y, ctx)
        return pb.layout.split(exact(pb.jacobian(y, ctx), -np.concatenate(
            [R[n] for n in pb.names])))
    eb, ed = correction(block.x), correction(direct.x)
    eps = np.finfo(float).eps
    for b, v in pb.layout.split(block.x).items():
        w = pb.layout.split(direct.x)[b]
        bound = 2 * (np.abs(eb[b]).max() + np.abs(ed[b]).max()) + 8 * eps * np.abs(w).max()
        assert np.abs(v - w).max() <= bound, b
    half = solve_step("monolithic", pb, x.copy(), ctx,
                      linear_solver=lambda K, r: 0.5 * exact(K, r))
    assert (half.iterations, half.notes) != (direct.iterations, direct.notes)
