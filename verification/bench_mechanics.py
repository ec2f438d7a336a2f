"""Speed of one Newton iteration of the mechanics solve (a benchmark, not a test).

What is timed, per mesh (medians of ``repeats`` runs, all in one process, side by side):

- ``residual``: ``MechanicsSolver.residual(u)`` (F, F-bar, stresses, assembly);
- ``jacobian``: ``MechanicsSolver.jacobian(u)`` (consistent tangent, assembly to CSR);
- ``laplacian``: a plain scikit-fem vector Laplacian ``ddot(grad u, grad v)`` on the same
  mesh, element and quadrature (``BilinearForm.assemble``), the yardstick of the
  throughput goal: (residual + jacobian) / laplacian within a factor of 3;
- ``solve``: the linear solve K du = -R with each solver of ``reference.fem.linsolve``
  (``superlu``; ``pardiso`` if pypardiso is installed; ``amg``, smoothed aggregation with
  the rigid-body modes as near-null space), its relative residual ||K du + R|| / ||R||
  and iteration count.

The state u is a generic admissible one: homogeneous uniaxial stretch 1.1 with the lateral
contraction 0.96 plus a smooth bending perturbation, so every term (collagen, fluid on the
compressed side, F-bar) is active. Model: WLC collagen + upper-bound fluid with
cavitation, F-bar, Q1 (and Q2 on the axisymmetric meshes), Table ``parameters``.

Newton iteration (printed first): on the 3840-hexahedron cylinder
(``cylinder_mesh(n_radial=8, n_axial=20)``, 13,167 dofs, Q1, WLC collagen + upper-bound fluid,
F-bar) the pieces of one Newton iteration are timed in interleaved rounds (every piece once
per round, so machine load affects all alike), and medians printed: the residual; the
tangent by the original assembly path (dense-B kernel, COO -> CSR) and the current one
(structured kernel, fixed sparsity pattern); the linear solve K du = -R by every
configuration of :data:`SOLVER_CONFIGS`: each registry solver as configured by default and
as it was originally (``*-original``: no elimination of the Dirichlet rows, nonsymmetric
LU / GMRES, a new analysis every call); and residual + tangent + solve per configuration.
PARDISO's first call (with the symbolic analysis) is reported apart: the rounds after it
reuse the analysis, as Newton iterations 2, 3, ... do.

Load steps (``--newton-only`` prints them too): ``MechanicsSolver.solve(n_steps=2)`` of the
same problem from u = 0 (two load steps to the stretch 1.1; one step of the full load stalls
at the cavitation kink and is cut, which measures the line search, not the iteration) with
each default solver: Newton iterations per step (the equilibrium iterations included),
linear solves, residual evaluations, and the wall time.

Meshes: the 3D O-grid cylinder at levels 0..3 (144 .. 73,728 hexahedra; level 3 only with
``--full``) and the axisymmetric rectangle at three sizes. Output: a printed table and JSON
(with provenance). For reference, the paper reports about 27 s per Newton iteration of its
3D mechanics solve (FEAP, 3.4 GHz Xeon), mesh size not stated.
"""

from __future__ import annotations

import argparse
import math
import os
import time

import numpy as np

from reference.parameters import GEOMETRY, TENDON
from verification.convergence import write_json_atomic
from verification.provenance import provenance

R, L = GEOMETRY.radius, GEOMETRY.length


def _median(fn, repeats: int) -> tuple[float, object]:
    times, out = [], None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return float(np.median(times)), out


def _problem(mesh, geometry: str, order: int):
    from reference.mechanics.solver import Dirichlet, MechanicsProblem
    from reference.mechanics import TissueModel, WLCCollagen

    axial = 1 if geometry == "axisymmetric" else 2
    tol = 1e-9
    bcs = [Dirichlet(lambda x: np.abs(x[axial]) < tol * L, axial, 0.0),
           Dirichlet(lambda x: np.abs(x[axial] - L) < tol * L, axial, 0.1 * L)]
    if geometry == "axisymmetric":
        bcs.append(Dirichlet(lambda x: np.abs(x[0]) < tol * R, 0, 0.0))
    else:
        bcs += [Dirichlet(lambda x: np.abs(x[0]) < tol * R, 0, 0.0),
                Dirichlet(lambda x: np.abs(x[1]) < tol * R, 1, 0.0)]
    return MechanicsProblem(mesh=mesh, geometry=geometry, order=order,
                            model=TissueModel(WLCCollagen(), fluid="upper"),
                            fields=dict(rho0_c=500.0, rho0_c_ini=500.0, rho0_f=500.0,
                                        rho0_f_sat=500.0),
                            dirichlet=bcs)


def _state(solver, geometry: str) -> np.ndarray:
    X = solver.doflocs
    dim = solver.dim
    u = np.zeros((X.shape[1], dim))
    axial = dim - 1
    u[:, axial] = 0.1 * X[axial]
    u[:, 0] = -0.04 * X[0] + 1e-3 * R * np.sin(np.pi * X[axial] / L)
    if geometry == "3d":
        u[:, 1] = -0.04 * X[1]
    return u.ravel()


def _near_null_space(X: np.ndarray, geometry: str) -> dict:
    """Options of the ``amg`` solver: 3D rigid-body modes, or in (r, z) the axial
    translation and the radial breathing mode (the only rigid motion of an axisymmetric
    body is axial; breathing is its softest mode)."""
    if geometry == "3d":
        return {"coordinates": X, "block_size": 3}
    n = X.shape[1]
    B = np.zeros((2 * n, 2))
    B[1::2, 0] = 1.0
    B[0::2, 1] = X[0] / R
    return {"near_null_space": B, "block_size": 2}


def _vector_laplacian_time(mesh, order: int, intorder: int, repeats: int) -> float:
    import skfem
    from skfem.helpers import ddot, grad

    from reference.fem.spaces import element_for

    basis = skfem.Basis(mesh, skfem.ElementVector(element_for(mesh, order)),
                        intorder=intorder)

    @skfem.BilinearForm
    def vector_laplacian(u, v, _):
        return ddot(grad(u), grad(v))

    t, _ = _median(lambda: vector_laplacian.assemble(basis), repeats)
    return t


def bench_mesh(name: str, mesh, geometry: str, order: int, *, repeats: int,
               solvers: tuple[str, ...]) -> dict:
    """Time residual, Jacobian, Laplacian and linear solves on one mesh."""
    from reference.mechanics.solver import MechanicsSolver

    t0 = time.perf_counter()
    solver = MechanicsSolver(_problem(mesh, geometry, order))
    setup = time.perf_counter() - t0
    u = _state(solver, geometry)
    _ = solver.bc_scale                       # computed once, outside the timings
    t_res, Rv = _median(lambda: solver.residual(u), repeats)
    t_jac, K = _median(lambda: solver.jacobian(u), repeats)
    t_lap = _vector_laplacian_time(mesh, order, solver.asm.intorder, repeats)
    row = {"mesh": name, "geometry": geometry, "order": order,
           "n_elements": int(mesh.t.shape[1]), "n_dofs": int(solver.n_dofs),
           "n_quadrature_points": int(solver.asm.n_points), "setup_s": setup,
           "residual_s": t_res, "jacobian_s": t_jac, "laplacian_s": t_lap,
           "assembly_ratio": (t_res + t_jac) / t_lap, "nnz": int(K.nnz), "solves": {}}
    from reference.fem.linsolve import get_linear_solver

    r = -Rv
    for s in solvers:
        options = _near_null_space(solver.doflocs, geometry) if s == "amg" else {}
        solve = get_linear_solver(s, **options)
        try:
            t, x = _median(lambda solve=solve: solve(K, r),
                           1 if row["n_dofs"] > 5e4 else repeats)
            rel = float(np.linalg.norm(K @ x - r) / np.linalg.norm(r))
            row["solves"][s] = {"time_s": t, "iterations": getattr(solve, "iterations", 1),
                                "relative_residual": rel}
        except (RuntimeError, MemoryError) as exc:
            row["solves"][s] = {"error": str(exc)}
    best = min((v["time_s"] for v in row["solves"].values() if "time_s" in v), default=math.nan)
    row["newton_iteration_s"] = t_res + t_jac + best
    return row


def _timed(fn) -> tuple[float, object]:
    t0 = time.perf_counter()
    out = fn()
    return time.perf_counter() - t0, out


def _tangent(solver, u: np.ndarray, *, old: bool):
    """The Jacobian by the original path (dense-B kernel, COO -> CSR, 4096-element chunks)
    or the current one (structured kernel, fixed pattern, the default chunk)."""
    asm = solver.asm
    saved = asm.kernel, asm.sparse_assembly, asm.chunk
    if old:
        asm.kernel, asm.sparse_assembly, asm.chunk = "dense", "coo", 4096
    try:
        return solver.jacobian(u)
    finally:
        asm.kernel, asm.sparse_assembly, asm.chunk = saved


# name -> (registry name, options): each solver as configured by default and as it was
# originally (no elimination of the Dirichlet rows, nonsymmetric LU / GMRES, pyamg's dense
# coarse solver, a new PARDISO analysis every call); "amg" options get the coordinates
SOLVER_CONFIGS = {
    "superlu": ("superlu", {}),
    "superlu-original": ("superlu", {"eliminate": False}),
    "pardiso": ("pardiso", {}),
    "pardiso-original": ("pardiso", {"eliminate": False, "symmetric": False,
                                     "reuse_analysis": False}),
    "amg": ("amg", {}),
    "amg-reuse": ("amg", {"reuse_hierarchy": True}),
    "amg-original": ("amg", {"eliminate": False, "symmetry": "nonsymmetric",
                             "coarse_solver": "pinv"}),
}


def _configured_solvers(X: np.ndarray, names=None) -> dict:
    """The available configurations of :data:`SOLVER_CONFIGS` (all, or ``names``)."""
    from reference.fem.linsolve import available_linear_solvers, get_linear_solver

    out = {}
    for name, (base, options) in SOLVER_CONFIGS.items():
        if base not in available_linear_solvers() or (names and name not in names):
            continue
        if base == "amg":
            options = {"coordinates": X, "block_size": 3, **options}
        out[name] = get_linear_solver(base, **options)
    return out


def _newton_problem(n_radial: int, n_axial: int):
    from reference.mechanics.solver import MechanicsSolver
    from reference.fem.meshes import cylinder_mesh

    mesh = cylinder_mesh(n_radial=n_radial, n_axial=n_axial)
    solver = MechanicsSolver(_problem(mesh, "3d", 1))
    _ = solver.bc_scale                       # computed once, outside the timings
    return mesh, solver


def bench_newton_iteration(*, n_radial: int = 8, n_axial: int = 20, repeats: int = 5,
                           solvers=None) -> dict:
    """Medians of the pieces of one mechanics Newton iteration (module docstring)."""
    mesh, solver = _newton_problem(n_radial, n_axial)
    u = _state(solver, "3d")
    configured = _configured_solvers(solver.doflocs, solvers)
    pieces = {"residual": lambda: solver.residual(u),
              "tangent_old": lambda: _tangent(solver, u, old=True),
              "tangent_new": lambda: _tangent(solver, u, old=False)}
    times: dict[str, list[float]] = {k: [] for k in list(pieces) + list(configured)}
    first: dict[str, float] = {}
    rel: dict[str, float] = {}
    its: dict[str, int] = {}
    for k in range(repeats + 1):              # round 0: PARDISO's first analysis, warm-up
        for name, fn in pieces.items():
            t, out = _timed(fn)
            if k:
                times[name].append(t)
            if name == "residual":
                r = -out
            elif name == "tangent_new":
                K = out
        for name, solve in configured.items():
            t, x = _timed(lambda solve=solve, K=K, r=r: solve(K, r))
            if k:
                times[name].append(t)
            else:
                first[name] = t
            rel[name] = float(np.linalg.norm(K @ x - r) / np.linalg.norm(r))
            its[name] = int(getattr(solve, "iterations", 1))
    med = {k: float(np.median(v)) for k, v in times.items()}
    return {"mesh": f"cylinder_mesh(n_radial={n_radial}, n_axial={n_axial})",
            "n_elements": int(mesh.t.shape[1]), "n_dofs": int(solver.n_dofs),
            "nnz": int(K.nnz), "repeats": repeats, "median_s": med, "first_call_s": first,
            "relative_residual": rel, "iterations": its,
            "threads": {v: os.environ.get(v) for v in ("OMP_NUM_THREADS", "MKL_NUM_THREADS")},
            "newton_iteration_s": {name: med["residual"] + med["tangent_new"] + med[name]
                                   for name in configured}}


class _CountedSolve:
    """A linear solver that counts its calls and their time."""

    def __init__(self, solve):
        self.solve, self.calls, self.seconds = solve, 0, 0.0

    def __call__(self, K, r):
        t0 = time.perf_counter()
        x = self.solve(K, r)
        self.seconds += time.perf_counter() - t0
        self.calls += 1
        return x


def bench_load_steps(*, n_radial: int = 8, n_axial: int = 20, n_steps: int = 2,
                     solvers=("superlu", "pardiso", "amg", "amg-reuse")) -> dict:
    """Newton iterations and wall time of ``solve(n_steps=...)`` per solver (docstring)."""
    _mesh, solver = _newton_problem(n_radial, n_axial)
    out = {"mesh": f"cylinder_mesh(n_radial={n_radial}, n_axial={n_axial})",
           "n_steps": n_steps, "solvers": {}}
    calls = {"residual": 0}
    residual = solver.residual

    def counted_residual(*args, **kwargs):
        calls["residual"] += 1
        return residual(*args, **kwargs)

    solver.residual = counted_residual
    for name, solve in _configured_solvers(solver.doflocs, solvers).items():
        lin = _CountedSolve(solve)
        calls["residual"] = 0
        t0 = time.perf_counter()
        try:
            sol = solver.solve(n_steps=n_steps, linear_solve=lin)
        except RuntimeError as exc:           # LinearSolveError, MechanicsSolveError
            out["solvers"][name] = {"error": str(exc)[:300], "time_s": time.perf_counter() - t0,
                                    "linear_solves": lin.calls}
            continue
        out["solvers"][name] = {
            "time_s": time.perf_counter() - t0,
            "newton_iterations": [int(r.iterations) for r in sol.newton],
            "loads": [float(v) for v in sol.loads], "cuts": int(sol.cuts),
            "linear_solves": lin.calls, "linear_solve_s": lin.seconds,
            "residual_evaluations": calls["residual"],
            "final_residual": [float(r.residual_norms[-1]) for r in sol.newton]}
    solver.residual = residual
    return out


def load_steps_text(b: dict) -> str:
    """The load-step figures as printed lines."""
    lines = [f"Load steps, {b['mesh']}: solve(n_steps={b['n_steps']}) from u = 0"]
    for name, v in b["solvers"].items():
        if "error" in v:
            lines.append(f"  {name:<10} failed after {v['time_s']:.1f} s, {v['linear_solves']} "
                         f"linear solves: {v['error'][:120]}")
            continue
        lines.append(f"  {name:<10} {v['time_s']:7.2f} s, Newton iterations per step "
                     f"{v['newton_iterations']}, cuts {v['cuts']}, {v['linear_solves']} "
                     f"linear solves ({v['linear_solve_s']:.2f} s), "
                     f"{v['residual_evaluations']} residuals")
    return "\n".join(lines)


def newton_text(b: dict) -> str:
    """The Newton-iteration figures as printed lines."""
    m = b["median_s"]
    lines = [(f"Newton iteration, {b['mesh']}: {b['n_elements']} hexahedra, "
              f"{b['n_dofs']} dofs, nnz {b['nnz']}, medians of {b['repeats']} interleaved "
              f"rounds, threads {b['threads']}"),
             f"  residual                                 {m['residual']:8.3f} s",
             f"  tangent, old (dense B, COO->CSR, 4096)   {m['tangent_old']:8.3f} s",
             f"  tangent, new (structured, pattern, 512)  {m['tangent_new']:8.3f} s",
             (f"  tangent speed-up                         "
              f"{m['tangent_old'] / m['tangent_new']:8.2f} x")]
    for name, total in b["newton_iteration_s"].items():
        its = b["iterations"][name]
        its = f", {its} its" if name.startswith("amg") else ""
        lines.append(f"  solve {name:<17} {m[name]:7.3f} s (first call "
                     f"{b['first_call_s'][name]:6.3f} s, rel. residual "
                     f"{b['relative_residual'][name]:.1e}{its}); per Newton iteration "
                     f"{total:7.3f} s")
    return "\n".join(lines)


def run(*, full: bool = False, repeats: int = 3) -> dict:
    from reference.fem.meshes import axisymmetric_mesh, cylinder_level

    rows = []
    levels = (0, 1, 2, 3) if full else (0, 1, 2)
    for lev in levels:
        mesh = cylinder_level(lev)
        solvers = _table_solvers() if lev <= 2 else ("amg",)
        rows.append(bench_mesh(f"cylinder-L{lev}", mesh, "3d", 1,
                               repeats=repeats if lev <= 2 else 1, solvers=solvers))
        print(_row_text(rows[-1]), flush=True)
    for nr, nz in AXISYMMETRIC_MESHES:
        for order in (1, 2):
            rows.append(bench_mesh(f"axisym-{nr}x{nz}", axisymmetric_mesh(nr, nz), "axisymmetric",
                                   order, repeats=repeats, solvers=_table_solvers()))
            print(_row_text(rows[-1]), flush=True)
    return {"benchmark": "mechanics", "rows": rows,
            "provenance": provenance(parameters=TENDON, geometry=GEOMETRY, full=full,
                                     repeats=repeats, **bench_record(full))}


AXISYMMETRIC_MESHES = ((8, 96), (16, 192), (32, 384))


def bench_record(full: bool) -> dict:
    """The benchmark's model, meshes and solver settings, for its provenance."""
    from reference.fem.linsolve import AMGSolver
    from reference.mechanics.solver import MechanicsSolver
    from verification.provenance import settings_of

    return {
        "model": {"collagen": "WLCCollagen() (Table parameters)", "fluid": "upper",
                  "kappa_f": TENDON.kappa_f, "cavitation": True, "formulation": "fbar",
                  "concentrations": "rho0_c = rho0_c_ini = rho0_f = rho0_f_sat = 500 kg/m^3",
                  "state": "uniaxial stretch 1.1, lateral 0.96, plus a bending perturbation "
                           "1e-3 R sin(pi Z / L)",
                  "boundary": "u_z = 0 at Z = 0, u_z = 0.1 L at Z = L, symmetry planes"},
        "mesh": {"table": {"cylinder_levels": [0, 1, 2, 3] if full else [0, 1, 2],
                           "cylinder_order": 1,
                           "axisymmetric": [f"axisymmetric_mesh({a}, {b})"
                                            for a, b in AXISYMMETRIC_MESHES],
                           "axisymmetric_orders": [1, 2]},
                 "newton_iteration": "cylinder_mesh(n_radial=8, n_axial=20): 3840 "
                                     "hexahedra, Q1", "load_steps": "the same mesh"},
        "solver": {"linear_solvers": {k: {"solver": v[0], **v[1]}
                                      for k, v in SOLVER_CONFIGS.items()},
                   "amg_near_null_space": "3D: rigid-body modes from the coordinates; "
                                          "axisymmetric: axial translation and breathing",
                   "amg": settings_of(AMGSolver.__init__),
                   "direct_accuracy": "each solve's relative residual ||K du + R|| / ||R|| "
                                      "is recorded with its time",
                   "load_steps": settings_of(MechanicsSolver.solve, n_steps=2,
                                             linear_solve="each default solver")}}


def _table_solvers() -> tuple[str, ...]:
    from reference.fem.linsolve import available_linear_solvers

    return available_linear_solvers()


HEADER = (f"{'mesh':<18} {'Q':>2} {'elements':>9} {'dofs':>8} {'resid s':>8} {'jacob s':>8} "
          f"{'lapl s':>8} {'ratio':>6} {'slu s':>8} {'pard s':>8} {'amg s':>8} {'amg it':>6} "
          f"{'newton s':>9}")


def _row_text(r: dict) -> str:
    s = r["solves"]
    t = {k: s.get(k, {}).get("time_s", math.nan) for k in ("superlu", "pardiso", "amg")}
    it = s.get("amg", {}).get("iterations", "-")
    return (f"{r['mesh']:<18} {r['order']:>2} {r['n_elements']:>9} {r['n_dofs']:>8} "
            f"{r['residual_s']:8.3f} {r['jacobian_s']:8.3f} {r['laplacian_s']:8.3f} "
            f"{r['assembly_ratio']:6.2f} {t['superlu']:8.3f} {t['pardiso']:8.3f} "
            f"{t['amg']:8.3f} {it!s:>6} {r['newton_iteration_s']:9.3f}")


def main(json_path: str = "bench_mechanics.json", *, full: bool = False,
         repeats: int = 3, newton_only: bool = False, newton_repeats: int = 5,
         load_steps: bool = True, solvers=None) -> int:
    newton_figures = bench_newton_iteration(repeats=newton_repeats, solvers=solvers)
    print(newton_text(newton_figures) + "\n", flush=True)
    steps = None
    if load_steps:
        steps = bench_load_steps()
        print(load_steps_text(steps) + "\n", flush=True)
    if newton_only:
        result = {"benchmark": "mechanics", "rows": [],
                  "provenance": provenance(parameters=TENDON, geometry=GEOMETRY, full=full,
                                           repeats=repeats, **bench_record(full))}
    else:
        print(HEADER)
        result = run(full=full, repeats=repeats)
        print("\n" + HEADER)
        for r in result["rows"]:
            print(_row_text(r))
    result["newton_iteration"] = newton_figures
    result["load_steps"] = steps
    write_json_atomic(json_path, result)
    print(f"wrote {json_path}")
    return 0


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", default="bench_mechanics.json")
    ap.add_argument("--full", action="store_true", help="include the 73,728-element level 3")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--newton-only", action="store_true",
                    help="only the Newton-iteration and load-step figures on the "
                         "3840-element cylinder")
    ap.add_argument("--newton-repeats", type=int, default=5)
    ap.add_argument("--no-load-steps", action="store_true",
                    help="skip the load-step solves (Newton iteration counts)")
    ap.add_argument("--solvers", nargs="+", choices=list(SOLVER_CONFIGS),
                    help="linear-solver configurations of the Newton-iteration figures "
                         "(default: all available)")
    a = ap.parse_args()
    raise SystemExit(main(a.json, full=a.full, repeats=a.repeats, newton_only=a.newton_only,
                          newton_repeats=a.newton_repeats, load_steps=not a.no_load_steps,
                          solvers=a.solvers))
