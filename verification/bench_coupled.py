"""Benchmark: the three coupled solvers on one step of the constriction (not a test).

The constriction of section ``pinching`` (``verification.constriction``: axisymmetric upper
half, 10 % radial constriction ramped over 1 s, bath p = 0 on the top and lateral faces,
Table ``parameters``: kappa^f = 1 GPa, D^f = 1e-14 s). The state at t = 0.5 s is reached by
five BE steps of 0.1 s with the monolithic solver; then the step 0.5 -> 0.6 s
(dt = 0.1 s, Table ``resnorms``' "typical time increment") is solved from that same state
by each solver, for the upper bound ("strong", the paper's strongly coupled case) and the
lower bound ("weak"):

- staggered: the paper's split (mechanics at fixed rho0^f, then the fluid at fixed u);
- monolithic: Newton on the full block Jacobian, safeguarded by the split;
- accelerated: undrained split + projected fixed-stress transport + Anderson.

Every solver stops when each block of the coupled residual is within 1e-10 of the first
coupled residual or at its round-off floor (``reference.coupling.solvers``). Printed per
solver: iterations (passes or Newton steps), converged, wall time (median of ``--repeat``
runs, all solvers interleaved in one process), the final coupled residual relative to the
first, the per-block residuals at the end, and the contraction: the least-squares rate of
the mechanics residual at the start of passes >= 2 (Table ``resnorms``' quantity, 0.977
strong and 0.038 weak in the paper) and the spectral radius of the linearised pass map
(:func:`pass_map_radius`), the rate the passes tend to. Variants (controls) follow: the
pointwise fixed-stress law, the plain undrained split with Anderson, and the drained split
(``frozen="current"``).

``--mesh-study`` prints the spectral radius of the paper's split against the radial mesh
size and against D^f (what it takes to see 0.977). ``--size large`` times one monolithic
Newton iteration of the coupled problem against one iteration of the mechanics Newton of
``verification.bench_mechanics`` on the 3D cylinder of 3840 hexahedra (13,167 displacement
dofs), interleaved, at the state after one coupled step, with the block-preconditioned
solver of ``reference.coupling.blocksolve`` (PARDISO's factorizations if installed), and
for comparison the direct solve of the whole coupled Jacobian.
``--cavitation`` keeps the ``(cavitation)`` switch on (the paper's model).
``--json PATH`` writes ``{"cases": [...], "provenance": {...}}``.

    python -m verification.bench_coupled [--n-r 6 --n-z 24] [--json out/bench_coupled.json]
    python -m verification.bench_coupled --mesh-study
    python -m verification.bench_coupled --size large
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from reference.coupling.march import march
from reference.coupling.solvers import ProjectedFixedStress, solve_step
from reference.fem.field import StepContext
from verification.constriction import constriction_problem, constriction_problem_3d

SPLITS = ("undrained", "projected", "pointwise", "drained")


def pass_map(problem, x, ctx, split: str = "undrained") -> np.ndarray:
    """The pass map of a split linearised at x, as a dense matrix (small meshes only).

    Blocks (u, rho0_f, p) of ``problem.jacobian(x)``; e the error of the iterate the next
    pass starts from. ``"undrained"`` (the paper's split, ``staggered``): the mechanics
    K_uu du = -K_ur dr, then the transport at fixed u, [K_rr K_rp; K_pr K_pp] [dr'; dp'] =
    -[K_ru; K_pu] du; e = dr. ``"projected"`` / ``"pointwise"``: the same with the p-row
    K_pr of the transport replaced by the fixed-stress one (``ProjectedFixedStress``, or
    ``CoupledProblem.fixed_stress``) and the difference moved to the right-hand side at the
    previous iterate. ``"drained"`` (``staggered(frozen="current")``): the mechanics at
    fixed p, [K_uu K_ur; K_pu K_pr] [du; dr] = -[0; K_pp dp] (rho0^f held on the p-Dirichlet
    rows), then the transport; e = dp."""
    if tuple(problem.names) != ("u", "rho0_f", "p"):
        raise ValueError(f"pass_map needs the blocks (u, rho0_f, p), got {problem.names}")
    if split not in SPLITS:
        raise ValueError(f"split must be one of {SPLITS}, got {split!r}")
    K = problem.jacobian(x, ctx).toarray()
    idx = {n: problem.layout.indices((n,)) for n in problem.names}

    def B(r, c):
        return K[np.ix_(idx[r], idx[c])]

    n, nu = idx["rho0_f"].size, idx["u"].size
    Ktu = np.vstack([B("rho0_f", "u"), B("p", "u")])
    Kpr = B("p", "rho0_f")
    if split == "drained":
        A = np.block([[B("u", "u"), B("u", "rho0_f")], [B("p", "u"), Kpr]])
        rhs = np.vstack([np.zeros((nu, n)), B("p", "p")])
        for j in problem.constrained["p"]:
            A[nu + j, :] = 0.0
            A[nu + j, nu + j] = 1.0
            rhs[nu + j, :] = 0.0
        du = -np.linalg.solve(A, rhs)[:nu]
        Ktt = np.block([[B("rho0_f", "rho0_f"), B("rho0_f", "p")], [Kpr, B("p", "p")]])
        return -np.linalg.solve(Ktt, Ktu @ du)[n:]
    Kfs = Kpr
    if split == "projected":
        Kfs = Kpr + ProjectedFixedStress(problem, ctx, x).C.toarray()
    elif split == "pointwise":
        Kfs = problem.fixed_stress(x, ctx).jacobian(x).toarray()[n:, :n]
    Ktt = np.block([[B("rho0_f", "rho0_f"), B("rho0_f", "p")], [Kfs, B("p", "p")]])
    M1 = -np.linalg.solve(B("u", "u"), B("u", "rho0_f"))
    rhs = Ktu @ M1 + np.vstack([np.zeros((n, n)), Kpr - Kfs])
    return -np.linalg.solve(Ktt, rhs)[:n]


def pass_map_radius(problem, x, ctx, split: str = "undrained") -> float:
    """Spectral radius of :func:`pass_map`: the asymptotic contraction per pass."""
    T = pass_map(problem, x, ctx, split)
    return float(np.max(np.abs(np.linalg.eigvals(T)))) if T.size else 0.0


def constriction_state(fluid: str, *, n_r: int, n_z: int, cavitation: bool,
                       linear_solver: str = "superlu", t_end: float = 0.5, dt: float = 0.1,
                       D_f: float | None = None):
    """(problem, x at t_end, ctx of the step t_end -> t_end + dt): five monolithic BE
    steps from rest."""
    kw = {} if D_f is None else {"D_f": D_f}
    pb = constriction_problem(fluid=fluid, n_r=n_r, n_z=n_z, **kw)
    pb.model.cavitation = cavitation
    x0 = pb.initial_state(rho0_f=500.0)
    n = int(round(t_end / dt))
    run = march(pb, x0, np.linspace(0.0, t_end, n + 1), solver="monolithic",
                linear_solver=linear_solver)
    ctx = StepContext(t=t_end + dt, dt=dt, scheme="be", step=1, history=(run.states[-1],))
    return pb, run.states[-1], ctx


MAIN = {"staggered": {}, "monolithic": {}, "accelerated": {}}
VARIANTS = {   # name: (solver, options, the split whose pass map it iterates)
    "accelerated[pointwise]": ("accelerated", {"fixed_stress": "pointwise"}, "pointwise"),
    "accelerated[pointwise, no finish]": ("accelerated", {"fixed_stress": "pointwise",
                                                          "finish": False}, "pointwise"),
    "accelerated[undrained]": ("accelerated", {"fixed_stress": None}, "undrained"),
    "staggered[current]": ("staggered", {"frozen": "current"}, "drained"),
    "monolithic[no safeguard]": ("monolithic", {"safeguard": None}, None)}


def run_case(fluid: str, *, n_r: int, n_z: int, cavitation: bool, repeat: int,
             max_passes: int, linear_solver: str, variants: bool = True):
    pb, x, ctx = constriction_state(fluid, n_r=n_r, n_z=n_z, cavitation=cavitation,
                                    linear_solver=linear_solver)
    case = "strong" if fluid == "upper" else "weak"
    walls: dict[str, list[float]] = {s: [] for s in MAIN}
    recs = {}
    for _ in range(repeat):
        for solver, opt in MAIN.items():
            extra = {"max_passes": max_passes} if solver != "monolithic" else {}
            t0 = time.perf_counter()
            recs[solver] = solve_step(solver, pb, x.copy(), ctx, linear_solver=linear_solver,
                                      **opt, **extra)
            walls[solver].append(time.perf_counter() - t0)
    xs = recs["monolithic"].x if recs["monolithic"].converged else x   # the fixed point
    radius = {s: pass_map_radius(pb, xs, ctx, s) for s in SPLITS
              if fluid == "upper" or s != "drained"}        # lower: p does not read rho0_f
    out = []

    def row(name, rec, wall, split=None):
        q = rec.contraction
        src = "passes"
        if not np.isfinite(q) and split in radius:
            q, src = radius[split], f"spectral radius, {split} (fewer than 3 passes)"
        return {"case": case, "solver": name, "iterations": rec.iterations,
                "converged": bool(rec.converged), "wall_s": wall, "contraction": q,
                "contraction_source": src if rec.solver != "monolithic" else
                "coupled norm per Newton step",
                "final_relative": (rec.residuals[-1] / rec.residuals[0]
                                   if rec.residuals else None),
                "blocks": rec.blocks, "tolerances": rec.tolerances,
                "residuals": rec.residuals, "pass_start": rec.pass_start,
                "newton_per_pass": rec.newton_per_pass, "notes": rec.notes}
    split_of = {"staggered": "undrained", "accelerated": "projected"}
    for solver, rec in recs.items():
        out.append(row(solver, rec, statistics.median(walls[solver]), split_of.get(solver)))
    out[0]["spectral_radius"] = radius
    if variants:
        for name, (solver, opt, split) in VARIANTS.items():
            if "current" in name and fluid != "upper":
                continue
            extra = {"max_passes": max_passes} if solver != "monolithic" else {}
            t0 = time.perf_counter()
            rec = solve_step(solver, pb, x.copy(), ctx, linear_solver=linear_solver,
                             **opt, **extra)
            r = row(name, rec, time.perf_counter() - t0, split)
            r["variant"] = True
            out.append(r)
    return out, pb


def mesh_study(levels=(3, 6, 12, 24), D_factors=(1.0, 10.0, 100.0, 1000.0)) -> list[dict]:
    """The spectral radius of the paper's (undrained) split on the strong step against the
    radial mesh (n_z = 4 n_r) and against D^f (6 x 24). The converged state the map is
    linearised at comes from the monolithic solver, else the accelerated one; a step
    neither converges is recorded as such."""
    cases = [(n_r, 1.0) for n_r in levels] + [(6, f) for f in D_factors[1:]]
    rows = []
    for n_r, f in cases:
        pb, x, ctx = constriction_state("upper", n_r=n_r, n_z=4 * n_r, cavitation=False,
                                        D_f=1e-14 * f)
        row = {"n_r": n_r, "n_z": 4 * n_r, "D_f": pb.D_f, "radius": None, "state_from": None}
        for solver in ("monolithic", "accelerated"):
            rec = solve_step(solver, pb, x.copy(), ctx)
            if rec.converged:
                row["state_from"] = solver
                row["radius"] = pass_map_radius(pb, rec.x, ctx)
                break
        rows.append(row)
        r = "no converged state" if row["radius"] is None else f"{row['radius']:.4f}"
        print(f"  n_r = {n_r:3d}, n_z = {4 * n_r:3d}, D_f = {pb.D_f:.3g} s: radius {r}"
              f" (state: {row['state_from']})", flush=True)
    return rows


def bench_large(*, n_radial: int = 8, n_axial: int = 20, repeats: int = 3,
                linear_solver: str | None = None) -> dict:
    """One monolithic Newton iteration of the coupled 3D constriction against one
    mechanics Newton iteration of ``verification.bench_mechanics`` on the same mesh
    (residual + tangent + linear solve each; interleaved rounds, medians). The coupled
    state: one accelerated step 0 -> 0.1 s from rest (cavitation off), then the
    Jacobian at the start of the next step. Also the per-step set-up of the coupled
    solvers (``residual_scales``, ``round_off_floor`` from the Jacobian).

    The coupled iteration is timed on the path a user of ``linear_solver`` gets:
    ``"block"`` (default; ``reference.coupling.blocksolve.BlockSolver`` with PARDISO's
    factorizations if installed, else SuperLU's): the Jacobian with its fixed-stress
    coupling (``fixed_stress_out``), and the solve with the blocks factorized for this
    Jacobian (``c_solve``: every iteration refactorizes, as the mechanics iteration does;
    ``fgmres_iterations``); for comparison the direct solve of the whole Jacobian by the
    base solver (``c_solve_direct``, the previous path, PARDISO's LU) and the ratio with
    it (``ratio_direct``). ``monolithic_step``: the monolithic step 0.1 -> 0.2 s from the
    state with the factors kept across the step's Newton iterations (``reuse=True``, the
    default of ``linear_solver="block"``): per block solve its FGMRES iterations, whether
    the kept factors served it, and its wall time, with the mean solve per Newton step
    and the ratio with it (``ratio_step_mean``).
    Another ``linear_solver`` (a registry name) times that solver on the whole Jacobian."""
    from reference.coupling.blocksolve import BlockSolver
    from reference.coupling.solvers import CoupledNorm, round_off_floor
    from reference.fem.linsolve import get_linear_solver, pardiso_available
    from reference.mechanics.solver import MechanicsSolver
    from reference.fem.meshes import cylinder_mesh
    from verification.bench_mechanics import _problem, _state

    base = "pardiso" if pardiso_available() else "superlu"
    linear_solver = linear_solver or "block"
    block = linear_solver == "block"
    mesh = cylinder_mesh(n_radial=n_radial, n_axial=n_axial)
    ms = MechanicsSolver(_problem(mesh, "3d", 1))
    u = _state(ms, "3d")
    _ = ms.bc_scale
    pb = constriction_problem_3d(n_radial=n_radial, n_axial=n_axial)
    pb.model.cavitation = False
    x0 = pb.initial_state(rho0_f=500.0)
    ctx1 = StepContext(t=0.1, dt=0.1, scheme="be", step=1, history=(x0,))
    t0 = time.perf_counter()
    # the state's preparation uses SuperLU (as before PARDISO's iparm fix, so that the
    # state is the one of the earlier records); the timed iteration uses ``linear_solver``
    step = solve_step("accelerated", pb, x0.copy(), ctx1, linear_solver="superlu")
    step_s = time.perf_counter() - t0
    x = step.x
    ctx = StepContext(t=0.2, dt=0.1, scheme="be", step=1, history=(x,))
    msolve = get_linear_solver(base)
    csolve = (BlockSolver(pb, base=base, reuse=False) if block
              else get_linear_solver(linear_solver))
    direct = get_linear_solver(base)
    names = ("m_residual", "m_tangent", "m_solve", "c_residual", "c_jacobian", "c_solve",
             "c_solve_direct", "c_residual_scales", "c_round_off_floor")
    times: dict[str, list[float]] = {k: [] for k in names}
    its: list[int] = []

    def timed(key, fn):
        t = time.perf_counter()
        out = fn()
        times[key].append(time.perf_counter() - t)
        return out
    for _ in range(repeats):
        R = timed("m_residual", lambda: ms.residual(u))
        K = timed("m_tangent", lambda: ms.jacobian(u))
        timed("m_solve", lambda: msolve(K, -R))
        Rc = timed("c_residual", lambda: pb.residual(x, ctx))
        fs: dict = {}
        Kc = timed("c_jacobian", lambda: pb.jacobian(x, ctx, fixed_stress_out=fs)
                   if block else pb.jacobian(x, ctx))
        r = -np.concatenate([Rc[n] for n in pb.names])
        dx = timed("c_solve", lambda: csolve(Kc, r, fixed_stress=fs.get("C"))
                   if block else csolve(Kc, r))
        if block:
            its.append(csolve.iterations)
        dd = timed("c_solve_direct", lambda: direct(Kc, r))
        sc = timed("c_residual_scales", lambda: pb.residual_scales(x, ctx))
        timed("c_round_off_floor", lambda: round_off_floor(pb, x, ctx, CoupledNorm(pb, sc), Kc))
    med = {k: float(np.median(v)) for k, v in times.items()}
    mech = med["m_residual"] + med["m_tangent"] + med["m_solve"]
    coup = med["c_residual"] + med["c_jacobian"] + med["c_solve"]
    coup_direct = med["c_residual"] + med["c_jacobian"] + med["c_solve_direct"]
    out = {"mesh": f"cylinder_mesh(n_radial={n_radial}, n_axial={n_axial})",
           "n_elements": int(mesh.t.shape[1]), "mechanics_dofs": int(ms.n_dofs),
           "coupled_unknowns": int(pb.layout.size), "nnz_mechanics": int(K.nnz),
           "nnz_coupled": int(Kc.nnz), "linear_solver": linear_solver, "base_solver": base,
           "median_s": med, "mechanics_iteration_s": mech, "coupled_iteration_s": coup,
           "ratio": coup / mech, "coupled_iteration_direct_s": coup_direct,
           "ratio_direct": coup_direct / mech, "repeats": repeats,
           "fgmres_iterations": its,
           "coupled_relative_residual": float(np.linalg.norm(Kc @ dx - r) / np.linalg.norm(r)),
           "direct_to_block_max_difference": {
               b: float(np.abs(v - pb.layout.split(dd)[b]).max()
                        / max(np.abs(pb.layout.split(dd)[b]).max(), 1e-300))
               for b, v in pb.layout.split(dx).items()},
           "first_step": {"solver": "accelerated", "passes": step.iterations,
                          "converged": step.converged, "wall_s": step_s}}
    if block:
        out["monolithic_step"] = _monolithic_step(pb, x, ctx, csolve)
        ms_ = out["monolithic_step"]
        out["ratio_step_mean"] = ((med["c_residual"] + med["c_jacobian"]
                                   + ms_["mean_solve_s"]) / mech)
    return out


def _monolithic_step(pb, x, ctx, solver) -> dict:
    """The monolithic step from x with ``solver`` (a BlockSolver, its PARDISO analyses
    already made by the timed rounds, as in a run, where they are made once) switched to
    ``reuse=True`` with nothing kept: every block solve's FGMRES iterations, kept factors
    or not, wall time; Newton iterations and notes."""
    solver.reuse = True
    solver.forget()
    f0 = solver.factorizations
    calls = []
    inner = solver.__call__

    def solve(K, r, **kw):
        t = time.perf_counter()
        out = inner(K, r, **kw)
        if solver.path == "block":
            calls.append({"fgmres_iterations": solver.iterations, "kept": solver.reused,
                          "wall_s": time.perf_counter() - t,
                          "relative_residual": solver.relative_residual})
        return out
    solve.wants_fixed_stress = True
    solve.forget = solver.forget
    t0 = time.perf_counter()
    rec = solve_step("monolithic", pb, x.copy(), ctx, linear_solver=solve)
    wall = time.perf_counter() - t0
    return {"newton_iterations": rec.iterations, "converged": rec.converged,
            "notes": rec.notes, "wall_s": wall, "block_solves": calls,
            "factorizations": solver.factorizations - f0,
            "mean_solve_s": (float(np.mean([c["wall_s"] for c in calls])) if calls
                             else float("nan"))}


def large_text(b: dict) -> str:
    m = b["median_s"]
    lines = [
        f"3D {b['mesh']}: {b['n_elements']} hexahedra, mechanics {b['mechanics_dofs']} dofs "
        f"(nnz {b['nnz_mechanics']}), coupled {b['coupled_unknowns']} unknowns (nnz "
        f"{b['nnz_coupled']}), linear solver {b['linear_solver']} (factorizations and "
        f"mechanics: {b.get('base_solver', b['linear_solver'])}), medians of "
        f"{b['repeats']} interleaved rounds",
        f"  mechanics Newton iteration: residual {m['m_residual']:.3f} + tangent "
        f"{m['m_tangent']:.3f} + solve {m['m_solve']:.3f} = {b['mechanics_iteration_s']:.3f} s",
        f"  coupled Newton iteration:   residual {m['c_residual']:.3f} + Jacobian "
        f"{m['c_jacobian']:.3f} + solve {m['c_solve']:.3f} = {b['coupled_iteration_s']:.3f} s",
        f"  ratio coupled / mechanics: {b['ratio']:.2f} (goal <= 1.5)"
        + (f"; FGMRES iterations {b['fgmres_iterations']}" if b.get("fgmres_iterations") else ""),
        f"  the whole Jacobian by {b.get('base_solver', '')} instead: solve "
        f"{m['c_solve_direct']:.3f}, iteration {b['coupled_iteration_direct_s']:.3f} s, "
        f"ratio {b['ratio_direct']:.2f}",
        f"  per coupled step, once: residual_scales {m['c_residual_scales']:.3f} s, "
        f"round_off_floor (from the Jacobian) {m['c_round_off_floor']:.3f} s",
        f"  first step 0 -> 0.1 s (accelerated): {b['first_step']['passes']} passes, "
        f"{b['first_step']['wall_s']:.1f} s"]
    st = b.get("monolithic_step")
    if st:
        solves = ", ".join(f"{c['fgmres_iterations']} its{' (kept)' if c['kept'] else ''} "
                           f"{c['wall_s']:.3f} s" for c in st["block_solves"])
        lines.append(
            f"  monolithic step 0.1 -> 0.2 s, factors kept across its Newton steps: "
            f"{st['newton_iterations']} iterations ({'; '.join(st['notes'])}), "
            f"{st['wall_s']:.1f} s; block solves: {solves}; {st['factorizations']} "
            f"factorizations; mean solve {st['mean_solve_s']:.3f} s, ratio with it "
            f"{b['ratio_step_mean']:.2f}")
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n-r", type=int, default=6)
    ap.add_argument("--n-z", type=int, default=24)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--max-passes", type=int, default=50)
    ap.add_argument("--cavitation", action="store_true")
    ap.add_argument("--linear-solver", default="superlu")
    ap.add_argument("--no-variants", action="store_true")
    ap.add_argument("--mesh-study", action="store_true")
    ap.add_argument("--size", choices=("small", "large"), default="small")
    ap.add_argument("--json", default=None)
    args = ap.parse_args(argv)
    payload: dict = {}
    if args.size == "large":
        b = bench_large(repeats=args.repeat)
        print(large_text(b))
        payload["large"] = b
    elif args.mesh_study:
        print("spectral radius of the paper's split (undrained), strong step 0.5 -> 0.6 s:")
        payload["mesh_study"] = mesh_study()
    else:
        cases = []
        for fluid in ("upper", "lower"):
            rows, pb = run_case(fluid, n_r=args.n_r, n_z=args.n_z, cavitation=args.cavitation,
                                repeat=args.repeat, max_passes=args.max_passes,
                                linear_solver=args.linear_solver,
                                variants=not args.no_variants)
            cases += rows
        print(f"constriction step 0.5 -> 0.6 s, axisymmetric Q1 F-bar {args.n_r} x {args.n_z} "
              f"({pb.layout.size} unknowns), kappa_f = {pb.model.kappa_f:g} Pa, D_f = "
              f"{pb.D_f:g} s, cavitation {'on' if args.cavitation else 'off'}, linear solver "
              f"{args.linear_solver}; wall: median of {args.repeat} interleaved runs "
              f"(variants: one run)")
        print(f"{'case':7s} {'solver':34s} {'its':>4s} {'conv':>5s} {'wall (s)':>9s} "
              f"{'final/first':>11s} {'contraction':>11s}  blocks ||R_b||/S_b")
        for c in cases:
            blocks = " ".join(f"{b} {v:.1e}" for b, v in c["blocks"].items())
            fr = c["final_relative"]
            print(f"{c['case']:7s} {c['solver']:34s} {c['iterations']:4d} "
                  f"{str(c['converged']):>5s} {c['wall_s']:9.3f} "
                  f"{(fr if fr is not None else float('nan')):11.2e} "
                  f"{c['contraction']:11.4g}  {blocks}")
        for c in cases:
            if "spectral_radius" in c:
                print(f"{c['case']}: spectral radius of the linearised pass map: "
                      + ", ".join(f"{k} {v:.3g}" for k, v in c["spectral_radius"].items()))
            if c["solver"] == "staggered":
                print(f"{c['case']} staggered, mechanics residual at the start of each pass "
                      f"(N): " + " ".join(f"{r:.3e}" for r in c["pass_start"]))
        print("contraction: staggered/accelerated, rate of the mechanics residual at the start "
              "of passes >= 2 (the spectral radius when there are fewer than three passes); "
              "monolithic, of the coupled norm per Newton step")
        payload["cases"] = [{k: v for k, v in c.items()} for c in cases]
    if args.json:
        from verification.convergence import write_json_atomic
        from verification.provenance import provenance
        payload["provenance"] = provenance(
            benchmark="bench_coupled", n_r=args.n_r, n_z=args.n_z, repeat=args.repeat,
            cavitation=args.cavitation, linear_solver=args.linear_solver, size=args.size,
            mesh_study=args.mesh_study, step=[0.5, 0.6], **bench_record(args))
        write_json_atomic(args.json, _finite(payload))
    return 0


def bench_record(args) -> dict:
    """The benchmark's parameters, mesh and solver settings, for its provenance."""
    from reference.coupling.solvers import accelerated, monolithic, staggered
    from verification.provenance import settings_of

    problem = settings_of(constriction_problem)
    problem.pop("extra_blocks", None)
    problem.update(cavitation=bool(args.cavitation), faces=["top", "lateral"],
                   bath="current (upper bound), reference (lower bound)")
    common = {"linear_solver": args.linear_solver}
    solver = {"staggered": settings_of(staggered, max_passes=args.max_passes, **common),
              "monolithic": settings_of(monolithic, **common),
              "accelerated": settings_of(accelerated, max_passes=args.max_passes, **common),
              "variants": {k: {"solver": v[0], **v[1]} for k, v in VARIANTS.items()},
              "state": "five monolithic BE steps of 0.1 s from rest to t = 0.5 s",
              "timing": f"median of {args.repeat} interleaved runs (variants: one run)"}
    if args.size == "large":
        mesh = {"mesh": "cylinder_mesh(n_radial=8, n_axial=20): 3840 hexahedra, Q1",
                "coupled": "constriction_problem_3d(n_radial=8, n_axial=20)"}
        solver["large"] = {"linear_solver": "block",
                           "factorizations": "pardiso if installed, else superlu",
                           "compared_with": "the base solver on the whole Jacobian"}
    elif args.mesh_study:
        mesh = {"n_r": [3, 6, 12, 24], "n_z": "4 n_r", "D_f_factors": [1, 10, 100, 1000],
                "order": 1, "formulation": "fbar"}
    else:
        mesh = {"kind": "axisymmetric upper half [0, R0] x [H/2, H], quadrilaterals",
                "n_r": args.n_r, "n_z": args.n_z, "order": 1, "formulation": "fbar",
                "step_s": [0.5, 0.6], "dt_s": 0.1, "scheme": "be"}
    return {"parameters": {"problem": "verification.constriction.constriction_problem",
                           **problem, "fluid": ["upper (strong)", "lower (weak)"]},
            "mesh": mesh, "solver": solver}


def _finite(obj):
    """JSON has no NaN: nan/inf -> None, recursively."""
    if isinstance(obj, dict):
        return {k: _finite(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_finite(v) for v in obj]
    if isinstance(obj, (float, np.floating)):
        return float(obj) if np.isfinite(obj) else None
    if isinstance(obj, np.integer):
        return int(obj)
    return obj


if __name__ == "__main__":
    raise SystemExit(main())
