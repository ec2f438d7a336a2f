"""Cross-check of the 1D solute solver against FiPy (finite volumes).

Cases
-----
1. ``steady-layer-source``: -D u'' + a u' = s(x) on (0, 1), u(0) = 0, u(1) = 1, a = 1,
   D = 1/50, exact u = (exp(Pe (x-1)) - exp(-Pe)) / (1 - exp(-Pe)) + sin(pi x) / 2, s
   derived by sympy (nondimensional). With a source: FiPy's exponential scheme is exact at
   cell centres for a 1D steady constant-coefficient problem without one, and an exact
   scheme would have no order to compare.
2. ``transient-mm``: du/dt + a u' - D u'' = pi^s(u), Michaelis-Menten consumption
   (``enzymekineticseq``, k_max = 5 1/s, rho_cell = 0.2, rho_s_m = 0.2 kg/m^3), a = 1 m/s,
   D = 1e-2 m^2/s, u(0, t) = 1, u(1, t) = 0, u(x, 0) = 1 - x kg/m^3 on x in [0, 1] m,
   t in [0, 0.1] s, max(4, n // 6) steps on n cells. No exact solution: both codes' orders
   come from their own grid sequences.
3. ``fluid-nonlinear-diffusion``: from :mod:`verification.fipy_fluid` (the fluid cross-check's
   module) when it exists.

Method: FiPy cell-centred grids with n = 27, 81, 243, 729 cells (ratio 3, so every
coarse-cell centre is a fine-cell centre) for each convection scheme (exponential,
power-law, central, upwind), solved with ``LinearLUSolver(tolerance=1e-14)`` (FiPy 4's
default tolerance, 1e-5 relative to the right-hand side, skips a solve whenever the current
guess meets it, and a time march can freeze), nonlinear source by Newton-linearised
sweeps to a change below 1e-10.
Ours: P2, SUPG (Tezduyar tau), BDF2 in time, on the same n. Both are compared at FiPy's
cell centres of the finest grid.

Each code's own observed order p comes from its three finest levels; its finest-level
discretisation error is estimated by Richardson, E = max|u_N - u_{N/3}| / (3^p - 1)
(max over the coarse centres). The agreement max|u_FiPy - u_ours| at the finest FiPy centres
must be below tolerance = Fs (E_FiPy + E_ours) + 1e-12, Fs = 3 (Roache's safety factor for
estimates not confirmed by a third grid ratio; the agreement is bounded by the sum of the
two errors, each estimated, not known).

Records: each carries ``settings`` (:func:`case_settings`: the equation's data with units,
the grids, the time steps, FiPy's solver and sweeps, our element, stabilisation, time
scheme and Newton tolerance); the JSON's provenance holds them per case under
``parameters``, ``mesh`` and ``solver``.
"""

from __future__ import annotations

import math
import re
import time

import numpy as np
import sympy as sp

from reference.fem.spaces import interval_mesh, scalar_basis
from reference.parameters import TENDON
from reference.transport import solute as so
from verification.convergence import fitted_order, save_figure_atomic, write_json_atomic
from verification.provenance import provenance

SCHEMES = ("exponential", "power-law", "central", "upwind")
OURS_ORDER = 2                  # our element degree (P2)
FS = 3.0
MM = {"rho_cell": TENDON.rho_cell, "k_max": TENDON.k_max, "rho_s_m": TENDON.rho_s_m}


def _fipy():
    import fipy

    return fipy


def _convection(fipy, scheme: str, a: float):
    cls = {"exponential": fipy.ExponentialConvectionTerm,
           "power-law": fipy.PowerLawConvectionTerm,
           "central": fipy.CentralDifferenceConvectionTerm,
           "upwind": fipy.UpwindConvectionTerm}[scheme]
    return cls(coeff=(a,))


FIPY_SOLVER = {"class": "fipy.solvers.scipy.LinearLUSolver", "tolerance": 1e-14,
               "iterations": 10}
SWEEPS = {"change_below": 1e-10, "max_sweeps": 50}   # FiPy's Newton sweeps (transient-mm)


def _solver(fipy=None):
    """FiPy's direct solver as :data:`FIPY_SOLVER` records it (every FiPy cross-check and
    benchmark uses this one)."""
    from fipy.solvers.scipy import LinearLUSolver

    return LinearLUSolver(tolerance=FIPY_SOLVER["tolerance"],
                          iterations=FIPY_SOLVER["iterations"])


# --------------------------------------------------------------------------- case 1


def _steady_exact(Pe: float):
    x = sp.Symbol("x", real=True)
    u = (sp.exp(Pe * (x - 1)) - sp.exp(-Pe)) / (1 - sp.exp(-Pe)) + sp.sin(sp.pi * x) / 2
    a, D = 1.0, 1.0 / Pe
    s = a * sp.diff(u, x) - D * sp.diff(u, x, 2)
    return (sp.lambdify(x, u, "numpy"), sp.lambdify(x, s, "numpy"), a, D)


def fipy_steady(n: int, scheme: str, Pe: float = 50.0) -> tuple[np.ndarray, np.ndarray]:
    fipy = _fipy()
    _u_ex, s_ex, a, D = _steady_exact(Pe)
    mesh = fipy.Grid1D(nx=n, dx=1.0 / n)
    xc = np.asarray(mesh.cellCenters[0])
    u = fipy.CellVariable(mesh=mesh, value=0.0)
    u.constrain(0.0, mesh.facesLeft)
    u.constrain(1.0, mesh.facesRight)
    src = fipy.CellVariable(mesh=mesh, value=s_ex(xc))
    eq = _convection(fipy, scheme, a) == fipy.DiffusionTerm(coeff=D) + src
    eq.solve(var=u, solver=_solver(fipy))
    return xc, np.array(u.value)


def ours_steady(n: int, Pe: float = 50.0, order: int = OURS_ORDER):
    """Our P2 SUPG solution on n elements; returns an evaluator at points."""
    _u_ex, s_ex, a, D = _steady_exact(Pe)
    space = so.SoluteSpace(scalar_basis(interval_mesh(n), order, extra=4), "1d")
    fl = so.uniform_flow(space.dx.shape, 1, velocity=[a])
    xd = space.basis.doflocs[0]
    ends = np.array([int(np.argmin(xd)), int(np.argmax(xd))])
    prob = so.SoluteProblem(space=space, D=D, fluid=lambda t: fl,
                            forcing=lambda t: s_ex(space.x[0]), dirichlet_dofs=ends,
                            dirichlet_values=lambda t: np.array([0.0, 1.0]), tau="tezduyar",
                            check_sign=False)
    u, _ = prob.solve_steady()
    return lambda pts: space.basis.probes(np.atleast_2d(pts)) @ u


# --------------------------------------------------------------------------- case 2

A2, D2, T_END = 1.0, 1e-2, 0.1


def fipy_transient(n: int, scheme: str, n_steps: int) -> tuple[np.ndarray, np.ndarray]:
    fipy = _fipy()
    mesh = fipy.Grid1D(nx=n, dx=1.0 / n)
    xc = np.asarray(mesh.cellCenters[0])
    u = fipy.CellVariable(mesh=mesh, value=1.0 - xc, hasOld=True)
    u.constrain(1.0, mesh.facesLeft)
    u.constrain(0.0, mesh.facesRight)
    k, rm = MM["k_max"] * MM["rho_cell"], MM["rho_s_m"]
    # Newton linearisation of pi(u) = -k u / (rm + u) about the current sweep value:
    # pi(u*) + pi'(u*) (u - u*), pi' = -k rm / (rm + u*)^2 (FiPy re-evaluates u* per sweep)
    dpi = -k * rm / (rm + u) ** 2
    pi = -k * u / (rm + u)
    eq = (fipy.TransientTerm() + _convection(fipy, scheme, A2)
          == fipy.DiffusionTerm(coeff=D2) + fipy.ImplicitSourceTerm(coeff=dpi) + (pi - dpi * u))
    dt = T_END / n_steps
    solver = _solver(fipy)
    for _ in range(n_steps):
        u.updateOld()
        prev = np.array(u.value)
        for _sweep in range(SWEEPS["max_sweeps"]):          # Newton sweeps on the source
            eq.sweep(var=u, dt=dt, solver=solver)
            now = np.array(u.value)
            # << the 1e-5 discretisation errors
            if np.max(np.abs(now - prev)) < SWEEPS["change_below"]:
                break
            prev = now
        else:
            raise RuntimeError("FiPy sweeps did not converge")
    return xc, np.array(u.value)


def ours_transient(n: int, n_steps: int, order: int = OURS_ORDER,
                   scheme: str = "bdf2"):
    space = so.SoluteSpace(scalar_basis(interval_mesh(n), order, extra=4), "1d")
    fl = so.uniform_flow(space.dx.shape, 1, velocity=[A2])
    xd = space.basis.doflocs[0]
    ends = np.array([int(np.argmin(xd)), int(np.argmax(xd))])
    prob = so.SoluteProblem(space=space, D=D2, fluid=lambda t: fl,
                            source=so.michaelis_menten_source(**MM), dirichlet_dofs=ends,
                            dirichlet_values=lambda t: np.array([1.0, 0.0]), tau="tezduyar")
    mar = prob.march(1.0 - xd, t0=0.0, dt=T_END / n_steps, n_steps=n_steps, scheme=scheme)
    u = mar.u
    return lambda pts: space.basis.probes(np.atleast_2d(pts)) @ u


# --------------------------------------------------------------------------- driver


def _richardson_error(coarse: np.ndarray, fine_at_coarse: np.ndarray, p: float) -> float:
    p = max(p, 0.5)   # an order below 1/2 would make the estimate meaningless; floor it
    return float(np.max(np.abs(fine_at_coarse - coarse)) / (3.0**p - 1.0))


def fipy_levels(quick: bool) -> tuple[int, ...]:
    return (27, 81, 243) if quick else (27, 81, 243, 729)


def transient_steps(n: int) -> int:
    """Time steps of ``transient-mm`` on n cells or elements (dt ~ h)."""
    return max(4, n // 6)



def case_settings(case: str, quick: bool = True) -> dict:
    """What a case solves and how: data with units, grids, steps, both codes' solvers."""
    levels = fipy_levels(quick)
    ours_levels = (9,) + levels
    ours = {"element": f"P{OURS_ORDER} Lagrange (1D), quadrature extra 4",
            "stabilisation": "SUPG, Tezduyar tau", "levels": list(ours_levels),
            "newton_rtol": so.SoluteProblem.newton_rtol,
            "newton_atol": "newton_rtol x || |J| |u| || (scale-aware)"}
    fipy = {"grid": "Grid1D, cell-centred", "cells": list(levels), "linear_solver": FIPY_SOLVER}
    if case == "steady-layer-source":
        Pe = 50.0
        return {"equation": "-D u'' + a u' = s(x), u(0) = 0, u(1) = 1", "units": "nondimensional",
                "domain": [0.0, 1.0], "D": 1.0 / Pe, "velocity": 1.0, "Peclet": Pe,
                "source": "manufactured (sympy) for u = (exp(Pe (x-1)) - exp(-Pe)) / "
                          "(1 - exp(-Pe)) + sin(pi x) / 2",
                "dt": None, "fipy": {**fipy, "schemes": list(SCHEMES)},
                "ours": {**ours, "time": "steady"}}
    if case == "transient-mm":
        return {"equation": "du/dt + a u' - D u'' = pi^s(u), Michaelis-Menten consumption",
                "units": "SI: x m, t s, u kg/m^3, D m^2/s, a m/s", "domain": [0.0, 1.0],
                "D": D2, "velocity": A2, "t_end": T_END, **{k: float(v) for k, v in MM.items()},
                "boundary": "u(0, t) = 1, u(1, t) = 0", "initial": "u(x, 0) = 1 - x",
                "steps": {str(n): transient_steps(n) for n in ours_levels},
                "dt": {str(n): T_END / transient_steps(n) for n in ours_levels},
                "fipy": {**fipy, "schemes": list(SCHEMES), "time": "implicit (BE) "
                         "TransientTerm", "sweeps": SWEEPS},
                "ours": {**ours, "time": "BDF2 (BE start)"}}
    raise ValueError(f"case must be 'steady-layer-source' or 'transient-mm', got {case!r}")


def run_case(case: str, quick: bool = True) -> list[dict]:
    levels = fipy_levels(quick)
    records = []
    settings = case_settings(case, quick)
    # ours on the same n (plus one coarser level for its order); dt ~ h for the transient
    ours, our_levels = {}, (9,) + levels
    steps = {n: transient_steps(n) for n in our_levels}
    for n in our_levels:
        ours[n] = ours_steady(n) if case == "steady-layer-source" else ours_transient(n, steps[n])
    ref_exact = None
    if case == "steady-layer-source":
        ref_exact = _steady_exact(50.0)[0]
    N = levels[-1]
    xN = (np.arange(N) + 0.5) / N
    # our observed order from self-differences on the finest FiPy centres (or the exact)
    if ref_exact is not None:
        e_ours = [float(np.max(np.abs(ours[n](xN) - ref_exact(xN)))) for n in our_levels]
        hs = [1.0 / n for n in our_levels]
        p_ours = fitted_order(hs, e_ours)
    else:
        d = [float(np.max(np.abs(ours[our_levels[i]](xN) - ours[our_levels[i + 1]](xN))))
             for i in range(len(our_levels) - 1)]
        p_ours = float(np.polyfit(np.log([1.0 / n for n in our_levels[:-1]]), np.log(d), 1)[0])
        e_ours = None
    xc3 = (np.arange(N // 3) + 0.5) / (N // 3)
    E_ours = _richardson_error(ours[N // 3](xc3), ours[N](xc3), p_ours)
    for scheme in SCHEMES:
        t0 = time.perf_counter()
        sol = {}
        for n in levels:
            sol[n] = (fipy_steady(n, scheme) if case == "steady-layer-source"
                      else fipy_transient(n, scheme, steps[n]))
        wall = time.perf_counter() - t0
        # FiPy's order: against the exact solution, or its own three-grid differences
        if ref_exact is not None:
            e_f = [float(np.max(np.abs(sol[n][1] - ref_exact(sol[n][0])))) for n in levels]
            p_f = fitted_order([1.0 / n for n in levels], e_f)
        else:
            diffs = []
            for i in range(len(levels) - 1):
                nc, nf = levels[i], levels[i + 1]
                diffs.append(float(np.max(np.abs(sol[nf][1][1::3] - sol[nc][1]))))
            p_f = (math.log(diffs[-2] / diffs[-1]) / math.log(3.0) if len(diffs) >= 2
                   else float("nan"))
            e_f = None
        E_f = _richardson_error(sol[N // 3][1], sol[N][1][1::3], p_f)
        agreement = float(np.max(np.abs(sol[N][1] - ours[N](sol[N][0]))))
        tol = FS * (E_f + E_ours) + 1e-12
        rec = {"case": case, "scheme": scheme, "n_cells": N, "agreement": agreement,
               "tolerance": tol, "passed": bool(agreement <= tol), "our_order": p_ours,
               "fipy_order": p_f, "fipy_error_estimate": E_f, "our_error_estimate": E_ours,
               "levels": list(levels), "fipy_wall_s": wall, "settings": settings}
        if e_f is not None:
            rec["fipy_errors_vs_exact"] = e_f
            rec["our_errors_vs_exact"] = e_ours
            rec["our_levels"] = list(our_levels)
        rec["profile_x"] = sol[N][0].tolist()
        rec["profile_fipy"] = sol[N][1].tolist()
        rec["profile_ours"] = ours[N](sol[N][0]).tolist()
        records.append(rec)
    return records


def fluid_records(quick: bool) -> list[dict]:
    try:
        from verification.fipy_fluid import fluid_case
    except ModuleNotFoundError as exc:
        if exc.name == "verification.fipy_fluid":
            return []
        raise
    rec = fluid_case(quick)
    return list(rec) if isinstance(rec, (list, tuple)) else [rec]


def main(json_path: str | None = "fipy_crosscheck.json",
         plot_path: str | None = "fipy_crosscheck.png", quick: bool = True,
         progress: bool = False) -> int:
    """Run the cases, print the table, write JSON / PNG (skipped when a path is None);
    0 when every record passes."""
    import sys

    from tqdm import tqdm

    records = []
    jobs = [("steady-layer-source", lambda: run_case("steady-layer-source", quick)),
            ("transient-mm", lambda: run_case("transient-mm", quick)),
            ("fluid", lambda: fluid_records(quick))]
    for _name, job in tqdm(jobs, desc="crosscheck fipy", unit="case", file=sys.stderr,
                           disable=not progress, leave=False):
        records += job()
    print(f"{'case':>26} {'scheme':>12} {'cells':>6} {'agreement':>10} {'tolerance':>10} "
          f"{'our p':>6} {'FiPy p':>6} passed")
    for r in records:
        print(f"{r['case']:>26} {r.get('scheme', '')!s:>12} {r.get('n_cells', 0):>6} "
              f"{r['agreement']:10.3e} {r['tolerance']:10.3e} "
              f"{r.get('our_order', float('nan')):6.2f} "
              f"{r.get('fipy_order', float('nan')):6.2f} {r['passed']}")
    if json_path:
        write_json_atomic(json_path, {"schema": "growthref.crosscheck/1", "records": records,
                                      "provenance": crosscheck_provenance(records, quick)})
        print(f"wrote {json_path}")
    if plot_path:
        _plot(records, plot_path)
        print(f"wrote {plot_path}")
    return 0 if all(r["passed"] for r in records) else 1


def crosscheck_provenance(records, quick: bool) -> dict:
    """The run's provenance with each case's settings split into ``parameters`` (the
    equation's data), ``mesh`` (grids, steps) and ``solver`` (both codes' solvers and
    tolerances)."""
    params, mesh, solver = {}, {}, {}
    for r in records:
        st = r.get("settings")
        if not st or r["case"] in params:
            continue
        params[r["case"]] = {k: v for k, v in st.items()
                             if k not in ("fipy", "ours", "steps", "dt")}
        mesh[r["case"]] = {"fipy_cells": st["fipy"].get("cells"),
                           "ours_levels": st["ours"].get("levels"),
                           "ours_element": st["ours"].get("element"),
                           "steps": st.get("steps"), "dt": st.get("dt")}
        solver[r["case"]] = {"fipy": st["fipy"], "ours": st["ours"]}
    return provenance(quick=quick, parameters=params, mesh=mesh, solver=solver)


# the unit of each case's field and coordinate, for the plot's axes
CASE_UNITS = {"steady-layer-source": ("u", "nondimensional", "nondimensional"),
              "transient-mm": (r"$\rho^s$", "kg/m^3", "m"),
              "fluid-nonlinear-diffusion": (r"$\rho^f$", "kg/m^3", "m")}
COLOURS = ("tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple")
MARKERS = ("o", "s", "^", "D", "v")


def _plot(records, path):
    import matplotlib.pyplot as plt

    fig = figure(records)
    try:
        save_figure_atomic(fig, path)
    finally:
        plt.close(fig)


def figure(records):
    """Top row: each case's profiles, ours and FiPy's per scheme (they agree to plotting
    accuracy, so each FiPy curve has its own colour, line style and markers, staggered);
    bottom row: |FiPy - ours| per scheme on a log axis, in the field's unit, with each
    scheme's pass tolerance (dotted, same colour): a scheme passes when its maximum is below
    its line. Lines carry ids: ``ours``, ``fipy:SCHEME``, ``diff:SCHEME``,
    ``tolerance:SCHEME``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    cases = [c for c in dict.fromkeys(r["case"] for r in records) if any(
        "profile_x" in r for r in records if r["case"] == c)]
    n = max(1, len(cases))
    fig, axes = plt.subplots(2, n, figsize=(5.2 * n, 7.0), sharex="col", squeeze=False,
                             gridspec_kw={"height_ratios": [3, 2]})
    styles = ["-", "--", "-.", (0, (5, 1, 1, 1, 1, 1))]
    for j, case in enumerate(cases):
        ax, dx = axes[0, j], axes[1, j]
        rs = [r for r in records if r["case"] == case and "profile_x" in r]
        name, unit, x_unit = CASE_UNITS.get(case, ("field", "unit not recorded",
                                                   "unit not recorded"))
        unit_tex = re.sub(r"\^(\d+)", r"$^{\1}$", unit)
        x = np.asarray(rs[0]["profile_x"], float)
        xs = 1.0
        if x_unit == "m" and x.max() < 1e-2:          # a sub-millimetre slab: in mm
            xs, x_unit = 1e3, "mm"
        ax.plot(x * xs, rs[0]["profile_ours"], "-", color="0.55", lw=3.0,
                label="ours" + (" (P2 SUPG)" if case != "fluid-nonlinear-diffusion"
                                else " (P1 Galerkin)"), gid="ours")
        for i, r in enumerate(rs):
            colour, style, marker = COLOURS[i % 5], styles[i % 4], MARKERS[i % 5]
            step = max(1, len(x) // 10)          # markers staggered between the schemes
            every = ((i * step) // max(1, len(rs)), step)
            xr = np.asarray(r["profile_x"], float) * xs
            ax.plot(xr, r["profile_fipy"], linestyle=style, color=colour, lw=1.0,
                    marker=marker, ms=4, mfc="none", markevery=every,
                    label=f"FiPy {r['scheme']}", gid=f"fipy:{r['scheme']}")
            d = np.abs(np.asarray(r["profile_fipy"]) - np.asarray(r["profile_ours"]))
            floor = 1e-6 * max(float(r["tolerance"]), float(d.max()), 1e-300)
            dx.semilogy(xr, np.maximum(d, floor), linestyle=style, color=colour, lw=1.0,
                        marker=marker, ms=3, mfc="none", markevery=every,
                        label=f"{r['scheme']}: max {r['agreement']:.1e}, tol. "
                              f"{r['tolerance']:.1e}{', pass' if r['passed'] else ', FAIL'}",
                        gid=f"diff:{r['scheme']}")
            dx.axhline(r["tolerance"], color=colour, lw=1.0, ls=(0, (1, 2)),
                       gid=f"tolerance:{r['scheme']}")
        ax.set_title(f"{case} ({rs[0]['n_cells']} cells): the curves coincide;\n"
                     f"their differences below", fontsize=9)
        ax.set_ylabel(f"{name} ({unit_tex})")
        ax.legend(fontsize=7)
        dx.plot([], [], color="k", lw=1.0, ls=(0, (1, 2)),
                label="pass tolerance of the scheme (dotted)")
        dx.set_ylabel(f"|FiPy - ours| ({unit_tex})")
        dx.set_xlabel(f"x ({x_unit})")
        dx.legend(fontsize=6, loc="best", framealpha=0.8)
        dx.grid(True, which="major", lw=0.3)
        ax.grid(True, lw=0.3)
    fig.tight_layout()
    return fig


if __name__ == "__main__":
    raise SystemExit(main())
