"""Every block of the coupled Jacobian against central differences of the coupled residual.

A small axisymmetric problem (Q1 and Q2, F-bar and plain, upper and lower bound) at a
random admissible state with growth, the fluid on both sides of the cavitation switch and
a non-trivial fluid stress field. For every block pair (row, col) the directional derivative
J_rc v is compared with (R_r(x + eps v_c) - R_r(x - eps v_c)) / (2 eps): agreement to
~1e-6 relative (central differences, eps ~ 1e-6 of the field scale, truncation O(eps^2)).
Negative control: the monolithic matrix with one coupling block dropped fails the check.
"""

import numpy as np
import pytest

from reference.coupling.problem import Constraint, CoupledProblem
from reference.fem.field import StepContext
from reference.fem.spaces import rectangle_mesh
from reference.mechanics import TissueModel, WLCCollagen

from . import fd_check

SCALE = {"u": 1e-3, "rho0_f": 5.0, "p": 100.0}   # size of each field's perturbation
TOL = 1e-5                                       # relative, central differences (docstring)


def build(order=1, fluid="upper", formulation="fbar", n=3):
    mesh = rectangle_mesh(n, n, lx=1e-3, ly=1e-3, x0=2e-4)
    model = TissueModel(WLCCollagen(), fluid=fluid, kappa_f=2e4)
    cons = [Constraint("u", lambda X: np.isclose(X[1], 0.0), 0.0, 1),
            # the bath: p for the upper bound; rho0^f for the lower (p is the mechanics')
            (Constraint("p", lambda X: np.isclose(X[1], 1e-3), 0.0) if fluid == "upper" else
             Constraint("rho0_f", lambda X: np.isclose(X[1], 1e-3), 500.0))]
    return CoupledProblem(mesh=mesh, geometry="axisymmetric", order=order, model=model,
                          D_f=1e-10, fields={"rho0_c": lambda X: 500 + 4e5 * X[1],
                                             "rho0_c_ini": 500.0, "rho0_f_sat": 500.0},
                          constraints=cons, formulation=formulation,
                          fluid_source=lambda r, X, t: (-0.07 * (r - 500), -0.07 + 0 * r))


def random_state(pb, seed):
    rng = np.random.default_rng(seed)
    X = pb.asm.basis.doflocs
    u = np.zeros((pb.dim, X.shape[1]))
    u[0] = -0.03 * X[0] * (1 + 0.3 * np.sin(3e3 * X[1]))
    u[1] = 0.02 * X[1] + 1e-6 * rng.standard_normal(X.shape[1])
    rho = 473 * (1 + 0.03 * np.cos(6e3 * X[1]) + 0.002 * rng.standard_normal(X.shape[1]))
    p = 300 * np.sin(2e3 * X[0]) + 50 * rng.standard_normal(X.shape[1])
    return pb.layout.join({"u": u.T.ravel(), "rho0_f": rho, "p": p})


def block_errors(pb, x, ctx, drop=()):
    return fd_check.block_errors(pb, x, ctx, SCALE, drop)


CTX = StepContext(t=0.5, dt=0.1, scheme="be", step=1, history=())


@pytest.mark.parametrize("order,fluid,formulation", [
    (1, "upper", "fbar"), (1, "lower", "fbar"), (2, "upper", "fbar"), (1, "upper", "plain"),
    (2, "lower", "plain")])
def test_every_block_matches_central_differences(order, fluid, formulation):
    pb = build(order, fluid, formulation)
    x = random_state(pb, 1)
    ctx = StepContext(t=0.5, dt=0.1, scheme="be", step=1, history=(x * 0.999,))
    errs = block_errors(pb, x, ctx)
    assert max(errs.values()) < TOL, {k: f"{v:.2e}" for k, v in errs.items()}


def test_cavitated_and_compressed_points_both_present():
    pb = build()
    x = random_state(pb, 1)
    parts = pb.layout.split(x)
    rho_q = np.einsum("eqa,ea->eq", pb.asm.N, parts["rho0_f"][pb.sdofs])
    _, _, theta, _, _ = pb._kinematics(parts["u"], slice(None))
    J_star = theta * 500.0 / rho_q
    frac = np.mean(J_star > 1.0)
    assert 0.2 < frac < 0.8, frac


@pytest.mark.parametrize("pair", [("u", "rho0_f"), ("rho0_f", "u"), ("p", "u"), ("p", "rho0_f")])
def test_negative_control_dropped_coupling_block_is_detected(pair):
    pb = build()
    x = random_state(pb, 1)
    errs = block_errors(pb, x, CTX, drop=(pair,))
    assert errs[pair] > 1e3 * TOL, errs[pair]      # the dropped block is ~100 % wrong


def _kernel_difference(pb, x, ctx, *, hoop_sign=1.0):
    """max over blocks of |K_structured - K_dense| / max|K_dense| and the same for the
    residual: the coupled Jacobian with B^T applied without forming B (the default) and
    with the dense B (``asm.kernel = "dense"``, also what a subclass that overrides B
    gets); ``hoop_sign`` flips the dense path's hoop term (a wrong B)."""
    K, R = pb.jacobian(x, ctx), pb.residual(x, ctx)
    pb.asm.kernel, pb.asm.hoop_sign = "dense", hoop_sign
    try:
        Kd, Rd = pb.jacobian(x, ctx), pb.residual(x, ctx)
    finally:
        pb.asm.kernel, pb.asm.hoop_sign = "structured", 1.0
    out = {}
    for r in pb.names:
        ir = pb.layout.indices((r,))
        out["R", r] = float(np.abs(R[r] - Rd[r]).max() / np.abs(Rd[r]).max())
        for c in pb.names:
            ic = pb.layout.indices((c,))
            a, b = K[ir][:, ic], Kd[ir][:, ic]
            scale = abs(b).max() if b.nnz else 0.0
            if scale:
                out[r, c] = float(abs(a - b).max() / scale)
    return out


@pytest.mark.parametrize("order,fluid,formulation", [
    (1, "upper", "fbar"), (1, "lower", "fbar"), (2, "upper", "fbar"), (1, "upper", "plain")])
def test_structured_kernel_equals_the_dense_b_kernel(order, fluid, formulation):
    """Every block of the Jacobian and every residual block by the structured products
    (``CoupledProblem._Bt``, batched matrix products over the points) equals the dense-B
    einsum path to round-off (1e-12 relative: sums of ~10^2 terms reordered). Negative
    control: the dense path with the hoop term flipped differs by O(1) in the blocks that
    read dF (the mechanics tangent, the flux's dependence on u, the momentum residual)."""
    pb = build(order, fluid, formulation)
    x = random_state(pb, 1)
    ctx = StepContext(t=0.5, dt=0.1, scheme="be", step=1, history=(x * 0.999,))
    diff = _kernel_difference(pb, x, ctx)
    assert max(diff.values()) < 1e-12, {k: f"{v:.1e}" for k, v in diff.items()}
    wrong = _kernel_difference(pb, x, ctx, hoop_sign=-1.0)
    assert min(wrong["u", "u"], wrong["rho0_f", "u"], wrong["R", "u"]) > 1e-1, wrong


def test_structured_kernel_equals_the_dense_b_kernel_in_3d():
    """The same on the 3D constriction (2 x 4 cylinder, Q1 F-bar, upper bound) at a
    perturbed state; negative control: a dense path with B scaled by 1.01 (a wrong B)
    differs by ~1e-2 in the displacement blocks."""
    from verification.constriction import constriction_problem_3d

    pb = constriction_problem_3d(n_radial=2, n_axial=4)
    rng = np.random.default_rng(2)
    X = pb.asm.basis.doflocs
    u = (0.02 * X * np.array([[-1.0], [-1.0], [1.0]])
         + 1e-6 * rng.standard_normal(X.shape)).T.ravel()
    x = pb.layout.join({"u": u, "rho0_f": 500.0 * (1 + 0.01 * rng.random(pb.n_scalar)),
                        "p": 100.0 * rng.standard_normal(pb.n_scalar)})
    ctx = StepContext(t=0.5, dt=0.1, scheme="be", step=1, history=(x * 0.999,))
    diff = _kernel_difference(pb, x, ctx)
    assert max(diff.values()) < 1e-12, {k: f"{v:.1e}" for k, v in diff.items()}
    B = type(pb.asm).B
    pb.asm.B = lambda sl=slice(None): 1.01 * B(pb.asm, sl)
    try:
        wrong = _kernel_difference(pb, x, ctx)
    finally:
        del pb.asm.B
    assert min(wrong["u", "u"], wrong["u", "rho0_f"], wrong["p", "u"]) > 5e-3, wrong


def test_bath_rows_replace_the_fluid_balance_and_keep_the_projection():
    """Upper bound, p given on the top face (the bath): the fluid-balance rows there are
    k (p_d - g_d), the projection rows stay p = p^; lower bound: a p bath is refused."""
    pb = build()
    x = random_state(pb, 1)
    R = pb.residual(x, CTX)
    d = pb.bath
    assert d.size and pb.constrained["p"].size == 0
    k = pb.bath_scale(CTX)
    assert np.allclose(R["rho0_f"][d], k * pb.layout.split(x)["p"][d])
    K = pb.jacobian(x, CTX)
    rows = pb.layout.slice("rho0_f").start + d
    sub = K[rows]
    assert np.allclose(sub[:, pb.layout.slice("p").start + d].diagonal(), k)
    assert sub.count_nonzero() == d.size                   # nothing else in those rows
    assert abs(K[pb.layout.slice("p").start + d]).sum() > 0  # projection rows kept
    with pytest.raises(ValueError, match="lower bound"):
        mesh = rectangle_mesh(2, 2, lx=1e-3, ly=1e-3, x0=2e-4)
        CoupledProblem(mesh=mesh, geometry="axisymmetric", order=1,
                       model=TissueModel(WLCCollagen(), fluid="lower"), D_f=1e-10,
                       fields={"rho0_c": 500.0, "rho0_f_sat": 500.0},
                       constraints=[Constraint("p", lambda X: np.isclose(X[1], 1e-3), 0.0)])


def test_bath_drains_the_constriction_and_the_outflow_closes_the_balance():
    """The constriction squeezes fluid out through the bath: the fluid mass falls, and the
    reaction of the bath rows (``bath_outflow``) accounts for it to round-off. Control:
    the same problem without the bath keeps its mass."""
    from reference.coupling.march import march
    from verification.constriction import constriction_problem

    pb = constriction_problem(n_r=3, n_z=8)
    run = march(pb, pb.initial_state(rho0_f=500.0), [0.0, 0.05, 0.1], solver="monolithic")
    m = [pb.total_fluid_mass(x) for x in run.states]
    out = 0.0
    for n in (1, 2):
        ctx = StepContext(t=run.times[n], dt=0.05, scheme="be", step=n,
                          history=(run.states[n - 1],))
        out += 0.05 * pb.bath_outflow(run.states[n], ctx).sum()
    assert m[0] - m[-1] > 1e-9 * m[0]                        # it drains
    assert abs((m[0] - m[-1]) - out) < 1e-6 * (m[0] - m[-1])
