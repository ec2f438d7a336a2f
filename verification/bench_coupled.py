"""Benchmark: the three coupled solvers on one step of the constriction (not a test).

The constriction of section ``pinching`` (``verification.constriction``: axisymmetric upper
half, 10 % radial constriction ramped over 1 s, bath p = 0 on the top and lateral faces,
Table ``parameters``: kappa^f = 1 GPa, D^f = 1e-14 s). The state at t = 0.5 s is reached by
five BE steps of 0.1 s with the monolithic solver; then the step 0.5 -> 0.6 s is solved
from that same state by each solver, for the upper bound ("strong") and the lower bound
("weak"):

- staggered: the paper's split, passes until the coupled norm is 1e-10 of the first (or
  the round-off floor), at most ``--max-passes``; and, separately, 8 passes without the
  floor to measure the contraction per pass (the quantity of Table ``resnorms``:
  0.977 strong, 0.038 weak, register R17);
- monolithic: Newton on the full block Jacobian;
- accelerated: fixed-stress transport + Anderson on rho0^f.

Prints iterations, wall time (medians of ``--repeat`` runs, all solvers interleaved in one
process) and contraction; ``--json PATH`` writes ``{"cases": [...], "provenance": {...}}``.
``--cavitation`` keeps the ``(cavitation)`` switch on (the paper's model): see the note in
the printed output for what it does to the Newton iterations from the kink at J^* = 1.

    python -m verification.bench_coupled [--n-r 6 --n-z 24] [--json out/bench_coupled.json]
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from reference.coupling.march import march
from reference.coupling.solvers import solve_step
from reference.fem.field import StepContext
from verification.constriction import constriction_problem


def run_case(fluid: str, *, n_r: int, n_z: int, cavitation: bool, repeat: int,
             max_passes: int, linear_solver: str) -> list[dict]:
    pb = constriction_problem(fluid=fluid, n_r=n_r, n_z=n_z)
    pb.model.cavitation = cavitation
    x0 = pb.initial_state(rho0_f=500.0)
    run = march(pb, x0, np.linspace(0.0, 0.5, 6), solver="monolithic",
                linear_solver=linear_solver)
    ctx = StepContext(t=0.6, dt=0.1, scheme="be", step=1, history=(run.states[-1],))
    case = "strong" if fluid == "upper" else "weak"
    options = {"staggered": {"max_passes": max_passes}, "monolithic": {},
               "accelerated": {"max_passes": max_passes}}
    walls: dict[str, list[float]] = {s: [] for s in options}
    recs = {}
    for _ in range(repeat):
        for solver, opt in options.items():
            t0 = time.perf_counter()
            recs[solver] = solve_step(solver, pb, run.states[-1].copy(), ctx,
                                      linear_solver=linear_solver, **opt)
            walls[solver].append(time.perf_counter() - t0)
    probe = solve_step("staggered", pb, run.states[-1].copy(), ctx, max_passes=8,
                       use_floor=False, linear_solver=linear_solver)
    out = []
    for solver, rec in recs.items():
        q = probe.contraction if solver == "staggered" else rec.contraction
        out.append({"case": case, "solver": solver, "iterations": rec.iterations,
                    "converged": bool(rec.converged),
                    "wall_s": statistics.median(walls[solver]), "contraction": q,
                    "residuals": rec.residuals, "final_residual": rec.residuals[-1]
                    if rec.residuals else None,
                    "newton_per_pass": rec.newton_per_pass})
    out[0]["passes_probe"] = probe.residuals
    return out, pb


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n-r", type=int, default=6)
    ap.add_argument("--n-z", type=int, default=24)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--max-passes", type=int, default=50)
    ap.add_argument("--cavitation", action="store_true")
    ap.add_argument("--linear-solver", default="superlu")
    ap.add_argument("--json", default=None)
    args = ap.parse_args(argv)
    cases = []
    for fluid in ("upper", "lower"):
        rows, pb = run_case(fluid, n_r=args.n_r, n_z=args.n_z, cavitation=args.cavitation,
                            repeat=args.repeat, max_passes=args.max_passes,
                            linear_solver=args.linear_solver)
        cases += rows
    print(f"constriction step 0.5 -> 0.6 s, axisymmetric Q1 F-bar {args.n_r} x {args.n_z} "
          f"({pb.layout.size} unknowns), kappa_f = {pb.model.kappa_f:g} Pa, D_f = {pb.D_f:g} s, "
          f"cavitation {'on' if args.cavitation else 'off'}, linear solver {args.linear_solver}")
    print(f"{'case':7s} {'solver':12s} {'iterations':>10s} {'converged':>9s} {'wall (s)':>9s} "
          f"{'final':>9s} {'contraction':>11s}")
    for c in cases:
        print(f"{c['case']:7s} {c['solver']:12s} {c['iterations']:10d} {str(c['converged']):>9s} "
              f"{c['wall_s']:9.3f} {c['final_residual']:9.2e} {c['contraction']:11.4f}")
    for c in cases:
        if "passes_probe" in c:
            print(f"{c['case']} staggered, coupled norm after each of 8 passes (no floor): "
                  + " ".join(f"{r:.2e}" for r in c["passes_probe"]))
    if args.json:
        from verification.convergence import write_json_atomic
        from verification.provenance import provenance
        write_json_atomic(args.json, {"cases": cases, "provenance": provenance(
            benchmark="bench_coupled", n_r=args.n_r, n_z=args.n_z, repeat=args.repeat,
            cavitation=args.cavitation, linear_solver=args.linear_solver,
            kappa_f=pb.model.kappa_f, D_f=pb.D_f, step=[0.5, 0.6])})
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
