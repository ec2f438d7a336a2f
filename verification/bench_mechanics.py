"""Speed of one Newton iteration of the mechanics solve (a benchmark, not a test).

What is timed, per mesh (medians of ``repeats`` runs, all in one process, side by side):

- ``residual``: ``MechanicsSolver.residual(u)`` (F, F-bar, stresses, assembly);
- ``jacobian``: ``MechanicsSolver.jacobian(u)`` (consistent tangent, assembly to CSR);
- ``laplacian``: a plain scikit-fem vector Laplacian ``ddot(grad u, grad v)`` on the same
  mesh, element and quadrature (``BilinearForm.assemble``), the yardstick of the issue's
  throughput goal: (residual + jacobian) / laplacian within a factor of 3;
- ``solve``: the linear solve K du = -R with each candidate solver, its relative residual
  ||K du + R|| / ||R|| and iteration count:
  ``spsolve-mmd`` (SuperLU, ``permc_spec="MMD_AT_PLUS_A"``; the default COLAMD ordering is
  3x slower and larger on 3D meshes, measured-facts.md) and ``pyamg-gmres`` (smoothed
  aggregation with the rigid-body modes as near-null space, preconditioning restarted
  GMRES to 1e-8; the F-bar tangent with Dirichlet rows is not symmetric, so not CG).

The state u is a generic admissible one: homogeneous uniaxial stretch 1.1 with the lateral
contraction 0.96 plus a smooth bending perturbation, so every term (collagen, fluid on the
compressed side, F-bar) is active. Model: WLC collagen + upper-bound fluid with
cavitation, F-bar, Q1 (and Q2 on the axisymmetric meshes), Table ``parameters``.

Newton iteration (printed first): on the 3840-hexahedron cylinder
(``cylinder_mesh(n_radial=8, n_axial=20)``, 13,167 dofs, Q1, WLC collagen + upper-bound fluid,
F-bar) the pieces of one Newton iteration are timed in interleaved rounds (every piece once
per round, so machine load affects all alike), and medians printed: the residual; the
tangent by the original path (dense-B kernel, COO -> CSR) and the current one (structured
kernel, fixed sparsity pattern); the linear solve K du = -R by each available solver of
``reference.fem.linsolve`` (``superlu``, ``amg`` with the rigid-body modes, ``pardiso`` if
pypardiso is installed); and residual + tangent + solve per solver.

Meshes: the 3D O-grid cylinder at levels 0..3 (144 .. 73,728 hexahedra; level 3 only with
``--full``) and the axisymmetric rectangle at three sizes. Output: a printed table and JSON
(with provenance). For reference, the paper reports about 27 s per Newton iteration of its
3D mechanics solve (FEAP, 3.4 GHz Xeon), mesh size not stated.
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np
import scipy.sparse.linalg as spla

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
    from reference.fem.mechanics_solver import Dirichlet, MechanicsProblem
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


def _rigid_body_modes(X: np.ndarray, geometry: str) -> np.ndarray:
    """Near-null space for smoothed aggregation: translations (and rotations in 3D)."""
    n = X.shape[1]
    if geometry == "axisymmetric":      # only the axial translation is rigid in (r, z)
        B = np.zeros((2 * n, 2))
        B[1::2, 0] = 1.0
        B[0::2, 1] = X[0] / R           # radial breathing: a soft mode worth carrying
        return B
    B = np.zeros((3 * n, 6))
    for i in range(3):
        B[i::3, i] = 1.0
    x, y, z = X / R
    B[0::3, 3], B[1::3, 3] = -y, x
    B[1::3, 4], B[2::3, 4] = -z, y
    B[0::3, 5], B[2::3, 5] = z, -x
    return B


def _solve_mmd(K, r):
    return spla.spsolve(K.tocsc(), r, permc_spec="MMD_AT_PLUS_A"), 1


def _solve_amg(K, r, B):
    import pyamg

    its = []
    ml = pyamg.smoothed_aggregation_solver(K.tocsr(), B=B, symmetry="nonsymmetric",
                                           max_coarse=500)
    x, info = spla.gmres(K, r, M=ml.aspreconditioner(), rtol=1e-8, restart=50, maxiter=20,
                         callback=lambda rk: its.append(rk), callback_type="pr_norm")
    if info != 0:
        raise RuntimeError(f"pyamg-gmres did not converge (info {info})")
    return x, len(its)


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
    from reference.fem.mechanics_solver import MechanicsSolver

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
    B = _rigid_body_modes(solver.doflocs, geometry)
    r = -Rv
    for s in solvers:
        fn = (lambda: _solve_mmd(K, r)) if s == "spsolve-mmd" else (lambda: _solve_amg(K, r, B))
        try:
            t, (x, its) = _median(fn, 1 if row["n_dofs"] > 5e4 else repeats)
            rel = float(np.linalg.norm(K @ x - r) / np.linalg.norm(r))
            row["solves"][s] = {"time_s": t, "iterations": its, "relative_residual": rel}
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


def bench_newton_iteration(*, n_radial: int = 8, n_axial: int = 20, repeats: int = 5) -> dict:
    """Medians of the pieces of one mechanics Newton iteration (module docstring)."""
    from reference.fem.linsolve import available_linear_solvers, get_linear_solver
    from reference.fem.mechanics_solver import MechanicsSolver
    from reference.fem.meshes import cylinder_mesh

    mesh = cylinder_mesh(n_radial=n_radial, n_axial=n_axial)
    solver = MechanicsSolver(_problem(mesh, "3d", 1))
    u = _state(solver, "3d")
    _ = solver.bc_scale                       # computed once, outside the timings
    X = solver.doflocs
    solvers = {name: get_linear_solver(name, **({"coordinates": X, "block_size": 3}
                                                if name == "amg" else {}))
               for name in available_linear_solvers()}
    pieces = {"residual": lambda: solver.residual(u),
              "tangent_old": lambda: _tangent(solver, u, old=True),
              "tangent_new": lambda: _tangent(solver, u, old=False)}
    times: dict[str, list[float]] = {k: [] for k in list(pieces) + list(solvers)}
    rel: dict[str, float] = {}
    for _ in range(repeats):
        for name, fn in pieces.items():
            t, out = _timed(fn)
            times[name].append(t)
            if name == "residual":
                r = -out
            elif name == "tangent_new":
                K = out
        for name, solve in solvers.items():
            t, x = _timed(lambda: solve(K, r))
            times[name].append(t)
            rel[name] = float(np.linalg.norm(K @ x - r) / np.linalg.norm(r))
    med = {k: float(np.median(v)) for k, v in times.items()}
    return {"mesh": f"cylinder_mesh(n_radial={n_radial}, n_axial={n_axial})",
            "n_elements": int(mesh.t.shape[1]), "n_dofs": int(solver.n_dofs),
            "nnz": int(K.nnz), "repeats": repeats, "median_s": med,
            "relative_residual": rel,
            "amg_iterations": getattr(solvers.get("amg"), "iterations", None),
            "newton_iteration_s": {name: med["residual"] + med["tangent_new"] + med[name]
                                   for name in solvers}}


def newton_text(b: dict) -> str:
    """The Newton-iteration figures as printed lines."""
    m = b["median_s"]
    lines = [f"Newton iteration, {b['mesh']}: {b['n_elements']} hexahedra, {b['n_dofs']} dofs, "
             f"nnz {b['nnz']}, medians of {b['repeats']} interleaved rounds",
             f"  residual                                 {m['residual']:8.3f} s",
             f"  tangent, old (dense B, COO->CSR, 4096)   {m['tangent_old']:8.3f} s",
             f"  tangent, new (structured, pattern, 512)  {m['tangent_new']:8.3f} s",
             f"  tangent speed-up                         "
             f"{m['tangent_old'] / m['tangent_new']:8.2f} x"]
    for name, total in b["newton_iteration_s"].items():
        its = f", {b['amg_iterations']} GMRES its" if name == "amg" else ""
        lines.append(f"  solve {name:<8} {m[name]:8.3f} s (rel. residual "
                     f"{b['relative_residual'][name]:.1e}{its});  per Newton iteration "
                     f"{total:8.3f} s")
    return "\n".join(lines)


def run(*, full: bool = False, repeats: int = 3) -> dict:
    from reference.fem.meshes import axisymmetric_mesh, cylinder_level

    rows = []
    levels = (0, 1, 2, 3) if full else (0, 1, 2)
    for lev in levels:
        mesh = cylinder_level(lev)
        solvers = ("spsolve-mmd", "pyamg-gmres") if lev <= 2 else ("pyamg-gmres",)
        rows.append(bench_mesh(f"cylinder-L{lev}", mesh, "3d", 1,
                               repeats=repeats if lev <= 2 else 1, solvers=solvers))
        print(_row_text(rows[-1]), flush=True)
    for nr, nz in ((8, 96), (16, 192), (32, 384)):
        for order in (1, 2):
            rows.append(bench_mesh(f"axisym-{nr}x{nz}", axisymmetric_mesh(nr, nz), "axisymmetric",
                                   order, repeats=repeats, solvers=("spsolve-mmd",
                                                                    "pyamg-gmres")))
            print(_row_text(rows[-1]), flush=True)
    return {"benchmark": "mechanics", "rows": rows,
            "provenance": provenance(parameters=TENDON, geometry=GEOMETRY, full=full,
                                     repeats=repeats)}


HEADER = (f"{'mesh':<18} {'Q':>2} {'elements':>9} {'dofs':>8} {'resid s':>8} {'jacob s':>8} "
          f"{'lapl s':>8} {'ratio':>6} {'mmd s':>8} {'amg s':>8} {'amg it':>6} "
          f"{'newton s':>9}")


def _row_text(r: dict) -> str:
    s = r["solves"]
    mmd = s.get("spsolve-mmd", {}).get("time_s", math.nan)
    amg = s.get("pyamg-gmres", {}).get("time_s", math.nan)
    it = s.get("pyamg-gmres", {}).get("iterations", "-")
    return (f"{r['mesh']:<18} {r['order']:>2} {r['n_elements']:>9} {r['n_dofs']:>8} "
            f"{r['residual_s']:8.3f} {r['jacobian_s']:8.3f} {r['laplacian_s']:8.3f} "
            f"{r['assembly_ratio']:6.2f} {mmd:8.3f} {amg:8.3f} {it!s:>6} "
            f"{r['newton_iteration_s']:9.3f}")


def main(json_path: str = "bench_mechanics.json", *, full: bool = False,
         repeats: int = 3, newton_only: bool = False, newton_repeats: int = 5) -> int:
    newton_figures = bench_newton_iteration(repeats=newton_repeats)
    print(newton_text(newton_figures) + "\n", flush=True)
    if newton_only:
        result = {"benchmark": "mechanics", "rows": [],
                  "provenance": provenance(parameters=TENDON, geometry=GEOMETRY, full=full,
                                           repeats=repeats)}
    else:
        print(HEADER)
        result = run(full=full, repeats=repeats)
        print("\n" + HEADER)
        for r in result["rows"]:
            print(_row_text(r))
    result["newton_iteration"] = newton_figures
    write_json_atomic(json_path, result)
    print(f"wrote {json_path}")
    return 0


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", default="bench_mechanics.json")
    ap.add_argument("--full", action="store_true", help="include the 73,728-element level 3")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--newton-only", action="store_true",
                    help="only the Newton-iteration figures on the 3840-element cylinder")
    ap.add_argument("--newton-repeats", type=int, default=5)
    a = ap.parse_args()
    raise SystemExit(main(a.json, full=a.full, repeats=a.repeats, newton_only=a.newton_only,
                          newton_repeats=a.newton_repeats))
