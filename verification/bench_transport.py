"""Work-precision benchmark of the 1D solute solver against FiPy (a benchmark, not a test).

Problem (both codes, same process): du/dt + a u' - D u'' = -k u + f on (0, 1), t in
[0, 1/2], a = 1, k = 1, exact u = exp(-t) (1 + sin(2 pi x) / 2 + x / 4), f from sympy,
Dirichlet data from the exact solution. Regimes: D = 1 ("diffusive", Pe_h < 1 on every grid)
and D = 1e-3 ("advective", Pe_h > 1 on every grid used).

Methods: ours = {Galerkin, SUPG (Tezduyar tau)} x {P1, P2} x {BE, BDF2}; FiPy =
{exponential, power-law, central, upwind} convection with its implicit (BE) TransientTerm.
Every method follows the same refinement path n = 8 ... (n cells / elements), dt = T/n.

Errors at t = T: ours in the finite-element L2 norm; FiPy in the discrete cell-centre L2
norm (its natural norm: a cell-centred solution has no interpolant). Wall time: median of
``repeats`` runs of the whole solve (set-up, assembly, all steps), sympy excluded.

Output: JSON (every point), PNG (error against time), and the ratio t_FiPy_best / t_ours_best
at equal L2 error, by interpolation on the log-log curves, at several tolerances.
"""

from __future__ import annotations

import time

import numpy as np
import sympy as sp

from reference.fem.spaces import interval_mesh, scalar_basis
from reference.transport import solute as so
from verification.convergence import save_figure_atomic, write_json_atomic
from verification.fipy_crosscheck import FIPY_SOLVER
from verification.provenance import provenance

T_END = 0.5
A, K = 1.0, 1.0
REGIMES = {"diffusive": 1.0, "advective": 1e-3}
FIPY_SCHEMES = ("exponential", "power-law", "central", "upwind")


def _exact(D: float):
    x, t = sp.symbols("x t", real=True)
    u = sp.exp(-t) * (1 + sp.sin(2 * sp.pi * x) / 2 + x / 4)
    f = sp.diff(u, t) + A * sp.diff(u, x) - D * sp.diff(u, x, 2) + K * u
    return sp.lambdify((x, t), u, "numpy"), sp.lambdify((x, t), f, "numpy")


def run_ours(n: int, D: float, *, order: int, tau: str, scheme: str, exact, forcing):
    space = so.SoluteSpace(scalar_basis(interval_mesh(n), order, extra=2), "1d")
    fl = so.uniform_flow(space.dx.shape, 1, velocity=[A])
    xd = space.basis.doflocs[0]
    ends = np.array([int(np.argmin(xd)), int(np.argmax(xd))])
    xe = xd[ends]
    prob = so.SoluteProblem(space=space, D=D, fluid=lambda t: fl,
                            source=so.first_order_source(k=K),
                            forcing=lambda t: forcing(space.x[0], t), dirichlet_dofs=ends,
                            dirichlet_values=lambda t: exact(xe, t), tau=tau, check_sign=False)
    mar = prob.march(exact(xd, 0.0), t0=0.0, dt=T_END / n, n_steps=n, scheme=scheme)
    val = space.interpolate(mar.u)[0]
    return float(np.sqrt(space.integrate((val - exact(space.x[0], T_END)) ** 2)))


def run_fipy(n: int, D: float, *, scheme: str, exact, forcing):
    import fipy

    from verification.fipy_crosscheck import _convection, _solver

    mesh = fipy.Grid1D(nx=n, dx=1.0 / n)
    xc = np.asarray(mesh.cellCenters[0])
    u = fipy.CellVariable(mesh=mesh, value=exact(xc, 0.0), hasOld=True)
    left, right = fipy.Variable(value=exact(0.0, 0.0)), fipy.Variable(value=exact(1.0, 0.0))
    u.constrain(left, mesh.facesLeft)
    u.constrain(right, mesh.facesRight)
    f = fipy.CellVariable(mesh=mesh, value=0.0)
    eq = (fipy.TransientTerm() + _convection(fipy, scheme, A)
          == fipy.DiffusionTerm(coeff=D) - fipy.ImplicitSourceTerm(coeff=K) + f)
    solver = _solver()
    dt = T_END / n
    for i in range(1, n + 1):
        t = i * dt
        left.setValue(exact(0.0, t))
        right.setValue(exact(1.0, t))
        f.setValue(forcing(xc, t))
        u.updateOld()
        eq.solve(var=u, dt=dt, solver=solver)
    return float(np.sqrt(np.sum((np.asarray(u.value) - exact(xc, T_END)) ** 2) / n))


def _median_time(fn, repeats: int):
    times, out = [], None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return out, float(np.median(times))


def methods():
    ours = [(f"{'SUPG' if tau != 'none' else 'Galerkin'} P{order} {scheme.upper()}",
             {"order": order, "tau": tau, "scheme": scheme})
            for tau in ("none", "tezduyar") for order in (1, 2) for scheme in ("be", "bdf2")]
    fipy = [(f"FiPy {s}", {"scheme": s}) for s in FIPY_SCHEMES]
    return ours, fipy




def bench_levels(quick: bool) -> tuple[int, ...]:
    return (8, 16, 32, 64) if quick else (8, 16, 32, 64, 128, 256)


def bench_record(quick: bool, repeats: int) -> dict:
    """The benchmark's parameters, meshes and solvers, for its provenance."""
    levels = list(bench_levels(quick))
    ours, fipy = methods()
    return {
        "parameters": {"equation": "du/dt + a u' - D u'' = -k u + f on (0, 1)",
                       "exact": "u = exp(-t) (1 + sin(2 pi x) / 2 + x / 4)",
                       "a": A, "k": K, "T_end": T_END, "D": dict(REGIMES),
                       "forcing": "from the exact u by sympy; Dirichlet data from it",
                       "units": "nondimensional"},
        "mesh": {"levels": levels, "levels_are": "elements (ours) or cells (FiPy) on (0, 1)",
                 "dt": "T_end / n on level n", "ours": "interval_mesh(n), P1 or P2, "
                 "quadrature extra 2", "fipy": "Grid1D(nx=n), cell-centred"},
        "solver": {"ours": {"methods": [m for m, _ in ours],
                            "nonlinear": "Newton (reference.fem.newton.newton)",
                            "newton_rtol": so.SoluteProblem.newton_rtol,
                            "newton_atol": "newton_rtol x || |J| |u| || (scale-aware)",
                            "linear_solver": "SuperLU, MMD ordering on A^T + A"},
                   "fipy": {"methods": [m for m, _ in fipy],
                            "time": "implicit (BE) TransientTerm",
                            "linear_solver": FIPY_SOLVER}},
        "timing": {"repeats": repeats, "statistic": "median of the whole solve (set-up, "
                   "assembly, every step), sympy excluded"}}


def run(quick: bool = True, repeats: int | None = None) -> dict:
    levels = bench_levels(quick)
    repeats = (1 if quick else 3) if repeats is None else repeats
    ours, fipy = methods()
    curves = []
    for regime, D in REGIMES.items():
        exact, forcing = _exact(D)
        for code, variants, solve in (("ours", ours, run_ours), ("fipy", fipy, run_fipy)):
            for label, kw in variants:
                pts = []
                for n in levels:
                    e, w = _median_time(lambda n=n, D=D, ex=exact, fo=forcing, kw=kw, solve=solve:
                                        solve(n, D, exact=ex, forcing=fo, **kw), repeats)
                    pts.append({"n": n, "L2": e, "wall_s": w})
                curves.append({"regime": regime, "method": label, "code": code,
                               "points": pts})
    return {"curves": curves, "levels": list(levels), "repeats": repeats}


def time_at_error(points, tol: float) -> float:
    """Wall time to reach L2 error ``tol``, log-log interpolation along the curve; nan if
    the curve never reaches it."""
    e = np.array([p["L2"] for p in points])
    w = np.array([p["wall_s"] for p in points])
    for i in range(len(e) - 1):
        lo, hi = sorted((e[i], e[i + 1]))
        if lo <= tol <= hi and e[i] != e[i + 1]:
            s = (np.log(tol) - np.log(e[i])) / (np.log(e[i + 1]) - np.log(e[i]))
            return float(np.exp(np.log(w[i]) + s * (np.log(w[i + 1]) - np.log(w[i]))))
    if e.min() <= tol:          # reached already at the coarsest level
        return float(w[int(np.argmax(e <= tol))])
    return float("nan")


def ratios(result: dict, tols=(1e-2, 1e-3, 1e-4, 1e-5, 1e-6)) -> list[dict]:
    rows = []
    for regime in REGIMES:
        cs = [c for c in result["curves"] if c["regime"] == regime]
        for tol in tols:
            best = {}
            groups = {"ours": lambda c: c["code"] == "ours",
                      # same time scheme as FiPy's TransientTerm: separates the gain of BDF2
                      "ours_be": lambda c: c["code"] == "ours" and c["method"].endswith(" BE"),
                      "fipy": lambda c: c["code"] == "fipy"}
            for code, pick in groups.items():
                cands = [(time_at_error(c["points"], tol), c["method"]) for c in cs if pick(c)]
                cands = [c for c in cands if np.isfinite(c[0])]
                best[code] = min(cands) if cands else (float("nan"), None)

            def ratio(mine, best=best):
                return (best["fipy"][0] / best[mine][0] if best[mine][1] and best["fipy"][1]
                        else float("nan"))

            rows.append({"regime": regime, "tol": tol, "ours_best": best["ours"][1],
                         "ours_s": best["ours"][0], "ours_be_best": best["ours_be"][1],
                         "ours_be_s": best["ours_be"][0], "fipy_best": best["fipy"][1],
                         "fipy_s": best["fipy"][0], "ratio_fipy_over_ours": ratio("ours"),
                         "ratio_fipy_over_ours_be": ratio("ours_be")})
    return rows


def main(json_path: str = "bench_transport.json", plot_path: str = "bench_transport.png",
         quick: bool = False) -> int:
    result = run(quick)
    result["ratios"] = ratios(result)
    result["provenance"] = provenance(benchmark="bench_transport", quick=quick,
                                      **bench_record(quick, result["repeats"]))
    for c in result["curves"]:
        print(f"{c['regime']:>10} {c['method']:>22}: " + "  ".join(
            f"n={p['n']} e={p['L2']:.2e} t={p['wall_s'] * 1e3:.1f}ms" for p in c["points"]))
    print_ratios(result["ratios"])
    if json_path:
        write_json_atomic(json_path, result)
    if plot_path:
        _plot(result, plot_path)
    return 0


def print_ratios(rows) -> None:
    """The table of t_FiPy_best / t_ours_best at equal L2 error (and ours restricted to BE)."""
    print(f"{'regime':>10} {'tol':>7} {'ours best':>18} {'t_ours':>8} {'ours best BE':>16} "
          f"{'t_BE':>8} {'FiPy best':>16} {'t_FiPy':>8} {'ratio':>7} {'ratioBE':>7}")
    for r in rows:
        print(f"{r['regime']:>10} {r['tol']:7.0e} {r['ours_best']!s:>18} {r['ours_s']:8.4f} "
              f"{r['ours_be_best']!s:>16} {r['ours_be_s']:8.4f} {r['fipy_best']!s:>16} "
              f"{r['fipy_s']:8.4f} {r['ratio_fipy_over_ours']:7.1f} "
              f"{r['ratio_fipy_over_ours_be']:7.1f}")


def _plot(result, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(REGIMES), figsize=(11, 4.5))
    for ax, regime in zip(axes, REGIMES):
        for c in result["curves"]:
            if c["regime"] != regime:
                continue
            ax.loglog([p["wall_s"] for p in c["points"]], [p["L2"] for p in c["points"]],
                      "o-" if c["code"] == "ours" else "s--", ms=3, lw=1, label=c["method"])
        ax.set_xlabel("wall time [s] (median)")
        ax.set_ylabel("L2 error at t = T")
        ax.set_title(f"{regime} (D = {REGIMES[regime]:g})", fontsize=9)
        ax.grid(True, which="both", lw=0.3)
    axes[-1].legend(fontsize=6, ncol=2)
    fig.tight_layout()
    save_figure_atomic(fig, path)
    plt.close(fig)


if __name__ == "__main__":
    raise SystemExit(main())
