"""Input of the coupled problem checked, naming the culprit: at construction, the
component of each constraint (an integer in range, not a bool or a float); before any
solver computes, the rigid motions the constraints on u leave free (the mechanics solver's
own check); and an initial state of the wrong length (the field and the expected shape).
Each check has a control: the valid input builds, solves, and gives the expected dofs or
state.
"""

from __future__ import annotations

import numpy as np
import pytest

import reference.coupling.problem as problem_module
import reference.mechanics.solver as mechanics_solver
from reference.coupling import SOLVERS, Constraint, CoupledProblem, Solute, march, solve_step
from reference.fem.field import StepContext
from reference.fem.spaces import box_mesh, rectangle_mesh
from reference.mechanics import TissueModel, WLCCollagen

L = 1e-3                                          # m, side of the meridian and of the box
AXIS = lambda X: np.isclose(X[0], 0.0)            # noqa: E731
SIDE = lambda X: np.isclose(X[0], L)              # noqa: E731
BOTTOM = lambda X: np.isclose(X[1], 0.0)          # noqa: E731
TOP = lambda X: np.isclose(X[1], L)               # noqa: E731
BATH = Constraint("p", TOP, 0.0)
HELD = [Constraint("u", AXIS, 0.0, 0), Constraint("u", BOTTOM, 0.0, 1), BATH]


def build(constraints=HELD, geometry="axisymmetric", **kw):
    mesh = (rectangle_mesh(2, 2, lx=L, ly=L) if geometry == "axisymmetric"
            else box_mesh(1, lengths=(L, L, L)))
    return CoupledProblem(mesh=mesh, geometry=geometry, order=1,
                          model=TissueModel(WLCCollagen(), fluid="upper", kappa_f=2e4),
                          D_f=1e-14, fields={"rho0_c": 500.0, "rho0_f_sat": 500.0},
                          constraints=list(constraints), **kw)


# --------------------------------------------------------------------------- components
@pytest.mark.parametrize("field, component, message", [
    ("u", 0.5, r"constraints\[1\] \(field 'u'\): component must be an integer in \[0, 2\) "
               r"for u, got 0\.5"),
    ("u", 1.0, r"constraints\[1\] \(field 'u'\): component must be an integer.*got 1\.0"),
    ("u", True, r"constraints\[1\] \(field 'u'\): component must be an integer.*got True"),
    ("u", np.True_, r"constraints\[1\] \(field 'u'\): component must be an integer.*got "
                    r"(np\.)?True_?"),
    ("u", 2, r"constraints\[1\] \(field 'u'\): component must be an integer in \[0, 2\) "
             r"for u, got 2"),
    ("u", -1, r"constraints\[1\] \(field 'u'\): component must be an integer.*got -1"),
    ("u", "1", r"constraints\[1\] \(field 'u'\): component must be an integer.*got '1'"),
    ("rho0_f", 1, r"constraints\[1\] \(field 'rho0_f'\): component must be 0 for the scalar "
                  r"field 'rho0_f', got 1"),
], ids=["half", "float-integer", "bool", "numpy-bool", "range", "negative", "string",
        "scalar-field"])
def test_constraint_component_must_be_an_integer(field, component, message):
    """Before: component 0.5 was accepted and built the dofs [0.5, 6.5, 12.5] (march then
    failed with a raw IndexError), True was taken as component 1."""
    cons = [HELD[0], Constraint(field, BOTTOM, 0.0 if field == "u" else 500.0, component),
            *HELD[1:]]
    with pytest.raises(ValueError, match=message):
        build(cons)


@pytest.mark.parametrize("component", [1, np.int64(1)], ids=["int", "numpy-int"])
def test_valid_constraint_components_build_the_expected_dofs(component):
    """Control: an integer component (a Python or a numpy integer) is kept, and the held
    dofs are integers: u_z (component 1) at the bottom nodes, u_r at the axis nodes."""
    pb = build([Constraint("u", AXIS, 0.0, 0), Constraint("u", BOTTOM, 0.0, component), BATH])
    locs = pb.asm.basis.doflocs
    want = np.union1d(2 * np.flatnonzero(AXIS(locs)), 2 * np.flatnonzero(BOTTOM(locs)) + 1)
    assert pb.constrained["u"].dtype.kind == "i"
    np.testing.assert_array_equal(pb.constrained["u"], want)


def test_other_constraint_errors_name_the_constraint():
    with pytest.raises(ValueError, match=r"constraints\[3\]: constraint field must be one "
                                         r"of .*got 'rho_s'"):
        build([*HELD, Constraint("rho_s", TOP, 1.0)])
    with pytest.raises(ValueError, match=r"constraints\[0\]: constraint on 'u' \(component "
                                         r"0\) selects no dof"):
        build([Constraint("u", lambda X: X[0] < -1.0, 0.0, 0), *HELD])


# --------------------------------------------------------------------------- rigid motions
def _ctx(x0):
    return StepContext(t=0.1, dt=0.1, scheme="be", step=1, history=(x0,))


def _refused_before_computing(pb, monkeypatch, message):
    """Every way to solve ``pb`` raises ``message`` before a residual or a Jacobian."""
    calls = []
    monkeypatch.setattr(pb, "residual", lambda *a, **k: calls.append("residual"))
    monkeypatch.setattr(pb, "jacobian", lambda *a, **k: calls.append("jacobian"))
    x0 = pb.initial_state(rho0_f=500.0)
    for solver in SOLVERS:
        with pytest.raises(ValueError, match=message):
            solve_step(solver, pb, x0.copy(), _ctx(x0))
    with pytest.raises(ValueError, match=message):
        march(pb, x0, [0.0, 0.1])
    assert calls == []


def test_free_rigid_motion_is_an_error(monkeypatch):
    """Before: an axisymmetric problem with u_r held only (the axial translation free)
    marched with the monolithic solver, reported convergence and returned an arbitrary
    u_z. Now every solver refuses it before computing, with the mechanics solver's wording
    (as ``MechanicsSolver.solve`` does; building the problem for its residual alone stays
    possible)."""
    radial_only = build([Constraint("u", AXIS, 0.0, 0), Constraint("u", SIDE, -1e-5, 0),
                         BATH])
    assert radial_only.free_rigid_motions() == ["translation along z"]
    _refused_before_computing(radial_only, monkeypatch,
                              r"^constraints: the constraints on u leave rigid motions free: "
                              r"translation along z \(the tangent is singular; constrain "
                              r"them\)$")
    assert build([BATH]).free_rigid_motions() == ["translation along z"]   # no u constraint
    # 3D: u_z held on the bottom face alone leaves both lateral translations and the
    # rotation about z free
    bottom_z = build([Constraint("u", lambda X: np.isclose(X[2], 0.0), 0.0, 2),
                      Constraint("p", lambda X: np.isclose(X[2], L), 0.0)], geometry="3d")
    assert bottom_z.free_rigid_motions() == ["translation along x", "translation along y",
                                             "rotation about z"]
    with pytest.raises(ValueError, match=r"leave rigid motions free: translation along x; "
                                         r"translation along y; rotation about z \("):
        bottom_z.check_rigid_motions()


def test_constraints_that_remove_every_rigid_motion_pass():
    """Control: the same problems with the motion held (axisymmetric: a bottom u_z; 3D:
    the bottom face clamped) pass the check, and the axisymmetric one takes a step."""
    pb = build([Constraint("u", AXIS, 0.0, 0), Constraint("u", SIDE, -1e-5, 0),
                Constraint("u", BOTTOM, 0.0, 1), BATH])
    assert pb.free_rigid_motions() == []
    pb.check_rigid_motions()
    x0 = pb.initial_state(rho0_f=500.0)
    rec = solve_step("monolithic", pb, x0.copy(), _ctx(x0))
    assert rec.converged, rec
    clamp = [Constraint("u", lambda X: np.isclose(X[2], 0.0), 0.0, c) for c in range(3)]
    pb3 = build(clamp + [Constraint("p", lambda X: np.isclose(X[2], L), 0.0)], geometry="3d")
    assert pb3.free_rigid_motions() == []


def test_rigid_motion_check_is_the_mechanics_solvers(monkeypatch):
    """One check, not two copies: the coupled problem calls the function the mechanics
    solver uses, with the u dofs its constraints hold."""
    assert problem_module.free_rigid_motions is mechanics_solver.free_rigid_motions
    calls = []

    def spy(doflocs, geometry, dofs):
        calls.append((geometry, np.array(dofs)))
        return mechanics_solver.free_rigid_motions(doflocs, geometry, dofs)
    monkeypatch.setattr(problem_module, "free_rigid_motions", spy)
    pb = build()
    pb.check_rigid_motions()
    assert len(calls) == 1 and calls[0][0] == "axisymmetric"
    np.testing.assert_array_equal(calls[0][1], pb.constrained["u"])


# --------------------------------------------------------------------------- initial state
def test_initial_state_wrong_length_is_named():
    """Before: a bare numpy 'operands could not be broadcast ... (3,) and requested shape
    (9,)' naming neither the argument nor the field."""
    pb = build(solute=Solute(D=1e-10))
    n, n_u = pb.n_scalar, pb.layout.sizes[0]
    assert (n, n_u) == (9, 18)                      # 2 x 2 Q1: 9 nodes, (u_r, u_z) at each
    for name in ("rho0_f", "p", "rho_s"):
        kw = {"rho0_f": 500.0, name: np.ones(3)}
        with pytest.raises(ValueError, match=rf"^initial_state: {name} has shape \(3,\); "
                                             rf"field '{name}' needs a scalar or shape "
                                             rf"\(9,\) \(one per node of the scalar space\)$"):
            pb.initial_state(**kw)
    with pytest.raises(ValueError, match=r"initial_state: u has shape \(9,\); field 'u' needs "
                                         r"a scalar or shape \(18,\) \(one per displacement "
                                         r"dof, interleaved by component\)"):
        pb.initial_state(rho0_f=500.0, u=np.zeros(9))
    with pytest.raises(ValueError, match=r"initial_state: rho0_f\(X\) returned shape \(2, 9\);"
                                         r" field 'rho0_f' needs a scalar or shape \(9,\)"):
        pb.initial_state(rho0_f=lambda X: 500.0 + 0.0 * X)


def test_initial_state_of_the_right_length_is_kept():
    """Control: a scalar, a callable of X and arrays of the right length give the state."""
    pb = build(solute=Solute(D=1e-10))
    X = pb.asm.basis.doflocs
    u = np.arange(pb.layout.sizes[0], dtype=float) * 1e-9
    x = pb.initial_state(rho0_f=lambda X: 500.0 + X[1], p=np.full(9, 2.0), u=u, rho_s=1.5)
    parts = pb.layout.split(x)
    np.testing.assert_array_equal(parts["rho0_f"], 500.0 + X[1])
    np.testing.assert_array_equal(parts["p"], 2.0)
    np.testing.assert_array_equal(parts["u"], u)
    np.testing.assert_array_equal(parts["rho_s"], 1.5)
