"""The coupled study with every field: u, rho0^f, p, the solute rho^s and the collagen rho0^c.

Manufactured solution ``mms.coupled_species.manufactured_species`` on top of the transient
upper-bound case of ``verification.coupled_studies`` (u = g(t) u_0, rho0^f, p the law with
``(cavitation)``, the first-order fluid sink): the collagen grows, rho0^c = rho0^c(X)
(1 + 0.1 t), and the mechanics sees the growth through ``(isotropicgrowth)``; the solute
rho^s(X, t) of ``mms.coupled_species.exact_solute`` is carried by the fluid flux,
diffuses (D = 0.04 m^2/s, pulled back: J D C^-1) and is converted into collagen by
Michaelis-Menten ``(enzymekineticseq)`` (Pi^s = J pi^s, Pi^c = -Pi^s, reading R7); the
forcings f_s, f_c close the balances. Every coupling of ``reference.coupling.species`` is
active at once: the deformation in the solute storage d(J rho^s)/dt and in its diffusion,
the fluid flux in its advection, the solute in the collagen source, the collagen in the
mechanics. Upper bound: the kink of p on z = 1/2 makes the solute's advective flux jump
too, by (J rho^s / rho0^f) [[M^f . n]]: supplied on those facets like the fluid's.

Study ``coupled-axi-q1-upper-species``: BDF2 with 16 steps (quick; 64 full) to T = 0.5 s
from the exact state, errors at T against the exact fields, refined in space
(axisymmetric Q1 F-bar, n = 4, 8, 16 quick; to 32 full). Expected (Q1): u, p, rho^s L2 2
and H1 1, rho0^c L2 2 (its balance is an L2 projection of a pointwise ODE whose source
is accurate to O(h^2)), rho_w 2 (the weak norm of ``verification.coupled_studies``). The
time error is below the spatial one on these meshes (BDF2, the transient study's
measurement: 1.5 % at n = 16).
"""

from __future__ import annotations

import time

import numpy as np
import skfem

from mms.coupled_species import StrainEnergyMMS, manufactured_species
from reference.coupling.march import march
from reference.coupling.problem import Constraint
from reference.coupling.species import MichaelisMenten, Solute, StrainEnergy
from reference.fem.spaces import element_for
from verification.convergence import Level, StudyResult, register_study
from verification.coupled_studies import (
    K_F, SPACE_LEVELS, TIME_T_END, CoupledStudyError, _bases, build, exact_fields, field_norms,
    case_parameters, discretisation, interface_supply, interpolant_errors, mesh_for,
    newton_options, solver_settings, space_result)
from verification.convergence import study_provenance

STEPS = {True: 16, False: 64}
EXPECTED = {"u_L2": 2.0, "u_H1": 1.0, "p_L2": 2.0, "p_H1": 1.0, "rho_w": 2.0,
            "s_L2": 2.0, "s_H1": 1.0, "c_L2": 2.0}


def species_case(geometry: str = "axisymmetric"):
    return manufactured_species(geometry, "upper", k_f=K_F)


def fe_reaction(spc, factors=None):
    """The finite-element reaction matching the case's sympy one (``spc.reaction``), each
    named constant times ``factors[name]`` (negative controls: {"k_max": 1.1},
    {"k_psi": 1.1}, {"psi_F_star": 1.1}, {"m": 0.0} drops (rho0^c/rho0^c_ini)^(-m))."""
    f = dict(factors or {})
    r = spc.reaction
    if isinstance(r, StrainEnergyMMS):
        names = ("k_psi", "psi_F_star", "m")
    else:
        names = ("rho_cell", "k_max", "rho_s_m")
    unknown = set(f) - set(names)
    if unknown:
        raise ValueError(f"factors {sorted(unknown)} are not constants of {names}")
    if isinstance(r, StrainEnergyMMS):
        return StrainEnergy(k_psi=f.get("k_psi", 1.0) * r.k_psi,
                            psi_F_star=f.get("psi_F_star", 1.0) * r.psi_F_star,
                            m=f.get("m", 1.0) * r.m, donor=r.donor)
    prm = spc.params
    return MichaelisMenten(rho_cell=f.get("rho_cell", 1.0) * prm["rho_cell"],
                           k_max=f.get("k_max", 1.0) * prm["k_max"],
                           rho_s_m=f.get("rho_s_m", 1.0) * prm["rho_s_m"])


def build_species(spc, n: int, *, k_max_factor: float = 1.0, reaction_factors=None):
    """The five-field problem on the n-mesh: exact u, rho0^f, p, rho^s on the boundary
    (rho0^c has no boundary condition), the interface sources of the fluid and the solute,
    the case's reaction (:func:`fe_reaction`). ``k_max_factor`` scales the FE's
    Michaelis-Menten rate, ``reaction_factors`` any constant of the reaction (negative
    controls)."""
    case, prm = spc.base, spc.params
    factors = dict(reaction_factors or {})
    if k_max_factor != 1.0:
        factors["k_max"] = factors.get("k_max", 1.0) * k_max_factor
    reaction = fe_reaction(spc, factors)
    mesh = mesh_for(case.geometry, n)
    basis = skfem.Basis(mesh, element_for(mesh, 1))      # the scalar dofs of the problem
    solute = Solute(D=prm["D_s"], rho_ref=1.0,
                    forcing=lambda Xq, t: spc.solute_forcing(Xq, t),
                    supply=interface_supply(basis, case, factor=spc.advective_factor))

    def solute_bc(boundary):
        return Constraint("rho_s", boundary, lambda Xv, t: spc.rho_s(Xv, t))
    return build(case, n, constraints=(solute_bc,), solute=solute, collagen=True,
                 collagen_forcing=lambda Xq, t: spc.collagen_forcing(Xq, t),
                 reactions=(reaction,))


def exact_species_state(pb, spc, t: float) -> np.ndarray:
    """The nodal interpolant of the five exact fields at time t."""
    Xd, case = pb.asm.basis.doflocs, spc.base
    return pb.layout.join({"u": case.displacement(Xd, t).T.ravel(),
                           "rho0_f": case.rho0_f(Xd, t), "p": case.pressure(Xd, t),
                           "rho_s": spc.rho_s(Xd, t), "rho0_c": spc.rho0_c(Xd, t)})


def species_norms(mesh, order: int, layout, x, spc, t: float) -> dict[str, float]:
    """s_L2, s_H1 (rho^s) and c_L2 (rho0^c) of x minus the exact fields at t."""
    _, sb, X, dx = _bases(mesh, order)
    parts = layout.split(x)
    sh = sb.interpolate(parts["rho_s"])
    d, g = np.asarray(sh) - spc.rho_s(X, t), sh.grad - spc.grad_rho_s(X, t)
    ch = sb.interpolate(parts["rho0_c"])
    dc = np.asarray(ch) - spc.rho0_c(X, t)
    return {"s_L2": float(np.sqrt(np.sum(d**2 * dx))),
            "s_H1": float(np.sqrt(np.sum(np.einsum("i...,i...->...", g, g) * dx))),
            "c_L2": float(np.sqrt(np.sum(dc**2 * dx)))}


def species_interpolant_errors(spc, n: int, t: float) -> dict[str, float]:
    mesh = mesh_for(spc.base.geometry, n)
    Xd = skfem.Basis(mesh, element_for(mesh, 1)).doflocs
    from reference.coupling.state import BlockLayout

    m = Xd.shape[1]
    lay = BlockLayout(("rho_s", "rho0_c"), (m, m))
    x = lay.join({"rho_s": spc.rho_s(Xd, t), "rho0_c": spc.rho0_c(Xd, t)})
    out = interpolant_errors(spc.base, n, 1, t)
    out.update(species_norms(mesh, 1, lay, x, spc, t))
    return out


def solve_species(spc, n: int, steps: int, *, k_max_factor: float = 1.0,
                  reaction_factors=None, **options):
    pb = build_species(spc, n, k_max_factor=k_max_factor, reaction_factors=reaction_factors)
    x0 = exact_species_state(pb, spc, 0.0)
    try:
        run = march(pb, x0, np.linspace(0.0, TIME_T_END, steps + 1), scheme="bdf2",
                    max_cuts=0, **newton_options(**options))
    except RuntimeError as exc:
        raise CoupledStudyError(f"species study, n = {n}: {exc}") from exc
    return pb, run.states[-1]


def species_levels(spc, ns, N: int, *, k_max_factor: float = 1.0, reaction_factors=None,
                   solver_options=None) -> list[Level]:
    """BDF2 with N steps to T on each n-mesh of ``ns``; the errors at T (u, p, rho0^f of
    :func:`field_norms`, rho^s and rho0^c of :func:`species_norms`)."""
    lv = []
    for n in ns:
        t0 = time.perf_counter()
        pb, x = solve_species(spc, n, N, k_max_factor=k_max_factor,
                              reaction_factors=reaction_factors, **(solver_options or {}))
        err = field_norms(pb.mesh, 1, pb.layout, x, exact_fields(spc.base, TIME_T_END))
        err.update(species_norms(pb.mesh, 1, pb.layout, x, spc, TIME_T_END))
        lv.append(Level(h=1.0 / n, dt=TIME_T_END / N, dofs=pb.layout.size, errors=err,
                        wall_s=time.perf_counter() - t0))
    return lv


def _levels_and_steps(quick: bool, levels, steps) -> tuple[list, int]:
    return (levels or SPACE_LEVELS[("axisymmetric", 1)][0 if quick else 1][:4],
            steps or STEPS[bool(quick)])


def _five_field_result(name: str, spc, ns, N: int, lv, *, expected, notes: str,
                       reactions: str, solver_options=None, **parameters) -> StudyResult:
    """The StudyResult of a five-field study: errors ``lv`` on the meshes ``ns``, N BDF2
    steps; the record's parameters are the case's, the reaction text and ``parameters``."""
    interp = species_interpolant_errors(spc, max(ns), TIME_T_END)
    return space_result(
        name, lv, expected, interp, notes=notes,
        provenance=study_provenance(
            parameters=case_parameters(
                spc.base, species={k: float(v) for k, v in spc.params.items()},
                reactions=reactions, **parameters),
            discretisation=discretisation("axisymmetric", 1, ns, scheme="bdf2 (BE start)",
                                          steps=N, t_end=TIME_T_END, dt=TIME_T_END / N,
                                          boundary="exact u, rho0^f, p, rho^s on the whole "
                                                   "boundary; rho0^c none (an ODE)"),
            solver=solver_settings(max_cuts=0, **(solver_options or {}))))


def run_species_study(name: str, quick: bool, *, levels=None, steps=None,
                      k_max_factor: float = 1.0, solver_options=None) -> StudyResult:
    spc = species_case()
    ns, N = _levels_and_steps(quick, levels, steps)
    lv = species_levels(spc, ns, N, k_max_factor=k_max_factor, solver_options=solver_options)
    return _five_field_result(
        name, spc, ns, N, lv, expected=EXPECTED,
        notes=(f"transient coupled u, rho0^f, p, rho^s, rho0^c: upper bound, axisymmetric "
               f"Q1 F-bar, growing collagen in the mechanics, solute advected by M^f and "
               f"converted by Michaelis-Menten, BDF2 {N} steps to T = {TIME_T_END:g} s; "
               f"rho_L2, rho_H1 reported, not asserted"),
        reactions="Michaelis-Menten (enzymekineticseq): Pi^c = -Pi^s",
        solver_options=solver_options, k_max_factor=k_max_factor)


@register_study("coupled-axi-q1-upper-species", "massbalance1",
                "transient coupled u + rho0^f + p + solute + collagen, upper bound, "
                "axisymmetric Q1, BDF2, space orders")
def coupled_axi_q1_upper_species(quick: bool = True) -> StudyResult:
    return run_species_study("coupled-axi-q1-upper-species", quick)


# --------------------------------------------------------------------------- strain energy
# The sibling study with the strain-energy source ``(strainsrc)`` (reading R8) instead of
# Michaelis-Menten, the solute its donor: Pi^c = k_psi [(rho0^c/rho0^c_ini)^(-m) psi_F -
# psi_F*], Pi^s = -Pi^c, per reference volume (the Pi^c of ``(massbalance1)`` is a reference
# source and (strainsrc) is written in reference quantities, so no J, unlike R7's Pi = J pi;
# ``mms.coupled_species``). psi_F = (W(F^e) - W(1)) / rho0^c_ini at Fbar, F^e = Fbar
# (rho0^c/rho0^c_ini)^(-1/3) (``reference.coupling.species.StrainEnergy``); the forcings
# f_s, f_c use the sympy twins only.
#
# Sizes at the exact fields (61 x 61 grid, t in [0, 0.5] s, measured): psi_F 0.010-0.59 J/kg
# (mean 0.10-0.13), the weight (rho0^c/rho0^c_ini)^(-2) 1 -> 0.67 over the domain
# (rho0^c/rho0^c_ini = 1 + 0.15 z^2 R up to 1.225). The choices, and why:
SE_GROWTH = 5e-4        # 1/s: d rho0^c/dt = 5e-4 rho0^c(X) ~ 0.26 kg/m^3/s rms, the size of
                        # Pi^c (0.4-0.5 rms) and of the solute's storage and diffusion
                        # (~0.1-0.25), so that the source is a leading term of the collagen
                        # balance; the species study's 0.1 1/s would make d rho0^c/dt ~ 55,
                        # 100 x Pi^c. The mechanics still sees the unknown rho0^c (its spatial
                        # growth 1 + 0.15 z^2 R), and so does psi_F through F^e.
SE_MMS = StrainEnergyMMS(
    k_psi=5.0,          # kg s/m^5: Pi^c = 5 (weighted psi_F - 0.05), mean 0.21-0.37, rms
                        # 0.41-0.52, max 1.9 kg/m^3/s (a corner): the size of d rho0^c/dt and
                        # of the solute terms, so Pi^s = -Pi^c is a leading term of the
                        # solute balance, whose error (s_L2 9e-4 at n = 16) sees a 10 %
                        # change of it (0.05 kg/m^3/s -> ~0.01 kg/m^3 in rho^s by T)
    psi_F_star=0.05,    # J/kg: half the mean weighted psi_F, so k psi_F* = 0.25 is ~40 % of
                        # the psi_F term (rms 0.58-0.72): neither 0 nor dominant; Pi^c < 0
                        # (resorption) on 12-31 % of the domain, production elsewhere
    m=2.0,              # -: the weight (rho0^c/rho0^c_ini)^(-2) varies 1 -> 0.67, so dropping
                        # it changes Pi^c by 0.13-0.15 kg/m^3/s rms (~25 % of the psi_F term);
                        # m > 0 is also R8's stable homeostasis (dPi^c/drho0^c < 0)
    donor="s")
SE_EXPECTED = dict(EXPECTED)


def strain_energy_case(geometry: str = "axisymmetric"):
    return manufactured_species(geometry, "upper", k_f=K_F, growth_rate=SE_GROWTH,
                                reaction=SE_MMS)


def run_strain_energy_study(name: str, quick: bool, *, levels=None, steps=None,
                            reaction_factors=None, solver_options=None) -> StudyResult:
    """The five-field study with the strain-energy source (above); ``reaction_factors``
    scales constants of the FE's StrainEnergy only (negative controls, :func:`fe_reaction`).
    Levels, steps, norms, orders, tolerance and caps as the Michaelis-Menten study."""
    spc = strain_energy_case()
    ns, N = _levels_and_steps(quick, levels, steps)
    lv = species_levels(spc, ns, N, reaction_factors=reaction_factors,
                        solver_options=solver_options)
    r = spc.reaction
    out = _five_field_result(
        name, spc, ns, N, lv, expected=SE_EXPECTED,
        notes=(f"transient coupled u, rho0^f, p, rho^s, rho0^c: upper bound, axisymmetric "
               f"Q1 F-bar, solute advected by M^f and given to the collagen by the "
               f"strain-energy source (strainsrc) at Fbar (k_psi = {r.k_psi:g} kg s/m^5, "
               f"psi_F* = {r.psi_F_star:g} J/kg, m = {r.m:g}, donor s), BDF2 {N} steps to "
               f"T = {TIME_T_END:g} s; rho_L2, rho_H1 reported, not asserted"),
        reactions="strain energy (strainsrc, reading R8): Pi^c = k_psi "
                  "[(rho0^c/rho0^c_ini)^(-m) psi_F - psi_F*], Pi^s = -Pi^c, per "
                  "reference volume; psi_F = (W(F^e) - W(1))/rho0^c_ini at Fbar",
        solver_options=solver_options, donor=r.donor,
        reaction_factors=dict(reaction_factors or {}))
    out.equation = "strainsrc"             # the law under test (the balances: massbalance1)
    return out


@register_study("coupled-axi-q1-upper-strain-energy", "strainsrc",
                "transient coupled u + rho0^f + p + solute + collagen with the strain-energy "
                "source (solute donor), upper bound, axisymmetric Q1, BDF2, space orders")
def coupled_axi_q1_upper_strain_energy(quick: bool = True) -> StudyResult:
    return run_strain_energy_study("coupled-axi-q1-upper-strain-energy", quick)
