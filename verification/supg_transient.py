"""Transient SUPG on a travelling front: order at a fixed Courant number, overshoot, cost.

The problem (``(stabilizedmassbal)`` with m^f / rho^f = a constant, no source, D constant)::

    u_t + a u_x = D u_xx  on (0, 1),  a = 1 m/s,
    u(x, t) = erfc((x - x0 - a t) / w(t)) / 2,  w(t) = sqrt(4 D (t + t0)),

the exact solution of an initial step at x0 smoothed for a time t0 and carried with speed
a: a front of width w (the distance between the 92 % and 8 % levels is about 2 w) that
travels from x0 = 0.25 to 0.75 by t_end = 0.5 s. Dirichlet data are the exact values at
both ends (u ~ 1 in, u ~ 0 out), the start is the nodal interpolant at t = 0. There is no
forcing, so nothing but the discretisation separates u_h from u.

Refinement: meshes of n = 25 ... elements, dt = C h / a at a fixed Courant number C, so
h and dt go to zero together and the observed order is that of the whole scheme in
space and time. Fitted over the finest three levels (``verification.convergence``).

Options (:data:`OPTIONS`), all P1 by default:

- ``galerkin``: tau = 0;
- ``paper``: Tezduyar-Osawa tau with the transient limit, tau = (tau_S1^-2 + (dt/2)^-2 +
  tau_S3^-2)^(-1/2) (``SoluteProblem`` defaults: the paper's choice);
- ``steady``: the same tau without (dt/2)^-2 (``tau_transient="steady"``; John & Novo
  2011);
- ``yzbeta1`` / ``yzbeta2``: the paper's tau plus the YZbeta discontinuity-capturing term
  with beta = 1 / 2 and Y = 1, the jump (``dc="yzbeta"``; Tezduyar & Senga 2006, Bazilevs
  et al. 2007), its diffusivity lagged by one step.

Measured per (front, C, scheme, option, mesh): the L2 error at t_end, the largest
overshoot above 1 and undershoot below 0 over every step (sampled at 10 points per
element), both in percent of the jump, and the wall time of the march.

Which front: ``resolved`` (w(0) = 0.2, 5 ... 40 elements across w), ``unresolved``
(w(0) = 0.01, a quarter to one element on the coarse meshes), and the Peclet number by D:
``D = 1e-2`` (Pe_h = a h / 2D = 2 ... 0.25 over n = 25 ... 200), ``1e-3`` (20 ... 2.5) and
``1e-5`` (2000 ... 250, advection dominated).

What to expect (and why). Galerkin P1 with BDF2 at a fixed Courant number is second order
(space O(h^2), time O(dt^2) = O(h^2)). SUPG's time and advective terms are consistent for
any tau, so tau -> dt/2 alone costs no order: P2, whose residual is complete, keeps 2.00
with the paper's tau. For P1 the element residual lacks D u_xx (div grad u_h = 0 on every
element), so SUPG is inconsistent by sum_K tau (a . grad w) D u_xx, an error of size
tau D |u_xx| with tau ~ min(h/(2a), h^2/(4D)) (steady) or min(h/(2a), C h/(2a),
h^2/(4D)) (paper: dt/2 = C h/(2a)). It is O(h) until tau reaches h^2/(4D) (Pe_h < 1
steady, Pe_h < C paper) and shows as a first-order rate where it exceeds the O(h^2)
Galerkin error. Hence neither tau is uniformly better: with C < 1 the paper's tau keeps
the O(h) term down to Pe_h ~ C but with a constant C times smaller, the steady tau only
down to Pe_h ~ 1 but with the full constant D/(2a). The measured tables (``--quick`` and
the full run) show both cases; which is accurate where is in the register entry.

``python -m verification.supg_transient [--quick]`` prints the tables; :func:`main`
returns the rows.
"""

from __future__ import annotations

import argparse
import time
from dataclasses import dataclass

import numpy as np
from scipy.special import erfc

from reference.fem.spaces import interval_mesh, scalar_basis
from reference.transport import solute as so
from verification.convergence import fitted_order, observed_orders

A = 1.0            # m/s
X0 = 0.25          # m, the front's position at t = 0
T_END = 0.5        # s
SAMPLES = 10       # sample points per element for the over/undershoot

OPTIONS = {
    "galerkin": {"tau": "none"},
    "paper": {},                                         # the SoluteProblem defaults
    "steady": {"tau_transient": "steady"},
    "yzbeta1": {"dc": "yzbeta", "dc_beta": 1.0, "dc_reference": 1.0},
    "yzbeta2": {"dc": "yzbeta", "dc_beta": 2.0, "dc_reference": 1.0},
}

FRONTS = {"resolved": 0.2, "unresolved": 0.01}          # w(0), m


@dataclass(frozen=True)
class Front:
    """The exact travelling front u = erfc((x - x0 - a t) / w(t)) / 2."""

    D: float
    w0: float

    @property
    def t0(self) -> float:
        return self.w0**2 / (4.0 * self.D)

    def __call__(self, x, t):
        w = np.sqrt(4.0 * self.D * (t + self.t0))
        return 0.5 * erfc((np.asarray(x) - X0 - A * t) / w)


def run_case(*, front: Front, n: int, courant: float, scheme: str, option: str,
             order: int = 1) -> dict:
    """One march on n elements at dt = C h / a to T_END; error, extremes and wall time."""
    h = 1.0 / n
    n_steps = max(1, round(T_END / (courant * h / A)))
    dt = T_END / n_steps
    space = so.SoluteSpace(scalar_basis(interval_mesh(n), order), "1d")
    fl = so.uniform_flow(space.dx.shape, 1, velocity=[A])
    locs = space.basis.doflocs[0]
    ends = np.array([int(np.argmin(locs)), int(np.argmax(locs))])
    prob = so.SoluteProblem(space=space, D=front.D, fluid=lambda t: fl,
                            dirichlet_dofs=ends,
                            dirichlet_values=lambda t: front(locs[ends], t),
                            check_sign=False, **OPTIONS[option])
    xs = np.linspace(0.0, 1.0, SAMPLES * n + 1)
    probe = space.basis.probes(xs[None])
    t0 = time.perf_counter()
    mar = prob.march(front(locs, 0.0), t0=0.0, dt=dt, n_steps=n_steps, scheme=scheme,
                     record=True)
    wall = time.perf_counter() - t0
    samples = np.array([probe @ u for u in mar.states[1:]])
    val = space.interpolate(mar.u)[0]
    l2 = space.integrate((val - front(space.x[0], T_END)) ** 2) ** 0.5
    return {"D": front.D, "w0": front.w0, "n": n, "h": h, "dt": dt, "courant": courant,
            "Pe_h": A * h / (2 * front.D), "scheme": scheme, "option": option,
            "order": order, "L2": float(l2),
            "overshoot_pct": 100.0 * float(max(0.0, samples.max() - 1.0)),
            "undershoot_pct": 100.0 * float(max(0.0, -samples.min())),
            "wall_s": wall, "steps": n_steps}


def order_of(rows: list[dict]) -> dict:
    """Fitted L2 order over the finest three meshes and the per-pair rates of rows that
    differ only in n."""
    rows = sorted(rows, key=lambda r: r["n"])
    h = [r["h"] for r in rows]
    e = [r["L2"] for r in rows]
    return {"order": fitted_order(h, e), "rates": list(observed_orders(h, e)),
            "finest_L2": e[-1], "wall_s": sum(r["wall_s"] for r in rows)}


def convergence_table(*, D: float, courants, schemes, options, levels,
                      w0: float = FRONTS["resolved"],
                      order: int = 1) -> list[dict]:
    """The fitted order of every (C, scheme, option) on the front (D, w0)."""
    out = []
    front = Front(D=D, w0=w0)
    for C in courants:
        for scheme in schemes:
            for option in options:
                rows = [run_case(front=front, n=n, courant=C, scheme=scheme, option=option,
                                 order=order) for n in levels]
                out.append({"D": D, "w0": w0, "courant": C, "scheme": scheme,
                            "option": option, "levels": list(levels),
                            "Pe_h": (rows[0]["Pe_h"], rows[-1]["Pe_h"]), **order_of(rows),
                            "rows": rows})
    return out


def overshoot_table(*, D: float, w0: float, courants, schemes, options, levels,
                    order: int = 1) -> list[dict]:
    """Max over/undershoot (percent of the jump) over the march, per mesh."""
    front = Front(D=D, w0=w0)
    return [run_case(front=front, n=n, courant=C, scheme=scheme, option=option, order=order)
            for C in courants for scheme in schemes for option in options for n in levels]


QUICK = {"levels": (50, 100, 200), "courants": (0.25, 2.0), "peclet_D": (1e-2, 1e-3),
         "overshoot_levels": (25, 50)}
FULL = {"levels": (25, 50, 100, 200), "courants": (0.1, 0.25, 0.5, 1.0, 2.0),
        "peclet_D": (1e-2, 1e-3, 1e-5), "overshoot_levels": (25, 50, 100)}


def main(argv=None) -> dict:
    """Run the study (``--quick``: fewer meshes, Courant and Peclet numbers), print the
    tables, return {"convergence": [...], "overshoot": [...]}."""
    ap = argparse.ArgumentParser(prog="python -m verification.supg_transient")
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--order", type=int, default=1, choices=(1, 2))
    args = ap.parse_args(argv)
    cfg = QUICK if args.quick else FULL
    options = tuple(OPTIONS)
    conv = []
    for D in cfg["peclet_D"]:
        conv += convergence_table(D=D, courants=cfg["courants"], schemes=("be", "bdf2"),
                                  options=options, levels=cfg["levels"], order=args.order)
    print(f"Travelling front, resolved (w0 = {FRONTS['resolved']}), P{args.order}: L2 order "
          f"at t = {T_END} (fit over the finest three of n = {cfg['levels']}), finest L2, "
          "wall time of all levels")
    print(f"{'D':>7} {'Pe_h':>13} {'C':>4} {'scheme':>6} " + " ".join(
        f"{o:>24}" for o in options))
    for D in cfg["peclet_D"]:
        for C in cfg["courants"]:
            for scheme in ("be", "bdf2"):
                sel = {r["option"]: r for r in conv if r["D"] == D and r["courant"] == C
                       and r["scheme"] == scheme}
                pe = sel[options[0]]["Pe_h"]
                print(f"{D:7.0e} {pe[0]:6.3g}..{pe[1]:<5.3g} {C:4.2g} {scheme:>6} " + " ".join(
                    f"{sel[o]['order']:5.2f} {sel[o]['finest_L2']:9.2e} {sel[o]['wall_s']:6.2f}s"
                    for o in options))
    over = overshoot_table(D=1e-5, w0=FRONTS["unresolved"], courants=cfg["courants"],
                           schemes=("be", "bdf2"), options=options,
                           levels=cfg["overshoot_levels"], order=args.order)
    print(f"\nUnresolved front (w0 = {FRONTS['unresolved']}, D = 1e-5): max overshoot / "
          "undershoot over the march, % of the jump")
    print(f"{'n':>4} {'w0/h':>5} {'C':>4} {'scheme':>6} " + " ".join(f"{o:>13}" for o in options))
    for n in cfg["overshoot_levels"]:
        for C in cfg["courants"]:
            for scheme in ("be", "bdf2"):
                sel = {r["option"]: r for r in over if r["n"] == n and r["courant"] == C
                       and r["scheme"] == scheme}
                print(f"{n:4d} {FRONTS['unresolved'] * n:5.2f} {C:4.2g} {scheme:>6} " + " ".join(
                    f"{sel[o]['overshoot_pct']:6.2f}/{sel[o]['undershoot_pct']:<6.2f}"
                    for o in options))
    print("\nWork-precision (BDF2): wall time of the march (s) / L2 error at t_end, per mesh")
    for D in cfg["peclet_D"]:
        for C in cfg["courants"]:
            print(f"D = {D:.0e}, C = {C}:")
            for o in options:
                r = next(r for r in conv if r["D"] == D and r["courant"] == C
                         and r["scheme"] == "bdf2" and r["option"] == o)
                print(f"  {o:>9}: " + "  ".join(f"n={x['n']} {x['wall_s']:.3f}s {x['L2']:.2e}"
                                                for x in r["rows"]))
    return {"convergence": conv, "overshoot": over}


if __name__ == "__main__":
    main()
