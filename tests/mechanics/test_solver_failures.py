"""Bad input and failure paths: step cutting, errors naming element and step, atomic VTU."""

from __future__ import annotations

import os

import meshio
import numpy as np
import pytest

from reference.mechanics.solver import (
    Dirichlet,
    MechanicsProblem,
    MechanicsSolveError,
    MechanicsSolver,
)
from reference.fem.spaces import box_mesh, rectangle_mesh
from reference.mechanics import TissueModel, WLCCollagen


def _stretch_problem(stretch: float, *, geometry="3d", fluid="none"):
    """A WLC block pulled along the tendon axis N_3 = e_z to ``stretch`` (bottom clamped)."""
    if geometry == "3d":
        mesh = box_mesh(2, origin=(0.5, 0.5, 0.0))
        bcs = [Dirichlet(lambda x: np.isclose(x[2], 0.0), c, 0.0) for c in range(3)]
        bcs.append(Dirichlet(lambda x: np.isclose(x[2], 1.0), 2, stretch - 1.0))
    else:
        mesh = rectangle_mesh(2, 2, x0=0.5)
        bcs = [Dirichlet(lambda x: np.isclose(x[1], 0.0), c, 0.0) for c in range(2)]
        bcs.append(Dirichlet(lambda x: np.isclose(x[1], 1.0), 1, stretch - 1.0))
    return MechanicsSolver(MechanicsProblem(
        mesh=mesh, geometry=geometry, order=1, model=TissueModel(WLCCollagen(), fluid=fluid),
        fields=dict(rho0_c=500.0, rho0_c_ini=500.0), dirichlet=bcs))


def test_failed_step_is_cut_and_then_converges():
    """Stretch 1.25 along N_3 in one step with at most 4 Newton iterations per step: the
    full step fails (it needs 5), halving rescues it and the final state is exact on top."""
    s = _stretch_problem(1.25)
    sol = s.solve(n_steps=1, max_cuts=8, max_iter=4)
    assert sol.cuts >= 1 and sol.loads[-1] == 1.0 and len(sol.loads) >= 2
    top = np.isclose(s.doflocs[2], 1.0)
    assert np.allclose(sol.u.reshape(-1, 3)[top, 2], 0.25)


def test_same_step_without_cuts_raises_naming_the_step():
    s = _stretch_problem(1.25)
    with pytest.raises(MechanicsSolveError) as info:
        s.solve(n_steps=1, max_cuts=0, max_iter=4)
    err = info.value
    assert err.step == 1 and err.load == 1.0 and "load step 1" in str(err)


def _resorbed_block(ratio):
    """A clamped WLC block whose collagen is resorbed to ``ratio`` rho0_c_ini: F^gc shrinks,
    F^e = F / g grows and the chains lock once g < r0/L (ratio < 0.654)."""
    mesh = box_mesh(2, origin=(0.5, 0.5, 0.0))
    lo, hi = mesh.p.min(axis=1)[:, None], mesh.p.max(axis=1)[:, None]
    clamped = lambda x: np.any(np.isclose(x, lo) | np.isclose(x, hi), axis=0)
    bcs = [Dirichlet(clamped, c, 0.0) for c in range(3)]
    return MechanicsSolver(MechanicsProblem(
        mesh=mesh, geometry="3d", order=1, model=TissueModel(WLCCollagen(), fluid="none"),
        fields=dict(rho0_c=500.0 * ratio, rho0_c_ini=500.0),
        dirichlet=bcs))


def test_locked_chains_cut_the_step_then_stop_with_element_and_reason():
    s = _resorbed_block(0.6)
    with pytest.raises(MechanicsSolveError) as info:
        s.solve(n_steps=1, max_cuts=3)
    err = info.value
    assert err.element is not None and 0 <= err.element < s.asm.n_elements
    assert "contour length" in err.reason and f"element: {err.element}" in str(err)


def test_inverted_element_stops_with_the_element():
    """Pushing the top face 1.2 below the bottom (height 1) must invert elements."""
    s = _stretch_problem(-0.2, fluid="lower")
    with pytest.raises(MechanicsSolveError) as info:
        s.solve(n_steps=2, max_cuts=2)
    assert info.value.element is not None
    assert info.value.step >= 1


def test_locate_bad_element_finds_the_inverted_one():
    s = _stretch_problem(1.1)
    u = np.zeros(s.n_dofs)
    e = 5
    dofs = s.asm.edofs[e].reshape(-1, 3)
    u[dofs[-1, 2]] = -3.0            # one vertex of element 5 pushed through the element
    elem, why = s.locate_bad_element(u, 1.0)
    assert "det F" in why and np.any(s.asm.edofs[elem].reshape(-1, 3)[:, 2] == dofs[-1, 2])
    with pytest.raises(ValueError, match="inverted"):
        s.residual(u)


# ----------------------------------------------------------------------- output

def test_write_vtu_is_complete_and_atomic(tmp_path):
    s = _stretch_problem(1.05, fluid="lower")
    sol = s.solve(n_steps=1)
    path = tmp_path / "out.vtu"
    s.write_vtu(str(path), sol.u)
    m = meshio.read(path)
    assert m.point_data["displacement"].shape == (s.problem.mesh.p.shape[1], 3)
    assert np.isclose(m.point_data["displacement"][:, 2].max(), 0.05)
    J = m.cell_data["J"][0]
    assert J.shape == (s.asm.n_elements,) and np.all(J > 1.0)
    assert m.cell_data["sigma"][0].shape == (s.asm.n_elements, 9)
    assert os.listdir(tmp_path) == ["out.vtu"]


def test_write_vtu_failure_leaves_nothing(tmp_path, monkeypatch):
    s = _stretch_problem(1.05, fluid="lower")
    sol = s.solve(n_steps=1)

    def broken(*a, **k):
        with open(a[0], "w") as f:
            f.write("half")
        raise OSError("disk full")
    monkeypatch.setattr(meshio, "write", broken)
    with pytest.raises(OSError):
        s.write_vtu(str(tmp_path / "out.vtu"), sol.u)
    assert os.listdir(tmp_path) == []


# ----------------------------------------------------------------------- bad input

def test_bad_input_raises_naming_the_parameter():
    mesh = box_mesh(1)
    model = TissueModel(WLCCollagen(), fluid="none")
    with pytest.raises(ValueError, match="component"):
        MechanicsSolver(MechanicsProblem(mesh=mesh, geometry="3d", order=1, model=model,
                                         dirichlet=[Dirichlet(lambda x: x[0] < 1e-9, 3)]))
    with pytest.raises(ValueError, match="selects no dof"):
        MechanicsSolver(MechanicsProblem(mesh=mesh, geometry="3d", order=1, model=model,
                                         dirichlet=[Dirichlet(lambda x: x[0] > 5, 0)]))
    with pytest.raises(ValueError, match="rho0_c"):
        MechanicsSolver(MechanicsProblem(mesh=mesh, geometry="3d", order=1, model=model,
                                         fields=dict(rho0_c=-1.0)))
    with pytest.raises(ValueError, match="formulation"):
        MechanicsProblem(mesh=mesh, geometry="3d", order=1, model=model, formulation="mixed")
    with pytest.raises(ValueError, match="geometry"):
        MechanicsSolver(MechanicsProblem(mesh=rectangle_mesh(1, 1), geometry="3d", order=1,
                                         model=model))
    with pytest.raises(ValueError, match="r > 0|R"):
        MechanicsSolver(MechanicsProblem(mesh=rectangle_mesh(1, 1, x0=-0.5),
                                         geometry="axisymmetric", order=1, model=model))
    with pytest.raises(ValueError, match="fluid"):
        TissueModel(WLCCollagen(), fluid="middle")
    with pytest.raises(ValueError, match="u must have shape"):
        MechanicsSolver(MechanicsProblem(mesh=mesh, geometry="3d", order=1,
                                         model=model)).residual(np.zeros(5))
