"""The paper-vs-ours table: every quantitative statement and qualitative claim of the
paper's examples, what we compute, the readings in force, and a verdict.

    python -m verification.paper_vs_ours --run [--bands]   rerun the scenes (full forms),
                                                           store their results, write the doc
    python -m verification.paper_vs_ours --check           the doc is current with the
                                                           stored results (exit 1 if not)

The stored results (``verification/data/scene_results.json``) hold, per scene, the
headline quantities of its full form (for a one-step analysis, its comparison) and the
provenance of the run; with ``--bands`` also a discretisation-error band for every scalar
headline from a refinement triple (the scene's mesh halved, as given, doubled in each
direction): the grid convergence index of the finest level (Roache: GCI = 1.25 |f_1 -
f_2| / (2^p - 1), p observed from the triple; an oscillating triple gets the largest
spread as its band and says so). ``docs/paper-vs-ours.md`` is generated from them; a test
checks that it is current and that a fresh run of the fast scenes reproduces the stored
values.

Verdicts: ``agree`` (ours meets the paper's statement, with the criterion stated),
``differ`` (it does not; the register entry that explains why is named), ``not
comparable`` (the paper gives no number or the quantities differ in kind; what we compute
is still shown).
"""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

from verification.paper_scenes.bands import convergence, flat_scalars, gci, run_or_reuse  # noqa: F401

RESULTS = Path(__file__).resolve().parent / "data" / "scene_results.json"
DOC = Path(__file__).resolve().parents[1] / "docs" / "paper-vs-ours.md"
FAST_SCENES = ("constriction-upper", "constriction-lower", "constriction-reference-bath",
               "resnorms")
"""Scenes whose full forms run in seconds (rerun by the test suite against the stored
results)."""
RTOL_REPRODUCE = 1e-6
"""A fresh run reproduces the stored numbers to this relative tolerance: the runs are
deterministic (SuperLU), so on the machine that stored them they agree bit for bit; the
margin is for another BLAS build's round-off, amplified at most by the Newton tolerance
1e-10 relative times the conditioning of the steps."""


@dataclass(frozen=True)
class Row:
    scene: str
    item: str           # the paper's figure / table / section
    paper: str          # what the paper says (quoted or summarised)
    readings: str       # register entries in force or that explain a difference
    evaluate: Callable[[dict], tuple[str, str, str]]  # results -> (ours, verdict, why)
    needs: tuple[str, ...] = ()     # other scenes the row reads


def _h(results: dict, scene: str) -> dict:
    return results[scene]["headline"]


def _band(results: dict, scene: str, key: str) -> str:
    """The refinement triple of a headline, as the table shows it."""
    b = results[scene].get("bands", {}).get(key)
    if not b:
        return ""
    v = ", ".join(f"{x:.3g}" for x in b["values"])
    if b["converging"]:
        return (f" [meshes x0.5, x1, x2: {v}; finest {b['values'][2]:.3g} +/- "
                f"{b['band']:.2g} (GCI, order {b['order']:.2f})]")
    if b["oscillating"]:
        return f" [meshes x0.5, x1, x2: {v}; oscillating, spread {b['band']:.2g}]"
    return f" [meshes x0.5, x1, x2: {v}; not converging under refinement]"


def _finest(r: dict, scene: str, key: str, value: float) -> float:
    b = r[scene].get("bands", {}).get(key)
    return max(abs(x) for x in b["values"]) if b else value


def _row_concentration(r):
    v = _h(r, "constriction-upper")["rho_f_max_rel_change"]
    worst = _finest(r, "constriction-upper", "rho_f_max_rel_change", v)
    return (f"max over space and time of abs(rho^f - 500)/500 = {v:.2g}"
            + _band(r, "constriction-upper", "rho_f_max_rel_change"),
            "agree" if worst < 1e-3 else "differ",
            "criterion: < 1e-3 on every mesh of the triple, 1 % of the change a fluid that "
            "did not follow the 10 % strain would show. Away from the bath the change is "
            "abs(h)/kappa^f ~ 1e-6 (undrained, N4); the maximum sits in the bath's boundary "
            "layer (thickness ~ 2 um), which no mesh here resolves, hence its growth")


def _row_flux_sign(r):
    f = _h(r, "constriction-upper")["vertical_flux_reference"]
    return (f"volume fraction of the upper half with M^f . E_Z > 0 at t = 1 s: "
            f"{f['positive_fraction']:.3f}; range {f['min']:.3g} to {f['max']:.3g} "
            f"kg/m^2/s", "agree" if f["positive_fraction"] == 1.0 else "differ",
            "criterion: positive everywhere above the mid-plane (the half model; by "
            "symmetry negative below)")


def _row_conc_faces(r):
    d = _h(r, "constriction-upper")["rho0_f"]["top_face_minus_mean"]
    return (f"top-face mean of rho0^f minus the mean over the half model at t = 1 s: "
            f"{d:.3g} kg/m^3", "agree" if d > 0 else "differ",
            "criterion: the face mean exceeds the mean (the paper prints no numbers)")


def _row_topdisp(r):
    h = _h(r, "constriction-upper")
    d = h["relaxation_after_ramp_m"]
    return (f"top-centre u_z falls by {d:.3g} m from t = 1 s to 10 s (of "
            f"{h['top_uz_centre_end_of_ramp_m']:.4g} m at t = 1 s)"
            + _band(r, "constriction-upper", "relaxation_after_ramp_m"),
            "agree" if d > 0 else "differ",
            "criterion: the sign (a decrease). The size (1e-4 of the rise) is far below "
            "what a figure would show: with the Table's D^f the upper bound is undrained over "
            "10 s (N4); what drains, drains through the unresolved bath boundary layer, "
            "hence the growth under refinement. A visible relaxation would need a split "
            "stopped early (S4) or a larger mobility")


def _row_wave(r):
    h = _h(r, "constriction-upper")
    return (f"fluid leaving through the bathed faces over 0-10 s: "
            f"{h['bath_outflow_total_kg']:.3g} kg per radian of the half model",
            "not comparable",
            "no travelling front is resolved on the scene's mesh: the consolidation "
            "coefficient D^f M^c / rho0^f = 4.4e-13 m^2/s gives a boundary layer of "
            "sqrt(c t) ~ 2 um at 10 s, below one element (N4)")


def _row_flux_ratio(r):
    up = _h(r, "constriction-upper")["vertical_flux_reference"]
    lo = _h(r, "constriction-lower")["vertical_flux_reference"]
    ratio = up["max_abs"] / lo["max_abs"]
    mean = up["volume_mean_abs"] / lo["volume_mean_abs"]
    return (f"upper / lower, max abs(M^f . E_Z) at t = 1 s: {ratio:.3g}; volume means: "
            f"{mean:.3g}", "agree" if 3e2 <= ratio <= 3e3 else "differ",
            "criterion: 'about three orders of magnitude', a ratio in [3e2, 3e3]. Under "
            "the lower bound's LB-a flux driver (R14) the driving stress gradients of the "
            "two bounds are of one order (N4, N8)")


def _row_flux_similar(r):
    up = _h(r, "constriction-upper")["vertical_flux_reference"]
    lo = _h(r, "constriction-lower")["vertical_flux_reference"]
    same = up["positive_fraction"] == lo["positive_fraction"] == 1.0
    return (f"both vertical fluxes positive over the whole upper half (fractions "
            f"{up['positive_fraction']:.3f}, {lo['positive_fraction']:.3f})",
            "agree" if same else "differ", "criterion: the same sign pattern")


def _comparison(r):
    return r["resnorms"]["result"]["comparison"]


def _row_passes(r):
    c = _comparison(r)
    s = ", ".join(f"{x['passes_to_tolerance']['weak']} vs {x['passes_to_tolerance']['strong']}"
                  f" (step from {x['step_start_s']:g} s)" for x in c)
    ok = all(x["passes_to_tolerance"]["weak"] < x["passes_to_tolerance"]["strong"] for x in c)
    return (f"passes to the tolerance, weak vs strong: {s}", "agree" if ok else "differ",
            "criterion: fewer passes for the lower bound")


def _row_q_strong(r):
    c = _comparison(r)
    qs = ", ".join(f"{x['contraction']['strong']:.3f}" for x in c)
    return (f"contraction per pass (passes 2-8), strong: {qs} (6 x 24 Q1; steps from "
            + ", ".join(f"{x['step_start_s']:g}" for x in c) + " s)", "differ",
            "R91: the split's contraction grows with refinement (0.655, 0.716, 0.803, 0.882 "
            "for n_r = 3, 6, 12, 24 on the step from 0.5 s) and with D^f (0.986 at 1000 D^f): "
            "the printed 0.977 fits a finer mesh or a larger mobility than the Table's")


def _row_q_weak(r):
    c = _comparison(r)
    n = ", ".join(str(x["passes_to_tolerance"]["weak"]) for x in c)
    return (f"the weak split converges in {n} pass(es): no contraction to fit (q = 0)",
            "differ", "N2: under R14 (LB-a) the lower-bound mechanics does not read the "
            "transported fluid, so the split is one-way; the printed 0.038 needs a "
            "fluid -> mechanics path the paper does not state")


def _row_cpu(r):
    c = _comparison(r)
    v = ", ".join(f"{x['time_ratio_weak_over_strong']:.2f}" for x in c)
    return (f"wall time weak / strong for the 8-pass table: {v}", "differ",
            "ours: the weak step is one pass (N2); machine times themselves are not "
            "comparable (N9), the ratio is")


def _row_reference_bath(r):
    s5 = _h(r, "constriction-reference-bath")
    s2 = _h(r, "constriction-upper")
    a, b = s5["vertical_flux_reference"]["max_abs"], s2["vertical_flux_reference"]["max_abs"]
    return (f"max abs(M^f . E_Z) at t = 1 s: reference bath {a:.3g}, current bath {b:.3g} "
            f"kg/m^2/s; fluid crossed over 0-10 s: {s5['bath_outflow_total_kg']:.3g} vs "
            f"{s2['bath_outflow_total_kg']:.3g} kg per radian", "differ",
            "not reproduced: in the coupled upper bound J stays ~1 on the boundary "
            "(undrained), so rho0^f = 500 and rho0^f = 500 J nearly coincide; the unbounded "
            "through-flow of R60 appears with F frozen at the end of the ramp (transport "
            "alone), not in the coupled solution")


def _row_eg3conc(r):
    h = _h(r, "bolus")
    c, o = h["collagen"], h["oracle"]
    return (f"collagen {c['min']:.6f} to {c['max']:.6f} kg/m^3 at t = 0.05 s; the centre's "
            f"increase {o['centre']['fe']:.4g} against the pointwise Michaelis-Menten ODE "
            f"{o['centre']['ode']:.4g} ({100 * o['centre']['rel_diff_ode']:+.2f} %) and a 1D "
            f"spherical diffusion reference {o['centre']['reference_1d']:.4g} "
            f"({100 * o['centre']['rel_diff_reference_1d']:+.2f} %)", "not comparable",
            "the figure's colour bar is not in the source (its figures have empty file names; "
            "only captions and labels survive); the range agrees with the expected "
            "500.009-500.042 of the pointwise Michaelis-Menten ODE (no transport, J = 1: "
            "+0.04152 at the centre, +0.009222 in the background)")


def _row_bolus_advection(r):
    h = _h(r, "bolus")
    ratio = h["solute_centroid"]["ratio"]
    pe = h["peclet"]["max"]
    return (f"solute centroid moves {h['solute_centroid']['dz_m']:.2g} m relative to the "
            f"solid in 0.05 s, {ratio:.2g} of sqrt(D t); largest cell Peclet number {pe:.2g}",
            "agree" if ratio < 1e-2 and pe < 1e-2 else "differ",
            "criterion: drift below 1 % of the diffusion length and Peclet << 1")


def _row_bolus_growth(r):
    g = _h(r, "bolus")["max_det_Fgc_minus_1"]
    return (f"largest det F^gc - 1 at t = 0.05 s: {g:.2g}", "agree" if g < 1e-3 else "differ",
            "criterion: below 1e-3 (a 'nominal' growth); the total is bounded by the initial "
            "solute mass (the collagen made is the solute consumed, Pi^c = -Pi^s)")


NOTES = {
    "N1": "Order of the staggered sweep: section numericalimplementation describes transport "
          "first, the text of Table resnorms (which describes the reported data) mechanics "
          "first; the scenes take mechanics first (resnorms.toml, solver.sweep).",
    "N2": "Under the register's lower-bound reading (R14, flux driver LB-a) the "
          "constriction's mechanics does not read the transported fluid, so the split must "
          "converge in one pass; the printed weakly coupled column contracts by 0.038 per "
          "pass from a pass-2 residual of 5.97e-8: the paper's lower bound had a fluid -> "
          "mechanics path it does not state (R91).",
    "N3": "The lower bound's flux driver: (equalpr), 'the fluid response is defined by "
          "(equalpr)' (LB-a: p = tr(sigma^c)/3 drives the flux, R14), against the swelling "
          "text's 'pressure difference, induced by the concentration difference' (LB-c: the "
          "fluid's own h(J^*) of (Pf)). No one driver reproduces both the constriction's "
          "'three orders of magnitude' and the swelling's 25 s (R92, R93).",
    "N4": "With the Table's values the upper-bound constriction is undrained over 10 s "
          "(consolidation coefficient D^f M^c / rho0^f = 4.4e-13 m^2/s, a boundary layer "
          "sqrt(c t) of about 2 um at 10 s): no travelling pressure wave, no visible "
          "relaxation of the top face, and driving gradients of the two bounds within a "
          "factor of about 3, not 1e3 (R92).",
    "N5": "The swelling bath, 410 kg/m^3, is above the saturation value 400: for a "
          "saturated, nearly incompressible fluid (incompderiv) keeps rho^f ~ 400, so a "
          "current concentration of 410 at the boundary is a 2.4 % compression of the "
          "fluid there (24 MPa under R3), or the uptake never equilibrates (R93).",
    "N6": "The swelling example's bath fixes the current concentration, its sink uses the "
          "reference one: as collagen grows J, rho0^f = J rho^f rises and Pi^c = k^f "
          "(J rho^f - 400) with it, so the growth is at least linear in time; the printed "
          "numbers are about 11 times below even the linear bound (R16).",
    "N7": "Figures eg2flux and lowerbound do not say whether the flux shown is the "
          "reference M^f or the current m^f; the scenes compute both.",
    "N8": "The coupling-strength estimate kappa^f / kappa^c: kappa^c is not given; with the "
          "network's bulk modulus K^c = 1.947e4 Pa (R1) it is 5.1e4, not 'about three "
          "orders', and it compares stiffnesses, not fluxes (R92).",
    "N9": "The absolute residuals of Table resnorms depend on units, norm and mesh the "
          "paper does not state, its CPU times on the machine: only ratios compare (R17).",
    "N10": "The enzyme example (bolus) gives no load history, no solute boundary condition "
           "or bath value, no dt and no end time; the scene's choices say so.",
    "N11": "The swelling example's volume figures are additive in V0 (1.6 + 6.8 = 8.4 %), "
           "not multiplicative (8.51 %).",
    "N12": "'Allowed to become unsaturated ... due to void formation. Then (cavitation) "
           "applies': void formation is unsaturation, which by (saturation) would set "
           "F^gf = 1 and switch on a mixing entropy; the paper uses the cavitation split "
           "for the same state (R5 keeps the tissue saturated).",
    "N13": "The LB-c swelling runs stop: once collagen growth makes J^* > 1 the pores "
           "cavitate (h = 0) and the flux stops; at the top-lateral corner a node whose "
           "rho0^f undershot 400 (the consistent mass matrix next to the bath) has Pi^c < 0, "
           "loses collagen, shrinks and expels its fluid, and the step fails (R93). With "
           "the storage and the sources lumped (swelling-lbc-lumped) no node undershoots and "
           "the run reaches 1800 s: the collapse is the discretisation's, not the reading's; "
           "the growth-stage volume is then the bath nodes' collagen at the ODE bound in a "
           "layer one element thick, so it depends on the mesh, and on the mesh refined "
           "twice the chains beside that layer near locking stall the momentum Newton at "
           "1615 s (R93).",
}
"""The notes on the paper's examples that the table's readings name (N1-N13), each
stated here; the page lists them below the table."""


SWELLING = ("swelling", "swelling-lbc", "swelling-lbc-product", "swelling-lbc-lumped")
SWELLING_LABEL = {"swelling": "LB-a, collagen-only growth (default, R14)",
                  "swelling-lbc": "LB-c, collagen-only growth",
                  "swelling-lbc-product": "LB-c, product growth F^gc F^gf",
                  "swelling-lbc-lumped": "LB-c, collagen-only growth, lumped storage"}


def swelling_numbers(history: dict, t_switch: float = 25.0, rho_ini: float = 400.0,
                     rho_bath: float = 410.0) -> dict:
    """The swelling scene's comparable numbers from its history (a completed or a failed
    run): volume changes, the transport stage's time scale, the collagen range at the last
    time."""
    import numpy as np

    t, V = np.asarray(history["t"]), np.asarray(history["volume"])
    V0 = V[0]
    out = {"t_last_s": float(t[-1]), "volume_change_last": float(V[-1] / V0 - 1.0),
           "collagen_min_last": float(history["rho0_c_min"][-1]),
           "collagen_max_last": float(history["rho0_c_max"][-1])}
    if t[-1] >= t_switch - 1e-9:
        i = int(np.argmin(np.abs(t - t_switch)))
        exc = np.asarray(history["mean_rho0_f"][: i + 1]) - rho_ini
        peak = float(np.max(exc))
        out["volume_change_transport"] = float(V[i] / V0 - 1.0)
        out["t63_s"] = float(t[int(np.argmax(exc >= 0.63 * peak))]) if peak > 0 else None
        out["axis_rise_fraction"] = float((history["rho0_f_axis"][i] - rho_ini)
                                          / (rho_bath - rho_ini))
        out["volume_change_growth"] = float((V[-1] - V[i]) / V0)
    return out


def _sw(r, name) -> tuple[dict, str | None]:
    rec = r[name]
    return rec["numbers"], (f"fails at {rec['failed']['at_s']:g} s" if "failed" in rec else None)


def _per_reading(r, key, fmt, criterion):
    parts, agree = [], []
    for name in SWELLING:
        n, failed = _sw(r, name)
        v = n.get(key) if not failed or key == "volume_change_transport" else None
        if failed and v is None:
            parts.append(f"{SWELLING_LABEL[name]}: {failed} (at {n['t_last_s']:g} s: "
                         f"V/V0 - 1 = {100 * n['volume_change_last']:.2f} %, collagen "
                         f"{n['collagen_min_last']:.0f}-{n['collagen_max_last']:.0f})")
            continue
        parts.append(f"{SWELLING_LABEL[name]}: {fmt(v)}" + (f" ({failed} later)" if failed
                                                           else ""))
        if v is not None and criterion(v):
            agree.append(SWELLING_LABEL[name])
    return "; ".join(parts), agree


def _row_swelling_transport(r):
    ours, agree = _per_reading(r, "volume_change_transport", lambda v: f"{100 * v:.2f} %",
                               lambda v: abs(v - 0.016) <= 0.003)
    return (ours, "agree" if agree else "differ",
            "criterion: within 0.3 percentage points of 1.6 %"
            + (f"; met by {', '.join(agree)}" if agree else "; met by no reading")
            + ". Under LB-a the bath does not drive the interior (N3): the change is a "
              "boundary layer that halves with each mesh refinement")


def _row_swelling_timescale(r):
    parts, agree = [], []
    for name in SWELLING:
        n, _ = _sw(r, name)
        if "t63_s" not in n:
            parts.append(f"{SWELLING_LABEL[name]}: did not reach 25 s")
            continue
        parts.append(f"{SWELLING_LABEL[name]}: mean uptake at 63 % of its peak at "
                     f"{n['t63_s']:g} s, axis at {abs(100 * n['axis_rise_fraction']):.0f} % of "
                     f"the bath excess by 25 s")
        if n["t63_s"] is not None and n["t63_s"] <= 25.0 and n["axis_rise_fraction"] >= 0.1:
            agree.append(SWELLING_LABEL[name])
    return ("; ".join(parts), "agree" if agree else "differ",
            "criterion: the uptake reaches 63 % of its peak before 25 s and reaches the "
            "interior (the fluid on the axis has risen by 10 % of the bath excess by then, "
            "not only in the bathed elements)" + (f"; met by {', '.join(agree)}" if agree
                                                    else "; met by no reading") + " (N3)")


def _row_swelling_growth(r):
    ours, agree = _per_reading(r, "volume_change_growth", lambda v: f"{100 * v:.2f} %",
                               lambda v: abs(v - 0.068) <= 0.01)
    return (ours, "agree" if agree else "differ",
            "criterion: within 1 percentage point of 6.8 %" + (
                f"; met by {', '.join(agree)}" if agree else "; met by no reading")
            + ". R16: with the printed k^f = 0.07 1/s the bath nodes reach the ODE bound "
              "1760 kg/m^3; the consistent-mass LB-c runs collapse at a corner once the "
              "pores cavitate, the lumped one does not (N13)")


def _row_swelling_collagen(r):
    parts, agree = [], []
    for name in SWELLING:
        n, failed = _sw(r, name)
        rng = f"{n['collagen_min_last']:.1f}-{n['collagen_max_last']:.1f} kg/m^3"
        parts.append(f"{SWELLING_LABEL[name]}: " + (f"{failed}; {rng} at {n['t_last_s']:g} s"
                                                   if failed else f"{rng} at 1800 s"))
        if not failed and n["collagen_min_last"] >= 585 * 0.97 and \
                n["collagen_max_last"] <= 626 * 1.03:
            agree.append(SWELLING_LABEL[name])
    return ("; ".join(parts), "agree" if agree else "differ",
            "criterion: the range within 3 % of 585-626" + (
                f"; met by {', '.join(agree)}" if agree else "; met by no reading")
            + ". R16: the printed gain needs k^f T = 12.6, not 0.07 x 1800 = 126")


def _row_tension(r):
    g = r["uniaxial"]["growth"]
    up = g["upper"]
    return (f"uniform growth 500 -> 600 kg/m^3: force per initial area at equal stretch x "
            f"{up['P33_ratio_min']:.4f} (= (600/500)^(2/3), every coupling); Cauchy stress "
            f"x {up['sigma33_ratio_min']:.4f}; stretch at r/L = 0.99 "
            f"{up['test_stretch_at_r/L=0.99']['before']:.4f} before, "
            f"{up['test_stretch_at_r/L=0.99']['after']:.4f} after (upper bound)",
            "agree" if min(v["P33_ratio_min"] for v in g.values()) > 1.0 else "differ",
            "criterion: more force at every stretch (stiffer) and at the chains' locking "
            "stretch (stronger) than before growth. With the mass-specific energy (R2) the "
            "grown tissue is stiffer as a structure (its cross-section carries more chains); "
            "per current area the stress is unchanged and so is the locking stretch; with the "
            "printed, concentration-free energy it would be weaker (R80)")


ROWS = [
    Row("uniaxial", "figure stress_strain",
        "The grown tissue is stiffer and stronger due to its higher collagen concentration.",
        "R2, R80, R81", _row_tension),
    Row("swelling", "figure volume_evolution",
        "A rapid, fluid-transport-dominated swelling of 1.6 % between 0 and 25 s.",
        "R14, R16, N3, N5", _row_swelling_transport, SWELLING[1:]),
    Row("swelling", "figure volume_evolution (caption)",
        "The fluid-transport-dominated regime lasts until 25 s.", "N3",
        _row_swelling_timescale, SWELLING[1:]),
    Row("swelling", "figure volume_evolution",
        "Between 25 and 1800 s a further 6.8 % of V0 from collagen production (8.4 % in all).",
        "R16, N6, N11, N13", _row_swelling_growth, SWELLING[1:]),
    Row("swelling", "figure after_growth",
        "Collagen between 585 and 626 kg/m^3 after 1800 s.", "R2, R16, N6",
        _row_swelling_collagen, SWELLING[1:]),
    Row("bolus", "figure eg3conc",
        "Collagen concentration at t = 5e-2 s (field, no numbers).", "R7, R9, R40",
        _row_eg3conc),
    Row("bolus", "section enzyme_kinetics_eg (text)",
        "The solute diffuses locally, but displays no observable advection along the fluid; "
        "the transport of the solute is diffusion dominated.", "R9, R10, R50",
        _row_bolus_advection),
    Row("bolus", "section enzyme_kinetics_eg (text)",
        "The enzyme-kinetics model results in a small source term for collagen production, "
        "and we observe nominal growth.", "R7", _row_bolus_growth),
    Row("constriction-upper", "section pinching (text)",
        "The current concentrations do not change for this boundary value problem.",
        "R3, R4, N4", _row_concentration),
    Row("constriction-upper", "figure eg2flux",
        "Upper-bound vertical fluid flux at t = 1 s: positive above the central plane, "
        "forcing fluid upward, and negative below.", "R11, N7", _row_flux_sign),
    Row("constriction-upper", "figure eg2conc",
        "Reference fluid concentration at t = 1 s: higher near the top and bottom faces.",
        "R60, R90", _row_conc_faces),
    Row("constriction-upper", "figure topdisp",
        "Relaxation of the top face after the constriction phase: a decrease in height.",
        "N4, R91", _row_topdisp),
    Row("constriction-upper", "section pinching (text)",
        "The applied stress sets up a pressure wave in the fluid travelling toward the top "
        "and bottom faces; as the fluid leaves these surfaces, the tendon relaxes.",
        "N4", _row_wave),
    Row("constriction-lower", "figure lowerbound",
        "The lower-bound flux is qualitatively similar to the upper bound's ...",
        "R14", _row_flux_similar, ("constriction-upper",)),
    Row("constriction-lower", "figure lowerbound",
        "... but they differ by about three orders of magnitude.", "R14, N3, N4, N8",
        _row_flux_ratio, ("constriction-upper",)),
    Row("resnorms", "Table resnorms (text)",
        "The weakly coupled case converges in far fewer iterations.", "R17, N2",
        _row_passes),
    Row("resnorms", "Table resnorms",
        "Strongly coupled: the first residual falls by 0.977 per pass (passes 2-8).",
        "R17, R91", _row_q_strong),
    Row("resnorms", "Table resnorms",
        "Weakly coupled: the first residual falls by 0.038 per pass (passes 2-8).",
        "R17, R14, N2", _row_q_weak),
    Row("resnorms", "Table resnorms",
        "CPU for 8 passes, weak / strong: 622.3 / 755.58 = 0.82.", "R17, N9", _row_cpu),
    Row("constriction-reference-bath", "section pinching (text)",
        "rho0^f = const. as the bath condition yields non-physical results, such as an "
        "unbounded flow.", "R60", _row_reference_bath, ("constriction-upper",)),
]


# ------------------------------------------------------------------ results
def compact(summary: dict) -> dict:
    """What the table needs from a scene's summary, plus where it came from."""
    prov = summary["provenance"]
    keep = {"git_revision": prov.get("git_revision"), "git_dirty": prov.get("git_dirty"),
            "version": prov.get("version"), "mesh": prov.get("mesh"),
            "solver": prov.get("solver"), "readings": prov.get("readings")}
    out = {"provenance": keep, "scene_file": Path(summary["scene"]["file"]).name}
    if "headline" in summary:
        out["headline"] = summary["headline"]
    if "result" in summary:
        out["result"] = {"comparison": summary["result"]["comparison"]}
    return out


def _uniaxial(out: Path) -> dict:
    """The tension test before and after uniform growth (``growthref run uniaxial``,
    full form): its growth ratios."""
    from verification.scenes import run_uniaxial

    out.mkdir(parents=True, exist_ok=True)
    path = out / "uniaxial.json"
    if run_uniaxial(json_path=str(path), quick=False) != 0:
        raise RuntimeError("the uniaxial scene failed its FE check; see its output")
    with open(path) as fh:
        rec = json.load(fh)
    prov = rec["provenance"]
    return {"growth": rec["growth"], "scene_file": "(growthref run uniaxial)",
            "provenance": {k: prov.get(k) for k in ("git_revision", "git_dirty", "version")}}


def run_scenes(names, *, bands: bool, out_root: Path) -> dict:
    from verification.paper_scenes import SceneRunError, load_scene

    results = {}
    for name in names:
        print(f"running {name} (full form)", file=sys.stderr, flush=True)
        if name == "uniaxial":               # the tension test (a check of the laws)
            results[name] = _uniaxial(out_root / name)
            continue
        scene = load_scene(name)
        out = out_root / name
        try:
            s = run_or_reuse(scene, out) if not (out / "failure.json").exists() else None
        except SceneRunError:
            s = None
        if s is None:                        # a failed run: what it computed until then
            with open(out / "failure.json") as fh:
                f = json.load(fh)
            results[name] = {"failed": {"at_s": f["failed_at_s"],
                                        "last_converged_s": f["last_converged_s"],
                                        "message": f["message"][:400]},
                             "provenance": compact({"provenance": f["provenance"],
                                                    "scene": f["scene"]})["provenance"],
                             "scene_file": Path(f["scene"]["file"]).name,
                             "numbers": swelling_numbers(f["history"])
                             if name in SWELLING else {}}
            continue
        results[name] = compact(s)
        if name in SWELLING:
            results[name]["numbers"] = swelling_numbers(s["history"])
        if bands and "headline" in s:
            b = convergence(scene, out_root / name, s)
            results[name]["bands"] = b["quantities"]
            results[name]["bands_levels"] = b["levels"]
    return results


# ------------------------------------------------------------------ the document
def markdown(results: dict) -> str:
    counts = {"agree": 0, "differ": 0, "not comparable": 0}
    lines = ["# The paper's examples against ours", "",
             "Generated by `python -m verification.paper_vs_ours` from the stored results of "
             "the scenes' full forms (`verification/data/scene_results.json`); the test suite "
             "checks that this page is current and that the fast scenes reproduce the stored "
             "numbers. One row per quantitative statement or qualitative claim of the paper's "
             "examples that a scene computes; the readings are entries of the register "
             "(`docs/interpretation.md`) and the notes N1-N13 on the paper's "
             "examples, stated below the table.", ""]
    body = ["| scene | paper item | the paper says | ours | readings | verdict | why |",
            "|---|---|---|---|---|---|---|"]
    missing = []
    for row in ROWS:
        if not {row.scene, *row.needs} <= set(results):
            missing.append(row)
            continue
        ours, verdict, why = row.evaluate(results)
        counts[verdict] += 1
        body.append(f"| `{row.scene}` | {row.item} | {row.paper} | {ours} | {row.readings} |"
                    f" **{verdict}** | {why} |")
    lines.append("Verdicts: " + ", ".join(f"{v} {k}" for k, v in counts.items()) + ".")
    lines.append("")
    lines += body
    lines.append("")
    revs = sorted({str(r["provenance"].get("git_revision"))[:12] for r in results.values()})
    lines.append("Stored results from revision(s) " + ", ".join(revs) + "; meshes and solvers: "
                 "see each scene's file (`growthref run --list`).")
    if missing:
        lines.append("")
        lines.append("Rows without stored results (run `python -m verification.paper_vs_ours "
                     "--run`): " + ", ".join(f"{r.scene}: {r.item}" for r in missing))
    lines += ["", "## Notes on the paper's examples", ""]
    lines += [f"- **{k}** {v}" for k, v in NOTES.items()]
    return "\n".join(lines) + "\n"


def load_results(path: Path = RESULTS) -> dict:
    with open(path) as fh:
        return json.load(fh)


def main(argv=None) -> int:
    from reference.atomic import atomic_path

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--run", action="store_true", help="rerun the scenes and store results")
    ap.add_argument("--bands", action="store_true", help="with --run: refinement triples")
    ap.add_argument("--scenes", nargs="*", default=None, help="with --run: only these")
    ap.add_argument("--check", action="store_true", help="exit 1 if the doc is stale")
    ap.add_argument("--out", default="out/paper-vs-ours", help="scene output root")
    args = ap.parse_args(argv)
    if args.check:
        current = DOC.read_text() if DOC.exists() else ""
        fresh = markdown(load_results())
        if current != fresh:
            print(f"{DOC} is stale: run python -m verification.paper_vs_ours", file=sys.stderr)
            return 1
        print(f"{DOC} is current")
        return 0
    results = load_results() if RESULTS.exists() else {}
    if args.run:
        names = args.scenes or sorted({n for r in ROWS for n in (r.scene, *r.needs)})
        results.update(run_scenes(names, bands=args.bands, out_root=Path(args.out)))
        with atomic_path(str(RESULTS), suffix=".json") as tmp, open(tmp, "w") as fh:
            json.dump(results, fh, indent=1, sort_keys=True)
        print(f"wrote {RESULTS}")
    with atomic_path(str(DOC), suffix=".md") as tmp, open(tmp, "w") as fh:
        fh.write(markdown(results))
    print(f"wrote {DOC}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
