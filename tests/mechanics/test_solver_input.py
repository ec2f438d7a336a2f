"""The mechanics solver checks its input where it enters and names the culprit: Dirichlet
conditions, rigid motions left free, missing or mis-shaped fields, the initial state; and a
step that fails near locking reports the largest chain stretch r/L and where."""

from __future__ import annotations

import numpy as np
import pytest

from reference.fem.spaces import box_mesh, rectangle_mesh
from reference.mechanics import TissueModel, WLCCollagen
from reference.mechanics.solver import (
    Dirichlet,
    MechanicsProblem,
    MechanicsSolveError,
    MechanicsSolver,
    required_fields,
)

BOTTOM = lambda x: np.isclose(x[2], 0.0)          # noqa: E731
TOP = lambda x: np.isclose(x[2], 1.0)             # noqa: E731
CLAMP = [Dirichlet(BOTTOM, c, 0.0) for c in range(3)] + [Dirichlet(TOP, 2, 0.05)]


def _solver(dirichlet=CLAMP, fields=None, fluid="none", geometry="3d", **kw):
    mesh = box_mesh(1, origin=(0.5, 0.5, 0.0)) if geometry == "3d" else \
        rectangle_mesh(1, 1, x0=0.5)
    fields = dict(rho0_c=500.0) if fields is None else fields
    return MechanicsSolver(MechanicsProblem(
        mesh=mesh, geometry=geometry, order=1, model=TissueModel(WLCCollagen(), fluid=fluid),
        fields=fields, dirichlet=dirichlet, **kw))


# --------------------------------------------------------------------------- Dirichlet data
@pytest.mark.parametrize("bc, message", [
    (Dirichlet(BOTTOM, 0.5), r"dirichlet\[0\]: Dirichlet component must be an integer in "
                             r"\[0, 3\), got 0.5"),
    (Dirichlet(BOTTOM, True), r"component must be an integer.*got True"),
    (Dirichlet(BOTTOM, 3), r"component must be an integer in \[0, 3\), got 3"),
    (Dirichlet(lambda x: np.flatnonzero(x[2] < 1e-9), 0),
     r"dirichlet\[0\] \(component 0\): 'where' must return a boolean array of shape \(8,\)"),
    (Dirichlet(BOTTOM, 0, lambda x: np.zeros(2)),
     r"dirichlet\[0\] \(component 0\): 'value' must be a scalar or shape \(4,\).*got shape "
     r"\(2,\)"),
    (Dirichlet(BOTTOM, 1, np.nan), r"dirichlet\[0\] \(component 1\): 'value' is not finite "
                                   r"at dof 1, x = \["),
], ids=["half", "bool", "range", "indices", "value-shape", "value-nan"])
def test_bad_dirichlet_condition_is_named(bc, message):
    """Before: component 0.5 built fractional dofs, 'where' returning indices selected the
    wrong dofs silently, a wrong-length value was a bare numpy broadcast error."""
    with pytest.raises(ValueError, match=message):
        _solver([bc])


def test_problem_without_enough_dirichlet_conditions_is_an_error():
    """Before: a MatrixRankWarning-free 'solution' (the singular system solved anyway)."""
    only_z = [Dirichlet(BOTTOM, 2, 0.0), Dirichlet(TOP, 2, 0.05)]
    s = _solver(only_z)
    assert s.free_rigid_motions() == ["translation along x", "translation along y",
                                      "rotation about z"]
    with pytest.raises(ValueError, match=r"leave rigid motions free: translation along x; "
                                         r"translation along y; rotation about z"):
        s.solve()
    with pytest.raises(ValueError, match=r"translation along z; rotation about x; rotation "
                                         r"about y; rotation about z"):
        _solver([]).solve()
    # a line of clamped nodes leaves the rotation about that line: a combination
    edge = lambda x: np.isclose(x[0], 0.5) & np.isclose(x[1], 0.5)   # noqa: E731
    assert _solver([Dirichlet(edge, c) for c in range(3)]).free_rigid_motions() == [
        "-0.5 translation along x + 0.5 translation along y + 1 rotation about z"]
    # axisymmetric: only the axial translation is rigid
    radial = [Dirichlet(lambda x: np.isclose(x[0], 0.5), 0)]
    with pytest.raises(ValueError, match="rigid motions free: translation along z"):
        _solver(radial, geometry="axisymmetric").solve()


def test_enough_dirichlet_conditions_pass_the_rigid_motion_check():
    """Control: the clamped block (3D) and the axially fixed meridian solve."""
    s = _solver()
    assert s.free_rigid_motions() == []
    assert np.isclose(s.solve().u.reshape(-1, 3)[TOP(s.doflocs), 2], 0.05).all()
    axi = [Dirichlet(lambda x: np.isclose(x[1], 0.0), 1)]
    assert _solver(axi, geometry="axisymmetric").free_rigid_motions() == []


# --------------------------------------------------------------------------- fields
def test_missing_field_is_named():
    """Before: fields={} used 1.0 kg/m^3 for every concentration, silently."""
    s = _solver(fields={}, fluid="upper")
    msg = r"fields: 'rho0_c', 'rho0_f' missing: the model needs \('rho0_c', 'rho0_f'\)"
    with pytest.raises(ValueError, match=msg):
        s.solve()
    with pytest.raises(ValueError, match=msg):
        s.residual(np.zeros(s.n_dofs))
    with pytest.raises(ValueError, match=r"'rho0_f' missing"):
        _solver(fields=dict(rho0_c=500.0), fluid="upper").solve()
    with pytest.raises(ValueError, match=r"fields: 'rho0_c' missing"):
        _solver(fields={}, fluid="none").solve()


def test_fields_the_model_does_not_use_are_not_required():
    """Control: the collagen alone and the lower bound need rho0_c only."""
    assert required_fields(TissueModel(WLCCollagen(), fluid="lower")) == ("rho0_c",)
    assert required_fields(TissueModel(WLCCollagen(), fluid="upper")) == ("rho0_c", "rho0_f")
    sol = _solver(fields=dict(rho0_c=500.0), fluid="lower").solve()
    assert np.all(np.isfinite(sol.u))


def test_shapes_are_named():
    with pytest.raises(ValueError, match=r"field 'rho0_c' has shape \(7,\), which does not "
                                         r"broadcast to the quadrature points \(n_elements, "
                                         r"n_points\) = \(1, 8\)"):
        _solver(fields=dict(rho0_c=np.full(7, 500.0)))
    with pytest.raises(ValueError, match=r"axes has shape \(2, 2\)"):
        _solver(axes=np.eye(2))
    with pytest.raises(ValueError, match=r"body_force\(X\) must return shape \(dim, "
                                         r"n_elements, n_points\) = \(3, 1, 8\), got \(2,\)"):
        _solver(body_force=lambda X: np.zeros(2))
    s = _solver()
    with pytest.raises(ValueError, match=r"'u0' must have shape \(24,\) \(one value per dof\),"
                                         r" got shape \(5,\)"):
        s.solve(u0=np.zeros(5))
    with pytest.raises(ValueError, match=r"'n_steps' must be an integer >= 1, got 1.5"):
        s.solve(n_steps=1.5)
    assert s.solve(u0=np.zeros(24), n_steps=1).u.shape == (24,)     # control


# --------------------------------------------------------------------------- locking
def _axial_stretch(stretch, ratio):
    """A meridian pulled along the tendon axis with the collagen resorbed to ``ratio``
    (F^e = F / g grows as g = ratio^(1/3) shrinks: the chains near their contour length)."""
    bcs = [Dirichlet(lambda x: np.isclose(x[1], 0.0), c, 0.0) for c in range(2)]
    bcs.append(Dirichlet(lambda x: np.isclose(x[1], 1.0), 1, stretch - 1.0))
    return MechanicsSolver(MechanicsProblem(
        mesh=rectangle_mesh(2, 2, x0=0.5), geometry="axisymmetric", order=1,
        model=TissueModel(WLCCollagen(), fluid="none"),
        fields=dict(rho0_c=500.0 * ratio, rho0_c_ini=500.0), dirichlet=bcs,
        ramp_growth=False))


def test_failure_near_locking_reports_the_largest_chain_stretch_and_where():
    """Before: "no convergence in 3 iterations ..." and the first rejected trial only."""
    s = _axial_stretch(1.2, 0.7)
    with pytest.raises(MechanicsSolveError) as info:
        s.solve(n_steps=1, max_cuts=0, max_iter=3)
    err = info.value
    cs = err.chain_stretch
    assert 0.98 <= cs["ratio"] < 1.0 and 0 <= cs["element"] < s.asm.n_elements
    assert (f"largest chain stretch r/L = {cs['ratio']:.6g} (near locking at r/L = 1) at "
            f"element {cs['element']}, quadrature point {cs['point']}, X = (") in str(err)
    assert "no convergence in 3 iterations" in str(err)


def test_failure_far_from_locking_reports_r_over_L_without_near_locking():
    """Control: a Newton failure at a moderate stretch is not called near locking."""
    s = _axial_stretch(1.25, 1.0)
    with pytest.raises(MechanicsSolveError) as info:
        s.solve(n_steps=1, max_cuts=0, max_iter=1)
    cs = info.value.chain_stretch
    assert cs["ratio"] < 0.98
    assert "largest chain stretch r/L" in str(info.value)
    assert "near locking" not in str(info.value)
