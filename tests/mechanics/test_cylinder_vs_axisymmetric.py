"""3D O-grid cylinder against the axisymmetric (r, z) formulation on an axisymmetric load.

Load case: a constriction u_r = -0.1 R sin(pi Z / H) imposed on the lateral surface of a
cylinder of the tendon's radius R and height H = 4 R (shorter than the 12 mm tendon so
that three 3D refinements stay cheap; the mesh family and the formulation are the same),
bottom face u_z = 0, top face traction free; collagen with the lower-bound fluid
(``(equalpr)``; smooth, so Newton's cost does not depend on the cavitation kink), F-bar,
Q1. The functional compared is the axial displacement of the top face's centre, which the
constriction pushes up.

Both discretisations converge at order 2 in h (Q1 energy-norm functionals, and the
3D polygonal section's O(h^2) geometry error) to the same continuum value, so their
difference D(h) = |u_3d - u_axi| on matching grids (n_r, n_z) must fall at about order 2.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from reference.mechanics.solver import Dirichlet, MechanicsProblem, MechanicsSolver
from reference.fem.meshes import axisymmetric_mesh, cylinder_mesh
from reference.mechanics import TissueModel, WLCCollagen
from reference.parameters import GEOMETRY
from verification.convergence import observed_orders

R = GEOMETRY.radius
H = 4 * R
STRAIN = 0.1
TOL = 1e-9  # relative tolerance for selecting boundary nodes


def _radial(z: np.ndarray) -> np.ndarray:
    return -STRAIN * R * np.sin(np.pi * z / H)


def top_centre_lift(geometry: str, n_r: int, n_z: int, *, hoop_sign: float = 1.0) -> float:
    """Axial displacement of the top face's centre under the constriction, m."""
    if geometry == "axisymmetric":
        mesh = axisymmetric_mesh(n_r, n_z, R, H)
        bcs = [Dirichlet(lambda x: np.abs(x[0]) < TOL * R, 0, 0.0),
               Dirichlet(lambda x: np.abs(x[0] - R) < TOL * R, 0, lambda x: _radial(x[1])),
               Dirichlet(lambda x: np.abs(x[1]) < TOL * H, 1, 0.0)]
        axial, centre = 1, np.array([0.0, H])
    else:
        mesh = cylinder_mesh(H, math.pi * R**2, n_r, n_z)
        lateral = lambda x: np.abs(np.hypot(x[0], x[1]) - R) < TOL * R
        bcs = [Dirichlet(lateral, 0, lambda x: _radial(x[2]) * x[0] / R),
               Dirichlet(lateral, 1, lambda x: _radial(x[2]) * x[1] / R),
               Dirichlet(lambda x: np.abs(x[2]) < TOL * H, 2, 0.0)]
        axial, centre = 2, np.array([0.0, 0.0, H])
    problem = MechanicsProblem(
        mesh=mesh, geometry=geometry, order=1,
        model=TissueModel(WLCCollagen(), fluid="lower"),
        fields=dict(rho0_c=500.0, rho0_c_ini=500.0, rho0_f=500.0, rho0_f_sat=500.0),
        dirichlet=bcs)
    solver = MechanicsSolver(problem)
    solver.asm.hoop_sign = hoop_sign
    u = solver.solve(n_steps=1).u.reshape(-1, solver.dim)
    X = solver.doflocs
    node = int(np.argmin(np.sum((X - centre[:, None]) ** 2, axis=0)))
    assert np.allclose(X[:, node], centre)
    return float(u[node, axial])


@pytest.fixture(scope="module")
def axisymmetric_lifts():
    return [top_centre_lift("axisymmetric", 2 * 2**k, 4 * 2**k) for k in range(3)]


@pytest.fixture(scope="module")
def lifts_3d():
    return [top_centre_lift("3d", 2 * 2**k, 4 * 2**k) for k in range(2)]


def test_3d_and_axisymmetric_agree_to_discretisation_error(axisymmetric_lifts, lifts_3d):
    axi = axisymmetric_lifts[:2]
    D = np.abs(np.array(lifts_3d) - np.array(axi))
    h = np.array([1.0, 0.5])
    rate = observed_orders(h, D)[0]
    print(f"3D {lifts_3d}, axisymmetric {axi}, D {D}, rate {rate:.3f}")
    # both converge at order 2 to one limit; the measured pair rate is 1.78 (level 2 in the
    # slow test gives 1.69: pre-asymptotic mixing of the two O(h^2) errors), so >= 1.5
    assert rate >= 1.5
    # the difference on the finer grid is 0.19 % of the lift; cap it at 0.3 %
    assert D[-1] / abs(axi[-1]) < 3e-3
    # and it is below the axisymmetric solution's own change from grid 1 to grid 2
    assert D[-1] < abs(axisymmetric_lifts[2] - axisymmetric_lifts[1])


def test_agreement_check_rejects_a_flipped_hoop_term(lifts_3d):
    # negative control: the axisymmetric formulation with the hoop strain's sign flipped
    # (the term that makes the (r, z) problem a solid of revolution) lifts the top by an
    # order of magnitude less; the 3D-vs-axisymmetric cap above rejects it on both grids
    wrong = [top_centre_lift("axisymmetric", 2 * 2**k, 4 * 2**k, hoop_sign=-1.0)
             for k in range(2)]
    D = np.abs(np.array(lifts_3d) - np.array(wrong))
    assert not D[-1] / abs(wrong[-1]) < 3e-3
    assert not observed_orders([1.0, 0.5], D)[0] >= 1.5


@pytest.mark.slow
def test_3d_and_axisymmetric_agree_over_three_levels(axisymmetric_lifts, lifts_3d):
    lifts = lifts_3d + [top_centre_lift("3d", 8, 16)]
    D = np.abs(np.array(lifts) - np.array(axisymmetric_lifts))
    rates = observed_orders([1.0, 0.5, 0.25], D)
    print(f"D {D}, rates {rates}")
    assert np.all(rates >= 1.5), rates
    assert D[-1] / abs(axisymmetric_lifts[-1]) < 1e-3
