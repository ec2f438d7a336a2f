"""The lumped storage of the fluid and collagen balances (``CoupledProblem(storage=
"lumped")``, module docstring of ``reference.coupling.problem``): every block of its
Jacobian against central differences of its residual (``fd_check``) with negative controls
(a dropped block, the consistent blocks under the lumped residual), the default unchanged bit
for bit, the discrete source balance and mass conservation, and the property it is for: next
to a held bath without transport the consistent mass drives rho0^f below 400 and consumes
collagen (Pi^c = k^f (rho0^f - 400) < 0), the lumped one does not (register R93)."""

import numpy as np
import pytest

from reference.coupling.march import march
from reference.coupling.problem import Constraint, CoupledProblem
from reference.coupling.species import FirstOrderFluid, MichaelisMenten, Solute
from reference.fem.field import StepContext
from reference.fem.spaces import rectangle_mesh
from reference.mechanics import TissueModel, WLCCollagen

from ..wrong_laws import LeakyFirstOrder
from . import fd_check
from .test_lower_bound_options import SCALE, TOL, L, random_state, top


def build(*, storage="lumped", flux="mean-stress", growth="collagen", bath="reference",
          order=1, n=3, formulation="fbar", reactions=None, rho0_f_bath=True, D_f=1e-10,
          mesh=None):
    model = TissueModel(WLCCollagen(), fluid="lower", kappa_f=2e4, cavitation=True,
                        lower_flux=flux, lower_growth=growth)
    cons = [Constraint("u", lambda X: np.isclose(X[1], 0.0), 0.0, 1)]
    if bath == "p":
        cons.append(Constraint("p", top, -300.0))
    elif rho0_f_bath:
        cons.append(Constraint("rho0_f", top, 410.0, current=(bath == "current")))
    return CoupledProblem(mesh=mesh or rectangle_mesh(n, n, lx=L, ly=L, x0=2e-4),
                          geometry="axisymmetric", order=order, model=model, D_f=D_f,
                          fields={"rho0_c": 500.0, "rho0_c_ini": 500.0, "rho0_f_sat": 400.0},
                          constraints=cons, formulation=formulation, collagen=True,
                          storage=storage,
                          reactions=reactions or (FirstOrderFluid(k_f=0.07, rho0_f_ini=400.0),))


CTX_HIST = 0.999


def errors(pb, x, drop=()):
    ctx = StepContext(t=0.5, dt=0.1, scheme="be", step=1, history=(x * CTX_HIST,))
    return fd_check.block_errors(pb, x, ctx, SCALE, drop)


CASES = {  # name: (build kwargs, a block the lumped storage changes: the control drops it)
    "LB-a, reference bath": (dict(), ("rho0_c", "rho0_f")),
    "LB-c, p bath": (dict(flux="fluid", bath="p"), ("rho0_f", "rho0_f")),
    "LB-c, product, current bath, Q2": (dict(flux="fluid", growth="product", bath="current",
                                             order=2, n=2), ("rho0_c", "rho0_c")),
    "LB-a, product, plain": (dict(growth="product", formulation="plain"),
                             ("rho0_c", "rho0_f")),
}


@pytest.mark.parametrize("name", CASES)
def test_every_lumped_block_matches_central_differences(name):
    kw, _ = CASES[name]
    pb = build(**kw)
    errs = errors(pb, random_state(pb))
    assert max(errs.values()) < TOL, {k: f"{v:.2e}" for k, v in errs.items()}


@pytest.mark.parametrize("name", CASES)
def test_negative_control_a_dropped_lumped_block_is_detected(name):
    kw, pair = CASES[name]
    pb = build(**kw)
    errs = errors(pb, random_state(pb), drop=(pair,))
    assert errs[pair] > 1e3 * TOL, errs[pair]


def test_negative_control_the_consistent_blocks_under_the_lumped_residual(monkeypatch):
    """The lumped residual with the consistent Jacobian (a wrong block, not a missing one):
    the storage and source blocks of both balances are caught, the rest still match."""
    pb, pc = build(), build(storage="consistent")
    x = random_state(pb)
    monkeypatch.setattr(pb, "jacobian", pc.jacobian)
    errs = errors(pb, x)
    for pair in (("rho0_f", "rho0_f"), ("rho0_c", "rho0_f"), ("rho0_c", "rho0_c")):
        assert errs[pair] > 1e3 * TOL, (pair, errs[pair])
    for pair in (("u", "u"), ("p", "u"), ("rho0_f", "p"), ("rho0_f", "u")):
        assert errs[pair] < TOL, (pair, errs[pair])


def test_default_storage_is_the_consistent_form_bit_for_bit():
    """Omitting ``storage`` and ``storage="consistent"`` give the same residual and Jacobian
    bit for bit; control: the lumped form changes both."""
    ctx = StepContext(t=0.5, dt=0.1, scheme="be", step=1, history=())
    mesh = rectangle_mesh(3, 3, lx=L, ly=L, x0=2e-4)

    def problem(**opts):
        return CoupledProblem(
            mesh=mesh, geometry="axisymmetric", order=1,
            model=TissueModel(WLCCollagen(), fluid="lower", kappa_f=2e4), D_f=1e-10,
            fields={"rho0_c": 500.0, "rho0_c_ini": 500.0, "rho0_f_sat": 400.0},
            constraints=[Constraint("u", lambda X: np.isclose(X[1], 0.0), 0.0, 1),
                         Constraint("rho0_f", top, 410.0)], collagen=True,
            reactions=(FirstOrderFluid(k_f=0.07, rho0_f_ini=400.0),), **opts)
    a, b, c = problem(), problem(storage="consistent"), problem(storage="lumped")
    x = random_state(a)
    Ra, Rb, Rc = a.residual(x, ctx), b.residual(x, ctx), c.residual(x, ctx)
    assert all(np.array_equal(Ra[k], Rb[k]) for k in Ra)
    Ka, Kb, Kc = a.jacobian(x, ctx), b.jacobian(x, ctx), c.jacobian(x, ctx)
    assert np.array_equal(Ka.data, Kb.data) and np.array_equal(Ka.indices, Kb.indices)
    assert not np.allclose(Ra["rho0_f"], Rc["rho0_f"], rtol=1e-3, atol=0)
    assert not np.allclose(Ra["rho0_c"], Rc["rho0_c"], rtol=1e-3, atol=0)
    assert np.array_equal(Ra["u"], Rc["u"]) and np.array_equal(Ra["p"], Rc["p"])
    assert abs((Kc - Ka).sum()) > 0


@pytest.mark.parametrize("storage", ["lumped", "consistent"])
def test_sourcebalance_holds_discretely_fluid_plus_collagen_conserved(storage):
    """No flux across the boundary (no bath): at any state the sum of all fluid and
    collagen rows is d/dt (total fluid + collagen) (the flux rows sum to zero, the sources
    cancel: sum_a m_a (Pi^f_a + Pi^c_a) = 0); control: a leaky source (Pi^c = -0.9 Pi^f)
    misses by a tenth of the sink's consumption."""
    for leaky in (False, True):
        r = (LeakyFirstOrder if leaky else FirstOrderFluid)(k_f=0.07, rho0_f_ini=400.0)
        pb = build(storage=storage, rho0_f_bath=False, reactions=(r,))
        x = random_state(pb)
        xh = random_state(pb, seed=2)
        dt = 0.1
        ctx = StepContext(t=0.5, dt=dt, scheme="be", step=1, history=(xh,))
        R = pb.residual(x, ctx)
        m1, m0 = pb.total_masses(x), pb.total_masses(xh)
        rate = (m1["f"] + m1["c"] - m0["f"] - m0["c"]) / dt
        total = float(R["rho0_f"].sum() + R["rho0_c"].sum())
        if not leaky:
            assert abs(total - rate) <= 1e-11 * abs(rate), (total, rate)
        else:
            consumed = 0.07 * float(np.einsum("eq,eq->", pb.asm.w, np.einsum(
                "eqa,ea->eq", pb.asm.N, pb.layout.split(x)["rho0_f"][pb.sdofs]) - 400.0))
            assert abs((total - rate) - 0.1 * consumed) <= 1e-9 * abs(consumed), (
                total - rate, consumed)


def test_lumped_storage_refuses_reactions_it_cannot_evaluate_at_the_nodes():
    with pytest.raises(ValueError, match="storage must be one of"):
        build(storage="diagonal")
    model = TissueModel(WLCCollagen(), fluid="lower", kappa_f=2e4)
    with pytest.raises(ValueError, match="storage='lumped'.*MichaelisMenten"):
        CoupledProblem(mesh=rectangle_mesh(2, 2, lx=L, ly=L, x0=2e-4),
                       geometry="axisymmetric", order=1, model=model, D_f=1e-10,
                       fields={"rho0_c": 500.0, "rho0_f_sat": 400.0}, collagen=True,
                       solute=Solute(D=1e-9), storage="lumped",
                       reactions=(MichaelisMenten(rho_cell=1.0, k_max=1.0, rho_s_m=1.0),))


def _bathed_strip(storage):
    """A column 1 element wide, 8 high, rho0^f = 410 held at the top, no transport
    (D^f = 1e-30 s), four BE steps of 5 s: every free node obeys its storage and the sink
    only."""
    pb = build(storage=storage, D_f=1e-30, mesh=rectangle_mesh(1, 8, lx=L / 8, ly=L, x0=2e-4))
    x0 = pb.initial_state(rho0_f=400.0, rho0_c=500.0)
    x0[pb.layout.slice("rho0_f")][pb.constrained["rho0_f"]] = 410.0
    run = march(pb, x0, np.linspace(0.0, 20.0, 5), solver="monolithic")
    parts = pb.layout.split(run.states[-1])
    free = np.setdiff1d(np.arange(pb.n_scalar), pb.constrained["rho0_f"])
    return parts["rho0_f"][free], parts["rho0_c"][free], parts["rho0_c"]


def test_consistent_mass_undershoots_400_next_to_a_bath_the_lumped_one_does_not():
    """R93's seed of the LB-c collapse on a small problem. Consistent: a node next to the
    bath falls below 400 (the bath node's k^f M_ab (410 - 400) > 0 in its row) and its
    collagen below 500; lumped: the free nodes stay at 400 and the collagen at 500 (to the
    solver's tolerance), while the bath node's own collagen grows (its row keeps its
    source: 500 + k^f 10 t = 514 at 20 s). The consistent run is the control."""
    rf, rc, _ = _bathed_strip("consistent")
    assert rf.min() < 400.0 - 0.5 and rc.min() < 500.0 - 0.5, (rf.min(), rc.min())
    rf, rc, c_all = _bathed_strip("lumped")
    assert rf.min() > 400.0 - 1e-6 and rc.min() > 500.0 - 1e-6, (rf.min(), rc.min())
    assert np.isclose(c_all.max(), 500.0 + 0.07 * 10.0 * 20.0, rtol=1e-9), c_all.max()


def test_lumped_fluid_source_and_forcings_match_central_differences():
    """The upper bound without collagen, a nonlinear ``fluid_source`` (evaluated at the
    nodes when lumped) and the given forcings (load vectors): every block against central
    differences; control: the source's diagonal block dropped."""
    from .test_jacobian import random_state as upper_state

    mesh = rectangle_mesh(3, 3, lx=L, ly=L, x0=2e-4)
    pb = CoupledProblem(
        mesh=mesh, geometry="axisymmetric", order=1,
        model=TissueModel(WLCCollagen(), fluid="upper", kappa_f=2e4), D_f=1e-10,
        fields={"rho0_c": 500.0, "rho0_c_ini": 500.0, "rho0_f_sat": 500.0},
        constraints=[Constraint("u", lambda X: np.isclose(X[1], 0.0), 0.0, 1),
                     Constraint("p", top, 0.0)], storage="lumped",
        fluid_source=lambda r, X, t: (-0.07 * (r - 500) ** 2 / 500 * (1 + 1e3 * X[0]),
                                      -0.14 * (r - 500) / 500 * (1 + 1e3 * X[0])),
        fluid_forcing=lambda X, t: 0.3 * np.sin(4e3 * X[1]))
    x = upper_state(pb, 3)
    errs = errors(pb, x)
    assert max(errs.values()) < TOL, {k: f"{v:.2e}" for k, v in errs.items()}
    R = pb.residual(x, StepContext(t=0.5, dt=0.1, scheme="be", step=1, history=(x,)))
    pc = CoupledProblem(**{**{f: getattr(pb, f) for f in (
        "mesh", "geometry", "order", "model", "D_f", "fields", "constraints",
        "fluid_source", "fluid_forcing")}, "storage": "consistent"})
    Rc = pc.residual(x, StepContext(t=0.5, dt=0.1, scheme="be", step=1, history=(x,)))
    assert not np.allclose(R["rho0_f"], Rc["rho0_f"], rtol=1e-3, atol=0)
    bad = errors(pb, x, drop=(("rho0_f", "rho0_f"),))
    assert bad["rho0_f", "rho0_f"] > 1e3 * TOL
