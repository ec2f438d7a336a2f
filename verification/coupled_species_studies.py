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

from mms.coupled_species import manufactured_species
from reference.coupling.march import march
from reference.coupling.problem import Constraint
from reference.coupling.species import MichaelisMenten, Solute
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


def build_species(spc, n: int, *, k_max_factor: float = 1.0):
    """The five-field problem on the n-mesh: exact u, rho0^f, p, rho^s on the boundary
    (rho0^c has no boundary condition), the interface sources of the fluid and the solute.
    ``k_max_factor`` scales the FE's Michaelis-Menten rate (a negative control)."""
    case, prm = spc.base, spc.params
    mm = MichaelisMenten(rho_cell=prm["rho_cell"], k_max=k_max_factor * prm["k_max"],
                         rho_s_m=prm["rho_s_m"])
    mesh = mesh_for(case.geometry, n)
    basis = skfem.Basis(mesh, element_for(mesh, 1))      # the scalar dofs of the problem
    solute = Solute(D=prm["D_s"], rho_ref=1.0,
                    forcing=lambda Xq, t: spc.solute_forcing(Xq, t),
                    supply=interface_supply(basis, case, factor=spc.advective_factor))

    def solute_bc(boundary):
        return Constraint("rho_s", boundary, lambda Xv, t: spc.rho_s(Xv, t))
    return build(case, n, constraints=(solute_bc,), solute=solute, collagen=True,
                 collagen_forcing=lambda Xq, t: spc.collagen_forcing(Xq, t), reactions=(mm,))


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


def solve_species(spc, n: int, steps: int, *, k_max_factor: float = 1.0, **options):
    pb = build_species(spc, n, k_max_factor=k_max_factor)
    x0 = exact_species_state(pb, spc, 0.0)
    try:
        run = march(pb, x0, np.linspace(0.0, TIME_T_END, steps + 1), scheme="bdf2",
                    max_cuts=0, **newton_options(**options))
    except RuntimeError as exc:
        raise CoupledStudyError(f"species study, n = {n}: {exc}") from exc
    return pb, run.states[-1]


def run_species_study(name: str, quick: bool, *, levels=None, steps=None,
                      k_max_factor: float = 1.0, solver_options=None) -> StudyResult:
    spc = species_case()
    ns = levels or SPACE_LEVELS[("axisymmetric", 1)][0 if quick else 1][:4]
    N = steps or STEPS[bool(quick)]
    lv = []
    for n in ns:
        t0 = time.perf_counter()
        pb, x = solve_species(spc, n, N, k_max_factor=k_max_factor, **(solver_options or {}))
        err = field_norms(pb.mesh, 1, pb.layout, x, exact_fields(spc.base, TIME_T_END))
        err.update(species_norms(pb.mesh, 1, pb.layout, x, spc, TIME_T_END))
        lv.append(Level(h=1.0 / n, dt=TIME_T_END / N, dofs=pb.layout.size, errors=err,
                        wall_s=time.perf_counter() - t0))
    interp = species_interpolant_errors(spc, max(ns), TIME_T_END)
    return space_result(
        name, lv, EXPECTED, interp,
        notes=(f"transient coupled u, rho0^f, p, rho^s, rho0^c: upper bound, axisymmetric "
               f"Q1 F-bar, growing collagen in the mechanics, solute advected by M^f and "
               f"converted by Michaelis-Menten, BDF2 {N} steps to T = {TIME_T_END:g} s; "
               f"rho_L2, rho_H1 reported, not asserted"),
        provenance=study_provenance(
            parameters=case_parameters(
                spc.base, species={k: float(v) for k, v in spc.params.items()},
                reactions="Michaelis-Menten (enzymekineticseq): Pi^c = -Pi^s",
                k_max_factor=k_max_factor),
            discretisation=discretisation("axisymmetric", 1, ns, scheme="bdf2 (BE start)",
                                          steps=N, t_end=TIME_T_END, dt=TIME_T_END / N,
                                          boundary="exact u, rho0^f, p, rho^s on the whole "
                                                   "boundary; rho0^c none (an ODE)"),
            solver=solver_settings(max_cuts=0, **(solver_options or {}))))


@register_study("coupled-axi-q1-upper-species", "massbalance1",
                "transient coupled u + rho0^f + p + solute + collagen, upper bound, "
                "axisymmetric Q1, BDF2, space orders")
def coupled_axi_q1_upper_species(quick: bool = True) -> StudyResult:
    return run_species_study("coupled-axi-q1-upper-species", quick)
