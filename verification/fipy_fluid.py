"""Cross-check of the nonlinear fluid diffusion against FiPy (finite volumes), 1D.

Problem (the swelling example's steady state in a slab, with a deformation-dependent
mobility): x in [0, L], L = R = 0.564 mm, TENDON D^f and kappa^f, SWELLING rho0_ini = 400,
bath 410 kg/m^3, first-order sink k^f = 0.07 1/s, F = diag(lambda(x), 1, 1) with
lambda = 1 + x / (10 L) (J = lambda, lateral area ratio 1):

    0 = d/dx( Gamma(x, rho) d rho/dx ) + pi^f(rho),
    Gamma = D^f lambda^2 kappa^f rho0_ini / rho^2   (= -k h'(rho), energy reading R3),
    pi^f = Pi^f(J rho) / J = -k^f (rho - rho0_ini / J),
    rho(L) = 410 (bath), no flux at x = 0.

No exact solution: each code's order comes from its own three finest grids.

FiPy: ``Grid1D``, ``DiffusionTerm(coeff=Gamma(rho.faceValue))`` (arithmetic face
average), ``ImplicitSourceTerm(-k^f)`` plus the explicit k^f rho0_ini / J, Picard sweeps to
a change below 1e-10 kg/m^3, an explicit ``LinearLUSolver(tolerance=1e-14)`` (FiPy 4's
default tolerance, 1e-5 relative to the right-hand side, skips a solve whenever the current
guess already meets it). Ours: P1 Galerkin + Newton (:mod:`reference.transport.fluid`,
``steady_state``, relative tolerance 1e-12), the same n elements as FiPy has cells. The
record's ``settings`` (:func:`fluid_settings`) hold the data, grids and both solvers.

Grids n = 27, 81, 243 (+729 in the full form), ratio 3, so every coarse-cell centre is a
fine-cell centre. Observed orders p from the finest three grids (max over the coarsest
centres of successive differences); finest-level error estimates by Richardson,
E = max|u_N - u_{N/3}| / (3^p - 1) at the centres of grid N/3; the agreement
max |u_FiPy - u_ours| at FiPy's finest cell centres must be below
tolerance = Fs (E_FiPy + E_ours), Fs = 3 (the convention of
``verification.fipy_crosscheck``; each E is an estimate, not a bound).
"""

from __future__ import annotations

import math
import time

import numpy as np

from reference.fem.spaces import interval_mesh, scalar_basis
from reference.transport.fluid import (
    current_configuration_problem,
    first_order_sink,
    fluid_stress_law,
    steady_state,
)
from verification.fipy_crosscheck import FIPY_SOLVER, _solver
from verification.provenance import provenance

FS = 3.0


def _data():
    from reference.parameters import GEOMETRY, SWELLING, TENDON

    return {"L": GEOMETRY.radius, "D_f": TENDON.D_f, "kappa_f": TENDON.kappa_f,
                "rho_ini": SWELLING.rho0_f_ini, "bath": SWELLING.rho_f_bath, "k_f": SWELLING.k_f}


def _stretch(x, L):
    return 1.0 + 0.1 * x / L


SWEEP_TOL, MAX_SWEEPS = 1e-10, 200     # FiPy's Picard sweeps: change (kg/m^3), cap
NEWTON_RTOL = 1e-12                     # ours: steady_state's relative tolerance


def levels_for(quick: bool) -> tuple[int, ...]:
    return (9, 27, 81, 243) if quick else (9, 27, 81, 243, 729)


def fluid_settings(quick: bool = True) -> dict:
    """The case's data (SI units), grids and both codes' solvers, for the record."""
    d = _data()
    levels = list(levels_for(quick))
    return {"equation": "0 = d/dx(Gamma d rho/dx) + pi^f(rho), Gamma = D^f lambda^2 kappa^f "
                        "rho0_ini / rho^2, pi^f = -k^f (rho - rho0_ini / J)",
            "units": "SI: x m, rho kg/m^3, D^f s, kappa^f Pa, k^f 1/s",
            "domain": [0.0, d["L"]], **d, "stretch": "lambda = J = 1 + x / (10 L)",
            "boundary": "rho(L) = bath, no flux at x = 0", "dt": None, "velocity": 0.0,
            "D": "Gamma = D^f lambda^2 kappa^f rho0_ini / rho^2 (m^2/s, of x and rho)",
            "fipy": {"grid": "Grid1D, cell-centred", "cells": levels,
                     "diffusion": "DiffusionTerm(Gamma(rho.faceValue)), arithmetic face "
                                  "average", "linear_solver": dict(FIPY_SOLVER),
                     "sweeps": {"kind": "Picard", "change_below": SWEEP_TOL,
                                "max_sweeps": MAX_SWEEPS}},
            "ours": {"element": "P1 Lagrange (1D)", "levels": levels,
                     "nonlinear": "Newton, consistent Jacobian (steady_state)",
                     "newton_rtol": NEWTON_RTOL}}


def fipy_fluid(n: int, *, sweep_tol: float = SWEEP_TOL, max_sweeps: int = MAX_SWEEPS,
               drop_stretch: bool = False):
    """FiPy's solution on n cells: (cell centres, values, sweeps used).

    ``drop_stretch`` (a negative control) omits lambda^2 from the mobility."""
    import fipy

    d = _data()
    L = d["L"]
    mesh = fipy.Grid1D(nx=n, dx=L / n)
    xc = np.asarray(mesh.cellCenters[0])
    xf = np.asarray(mesh.faceCenters[0])
    rho = fipy.CellVariable(mesh=mesh, value=d["rho_ini"], hasOld=True)
    rho.constrain(d["bath"], mesh.facesRight)
    lam_f = fipy.FaceVariable(mesh=mesh, value=1.0 if drop_stretch else _stretch(xf, L))
    J_c = _stretch(xc, L)
    Gamma = d["D_f"] * lam_f**2 * d["kappa_f"] * d["rho_ini"] / rho.faceValue**2
    eq = (fipy.DiffusionTerm(coeff=Gamma) + fipy.ImplicitSourceTerm(coeff=-d["k_f"])
          + fipy.CellVariable(mesh=mesh, value=d["k_f"] * d["rho_ini"] / J_c) == 0)
    solver = _solver()
    for k in range(1, max_sweeps + 1):
        old = np.array(rho.value)
        eq.sweep(var=rho, solver=solver)
        change = float(np.max(np.abs(np.array(rho.value) - old)))
        if change < sweep_tol:
            return xc, np.array(rho.value), k
    raise RuntimeError(f"FiPy sweeps did not converge in {max_sweeps} (change {change:.3e})")


def ours_fluid(n: int, order: int = 1):
    """Our solution on n elements: (evaluator at points, Newton residual norms)."""
    d = _data()
    L = d["L"]

    def F(x):
        out = np.zeros(x.shape[1:] + (3, 3))
        out[..., 0, 0] = _stretch(x[0], L)
        out[..., 1, 1] = out[..., 2, 2] = 1.0
        return out

    basis = scalar_basis(interval_mesh(n, L), order)
    law = fluid_stress_law(rho0_f_ini=d["rho_ini"], kappa_f=d["kappa_f"])
    bath = np.flatnonzero(np.isclose(basis.doflocs[0], L))
    prob = current_configuration_problem(
        basis, "1d", F=F, D_f=d["D_f"], law=law,
        source=first_order_sink(J=lambda x: _stretch(x[0], L), rho0_f_ini=d["rho_ini"],
                                k_f=d["k_f"]),
        dirichlet_dofs=bath, dirichlet_value=lambda x, t: d["bath"] * np.ones(x.shape[1]))
    res = steady_state(prob, np.full(basis.N, d["bath"]), rtol=NEWTON_RTOL)
    u = res.x
    return (lambda pts: basis.probes(np.atleast_2d(pts)) @ u), res.residual_norms


def _order3(vals: list[np.ndarray]) -> float:
    """Order from successive max differences at shared points, ratio 3 (finest pair)."""
    d = [float(np.max(np.abs(vals[i + 1] - vals[i]))) for i in range(len(vals) - 1)]
    return math.log(d[-2] / d[-1]) / math.log(3.0)


def fluid_case(quick: bool = True, *, negative_control: bool = False) -> dict:
    """The FiPy record for ``verification.fipy_crosscheck`` (keys as there).

    ``negative_control``: FiPy without the deformation factor lambda^2 in its mobility;
    the same check must then fail."""
    levels = levels_for(quick)
    t0 = time.perf_counter()
    fip = {n: fipy_fluid(n, drop_stretch=negative_control) for n in levels}
    t_fipy = time.perf_counter() - t0
    t0 = time.perf_counter()
    ours = {n: ours_fluid(n) for n in levels}
    t_ours = time.perf_counter() - t0
    N = levels[-1]
    x0 = fip[levels[0]][0]                       # centres shared by every grid
    f_at = [fip[n][1][_shared(n, levels[0])] for n in levels]
    o_at = [ours[n][0](x0) for n in levels]
    p_f, p_o = _order3(f_at[-3:]), _order3(o_at[-3:])
    i3 = _shared(N, N // 3)
    E_f = float(np.max(np.abs(fip[N][1][i3] - fip[N // 3][1]))) / (3.0 ** max(p_f, 0.5) - 1)
    xc3 = fip[N // 3][0]
    E_o = float(np.max(np.abs(ours[N][0](xc3) - ours[N // 3][0](xc3)))) / (3.0 ** max(p_o, 0.5) - 1)
    xN, uN = fip[N][0], fip[N][1]
    agreement = float(np.max(np.abs(uN - ours[N][0](xN))))
    tol = FS * (E_f + E_o)
    agreements = [float(np.max(np.abs(fip[n][1] - ours[n][0](fip[n][0])))) for n in levels]
    # both converge to the same limit: the level-by-level agreement falls at order ~2
    p_agree = math.log(agreements[-2] / agreements[-1]) / math.log(3.0)
    ok = (agreement <= tol and abs(p_f - 2.0) < 0.3 and abs(p_o - 2.0) < 0.3
          and p_agree > 1.5)
    return {"case": "fluid-nonlinear-diffusion", "scheme": "diffusion (central)",
            "n_cells": N, "agreement": agreement, "tolerance": tol, "passed": bool(ok),
            "our_order": p_o, "fipy_order": p_f, "fipy_error_estimate": E_f,
            "our_error_estimate": E_o, "levels": list(levels),
            "agreement_by_level": agreements, "agreement_order": p_agree,
            "fipy_sweeps": [fip[n][2] for n in levels],
            "our_newton_residuals_finest": ours[N][1],
            "fipy_wall_s": t_fipy, "our_wall_s": t_ours,
            "profile_x": xN.tolist(), "profile_fipy": uN.tolist(),
            "profile_ours": ours[N][0](xN).tolist(), "settings": fluid_settings(quick),
            "provenance": provenance(case="fluid-nonlinear-diffusion", quick=quick)}


def _shared(n_fine: int, n_coarse: int) -> np.ndarray:
    """Indices of the fine-grid cells whose centres are the coarse-grid centres."""
    r = n_fine // n_coarse
    if r * n_coarse != n_fine or r % 2 == 0:
        raise ValueError("grids must be nested with an odd ratio")
    return np.arange(n_coarse) * r + r // 2


def main() -> int:
    rec = fluid_case(quick=False)
    for k in ("n_cells", "agreement", "tolerance", "our_order", "fipy_order",
              "fipy_error_estimate", "our_error_estimate", "agreement_by_level",
              "agreement_order", "fipy_sweeps", "passed"):
        print(f"{k:>22}: {rec[k]}")
    return 0 if rec["passed"] else 1


if __name__ == "__main__":
    raise SystemExit(main())
