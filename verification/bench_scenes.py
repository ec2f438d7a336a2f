"""Benchmark of the scenes' full forms: wall time, steps, iterations per step, where the
time goes; and what assembling only the physics a scene needs saves.

    python -m verification.bench_scenes [--scenes NAME ...] [--repeat 3] [--json PATH]

Per scene (its full form, run into a temporary directory): total wall time (median of
``--repeat`` runs), steps, coupled iterations per step, and the split of the time between
residual evaluations, Jacobian assemblies, linear solves and the rest (file output,
kinematics for the records, Python), measured by timing wrappers on the problem's
``residual``/``jacobian`` and on the linear solver.

The JSON's provenance holds each timed scene as resolved (every value with its unit and
source), its mesh and its solver settings, and the fields-saving problem's.

Fields saving: the constriction (upper bound, the scene's mesh and steps to t = 2 s)
solved with the blocks it needs (u, rho0^f, p) and with the solute and the collagen
carried as well (``constriction_problem(extra_blocks=...)``: zero solute, collagen
without a source): the same solution (the difference is printed) at a cost ratio
measured side by side, interleaved, medians.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import tempfile
import time

import numpy as np


class _Timer:
    def __init__(self):
        self.t = {"residual": 0.0, "jacobian": 0.0, "linear_solve": 0.0}

    def wrap(self, key, fn):
        def timed(*a, **k):
            t0 = time.perf_counter()
            try:
                return fn(*a, **k)
            finally:
                self.t[key] += time.perf_counter() - t0
        return timed


def time_scene(name: str) -> dict:
    from reference.fem.linsolve import get_linear_solver
    from verification.paper_scenes import load_scene, runner

    scene = load_scene(name)
    timer = _Timer()
    real_kind_for = runner.kind_for
    record = {}

    def kind_for(sc):
        kind = real_kind_for(sc)
        # what the run solves, before the linear solver is wrapped in a timer
        record.update(mesh=kind.mesh_record(),
                      solver={"method": kind.solver, **runner._plain(kind.options)})
        pb = getattr(kind, "problem", None)
        if pb is not None:
            pb.residual = timer.wrap("residual", pb.residual)
            pb.jacobian = timer.wrap("jacobian", pb.jacobian)
            ls = kind.options.get("linear_solver", "superlu")
            kind.options["linear_solver"] = timer.wrap("linear_solve", get_linear_solver(ls))
        return kind
    runner.kind_for = kind_for
    try:
        with tempfile.TemporaryDirectory() as d:
            t0 = time.perf_counter()
            s = runner.run_scene(scene, d, progress=False)
            wall = time.perf_counter() - t0
    finally:
        runner.kind_for = real_kind_for
    steps = s.get("steps", [])
    its = [r["iterations"] for r in steps]
    split = dict(timer.t)
    split["other"] = wall - sum(split.values())
    return {"scene": name, "parameters": scene.as_dict(), "mesh": record.get("mesh"),
            "solver": record.get("solver"), "wall_s": wall, "steps": len(steps),
            "iterations_per_step_median": float(np.median(its)) if its else None,
            "iterations_per_step_max": int(max(its)) if its else None,
            "cuts": int(sum(r.get("cuts", 0) for r in steps)), "split_s": split}


MAX_CUTS = 4        # dt cuts per step in the fields-saving march (march's default)


def fields_saving_record(t_end: float, dt: float) -> dict:
    """The fields-saving comparison's problem, mesh and solver, for the records."""
    from reference.coupling.solvers import monolithic
    from verification.constriction import constriction_problem
    from verification.provenance import settings_of

    problem = settings_of(constriction_problem)
    problem.pop("extra_blocks", None)
    problem.update(bath="current (the upper bound's default)", faces=["top", "lateral"])
    return {"parameters": {"problem": "verification.constriction.constriction_problem "
                                      "(its defaults)", **problem,
                           "variants": {"needed (u, rho0_f, p)": [],
                                        "all (+ rho_s, rho0_c)": ["rho_s", "rho0_c"]}},
            "mesh": {"n_r": problem["n_r"], "n_z": problem["n_z"], "order": problem["order"],
                     "t_end_s": t_end, "dt_s": dt, "scheme": "be"},
            "solver": {"method": "monolithic", **settings_of(monolithic),
                       "max_cuts": MAX_CUTS}}


def fields_saving(repeat: int = 3, t_end: float = 2.0, dt: float = 0.1) -> dict:
    from reference.coupling.march import march
    from verification.constriction import constriction_problem

    times = np.linspace(0.0, t_end, int(round(t_end / dt)) + 1)
    variants = {"needed (u, rho0_f, p)": (), "all (+ rho_s, rho0_c)": ("rho_s", "rho0_c")}
    walls = {k: [] for k in variants}
    states = {}
    for _ in range(repeat):
        for key, extra in variants.items():
            pb = constriction_problem(extra_blocks=extra)
            x0 = pb.initial_state(rho0_f=500.0)
            t0 = time.perf_counter()
            run = march(pb, x0, times, solver="monolithic", max_cuts=MAX_CUTS)
            walls[key].append(time.perf_counter() - t0)
            parts = pb.layout.split(run.states[-1])
            states[key] = (parts["u"], parts["rho0_f"], pb.layout.size)
    (k1, k2) = variants
    du = float(np.max(np.abs(states[k1][0] - states[k2][0])) / np.max(np.abs(states[k1][0])))
    dr = float(np.max(np.abs(states[k1][1] - states[k2][1])))
    med = {k: statistics.median(v) for k, v in walls.items()}
    return {"t_end_s": t_end, "dt_s": dt, **fields_saving_record(t_end, dt),
            "unknowns": {k: int(states[k][2]) for k in variants},
            "median_wall_s": med, "ratio_all_over_needed": med[k2] / med[k1],
            "max_rel_diff_u": du, "max_abs_diff_rho0_f": dr, "repeat": repeat}


def main(argv=None) -> int:
    from reference.atomic import atomic_path
    from verification.paper_scenes import scene_files
    from verification.provenance import provenance

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenes", nargs="*", default=None)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--json")
    args = ap.parse_args(argv)
    names = args.scenes if args.scenes is not None else list(scene_files())
    rows = []
    from verification.paper_scenes.runner import SceneRunError

    failed = []
    for name in names:
        walls, r = [], None
        try:
            for _ in range(args.repeat):
                r = time_scene(name)
                walls.append(r["wall_s"])
        except SceneRunError as exc:        # a reading that does not reach t_end (R93)
            failed.append({"scene": name, "error": str(exc).split("; the last")[0]})
            print(f"{name:<30} failed: {failed[-1]['error']}", flush=True)
            continue
        r["wall_s_median"] = statistics.median(walls)
        rows.append(r)
        sp = r["split_s"]
        print(f"{name:<30} {r['wall_s_median']:7.2f} s (median of {args.repeat}), "
              f"{r['steps']} steps, iterations/step median {r['iterations_per_step_median']}"
              f" max {r['iterations_per_step_max']}, cuts {r['cuts']}; last run: residual "
              f"{sp['residual']:.2f} s, Jacobian {sp['jacobian']:.2f} s, solve "
              f"{sp['linear_solve']:.2f} s, other {sp['other']:.2f} s", flush=True)
    fs = fields_saving(repeat=args.repeat)
    (k1, k2) = fs["median_wall_s"]
    print(f"fields: constriction to {fs['t_end_s']} s with {k1}: {fs['median_wall_s'][k1]:.2f}"
          f" s ({fs['unknowns'][k1]} unknowns), with {k2}: {fs['median_wall_s'][k2]:.2f} s "
          f"({fs['unknowns'][k2]} unknowns): ratio {fs['ratio_all_over_needed']:.2f}; same "
          f"answer: max rel. diff of u {fs['max_rel_diff_u']:.1e}, of rho0_f "
          f"{fs['max_abs_diff_rho0_f']:.1e} kg/m^3", flush=True)
    if args.json:
        with atomic_path(args.json, suffix=".json") as tmp, open(tmp, "w") as fh:
            json.dump({"scenes": rows, "failed": failed, "fields_saving": fs,
                       "provenance": provenance(
                           script="verification.bench_scenes", repeat=args.repeat,
                           parameters={r["scene"]: r["parameters"] for r in rows},
                           mesh={r["scene"]: r["mesh"] for r in rows},
                           solver={r["scene"]: r["solver"] for r in rows},
                           fields_saving={k: fs[k] for k in ("parameters", "mesh",
                                                             "solver")})}, fh, indent=1)
        print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
