"""The solute and collagen blocks of the coupled problem (``reference.coupling.species``).

- Every block of the Jacobian of a problem with all five unknowns (u, rho0^f, p, rho^s,
  rho0^c) and both reactions (Michaelis-Menten solute -> collagen, first-order fluid ->
  collagen) against central differences of the residual (as ``test_jacobian.py``), with
  dropped blocks as negative controls.
- Conservation: no-flux boundaries, reactions on, a compressive ramp: the total mass of
  fluid + collagen + solute stays constant over many coupled steps, for every solver.
- The reference-configuration solute form against the current-configuration solver
  ``reference.transport.solute.SoluteProblem`` (Galerkin, original form) on the deformed
  mesh of a homogeneous stretch with a uniform fluid flux: the same discrete problem, so the
  same nodal solution to the Newton tolerance.
"""

import numpy as np
import pytest
import skfem
from scipy.sparse.linalg import spsolve

from reference.coupling.problem import Constraint, CoupledProblem, CoupledStateError
from reference.coupling.solvers import SOLVERS, solve_step
from reference.coupling.species import FirstOrderFluid, MichaelisMenten, Solute, StrainEnergy
from reference.fem.field import StepContext
from reference.fem.spaces import rectangle_mesh
from reference.mechanics import TissueModel, WLCCollagen

from . import fd_check

SCALE = {"u": 1e-3, "rho0_f": 5.0, "p": 100.0, "rho_s": 0.1, "rho0_c": 5.0}
TOL = 1e-5      # relative, central differences with eps = 1e-5 of each field's scale
H = 1e-3        # m, the side of the test domain


def reactions(donor="f"):
    """All three reaction laws at once (psi_F = 0.05-0.48 J/kg in the random state, so the
    strain-energy rate is 0.2-2 kg/m^3/s, the others ~0.1-1)."""
    return (MichaelisMenten(rho_cell=2.0, k_max=0.05, rho_s_m=0.5),
            FirstOrderFluid(k_f=0.07, rho0_f_ini=500.0),
            StrainEnergy(k_psi=5.0, psi_F_star=0.01, m=2.0, donor=donor))


def build(fluid="upper", order=1, formulation="fbar", n=3, constraints=None, D_f=1e-8,
          donor="f"):
    mesh = rectangle_mesh(n, n, lx=H, ly=H, x0=2e-4)
    model = TissueModel(WLCCollagen(), fluid=fluid, kappa_f=2e4)
    if constraints is None:
        constraints = [Constraint("u", lambda X: np.isclose(X[1], 0.0), 0.0, 1),
                       (Constraint("p", lambda X: np.isclose(X[1], H), 0.0) if fluid == "upper"
                        else Constraint("rho0_f", lambda X: np.isclose(X[1], H), 500.0)),
                       Constraint("rho_s", lambda X: np.isclose(X[1], H), 1.0)]
    return CoupledProblem(mesh=mesh, geometry="axisymmetric", order=order, model=model,
                          D_f=D_f, fields={"rho0_c": lambda X: 500 + 4e4 * X[1],
                                           "rho0_c_ini": 500.0, "rho0_f_sat": 500.0},
                          constraints=constraints, formulation=formulation,
                          solute=Solute(D=1e-9, rho_ref=1.0), collagen=True,
                          reactions=reactions(donor))


def random_state(pb, seed):
    rng = np.random.default_rng(seed)
    X = pb.asm.basis.doflocs
    n = X.shape[1]
    u = np.zeros((pb.dim, n))
    u[0] = -0.03 * X[0] * (1 + 0.3 * np.sin(3e3 * X[1]))
    u[1] = 0.02 * X[1] + 1e-6 * rng.standard_normal(n)
    rho = 473 * (1 + 0.03 * np.cos(6e3 * X[1]) + 0.002 * rng.standard_normal(n))
    p = 300 * np.sin(2e3 * X[0]) + 50 * rng.standard_normal(n)
    rs = 1.0 + 0.3 * np.sin(4e3 * X[0] + 2e3 * X[1]) + 0.02 * rng.standard_normal(n)
    c = (500 + 4e4 * X[1]) * (1 + 0.01 * rng.standard_normal(n))
    return pb.layout.join({"u": u.T.ravel(), "rho0_f": rho, "p": p, "rho_s": rs, "rho0_c": c})


def block_errors(pb, x, ctx, drop=()):
    return fd_check.block_errors(pb, x, ctx, SCALE, drop)


@pytest.mark.parametrize("order,fluid,formulation,donor", [
    (1, "upper", "fbar", "f"), (1, "lower", "fbar", "s"), (2, "upper", "plain", "s"),
    (1, "lower", "plain", "f")])
def test_every_block_with_solute_and_collagen_matches_central_differences(order, fluid,
                                                                        formulation, donor):
    pb = build(fluid, order, formulation, donor=donor)
    x = random_state(pb, 1)
    ctx = StepContext(t=0.5, dt=0.1, scheme="bdf2", step=2, history=(x * 0.999, x * 0.998))
    errs = block_errors(pb, x, ctx)
    assert max(errs.values()) < TOL, {k: f"{v:.2e}" for k, v in errs.items() if v > 0}
    # the new blocks are present and non-trivial
    K = pb.jacobian(x, ctx)
    for r, c in [("rho_s", "u"), ("rho_s", "p"), ("rho_s", "rho0_f"), ("u", "rho0_c"),
                 ("rho0_c", "rho_s"), ("rho0_c", "u"), ("rho0_c", "rho0_f")]:
        blk = K[pb.layout.slice(r)][:, pb.layout.slice(c)]
        assert abs(blk).max() > 0, (r, c)


@pytest.mark.parametrize("pair", [("rho_s", "u"), ("rho_s", "p"), ("u", "rho0_c"),
                                  ("rho0_c", "rho_s"), ("rho0_c", "u")])
def test_negative_control_dropped_species_block_is_detected(pair):
    pb = build()
    x = random_state(pb, 1)
    ctx = StepContext(t=0.5, dt=0.1, scheme="be", step=1, history=(x * 0.999,))
    errs = block_errors(pb, x, ctx, drop=(pair,))
    assert errs[pair] > 1e3 * TOL, errs[pair]


def test_lower_bound_pressure_depends_on_collagen_block():
    pb = build("lower")
    assert ("p", "rho0_c") in pb.pairs
    assert ("p", "rho0_c") not in build("upper").pairs   # upper: h(J*) has no rho0^c


def test_reaction_without_its_species_block_is_rejected():
    mesh = rectangle_mesh(2, 2, lx=H, ly=H, x0=2e-4)
    with pytest.raises(ValueError, match="rho0_c"):
        CoupledProblem(mesh=mesh, geometry="axisymmetric", order=1,
                       model=TissueModel(WLCCollagen(), fluid="upper", kappa_f=2e4), D_f=1e-10,
                       fields={"rho0_c": 500.0, "rho0_f_sat": 500.0},
                       solute=Solute(D=1e-9), reactions=(reactions()[0],))


def test_negative_solute_concentration_is_named_not_clamped():
    pb = build()
    x = random_state(pb, 1)
    parts = pb.layout.split(x)
    parts["rho_s"][5] = -3.0
    ctx = StepContext(t=0.5, dt=0.1, scheme="be", step=1, history=(x,))
    with pytest.raises(CoupledStateError, match="rho_s < 0 in element") as e:
        pb.residual(pb.layout.join(parts), ctx)
    assert e.value.field == "rho_s"


# ----------------------------------------------------------------- conservation

def closed_problem(fluid="upper"):
    """No flux of any species through any boundary (no p, rho^f or rho^s data), a
    compressive ramp of the top face, both reactions."""
    cons = [Constraint("u", lambda X: np.isclose(X[1], 0.0), 0.0, 1),
            Constraint("u", lambda X: np.isclose(X[1], H), lambda X, t: -2e-5 * t * X[0] / H, 1)]
    return build(fluid, 1, "fbar", n=4, constraints=cons, D_f=1e-9)


@pytest.mark.parametrize("solver", SOLVERS)
def test_total_mass_of_fluid_collagen_solute_is_constant(solver):
    pb = closed_problem()
    X = pb.asm.basis.doflocs
    x = pb.initial_state(rho0_f=lambda X: 500 * (1 - 0.01 * (1 + np.cos(np.pi * X[1] / H))),
                         rho_s=lambda X: 1.0 + 0.5 * np.cos(np.pi * X[0] / H))
    m0 = pb.total_masses(x)
    total0 = sum(m0.values())
    hist, dt, drift = (x,), 0.25, []
    for k in range(1, 9):
        ctx = StepContext(t=k * dt, dt=dt, scheme="be", step=k, history=hist)
        rec = solve_step(solver, pb, x, ctx)
        assert rec.converged, (solver, k, rec.residuals)
        x = rec.x
        hist = (x,)
        drift.append(abs(sum(pb.total_masses(x).values()) - total0) / total0)
    m = pb.total_masses(x)
    # the reactions moved mass between species (so the test is not trivially at rest) ...
    for k in ("f", "c", "s"):
        assert abs(m[k] - m0[k]) > 1e-4 * m0[k], (k, m[k], m0[k])
    # ... and the sum is kept to round-off (total ~ 1e-7 kg per radian; eps ~ 2e-16)
    assert max(drift) < 1e-12, drift
    assert X.shape[1] > 0


def test_conservation_check_sees_a_source_imbalance(monkeypatch):
    """Negative control: a collagen source 10 % short of the solute's consumption."""
    import reference.coupling.species as species

    orig = species.MichaelisMenten.rates

    def short(self, q):
        Pi, dPi = orig(self, q)
        Pi["c"] = 0.9 * Pi["c"]
        return Pi, dPi
    monkeypatch.setattr(species.MichaelisMenten, "rates", short)
    pb = closed_problem()
    x = pb.initial_state(rho0_f=500.0, rho_s=1.0)
    total0 = sum(pb.total_masses(x).values())
    hist = (x,)
    for k in range(1, 4):
        ctx = StepContext(t=0.25 * k, dt=0.25, scheme="be", step=k, history=hist)
        x = solve_step("monolithic", pb, x, ctx).x
        hist = (x,)
    assert abs(sum(pb.total_masses(x).values()) - total0) / total0 > 1e-8


# ----------------------------------------------------------------- reference vs current

@pytest.mark.parametrize("scheme", ["be", "bdf2"])
def test_reference_solute_form_equals_the_current_configuration_solver(scheme):
    """Homogeneous stretch r = 0.9 R, z = 1.05 Z (J = 0.8505), p = g Z (M^f = D^f J (0, g),
    m^f = F M^f / J uniform along z, rho^f = rho0^f / J), Michaelis-Menten sink; rho^s
    given on z = 0 and z = H (the advective term, integrated by parts in the coupled form
    and not in the current one, then differs only in the Dirichlet rows)."""
    from reference.transport.solute import (FluidField, SoluteProblem, SoluteSpace,
                                            michaelis_menten_source)

    lr, lz, g, rho0f, D_f = 0.9, 1.05, 4e5, 480.0, 1e-13
    mm = MichaelisMenten(rho_cell=2.0, k_max=0.01, rho_s_m=0.5)
    bc = lambda X: np.isclose(X[1], 0.0) | np.isclose(X[1], H)
    inflow = lambda X, t: 1.0 + 0.5 * np.sin(np.pi * X[0] / H) * np.isclose(X[1], 0.0)
    mesh = rectangle_mesh(6, 6, lx=H, ly=H, x0=2e-4)
    model = TissueModel(WLCCollagen(), fluid="upper", kappa_f=2e4)
    pb = CoupledProblem(mesh=mesh, geometry="axisymmetric", order=1, model=model, D_f=D_f,
                        fields={"rho0_c": 500.0, "rho0_f_sat": 500.0},
                        constraints=[Constraint("rho_s", bc, inflow)],
                        solute=Solute(D=1e-9), collagen=True, reactions=(mm,))
    Xd = pb.asm.basis.doflocs
    u = np.stack([(lr - 1) * Xd[0], (lz - 1) * Xd[1]])
    x = pb.initial_state(rho0_f=rho0f, p=lambda X: g * X[1], u=u.T.ravel(), rho_s=1.0)
    J = lr * lr * lz
    # current configuration: the same mesh mapped by the stretch, the same node order
    cmesh = skfem.MeshQuad(mesh.p * np.array([[lr], [lz]]), mesh.t)
    space = SoluteSpace(skfem.Basis(cmesh, skfem.ElementQuad1(), intorder=pb.asm.intorder),
                        "axisymmetric")
    shape = space.dx.shape
    m_f = np.zeros((2,) + shape)
    m_f[1] = D_f * lz * g                         # F M^f / J, M^f = D^f J (0, g)
    fluid = FluidField(m_f=m_f, rho_f=np.full(shape, rho0f / J),
                       grad_rho_f=np.zeros((2,) + shape), div_m_f=np.zeros(shape),
                       div_v=np.zeros(shape))
    cdofs = np.flatnonzero(bc(mesh.p))
    cur = SoluteProblem(space=space, D=1e-9, fluid=lambda t: fluid,
                        source=michaelis_menten_source(rho_cell=2.0, k_max=0.01, rho_s_m=0.5),
                        dirichlet_dofs=cdofs,
                        dirichlet_values=lambda t: inflow(mesh.p[:, cdofs], t),
                        form="original", tau="none")
    dt, n = 20.0, 4
    run = cur.march(np.full(mesh.p.shape[1], 1.0), t0=0.0, dt=dt, n_steps=n, scheme=scheme,
                    record=True)
    hist = (x,)
    idx = pb.layout.slice("rho_s")
    for k in range(1, n + 1):
        ctx = StepContext(t=k * dt, dt=dt, scheme=scheme, step=k, history=hist)
        y = x.copy()
        for _ in range(20):                     # Newton on the solute block alone
            r = pb.residual(y, ctx, ("rho_s",))["rho_s"]
            K = pb.jacobian(y, ctx, ("rho_s",), ("rho_s",))
            step = spsolve(K.tocsc(), r)
            y[idx] -= step
            if np.abs(step).max() < 1e-14:
                break
        hist = (y,) + hist
        x = y
    ours = pb.layout.split(x)["rho_s"]
    theirs = run.u
    assert np.ptp(theirs) > 0.1                   # a non-trivial profile
    assert np.abs(ours - theirs).max() < 1e-9 * np.abs(theirs).max()


def test_reference_current_comparison_sees_a_wrong_pull_back(monkeypatch):
    """Negative control: the pull-back J D C^-1 replaced by J D (C^-1 dropped)."""
    import reference.coupling.problem as problem

    real_inv = problem.inv
    calls = {"n": 0}

    def fake_inv(A):
        out = real_inv(A)
        # the solute uses inv(C) of a symmetric C; F^-1 elsewhere is not symmetric
        if np.allclose(A, np.swapaxes(A, -1, -2)):
            calls["n"] += 1
            return np.broadcast_to(np.eye(3), out.shape).copy()
        return out
    monkeypatch.setattr(problem, "inv", fake_inv)
    with pytest.raises(AssertionError):
        test_reference_solute_form_equals_the_current_configuration_solver("be")
    assert calls["n"] > 0


def test_negative_control_strain_energy_without_its_deformation_derivative(monkeypatch):
    """Dropping dPi/dFbar of ``(strainsrc)`` (the F-bar chain of the source) is seen in the
    (rho0_c, u) block although Michaelis-Menten also fills it (through J)."""
    orig = StrainEnergy.rates

    def no_F(self, q):
        Pi, dPi = orig(self, q)
        return Pi, {k: v for k, v in dPi.items() if k[1] != "Fbar"}
    pb = build()
    x = random_state(pb, 1)
    ctx = StepContext(t=0.5, dt=0.1, scheme="be", step=1, history=(x * 0.999,))
    assert block_errors(pb, x, ctx)["rho0_c", "u"] < TOL
    monkeypatch.setattr(StrainEnergy, "rates", no_F)
    assert block_errors(pb, x, ctx)["rho0_c", "u"] > 1e2 * TOL
