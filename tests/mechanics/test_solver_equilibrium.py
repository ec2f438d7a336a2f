"""MechanicsSolver.solve holds each step to equilibrium in force units (eq_rtol)."""

import numpy as np

from reference.mechanics.solver import MechanicsProblem, MechanicsSolver
from verification.scenes import _fe_model, _fields, _grip_conditions, uniaxial_mesh
from verification.uniaxial import UniaxialCase


def _upper_bound_uniaxial(stretch=1.1):
    # the case in which the first-residual test alone was measured loose (6.6e-5 relative
    # stress): the upper-bound fluid at kappa_f = 1 GPa makes k_D ~ 5e4 x the network's
    case = UniaxialCase(coupling="upper")
    mesh = uniaxial_mesh("axisymmetric")
    length, radius = float(np.ptp(mesh.p[1])), float(np.max(mesh.p[0]))
    problem = MechanicsProblem(mesh=mesh, geometry="axisymmetric", order=1,
                               model=_fe_model(case), fields=_fields(case),
                               dirichlet=_grip_conditions("axisymmetric", stretch, length,
                                                          radius),
                               formulation="fbar", ramp_growth=False)
    return MechanicsSolver(problem)


def test_solve_reaches_equilibrium_in_force_units():
    solver = _upper_bound_uniaxial()
    sol = solver.solve(n_steps=4)
    err, scale = solver.equilibrium_error(sol.u)
    # 1e-10 of the solution's force scale (or the round-off floor, far below here)
    assert err <= 1e-10 * scale, f"out of balance {err:.3e} N of {scale:.3e} N"


def test_first_residual_test_alone_is_looser():
    # negative control: without the equilibrium test the same solve stops earlier
    solver = _upper_bound_uniaxial()
    sol = solver.solve(n_steps=4, eq_rtol=None)
    err, _ = solver.equilibrium_error(sol.u)
    tight = _upper_bound_uniaxial()
    sol_t = tight.solve(n_steps=4)
    err_t, _ = tight.equilibrium_error(sol_t.u)
    assert err > 10 * err_t, f"loose {err:.3e} N vs tight {err_t:.3e} N"


def test_every_step_records_its_equilibrium():
    solver = _upper_bound_uniaxial()
    sol = solver.solve(n_steps=4)
    assert len(sol.equilibrium) == len(sol.loads) == 4
    assert all(err <= target for err, target in sol.equilibrium)
