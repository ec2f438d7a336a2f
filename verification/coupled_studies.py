"""Order-of-accuracy studies of the coupled mechanics-fluid problem (``reference.coupling``).

Manufactured solution ``mms.coupled.manufactured_coupled`` (time dependent: u = g(t) u_0,
rho0^f = 500 J(u) (1 - 0.03 s q(t)), p the law on them): every coupling term is active at
once -- growth of the collagen, the fluid content in the momentum balance (upper bound),
the deformation J in the flux M^f = D^f J GRAD p, the mechanics in the driving stress p
(both bounds). The exact fields are imposed on the whole boundary (u, rho0^f, p).

Space study: one backward-Euler step of dt = 1e-4 s from the nodal interpolant of the exact
state at t = 0 to t = dt, so that the time error (local, O(dt^2) ~ 1e-8 relative) is far
below the spatial one on every level; errors at t = dt in L2 and H1 (measure R dR dZ) of
u and p and in L2 of rho0^f. Expected (Q1): u, p L2 2 and H1 1; rho0^f L2 2.

The lower bound is the quick study in CI (its p is smooth). The upper bound with the
``(cavitation)`` switch has a kink of p on the plane z = 1/2 whose distributional flux
divergence needs an interface source (``mms.coupled`` docstring); it is not yet a study.
"""

from __future__ import annotations

import time

import numpy as np
import skfem

from mms.coupled import manufactured_coupled
from reference.coupling.problem import Constraint, CoupledProblem
from reference.coupling.solvers import solve_step
from reference.fem.field import StepContext
from reference.fem.spaces import element_for, rectangle_mesh
from reference.mechanics import TissueModel, WLCCollagen
from verification.convergence import Level, StudyResult, register_study
from verification.mechanics_studies import KAPPA_F_MMS, _numeric_field
from verification.provenance import provenance

DT = 1.0e-4
LEVELS = {"quick": [4, 8, 16], "full": [4, 8, 16, 32]}
ORDER_TOL = 0.25        # as the mechanics studies: coarse three-level fits scatter ~0.1-0.2
CAP_FACTOR = 10.0       # x the interpolant's error on the finest mesh (Cea-type bound)


def solve(case, n: int, *, order: int = 1, fluid: str = "lower", D_f_factor: float = 1.0,
          solver: str = "monolithic"):
    """One BE step of the manufactured problem on an n x n mesh; returns (problem, x)."""
    mesh = rectangle_mesh(n, n, x0=0.5)
    X = case.symbols[0]
    fields = {k: _numeric_field(case.fields[k], X) for k in ("rho0_c", "rho0_c_ini",
                                                            "rho0_f_sat")}
    model = TissueModel(WLCCollagen(), fluid=fluid, kappa_f=float(case.fields["kappa_f"]))
    lo, hi = mesh.p.min(axis=1), mesh.p.max(axis=1)

    def boundary(Xv):
        return np.any(np.isclose(Xv, lo[:, None]) | np.isclose(Xv, hi[:, None]), axis=0)

    cons = [Constraint("u", boundary, (lambda Xv, t, c=c: case.displacement(Xv, t)[c]), c)
            for c in range(2)]
    cons += [Constraint("rho0_f", boundary, lambda Xv, t: case.rho0_f(Xv, t)),
             Constraint("p", boundary, lambda Xv, t: case.pressure(Xv, t))]
    pb = CoupledProblem(mesh=mesh, geometry="axisymmetric", order=order, model=model,
                        D_f=D_f_factor * float(case.fields["D_f"]), fields=fields, constraints=cons,
                        body_force=lambda Xq, t: case.body_force(Xq, t),
                        fluid_forcing=lambda Xq, t: case.fluid_forcing(Xq, t))
    Xd = pb.asm.basis.doflocs
    x0 = pb.layout.join({"u": case.displacement(Xd, 0.0).T.ravel(),
                         "rho0_f": case.rho0_f(Xd, 0.0), "p": case.pressure(Xd, 0.0)})
    ctx = StepContext(t=DT, dt=DT, scheme="be", step=1, history=(x0,))
    rec = solve_step(solver, pb, x0, ctx)
    if not rec.converged:
        raise RuntimeError(f"coupled MMS step did not converge on n = {n}: {rec.residuals}")
    return pb, rec.x


def errors(pb, x, case, t: float) -> dict[str, float]:
    """L2/H1 errors of u and p, L2 of rho0^f at time t (quadrature 2 k + 3)."""
    mesh, k = pb.mesh, pb.order
    vb = skfem.Basis(mesh, skfem.ElementVector(element_for(mesh, k)), intorder=2 * k + 3)
    sb = skfem.Basis(mesh, element_for(mesh, k), intorder=2 * k + 3)
    Xq = np.asarray(sb.global_coordinates())
    dx = sb.dx * Xq[0]
    parts = pb.layout.split(x)
    uh = vb.interpolate(parts["u"])
    out = {}
    du = np.asarray(uh) - case.displacement(Xq, t)
    dg = uh.grad - case.grad_displacement(Xq, t)
    out["u_L2"] = float(np.sqrt(np.sum(np.einsum("i...,i...->...", du, du) * dx)))
    out["u_H1"] = float(np.sqrt(np.sum(np.einsum("ij...,ij...->...", dg, dg) * dx)))
    ph = sb.interpolate(parts["p"])
    dp = np.asarray(ph) - case.pressure(Xq, t)
    dgp = ph.grad - case.grad_pressure(Xq, t)
    out["p_L2"] = float(np.sqrt(np.sum(dp**2 * dx)))
    out["p_H1"] = float(np.sqrt(np.sum(np.einsum("i...,i...->...", dgp, dgp) * dx)))
    rh = sb.interpolate(parts["rho0_f"])
    out["rho_L2"] = float(np.sqrt(np.sum((np.asarray(rh) - case.rho0_f(Xq, t)) ** 2 * dx)))
    return out


def interpolant_errors(case, n: int, order: int = 1) -> dict[str, float]:
    """The same norms for the nodal interpolant of the exact fields at t = DT."""
    from types import SimpleNamespace

    mesh = rectangle_mesh(n, n, x0=0.5)
    b = skfem.Basis(mesh, element_for(mesh, order))
    Xd = b.doflocs
    from reference.coupling.state import BlockLayout

    lay = BlockLayout(("u", "rho0_f", "p"), (2 * Xd.shape[1], Xd.shape[1], Xd.shape[1]))
    x = lay.join({"u": case.displacement(Xd, DT).T.ravel(), "rho0_f": case.rho0_f(Xd, DT),
                  "p": case.pressure(Xd, DT)})
    return errors(SimpleNamespace(mesh=mesh, order=order, layout=lay), x, case, DT)


def run_study(name: str, quick: bool, *, fluid: str = "lower", D_f_factor: float = 1.0,
              levels=None) -> StudyResult:
    case = manufactured_coupled("axisymmetric", fluid, kappa_f=KAPPA_F_MMS,
                                time_dependent=True)
    ns = levels or LEVELS["quick" if quick else "full"]
    lv = []
    for n in ns:
        t0 = time.perf_counter()
        pb, x = solve(case, n, fluid=fluid, D_f_factor=D_f_factor)
        lv.append(Level(h=1.0 / n, dt=DT, dofs=pb.layout.size, errors=errors(pb, x, case, DT),
                        wall_s=time.perf_counter() - t0))
    interp = interpolant_errors(case, max(ns))
    expected = {"u_L2": 2.0, "u_H1": 1.0, "p_L2": 2.0, "p_H1": 1.0, "rho_L2": 2.0}
    return StudyResult(
        study=name, equation="massbalance1", levels=lv, expected_order=expected,
        tolerance={k: ORDER_TOL for k in expected},
        finest_cap={k: CAP_FACTOR * interp[k] for k in expected}, refine="h",
        notes=(f"coupled u, rho0^f, p, axisymmetric Q1 F-bar, {fluid} bound, WLC with "
               f"growth, M^f = D^f J GRAD p, one BE step dt = {DT:g} s, monolithic Newton"),
        provenance=provenance(geometry="axisymmetric", order=1, fluid=fluid, dt=DT,
                              kappa_f=KAPPA_F_MMS, D_f=float(case.fields["D_f"]) * D_f_factor,
                              levels=list(ns), solver="monolithic"))


@register_study("coupled-axi-q1-lower", "massbalance1",
                "coupled u + rho0^f + p, lower bound, axisymmetric Q1, one BE step")
def coupled_axi_q1_lower(quick: bool) -> StudyResult:
    return run_study("coupled-axi-q1-lower", quick)
