"""Focused tests for laws that the rest of the suite left unchecked, each found by a mutant of
``verification.mutants`` that survived it (the mutant's name is in the test's docstring).
"""

from __future__ import annotations

import numpy as np

from reference.coupling.march import march
from reference.coupling.solvers import CoupledNorm, round_off_floor, solve_step
from reference.fem.field import StepContext
from verification.constriction import constriction_problem

INNER = 0.1   # reference.coupling.solvers.staggered's default: one decade below the step


def test_staggered_sub_solves_stop_a_decade_below_the_step_test():
    """Kills ``staggered-inner-x10``. The split's sub-solves must converge each block to
    0.1 tau_b (never below its round-off floor), so that the residual after a pass measures
    the coupling error and not what a sub-solve left (``reference.coupling.solvers``). With
    quadratic convergence a sub-solve usually lands far below either test, so the law shows
    only where Newton converges slowly: the constriction with the (cavitation) kink (4 x 16
    Q1 upper bound, BE step 0.2 -> 0.3 s), where the mechanics sub-solves end at <= 1.2e-4
    tau_u and, with the sub-solves stopped at tau_u instead, one ends at 0.41 tau_u."""
    pb = constriction_problem(fluid="upper", n_r=4, n_z=16, lateral_bath=True)
    pb.model.cavitation = True
    t = np.array([0.0, 0.1, 0.2])
    x0 = march(pb, pb.initial_state(rho0_f=500.0), t, solver="monolithic").states[-1]
    ctx = StepContext(t=0.3, dt=0.1, scheme="be", step=1, history=(x0,))
    rec = solve_step("staggered", pb, x0.copy(), ctx)
    assert rec.converged and rec.iterations > 5
    scales = pb.residual_scales(x0, ctx)
    floor = round_off_floor(pb, x0, ctx, CoupledNorm(pb, scales))["u"]
    bound = max(INNER * rec.tolerances["u"], floor) * scales["u"]
    last = {}
    for k, r_u, _ in rec.rows:        # the mechanics residual after each Newton iteration
        last[k] = r_u
    assert len(last) == rec.iterations
    ends = np.array([last[k] for k in sorted(last)])
    assert np.all(ends <= bound), (ends / bound).max()
