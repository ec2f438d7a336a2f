"""The constriction of section ``pinching`` as a coupled problem (axisymmetric upper half).

Geometry (section ``numericalimplementation``, figure ``egmesh``): a cylinder of height
H = 12 mm and cross-section 1 mm^2, R0 = sqrt(1 mm^2 / pi) = 0.56419 mm. By the symmetry of
load, bath and material about the mid-plane only Z in [H/2, H] is modelled: u_Z = 0 and no
fluid flux (natural) on Z = H/2; u_r = 0 on the axis.

Load (section ``enzyme_kinetics_eg`` / ``pinching``): the radial displacement of the lateral
face u_r(R0, Z, t) = -lambda(t) eps(Z) R0, eps(Z) = 0.10 (1 - |2 Z / H - 1|) (10 % at the
mid-plane, 0 at the top), lambda(t) = min(t / 1 s, 1).

Bath (section ``curr-ref-mb``): rho^f = 500 kg/m^3 = rho0_sat on the current boundary, i.e.
(upper bound) p = h(rho0_sat / rho_bath) = 0 on the top and lateral faces (default: all
faces bathed but the symmetry plane), a condition that replaces the fluid balance's rows
there (``CoupledProblem.bath``: the boundary drains). Lower bound: p = tr(sigma^c)/3 is the
mechanics', so the bath is rho0^f = 500 kg/m^3 on those faces (the reference bath of
register R60; the current one would be rho0^f = 500 J). Initial state: u = 0, rho0^f = rho0^c = 500 kg/m^3, p = 0.
Parameters: Table ``parameters`` (kappa^f = 1 GPa, D^f = 1e-14 s), WLC collagen (R1, R2).
"""

from __future__ import annotations

import numpy as np

from reference.coupling.problem import Constraint, CoupledProblem
from reference.coupling.species import Solute
from reference.fem.spaces import rectangle_mesh
from reference.mechanics import TissueModel, WLCCollagen
from reference.parameters import TENDON

H = 12.0e-3                       # m
R0 = float(np.sqrt(1.0e-6 / np.pi))   # m
RHO = 500.0                       # kg/m^3


def strain_profile(Z: np.ndarray, *, height: float = H, max_strain: float = 0.10) -> np.ndarray:
    """eps(Z) = max_strain (1 - |2 Z / H - 1|): 10 % at the mid-plane, 0 at the faces."""
    return max_strain * (1.0 - np.abs(2.0 * Z / height - 1.0))


def load_factor(t: float, ramp_time: float = 1.0) -> float:
    """lambda(t) = min(t / ramp_time, 1): the ramp of section ``pinching`` (1 s)."""
    return min(float(t) / ramp_time, 1.0)


BATHS = ("current", "reference")
FACES = ("top", "lateral")


def constriction_problem(*, fluid: str = "upper", n_r: int = 6, n_z: int = 24, order: int = 1,
                         kappa_f: float = TENDON.kappa_f, D_f: float = TENDON.D_f,
                         lateral_bath: bool = True, height: float = H, radius: float = R0,
                         max_strain: float = 0.10, ramp_time: float = 1.0,
                         rho: float = RHO, bath: str | None = None,
                         faces: tuple[str, ...] | None = None,
                         cavitation: bool = True,
                         extra_blocks: tuple[str, ...] = ()) -> CoupledProblem:
    """The coupled problem on an n_r x n_z mesh of [0, R0] x [H/2, H] (module docstring).

    bath : "current" (upper bound: rho^f = rho on the current boundary, i.e. p = 0 for a
        bath at the saturation concentration ``rho``) or "reference" (rho0^f = rho on the
        reference boundary, register R60; the only one for the lower bound, whose p is the
        mechanics'); default: current for the upper bound, reference for the lower.
    faces : the bathed faces among ("top", "lateral"); default: both, or only the top when
        ``lateral_bath`` is False. The mid-plane is a symmetry plane (no flux).
    extra_blocks : blocks the constriction does not need, carried anyway ("rho_s": a
        solute at zero concentration, D = 1e-9 m^2/s; "rho0_c": the collagen as an
        unknown without a source): the same solution at a higher cost, to measure what
        assembling only the needed physics saves (``verification.bench_scenes``)."""
    bath = bath or ("current" if fluid == "upper" else "reference")
    if bath not in BATHS:
        raise ValueError(f"bath must be one of {BATHS}, got {bath!r}")
    if bath == "current" and fluid == "lower":
        raise ValueError("bath 'current' needs the upper bound: the lower bound's p is set by "
                         "the mechanics ((equalpr)), so its bath is on rho0_f ('reference')")
    faces = tuple(faces) if faces is not None else (("top", "lateral") if lateral_bath
                                                    else ("top",))
    unknown = set(faces) - set(FACES)
    if unknown:
        raise ValueError(f"faces must be among {FACES}, got {sorted(unknown)}")
    mesh = rectangle_mesh(n_r, n_z, lx=radius, ly=height / 2, y0=height / 2)
    model = TissueModel(WLCCollagen(), fluid=fluid, kappa_f=kappa_f, cavitation=cavitation)
    tol = 1e-9 * height
    cons = [Constraint("u", lambda X: X[0] < tol, 0.0, 0),
            Constraint("u", lambda X: np.abs(X[1] - height / 2) < tol, 0.0, 1),
            Constraint("u", lambda X: np.abs(X[0] - radius) < tol,
                       lambda X, t: -load_factor(t, ramp_time)
                       * strain_profile(X[1], height=height, max_strain=max_strain) * radius,
                       0),
            ]
    # the bath: upper bound p = h(rho0_sat / rho_bath) = 0 (the fluid balance's rows there
    # are replaced, the reaction is the outflow); lower bound (p set by the mechanics,
    # (equalpr)) rho0^f = rho_bath on the reference boundary (register R60's reference bath)
    held = ("p", 0.0) if bath == "current" else ("rho0_f", rho)
    where = {"top": lambda X: np.abs(X[1] - height) < tol,
             "lateral": lambda X: np.abs(X[0] - radius) < tol}
    for face in faces:
        cons.append(Constraint(held[0], where[face], held[1]))
    unknown = set(extra_blocks) - {"rho_s", "rho0_c"}
    if unknown:
        raise ValueError(f"extra_blocks must be among ('rho_s', 'rho0_c'), got {sorted(unknown)}")
    return CoupledProblem(mesh=mesh, geometry="axisymmetric", order=order, model=model,
                          D_f=D_f, fields={"rho0_c": rho, "rho0_c_ini": rho,
                                           "rho0_f_sat": rho}, constraints=cons,
                          solute=Solute(D=1e-9) if "rho_s" in extra_blocks else None,
                          collagen="rho0_c" in extra_blocks)


def constriction_problem_3d(*, fluid: str = "upper", n_radial: int = 8, n_axial: int = 20,
                            kappa_f: float = TENDON.kappa_f, D_f: float = TENDON.D_f
                            ) -> CoupledProblem:
    """The constriction on the full 3D cylinder (``reference.fem.meshes.cylinder_mesh``,
    Q1 hexahedra; n_radial = 8, n_axial = 20 is the 3840-hexahedron mesh of
    ``verification.bench_mechanics``, 13,167 displacement dofs), z in [0, H].

    Load: the lateral face moves radially, u = -lambda(t) eps(Z) (X, Y, 0) with eps of
    :func:`strain_profile` (both in-plane components prescribed, u_z free); the centre of
    the bottom face is held axially (section ``pinching``: "We keep the centre of the
    bottom face of the tendon fixed"). Bath p = 0 on every face (top, bottom, lateral).
    Cylindrical unit-cell axes (c along e_z, R20/R70)."""
    from reference.fem.meshes import cylinder_mesh

    mesh = cylinder_mesh(n_radial=n_radial, n_axial=n_axial)
    model = TissueModel(WLCCollagen(), fluid=fluid, kappa_f=kappa_f)
    bath = ("p", 0.0) if fluid == "upper" else ("rho0_f", RHO)     # as in 2D
    tol = 1e-9 * H
    radius = float(np.max(np.hypot(mesh.p[0], mesh.p[1])))

    def lateral(X):
        return np.abs(np.hypot(X[0], X[1]) - radius) < 1e-6 * radius

    def centre(X):
        return (np.hypot(X[0], X[1]) < tol) & (np.abs(X[2]) < tol)

    cons = [Constraint("u", lateral, lambda X, t: -load_factor(t) * strain_profile(X[2]) * X[0], 0),
            Constraint("u", lateral, lambda X, t: -load_factor(t) * strain_profile(X[2]) * X[1], 1),
            Constraint("u", centre, 0.0, 2),
            Constraint(bath[0], lateral, bath[1]),
            Constraint(bath[0], lambda X: (np.abs(X[2]) < tol) | (np.abs(X[2] - H) < tol),
                       bath[1])]
    return CoupledProblem(mesh=mesh, geometry="3d", order=1, model=model, D_f=D_f,
                          fields={"rho0_c": RHO, "rho0_c_ini": RHO, "rho0_f_sat": RHO},
                          constraints=cons)
