"""Scenes run by ``growthref run SCENE``: each writes JSON (with provenance), CSV and a PNG.

``uniaxial``: homogeneous uniaxial tension of the tendon, before and after growth
(uniform rho0^c 500 -> 600 kg/m^3, the range of section ``swelling``), for the collagen
alone and the upper and lower fluid bounds, up to near the chain's locking (r/L = 0.99).
The curve is the semi-analytic one of :mod:`verification.uniaxial` (root finding on the
pointwise laws only); the finite-element solver of ``reference.mechanics.solver`` is
held against it at points along the curve, on the axisymmetric rectangle and on the 3D
O-grid cylinder, with the same boundary conditions as a test machine with frictionless
grips:

- bottom face u_z = 0, top face u_z = (l - 1) L (l the axial stretch from the initial
  reference), lateral face traction free;
- rigid-body modes removed by symmetry: u_r = 0 on the axis (axisymmetric), u_x = 0 on
  x = 0 and u_y = 0 on y = 0 (3D), both satisfied by the homogeneous solution.

The homogeneous state is in the FE space (displacements linear in X), so the FE and the
semi-analytic stresses must agree to the Newton tolerance, not merely to discretisation
error: the nominal stress P_33 = (axial reaction on the top face) / (reference
cross-section of the mesh) and the lateral stretch 1 + u_r(R)/R are compared.
"""

from __future__ import annotations

import csv
import time
from collections.abc import Callable

import numpy as np

from reference.atomic import atomic_path
from reference.parameters import GEOMETRY, TENDON
from verification.confined import run_confined
from verification.convergence import save_figure_atomic, write_json_atomic
from verification.provenance import provenance
from verification.uniaxial import COUPLINGS, UniaxialCase, grown, locking_stretch, uniaxial_curve

# FE vs semi-analytic: Newton stops at a residual 1e-10 of the initial one (the solver's
# default rtol), which leaves stresses exact to about 1e-10 relative; 1e-7 is the bound we
# assert, far below any discretisation error (the homogeneous state is in the FE space).
FE_RTOL = 1e-7

READINGS = {
    "R1": "stress-free log coefficient of (wlcmeq)",
    "R2": "mass-specific collagen energy: (rho0_c / rho0_c_ini) W(F^e)",
    "R3": "fluid stress h = kappa_f (J^ef - 1)",
    "R14": "lower bound sigma = sigma^c + tr(sigma^c)/3 1",
    "R80": "stress-stretch figure: nominal axial stress per initial area vs stretch from "
           "the unloaded state",
}


# ----------------------------------------------------------------- FE uniaxial tension

def _fe_model(case: UniaxialCase):
    from reference.mechanics import TissueModel, WLCCollagen

    return TissueModel(WLCCollagen(network=case.network, scaling=case.scaling),
                       fluid=case.coupling, kappa_f=case.kappa_f, cavitation=case.cavitation)


def _fields(case: UniaxialCase) -> dict:
    return dict(rho0_c=case.rho0_c, rho0_c_ini=case.rho0_c_ini, rho0_f=case.rho0_f,
                rho0_f_sat=case.rho0_f_sat)


def uniaxial_mesh(geometry: str, *, fine: bool = False):
    """The small meshes of the FE comparison (the homogeneous state needs no refinement)."""
    from reference.fem.meshes import axisymmetric_mesh, cylinder_level

    if geometry == "axisymmetric":
        return axisymmetric_mesh(4, 8) if fine else axisymmetric_mesh(2, 4)
    if geometry == "3d":
        return cylinder_level(1 if fine else 0)
    raise ValueError(f"geometry must be 'axisymmetric' or '3d', got {geometry!r}")


def _grip_conditions(geometry: str, stretch: float, length: float, radius: float):
    from reference.mechanics.solver import Dirichlet

    top = (stretch - 1.0) * length
    if geometry == "axisymmetric":
        return [Dirichlet(lambda x: np.abs(x[0]) <= 1e-12 * radius, 0, 0.0),
                Dirichlet(lambda x: np.abs(x[1]) <= 1e-12 * length, 1, 0.0),
                Dirichlet(lambda x: np.abs(x[1] - length) <= 1e-12 * length, 1, top)]
    return [Dirichlet(lambda x: np.abs(x[0]) <= 1e-12 * radius, 0, 0.0),
            Dirichlet(lambda x: np.abs(x[1]) <= 1e-12 * radius, 1, 0.0),
            Dirichlet(lambda x: np.abs(x[2]) <= 1e-12 * length, 2, 0.0),
            Dirichlet(lambda x: np.abs(x[2] - length) <= 1e-12 * length, 2, top)]


FE_NEWTON = {"nonlinear": "Newton (reference.fem.newton.newton, line search), consistent "
                          "Jacobian, one solve per point at load factor 1",
             "atol": "max(1e-10 N k theta A, 100 eps max|K_ii| h): an out-of-balance force "
                     "of 1e-10 of the network's energy scale on the section, or the "
                     "residual's round-off floor",
             "rtol": 0.0, "max_iter": 40, "halvings": 8,
             "halving": "on failure, reach the stretch through the midpoint (up to 8 times)",
             "linear_solver": "SuperLU, MMD ordering on A^T + A (scipy spsolve)"}
"""The FE points' Newton settings (:func:`fe_uniaxial`), for the records."""
SEMI_ANALYTIC = {"lateral_stretch": "Brent's method on P_11(l) = 0 (a = b), xtol 1e-300, "
                                    "rtol 4 eps; accepted when |P_11|, |P_22| <= 1e-9 "
                                    "max(N k theta, |P_33|)",
                 "locking_stretch": "Brent's method on r/L, xtol 1e-14, rtol 4 eps"}


def fe_mesh_record(geometry: str, order: int, *, formulation: str = "fbar",
                   axes: str = "cylindrical") -> dict:
    """The FE comparison's mesh and discretisation on ``geometry``, for the records."""
    mesh = uniaxial_mesh(geometry)
    kind = ("axisymmetric_mesh(2, 4): (R, Z) in [0, R0] x [0, L], quadrilaterals"
            if geometry == "axisymmetric" else "cylinder_level(0): the O-grid cylinder, "
            "hexahedra")
    return {"geometry": geometry, "mesh": kind, "n_elements": int(mesh.t.shape[1]),
            "n_nodes": int(mesh.p.shape[1]), "order": order, "element": f"Q{order}",
            "formulation": formulation, "axes": axes,
            "boundary": "u_z = 0 at the bottom, u_z = (l - 1) L at the top, lateral "
                        "traction free, symmetry planes / axis"}


def fe_uniaxial(case: UniaxialCase, stretches, *, geometry: str = "axisymmetric",
                order: int = 1, mesh=None, axes: str = "cylindrical",
                formulation: str = "fbar", max_iter: int = FE_NEWTON["max_iter"]) -> list[dict]:
    """FE uniaxial tension at each axial stretch (from the initial reference), in order.

    Each point is a fresh :class:`MechanicsSolver` at load factor 1 (concentrations at their
    given values), solved by ``reference.fem.newton`` on the solver's residual and
    consistent Jacobian. The first point starts from the growth expansion u = (g - 1) X,
    g = (rho0^c/rho0^c_ini)^(1/3) (data, not the semi-analytic answer); each later one
    from the previous solution plus the grip increment spread linearly along the axis,
    (l_k - l_(k-1)) Z e_z, so the Dirichlet rows hold from the first iterate.

    Convergence: ||R|| <= 1e-10 N k theta A (A the cross-section), i.e. an out-of-balance
    force of 1e-10 of the network's energy scale on the whole section, or the residual's
    round-off floor 100 eps max|K_ii| h if larger (the fluid near J = 1, the chain near
    locking); the Dirichlet rows are satisfied exactly by the predictor, so the norm
    measures equilibrium only.

    Returns per point: ``stretch``, ``P33`` (top reaction / reference cross-section),
    ``lateral`` (1 + u_r(R)/R), ``J_min``/``J_max`` over quadrature points, ``newton``
    (iterations), ``residuals`` (Newton history), ``wall_s``.
    """
    from reference.mechanics.solver import MechanicsProblem, MechanicsSolver
    from reference.fem.newton import NewtonError, newton

    mesh = uniaxial_mesh(geometry) if mesh is None else mesh
    axial = 1 if geometry == "axisymmetric" else 2
    length = float(np.ptp(mesh.p[axial]))
    radius = float(np.max(mesh.p[0]))
    model = _fe_model(case)
    out, u, lam_prev = [], None, None

    def solve_at(lam: float, u_prev, lam_prev, depth: int = 0):
        """Newton at axial stretch ``lam`` from the predictor; on failure (an inadmissible
        predictor or no convergence) reach ``lam`` through the midpoint, up to
        ``FE_NEWTON["halvings"]`` halvings."""
        problem = MechanicsProblem(mesh=mesh, geometry=geometry, order=order, model=model,
                                   fields=_fields(case), axes=axes,
                                   dirichlet=_grip_conditions(geometry, lam, length, radius),
                                   formulation=formulation, ramp_growth=False)
        solver = MechanicsSolver(problem)
        X = solver.doflocs
        if u_prev is None:
            u0 = ((case.growth_stretch - 1.0) * X).T.ravel()
            u0[axial::solver.dim] = (lam - 1.0) * X[axial]
        else:
            u0 = u_prev.copy()
            u0[axial::solver.dim] += (lam - lam_prev) * X[axial]
        area = float(solver.asm.w.sum()) / length      # the mesh's cross-section (measure)
        # 1e-10 of the network scale N k theta on the section, but not below the residual's
        # round-off floor: F carries round-off eps, so nodal forces carry about
        # eps |K_ii| h (h the element size); the upper-bound fluid's kappa_f near J = 1 and
        # the chain's stiffness near locking raise it (measured floors 1e-16 .. 8e-13 N,
        # estimate eps |K_ii| h = 2.5e-13 N for the fluid); we allow 100 eps max|K_ii| h:
        # the scene's FE_RTOL comparison, not this tolerance, is the acceptance test
        h = (float(solver.asm.w.sum()) / solver.asm.n_elements) ** (1.0 / solver.dim)
        if geometry == "axisymmetric":
            h = (float(np.prod(np.ptp(mesh.p, axis=1))) / mesh.t.shape[1]) ** 0.5
        try:
            K0 = solver.jacobian(u0, 1.0)
            floor = 100 * np.finfo(float).eps * np.abs(K0.diagonal()).max() * h
            atol = max(1e-10 * case.params.NkT * area, floor)
            res = newton(lambda x: solver.residual(x, 1.0), lambda x: solver.jacobian(x, 1.0),
                         u0, atol=atol, rtol=FE_NEWTON["rtol"], max_iter=max_iter)
        except (NewtonError, ValueError, FloatingPointError):
            if u_prev is None or depth >= FE_NEWTON["halvings"]:
                raise
            mid = 0.5 * (lam + lam_prev)
            _, u_mid, _, _ = solve_at(mid, u_prev, lam_prev, depth + 1)
            return solve_at(lam, u_mid, mid, depth + 1)
        return solver, res.x, res, area

    for lam in stretches:
        lam = float(lam)
        t0 = time.perf_counter()
        solver, u, res, area = solve_at(lam, u, lam_prev)
        lam_prev = lam
        X = solver.doflocs
        f_int = solver.internal_force(u)
        top = np.flatnonzero(np.abs(X[axial] - length) <= 1e-12 * length)
        force = float(f_int[solver.dim * top + axial].sum())
        U = u.reshape(-1, solver.dim)
        rim = int(np.argmax(X[0]))
        post = solver.postprocess(u)
        out.append({"stretch": lam, "P33": force / area,
                    "lateral": 1.0 + U[rim, 0] / X[0, rim],
                    "J_min": float(post["J"].min()), "J_max": float(post["J"].max()),
                    "newton": res.iterations, "residuals": res.residual_norms,
                    "wall_s": time.perf_counter() - t0})
    return out


def compare_fe(curve, fe_points: list[dict]) -> list[dict]:
    """Relative differences FE vs semi-analytic at the FE points (matched by stretch)."""
    from verification.uniaxial import solve_lateral

    scale = curve.case.params.NkT
    rows = []
    for p in fe_points:
        sa = solve_lateral(p["stretch"], curve.case)
        rows.append({**p, "P33_semi_analytic": sa.P33, "lateral_semi_analytic": sa.lateral[0],
                     "rel_diff_P33": abs(p["P33"] - sa.P33) / max(abs(sa.P33), scale),
                     "rel_diff_lateral": abs(p["lateral"] - sa.lateral[0]) / sa.lateral[0]})
    return rows


# ----------------------------------------------------------------- the scene

def _cases() -> list[UniaxialCase]:
    out = []
    for coupling in COUPLINGS:
        before = UniaxialCase(coupling=coupling)
        out += [before, grown(before, 600.0)]
    return out


def _write_csv_atomic(path: str, rows: list[dict]) -> None:
    with atomic_path(path, suffix=".csv") as tmp, open(tmp, "w", newline="") as fh:
        fields = list(dict.fromkeys(k for r in rows for k in r))
        w = csv.DictWriter(fh, fieldnames=fields)
        w.writeheader()
        w.writerows(rows)


def _plot(results: list[dict], path: str) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axs = plt.subplots(2, 3, figsize=(12, 7), sharex=True)
    for res in results:
        col = COUPLINGS.index(res["case"]["coupling"])
        after = res["case"]["rho0_c"] > res["case"]["rho0_c_ini"]
        colour = "tab:red" if after else "tab:blue"
        lab = f"rho0_c = {res['case']['rho0_c']:g}"
        sa = res["semi_analytic"]
        ts = [r["test_stretch"] for r in sa]
        axs[0, col].plot(ts, [r["P33"] / 1e3 for r in sa], color=colour, label=lab)
        axs[1, col].plot(ts, [r["sigma33"] / 1e3 for r in sa], color=colour, label=lab)
        u3 = res["unloaded"][2]
        for name, marker in (("axisymmetric-Q1", "o"), ("3d-Q1", "x")):
            fe = res["fe"].get(name, [])
            if fe:
                axs[0, col].plot([p["stretch"] / u3 for p in fe], [p["P33"] / 1e3 for p in fe],
                                 marker, color=colour, ms=5, mfc="none",
                                 label=f"FE {name}" if after else None)
        axs[0, col].set_title(f"coupling: {res['case']['coupling']}")
    for ax in axs[0]:
        ax.set_ylabel("P33: force / initial area (kPa)")
        ax.legend(fontsize=7)
        ax.grid(True, lw=0.3)
    for ax in axs[1]:
        ax.set_ylabel("sigma33: Cauchy (kPa)")
        ax.set_xlabel("stretch from the unloaded state")
        ax.grid(True, lw=0.3)
    fig.suptitle("Homogeneous uniaxial tension to r/L = 0.99, before and after growth "
                 "(lines: semi-analytic; markers: FE)")
    fig.tight_layout()
    save_figure_atomic(fig, path)
    plt.close(fig)


def run_uniaxial(json_path: str | None = None, csv_path: str | None = None,
                 plot_path: str | None = None, quick: bool = False,
                 progress: bool = False) -> int:
    """The ``uniaxial`` scene (module docstring). Prints a summary per case; the
    point-by-point comparison goes to ``csv_path`` and ``json_path`` (``"-"``: standard
    output). ``progress``: a tqdm bar over the cases on standard error. Returns 0 if every
    FE point agrees with the semi-analytic curve to ``FE_RTOL``, else 1."""
    import sys

    from tqdm import tqdm

    n_points = 12 if quick else 40
    fe_every = 4 if quick else 3
    geometries = {"axisymmetric-Q1": ("axisymmetric", 1), "3d-Q1": ("3d", 1)}
    if not quick:
        geometries["axisymmetric-Q2"] = ("axisymmetric", 2)
    results, csv_rows, worst = [], [], 0.0
    for case in tqdm(_cases(), desc="uniaxial", unit="case", file=sys.stderr, leave=False,
                     disable=None if progress else True):
        curve = uniaxial_curve(case, n_points=n_points)
        idx = sorted(set(range(0, n_points, fe_every)) | {n_points - 1})
        stretches = [curve.points[i].stretch for i in idx]
        fe = {}
        for name, (geometry, order) in geometries.items():
            if quick and geometry == "3d" and case.coupling != "none":
                continue  # quick: the 3D mesh only for the collagen alone
            pts = stretches if not (quick and geometry == "3d") else stretches[::2]
            fe[name] = compare_fe(curve, fe_uniaxial(case, pts, geometry=geometry,
                                                     order=order))
            worst = max([worst] + [max(r["rel_diff_P33"], r["rel_diff_lateral"])
                                   for r in fe[name]])
        locking = {f"{s:g}": locking_stretch(case, chain_fraction=s)
                   for s in (0.99, 0.999, 0.9999)}
        res = {"case": case.as_dict(), "label": case.label(),
               "growth_stretch": case.growth_stretch, "unloaded": curve.unloaded.tolist(),
               "locking_stretch": locking, "semi_analytic": curve.rows(), "fe": fe}
        results.append(res)
        for r in curve.rows():
            csv_rows.append({"coupling": case.coupling, "rho0_c": case.rho0_c,
                             "source": "semi-analytic", **r})
        for name, pts in fe.items():
            for p in pts:
                csv_rows.append({"coupling": case.coupling, "rho0_c": case.rho0_c,
                                 "source": f"fe-{name}", "stretch": p["stretch"],
                                 "test_stretch": p["stretch"] / curve.unloaded[2],
                                 "lateral_1": p["lateral"], "P33": p["P33"],
                                 "rel_diff_P33": p["rel_diff_P33"],
                                 "rel_diff_lateral": p["rel_diff_lateral"]})
    growth = _growth_summary(results)
    passed = worst <= FE_RTOL
    _print_summary(results, growth, worst, passed)
    if json_path:
        write_json_atomic(json_path, {
            "schema": "growthref.uniaxial/1",
            "scene": "uniaxial", "quick": quick, "fe_rtol": FE_RTOL,
            "max_relative_difference": worst, "passed": passed, "growth": growth,
            "results": results,
            "provenance": provenance(
                parameters=TENDON, geometry=GEOMETRY, readings=READINGS,
                cases=[c.as_dict() for c in _cases()],
                mesh={name: fe_mesh_record(g, k) for name, (g, k) in geometries.items()},
                solver={"fe": FE_NEWTON, "semi_analytic": SEMI_ANALYTIC,
                        "fe_rtol": FE_RTOL},
                points={"semi_analytic": n_points, "fe_every": fe_every,
                        "chain_fraction_max": 0.99,
                        "quick_3d": "the 3D mesh for the collagen alone, every second "
                                    "point" if quick else None})})
        if json_path != "-":
            print(f"wrote {json_path} (every FE point against the curve)")
    if csv_path:
        _write_csv_atomic(csv_path, csv_rows)
        print(f"wrote {csv_path} ({len(csv_rows)} rows: the curves and every FE point)")
    if plot_path:
        _plot(results, plot_path)
        print(f"wrote {plot_path}")
    return 0 if passed else 1


def _growth_summary(results: list[dict]) -> dict:
    """Grown / ungrown force ratio at equal stretch from the unloaded state, per coupling."""
    out = {}
    for coupling in COUPLINGS:
        pair = [r for r in results if r["case"]["coupling"] == coupling]
        before = next(r for r in pair if r["case"]["rho0_c"] == r["case"]["rho0_c_ini"])
        after = next(r for r in pair if r["case"]["rho0_c"] > r["case"]["rho0_c_ini"])
        ratios_P = [a["P33"] / b["P33"] for a, b in zip(after["semi_analytic"][1:],
                                                        before["semi_analytic"][1:])]
        ratios_s = [a["sigma33"] / b["sigma33"] for a, b in zip(after["semi_analytic"][1:],
                                                                before["semi_analytic"][1:])]
        out[coupling] = {
            "P33_ratio_min": min(ratios_P), "P33_ratio_max": max(ratios_P),
            "sigma33_ratio_min": min(ratios_s), "sigma33_ratio_max": max(ratios_s),
            "g_squared": after["growth_stretch"] ** 2,
            "test_stretch_at_r/L=0.99": {
                "before": before["locking_stretch"]["0.99"] / before["unloaded"][2],
                "after": after["locking_stretch"]["0.99"] / after["unloaded"][2]},
        }
    return out


def _print_summary(results, growth, worst, passed) -> None:
    """A few lines: per case the FE points checked, their worst difference and the
    near-locking stretch; the growth ratios; the verdict. The points are in the files."""
    print("Homogeneous uniaxial tension to r/L = 0.99: semi-analytic curve vs FE "
          "(P33 = force / initial area)")
    print(f"  {'case':<28} {'FE points':>9} {'max rel diff':>12}   near-locking stretch l "
          "at r/L = 0.99, 0.999, 0.9999")
    for res in results:
        pts = [p for ps in res["fe"].values() for p in ps]
        diff = max((max(p["rel_diff_P33"], p["rel_diff_lateral"]) for p in pts), default=0.0)
        ls = res["locking_stretch"]
        print(f"  {res['label']:<28} {len(pts):>9} {diff:12.2e}   "
              + "  ".join(f"{ls[k]:.6f}" for k in ls))
    print("growth 500 -> 600 kg/m^3 at equal stretch from the unloaded state:")
    for coupling, g in growth.items():
        print(f"  {coupling:<6} P33 ratio {g['P33_ratio_min']:.6f}..{g['P33_ratio_max']:.6f} "
              f"(g^2 = {g['g_squared']:.6f}), sigma33 ratio {g['sigma33_ratio_min']:.6f}.."
              f"{g['sigma33_ratio_max']:.6f}")
    print(f"max relative FE - semi-analytic difference {worst:.3e} "
          f"({'<=' if passed else '>'} {FE_RTOL:g}): {'PASS' if passed else 'FAIL'}")


SCENES: dict[str, Callable[..., int]] = {"uniaxial": run_uniaxial,
                                         "confined-compression": run_confined}


def main() -> int:
    return run_uniaxial(quick=True)


if __name__ == "__main__":
    raise SystemExit(main())
