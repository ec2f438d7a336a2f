"""The constriction on the 3D cylinder against the axisymmetric half model (scene S2's
cross-check of the geometric reduction).

The axisymmetric upper half with mid-plane symmetry (``verification.constriction``) is
exact for the constriction when the unit-cell axes are cylindrical (R20, R70); the 3D
O-grid cylinder (``constriction_problem_3d``: full height, the bottom face's centre held
axially, cylindrical cell axes) is the paper's own geometry. Both are run with the same
load, bath (p = 0 on every face but the half model's symmetry plane), upper bound with
cavitation, BE dt = 0.1 s to t = 1 s (the end of the ramp), on matched meshes: 3D
(n_radial, n_axial) against axisymmetric (n_r, n_z) = (n_radial, n_axial / 2) over the
half height. Compared: the height change of the tendon at t = 1 s (3D: top-centre u_z
minus bottom-centre u_z; half model: twice its top-centre u_z) and the mean over the top
face. The gap between the two must fall under refinement (both converge to the same
solution); the O-grid's faceted circle (area kept exact) and the different element shapes
make it nonzero at every finite level.

    python -m verification.constriction_3d [--levels 2 3 4] [--json PATH]
"""

from __future__ import annotations

import argparse
import json
import sys
import time

import numpy as np

from verification.constriction import H, constriction_problem, constriction_problem_3d


def _march(pb, t_end: float, dt: float):
    from reference.coupling.march import march

    x0 = pb.initial_state(rho0_f=500.0)
    n = int(round(t_end / dt))
    t0 = time.perf_counter()
    run = march(pb, x0, np.linspace(0.0, t_end, n + 1), solver="monolithic")
    return run, time.perf_counter() - t0


def height_change_3d(n_radial: int, n_axial: int, t_end: float = 1.0, dt: float = 0.1):
    pb = constriction_problem_3d(n_radial=n_radial, n_axial=n_axial)
    run, wall = _march(pb, t_end, dt)
    X = pb.asm.basis.doflocs
    u = pb.layout.split(run.states[-1])["u"].reshape(-1, 3)
    r = np.hypot(X[0], X[1])
    tol = 1e-9 * H
    top, bottom = np.abs(X[2] - H) < tol, np.abs(X[2]) < tol
    centre = r < tol
    dz = float(u[top & centre, 2][0] - u[bottom & centre, 2][0])
    mean = float(np.mean(u[top, 2]) - np.mean(u[bottom, 2]))     # nodal means
    return {"n_radial": n_radial, "n_axial": n_axial, "elements": int(pb.mesh.t.shape[1]),
            "unknowns": int(pb.layout.size), "height_change_centre_m": dz,
            "height_change_mean_nodal_m": mean, "cuts": run.cuts, "wall_s": wall}


def height_change_axisymmetric(n_r: int, n_z: int, t_end: float = 1.0, dt: float = 0.1):
    pb = constriction_problem(n_r=n_r, n_z=n_z)
    run, wall = _march(pb, t_end, dt)
    X = pb.asm.basis.doflocs
    u = pb.layout.split(run.states[-1])["u"].reshape(-1, 2)
    top = np.flatnonzero(np.abs(X[1] - H) < 1e-9 * H)
    top = top[np.argsort(X[0, top])]
    return {"n_r": n_r, "n_z": n_z, "elements": int(pb.mesh.t.shape[1]),
            "unknowns": int(pb.layout.size),
            "height_change_centre_m": float(2.0 * u[top[0], 1]),
            "height_change_mean_nodal_m": float(2.0 * np.mean(u[top, 1])),
            "cuts": run.cuts, "wall_s": wall}


def study(levels=(2, 3, 4), axial_per_radial: int = 4) -> dict:
    rows = []
    for n in levels:
        n_axial = axial_per_radial * n
        print(f"level n_radial = {n}: 3D ...", file=sys.stderr, flush=True)
        a = height_change_3d(n, n_axial)
        print(f"  axisymmetric ...", file=sys.stderr, flush=True)
        b = height_change_axisymmetric(n, n_axial // 2)
        gap = abs(a["height_change_centre_m"] - b["height_change_centre_m"]) / abs(
            b["height_change_centre_m"])
        rows.append({"3d": a, "axisymmetric": b, "relative_gap_centre": gap})
        print(f"  3D {a['height_change_centre_m']:.6e} m, axisymmetric "
              f"{b['height_change_centre_m']:.6e} m, gap {gap:.3e} "
              f"(walls {a['wall_s']:.0f} s, {b['wall_s']:.1f} s)", file=sys.stderr, flush=True)
    gaps = [r["relative_gap_centre"] for r in rows]
    return {"levels": rows, "gaps": gaps,
            "gap_falls": bool(all(g2 < g1 for g1, g2 in zip(gaps, gaps[1:])))}


def main(argv=None) -> int:
    from reference.atomic import atomic_path
    from verification.provenance import provenance

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--levels", type=int, nargs="+", default=[2, 3, 4])
    ap.add_argument("--json")
    args = ap.parse_args(argv)
    out = study(tuple(args.levels))
    out["provenance"] = provenance(script="verification.constriction_3d", levels=args.levels)
    for r in out["levels"]:
        print(f"n_radial {r['3d']['n_radial']:2d} ({r['3d']['elements']:4d} hexahedra) vs "
              f"{r['axisymmetric']['n_r']}x{r['axisymmetric']['n_z']} quadrilaterals: height "
              f"change {r['3d']['height_change_centre_m']:.5e} / "
              f"{r['axisymmetric']['height_change_centre_m']:.5e} m, relative gap "
              f"{r['relative_gap_centre']:.3e}")
    print(f"gap falls under refinement: {out['gap_falls']}")
    if args.json:
        with atomic_path(args.json, suffix=".json") as tmp, open(tmp, "w") as fh:
            json.dump(out, fh, indent=1)
        print(f"wrote {args.json}")
    return 0 if out["gap_falls"] else 1


if __name__ == "__main__":
    raise SystemExit(main())
