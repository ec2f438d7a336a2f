"""Register R16: are the swelling example's numbers mutually consistent?

Section ``swelling`` prints: bath 410 kg/m^3 against rho0^f_ini = 400 (current
concentration at the boundary), first-order sink Pi^f = -k^f (rho0^f - rho0^f_ini),
k^f = 0.07 1/s, Pi^c = -Pi^f, rho0^c_ini = 500; a transport-dominated swelling of ~1.6 %
volume by 25 s, a further ~6.8 % by 1800 s from collagen, 8.4 % in total (~2.7 % in each
linear dimension), collagen 585-626 kg/m^3 at 1800 s.

This module works them out with the project's laws (F = 1: no mechanics, so the volume
figures are those implied by the growth tensors, not a coupled solve):

1. the fluid time scale R^2 / D_eff, D_eff = D^f kappa^f rho0_ini / rho^2 (R3, R11), the
   slowest radial mode R^2 / (j01^2 D_eff), and the diffusion-reaction length
   l = sqrt(D_eff / k^f) that sets how far the bath reaches against the sink;
2. the ODE bound: rho0^f held at the bath value, rho0^c(T) = 500 + k^f (410 - 400) T;
3. the transport solve (``reference.transport.fluid``, radial cross-section, P1,
   backward Euler) with the collagen it feeds (``reference.transport.collagen``);
4. what ``(isotropicgrowth)`` implies: J^gc = rho0^c / 500 for the printed range,
   J^gf = rho0^f / 400 for the fluid, and the 2.7 % / 8.4 % arithmetic;
5. three ways the two growth tensors can share the one F (product, fluid through J^ef
   only, a volume-fraction mixture) and what each predicts;
6. sensitivity: which single change reconciles which numbers.

``main()`` prints every figure; ``estimate(quick)`` returns them as a dict.
"""

from __future__ import annotations

import math

import numpy as np

from reference.parameters import GEOMETRY, SWELLING, TENDON
from reference.transport.fluid import march
from verification.fluid_studies import swelling_problem

J01 = 2.404825557695773   # first zero of the Bessel function J0


def fluid_time_scale(*, D_f: float = TENDON.D_f, k_f: float = SWELLING.k_f) -> dict:
    """D_eff at rho = 400 and 410, R^2 / D_eff, the slowest radial mode, l, R / l."""
    from reference.fluid import effective_fluid_diffusivity

    R = GEOMETRY.radius
    D = {rho: float(effective_fluid_diffusivity(rho, rho0_f_ini=SWELLING.rho0_f_ini,
                                                kappa_f=TENDON.kappa_f, D_f=D_f))
         for rho in (400.0, 410.0)}
    Dm = D[400.0]
    ell = math.sqrt(Dm / k_f)
    return {"D_eff_400": D[400.0], "D_eff_410": D[410.0], "R": R,
            "tau_R2_over_D": R**2 / Dm, "tau_slowest_mode": R**2 / (J01**2 * Dm),
            "reaction_length": ell, "R_over_length": R / ell,
            "axis_over_surface_steady": 1.0 / float(np.i0(R / ell)),
            "slab_centre_over_surface_steady": 1.0 / math.cosh(R / ell)}


def ode_bound(*, T: float = SWELLING.duration, k_f: float = SWELLING.k_f) -> float:
    """rho0^c(T) with rho0^f held at the bath value (the fastest possible production)."""
    return SWELLING.rho0_c_ini + k_f * (SWELLING.rho_f_bath - SWELLING.rho0_f_ini) * T


def transport_estimate(*, n: int = 24, k_f: float = SWELLING.k_f, D_f: float = TENDON.D_f,
                       T: float = SWELLING.duration, dt_early: float = 0.5,
                       dt_late: float = 5.0, geometry: str = "radial") -> dict:
    """Fluid transport with the sink and the collagen it feeds, radial section, F = 1.

    Backward Euler, dt_early up to 25 s, dt_late after. The collagen at the nodes is
    stepped by the same scheme with the same source evaluations (BE:
    rho0^c += dt k^f (rho^f_{n+1} - 400)). Returns mean rho^f at 25 s and at T, the axis
    and surface values, and the nodal collagen range and volume mean at T.
    """
    prob, u0 = swelling_problem(n=n, geometry=geometry, k_f=k_f, D_f=D_f)
    t_switch = min(25.0, T)
    times = np.linspace(0.0, t_switch, round(t_switch / dt_early) + 1)
    if T > t_switch:
        late = np.arange(t_switch + dt_late, T + 1e-9, dt_late)
        times = np.concatenate([times, late, [T] if late.size == 0 or late[-1] < T - 1e-9 else []])
    run = march(prob, u0, times, scheme="be")
    M = prob.mass_matrix()
    vol = float(M.sum())
    mean = lambda u: float((M @ u).sum() / vol)
    c = np.full(u0.size, SWELLING.rho0_c_ini)
    for i in range(1, len(times)):
        c = c + (times[i] - times[i - 1]) * k_f * (run.states[i] - SWELLING.rho0_f_ini)
    r = prob.basis.doflocs[0]
    i25 = int(np.argmin(np.abs(times - t_switch)))
    return {"k_f": k_f, "D_f": D_f, "T": T, "n": n, "steps": len(times) - 1,
            "geometry": geometry,
            "mean_rho_f_25s": mean(run.states[i25]), "mean_rho_f_T": mean(run.states[-1]),
            "rho_f_axis_T": float(run.states[-1][np.argmin(r)]),
            "rho_f_surface_T": float(run.states[-1][np.argmax(r)]),
            "rho_c_min": float(c.min()), "rho_c_max": float(c.max()), "rho_c_mean": mean(c),
            "newton_iterations_max": max(res.iterations for res in run.newton)}


def growth_arithmetic() -> dict:
    """What ``(isotropicgrowth)`` gives for the printed numbers."""
    lo, hi = SWELLING.reported_rho0_c_range
    c0 = SWELLING.rho0_c_ini
    v_t, v_g, v_tot = (SWELLING.reported_volume_change_transport,
                       SWELLING.reported_volume_change_growth,
                       SWELLING.reported_volume_change_total)
    return {"J_gc_585": lo / c0, "J_gc_626": hi / c0, "J_gc_mid": 0.5 * (lo + hi) / c0,
            "J_gf_bath": SWELLING.rho_f_bath / SWELLING.rho0_f_ini,
            "rho_c_for_6.8pct": c0 * (1.0 + v_g),
            "sum_1.6_6.8": v_t + v_g, "product_1.6_6.8": (1 + v_t) * (1 + v_g) - 1.0,
            "linear_from_8.4pct": (1 + v_tot) ** (1 / 3) - 1.0,
            "volume_from_2.7pct_linear": 1.027**3 - 1.0}


def sharing_options(mean_rho_f_25s: float, rho_c: float) -> dict:
    """Total volume change J^g - 1 predicted by three ways of sharing one F.

    product:  F^g = F^gc F^gf -> J^g = J^gc J^gf;
    fluid through J^ef only: F^g = F^gc (the fluid's growth only sets its elastic
        state J^ef = J / J^gf: no stress-free swelling from the fluid) -> J^g = J^gc;
    mixture: J^g = phi_c J^gc + phi_f J^gf with volume fractions phi (fitted here: the
        phi_f that turns J^gf into the printed 1.6 % and the phi_c that turns J^gc into
        6.8 %; consistent only if they sum to ~1); and the mass-fraction phi
        (rho0^c : rho0^f = 500 : 400) for comparison.
    """
    Jgf = mean_rho_f_25s / SWELLING.rho0_f_ini
    Jgc = rho_c / SWELLING.rho0_c_ini
    phi_f = SWELLING.reported_volume_change_transport / (Jgf - 1.0)
    phi_c = SWELLING.reported_volume_change_growth / (Jgc - 1.0)
    mc = SWELLING.rho0_c_ini / (SWELLING.rho0_c_ini + SWELLING.rho0_f_ini)
    return {"J_gf": Jgf, "J_gc": Jgc, "product": Jgc * Jgf - 1.0, "fluid_via_Jef": Jgc - 1.0,
            "phi_f_fit": phi_f, "phi_c_fit": phi_c, "phi_sum": phi_f + phi_c,
            "mass_fraction_mixture_transport": (1 - mc) * (Jgf - 1.0),
            "mass_fraction_mixture_growth": mc * (Jgc - 1.0)}


def estimate(quick: bool = False) -> dict:
    """Every figure of the audit (``quick``: a coarser transport solve)."""
    kw = {"n": 12, "dt_early": 1.0, "dt_late": 20.0} if quick else {}
    printed = transport_estimate(**kw)
    variants = {
        "k_f/10": transport_estimate(k_f=SWELLING.k_f / 10, **kw),
        "T=180s": transport_estimate(T=180.0, **kw),
        "D_f=0.58e-14": transport_estimate(D_f=0.58e-14, **kw),
        "T=180s,D=0.58": transport_estimate(T=180.0, D_f=0.58e-14, **kw),
        "T=180s,slab": transport_estimate(T=180.0, geometry="1d", **kw),
    }
    lo, hi = SWELLING.reported_rho0_c_range
    return {"time_scale": fluid_time_scale(), "ode_bound_1800s": ode_bound(),
            "transport": printed, "variants": variants, "arithmetic": growth_arithmetic(),
            "sharing_printed_range": sharing_options(printed["mean_rho_f_25s"], 0.5 * (lo + hi)),
            "sharing_computed": sharing_options(printed["mean_rho_f_25s"], printed["rho_c_mean"]),
            "gain_ratio_printed": (0.5 * (lo + hi) - SWELLING.rho0_c_ini)
            / (printed["rho_c_mean"] - SWELLING.rho0_c_ini),
            "axis_over_surface_gain_printed": (lo - SWELLING.rho0_c_ini) / (hi - SWELLING.rho0_c_ini)}


def main(quick: bool = False) -> int:
    e = estimate(quick)
    ts = e["time_scale"]
    print("fluid time scale (F = 1, TENDON, SWELLING):")
    print(f"  D_eff(400) = {ts['D_eff_400']:.4e} m^2/s, D_eff(410) = {ts['D_eff_410']:.4e} m^2/s")
    print(f"  R = {ts['R']:.4e} m, R^2/D_eff = {ts['tau_R2_over_D']:.3f} s, slowest radial mode "
          f"R^2/(j01^2 D_eff) = {ts['tau_slowest_mode']:.3f} s")
    print(f"  diffusion-reaction length sqrt(D_eff/k_f) = {ts['reaction_length']:.4e} m, "
          f"R/l = {ts['R_over_length']:.3f}, steady axis/surface excess 1/I0(R/l) = "
          f"{ts['axis_over_surface_steady']:.3f} (cylinder), 1/cosh(R/l) = "
          f"{ts['slab_centre_over_surface_steady']:.4f} (slab)")
    print(f"ODE bound (rho0^f = 410 held): rho0^c(1800 s) = {e['ode_bound_1800s']:.1f} kg/m^3")

    def row(name, t):
        print(f"  {name:<14} {t['geometry']:<6} k_f={t['k_f']:<7g} D_f={t['D_f']:<9.3g} T={t['T']:<6g} "
              f"mean rho_f(25 s)={t['mean_rho_f_25s']:.3f} rho_f axis/surface(T)="
              f"{t['rho_f_axis_T']:.3f}/{t['rho_f_surface_T']:.3f} rho0_c range "
              f"{t['rho_c_min']:.1f}-{t['rho_c_max']:.1f} (mean {t['rho_c_mean']:.1f})")
    print("transport solve (radial section, P1, BE):")
    row("printed", e["transport"])
    for k, v in e["variants"].items():
        row(k, v)
    a = e["arithmetic"]
    print("(isotropicgrowth) arithmetic:")
    print(f"  J^gc for 585 / 626 / mid: {a['J_gc_585']:.4f} / {a['J_gc_626']:.4f} / "
          f"{a['J_gc_mid']:.4f}  (printed collagen volume change 6.8 % <-> rho0^c = "
          f"{a['rho_c_for_6.8pct']:.1f})")
    print(f"  J^gf for the bath: {a['J_gf_bath']:.4f}; 1.6 + 6.8 = {100 * a['sum_1.6_6.8']:.2f} %,"
          f" (1.016)(1.068) - 1 = {100 * a['product_1.6_6.8']:.2f} %; 8.4 % volume -> "
          f"{100 * a['linear_from_8.4pct']:.3f} % linear; 2.7 % linear -> "
          f"{100 * a['volume_from_2.7pct_linear']:.3f} % volume")
    for key, label in (("sharing_printed_range", "printed collagen mid-range"),
                       ("sharing_computed", "computed collagen mean")):
        s = e[key]
        print(f"sharing one F ({label}, J^gc = {s['J_gc']:.4f}, J^gf(25 s) = {s['J_gf']:.4f}):")
        print(f"  product F^gc F^gf: {100 * s['product']:.2f} %; fluid via J^ef only: "
              f"{100 * s['fluid_via_Jef']:.2f} %; mixture fit phi_f = {s['phi_f_fit']:.3f}, "
              f"phi_c = {s['phi_c_fit']:.3f}, sum {s['phi_sum']:.3f}; mass-fraction mixture: "
              f"{100 * s['mass_fraction_mixture_transport']:.2f} % + "
              f"{100 * s['mass_fraction_mixture_growth']:.2f} %")
    print(f"printed gain / computed gain (means): {e['gain_ratio_printed']:.4f}; "
          f"printed axis/surface gain ratio (585-500)/(626-500) = "
          f"{e['axis_over_surface_gain_printed']:.3f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
