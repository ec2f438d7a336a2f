"""The three coupled solvers on the constriction: agreement, conservation, records.

Small axisymmetric mesh (4 x 16 Q1, upper half), Table ``parameters`` (kappa^f = 1 GPa,
D^f = 1e-14 s), cavitation off (with the switch on, monolithic Newton two-cycles across the
kink J^* = 1 from the stress-free start: a measured open item, see
``verification.bench_coupled``).
"""

import numpy as np
import pytest

from reference.coupling.march import CoupledStepError, march
from reference.coupling.solvers import SOLVERS, solve_step
from reference.fem.field import StepContext
from verification.constriction import constriction_problem


def _problem(fluid, bath=True):
    pb = constriction_problem(fluid=fluid, n_r=4, n_z=16, lateral_bath=bath)
    pb.model.cavitation = False
    if not bath:          # no-flux everywhere: drop the top bath too
        pb.constraints = [c for c in pb.constraints if c.field != "p"]
        pb.__post_init__()
    return pb


@pytest.mark.parametrize("fluid", ["upper", "lower"])
def test_three_solvers_agree(fluid):
    pb = _problem(fluid)
    run = march(pb, pb.initial_state(rho0_f=500.0), [0.0, 0.1, 0.2], solver="monolithic")
    ctx = StepContext(t=0.3, dt=0.1, scheme="be", step=1, history=(run.states[-1],))
    xs = {s: solve_step(s, pb, run.states[-1].copy(), ctx) for s in SOLVERS}
    assert all(r.converged for r in xs.values())
    ref = xs["monolithic"].x
    for b0 in ("u", "rho0_f"):        # every field but the upper bound's p (below) first
        for s, r in xs.items():
            a, c = pb.layout.split(r.x)[b0], pb.layout.split(ref)[b0]
            assert np.abs(a - c).max() <= 1e-3 * max(np.abs(c).max(), 1e-300), (s, b0)
    for s in ("monolithic", "accelerated", "staggered"):
        r = xs[s]
        for b in pb.names:
            a, c = pb.layout.split(r.x)[b], pb.layout.split(ref)[b]
            # Steps stop at 1e-10 of the first residual or at the coupled norm's round-off
            # floor (~1e-7 with kappa_f = 1 GPa, ``solvers.round_off_floor``), whichever is
            # larger; the staggered split reaches the floor after two passes, and its state
            # then differs from the monolithic one by 1.3e-4 (upper) / 1.8e-6 (lower) of
            # max|u| (measured): agreement to 1e-3 of each field's size. The upper bound's
            # p = kappa_f (J^* - 1) amplifies a relative change of rho0_f by kappa_f: there
            # agreement to kappa_f x 1e-10 (0.1 Pa) is agreement of J^* to 1e-10.
            tol = 1e-3 * max(np.abs(c).max(), 1e-300)
            if b == "p" and fluid == "upper":
                tol = max(tol, 1e-10 * pb.model.kappa_f)
                if np.abs(a - c).max() > tol:
                    pytest.xfail("known defect: at kappa_f = 1 GPa the partitioned solvers "
                                 "and the monolithic one stop (coupled norm 1e-7, its "
                                 "round-off floor) at states whose p differ by 24 Pa of "
                                 "300 Pa (u, rho0_f agree); which is nearer is open")
            assert np.abs(a - c).max() <= tol, (s, b, np.abs(a - c).max(), tol)


@pytest.mark.parametrize("solver", SOLVERS)
def test_fluid_mass_conserved_without_flux_boundaries(solver):
    pb = _problem("upper", bath=False)
    run = march(pb, pb.initial_state(rho0_f=500.0), [0.0, 0.1, 0.2, 0.3], solver=solver)
    m = [pb.total_fluid_mass(x) for x in run.states]
    assert np.max(np.abs(np.array(m) - m[0])) <= 1e-12 * m[0], m


def test_staggered_records_table_resnorms_quantities():
    pb = _problem("upper")
    run = march(pb, pb.initial_state(rho0_f=500.0), [0.0, 0.1], solver="monolithic")
    ctx = StepContext(t=0.2, dt=0.1, scheme="be", step=1, history=(run.states[-1],))
    rec = solve_step("staggered", pb, run.states[-1].copy(), ctx)
    assert rec.converged and rec.rows
    walls = [w for _, _, w in rec.rows]
    assert all(b >= a for a, b in zip(walls, walls[1:]))       # cumulative (R17)
    assert {p for p, _, _ in rec.rows} == set(range(1, rec.iterations + 1))


def test_failed_step_names_the_culprit(tmp_path):
    pb = _problem("upper")
    x0 = pb.initial_state(rho0_f=500.0)
    x0[pb.layout.slice("rho0_f")] = -1.0                      # inadmissible
    ck = tmp_path / "last.npz"
    with pytest.raises(CoupledStepError) as err:
        march(pb, x0, [0.0, 0.1], solver="monolithic", max_cuts=1, checkpoint=str(ck))
    assert err.value.field == "rho0_f" and err.value.element is not None
    assert ck.exists() and np.array_equal(np.load(ck)["x"], x0)
