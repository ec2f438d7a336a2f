"""The catalogue of mutants: deliberate, plausible errors at every layer of the code.

Each :class:`Mutant` changes one thing (a coefficient x1.1 or x0.9, a sign, a dropped
term, a perturbed step weight, a weakened solver) by wrapping the real function, method
or constant (:mod:`verification.mutants.patching`), never by editing a file. Each names
the test files most likely to see it (fast first: pytest stops at the first failure) and
the convergence studies of its equation whose setting contains the changed term (a hoop
term has no 3D study, a transient term no steady one).

Layers: ``law`` (pointwise laws, ``reference/{collagen,fluid,fluxes,sources,kinematics}``
and the tissue stress), ``weak-form`` (the terms of the transport, mechanics and coupled
weak forms), ``assembly`` (quadrature, projections, Jacobians), ``time`` (the step weights
of ``reference.fem.timeint``), ``solver`` (Newton, the linear solves, the coupled solvers).

:data:`EQUIVALENT` lists mutants that provably change nothing observable, with the proof;
they are not run and not counted.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from verification.mutants.patching import (
    replace_function,
    replace_method,
    scaled_keyword,
    scaled_result,
    set_value,
)

LAYERS = ("law", "weak-form", "assembly", "time", "solver")


@dataclass(frozen=True)
class Mutant:
    """One deliberate error.

    name : unique, lower-case with dashes. layer : one of :data:`LAYERS`.
    target : what is replaced ("module:attribute"). change : what the error is.
    patch : applies it (imports the target and replaces it in the running process).
    tests : test files (paths from the repository root) most likely to see it.
    studies : study names or fnmatch patterns (``growthref converge --list``).
    """

    name: str
    layer: str
    target: str
    change: str
    patch: Callable[[], None]
    tests: tuple[str, ...]
    studies: tuple[str, ...] = ()


@dataclass(frozen=True)
class Equivalent:
    """A mutant that changes nothing observable, and why (not run, not counted)."""

    name: str
    layer: str
    change: str
    proof: str


# ------------------------------------------------------------------ test file groups
T = "tests/"
COLLAGEN_LAW = (T + "reference/test_collagen.py", T + "mms/test_collagen_twin.py")
FLUID_LAW = (T + "reference/test_fluid.py", T + "mms/test_kinematics_fluid_twins.py")
KINEMATICS = (T + "reference/test_kinematics.py", T + "mms/test_kinematics_fluid_twins.py")
FLUX_LAW = (T + "reference/test_fluxes.py", T + "mms/test_fluxes_sources_twins.py")
SOURCE_LAW = (T + "reference/test_sources.py", T + "mms/test_fluxes_sources_twins.py")
MECH_FAST = (T + "mechanics/test_kernel.py", T + "mechanics/test_solver_properties.py",
             T + "mechanics/test_uniaxial_semianalytic.py")
MECH_MMS = (T + "mechanics/test_mms_orders.py",)
SOLUTE = (T + "transport/test_solute_solver.py", T + "transport/test_solute_twins.py",
          T + "transport/test_solute_forms.py", T + "transport/test_solute_gaps.py",
          T + "transport/test_solute_convergence.py", T + "transport/test_supg_regimes.py")
FLUID = (T + "transport/test_fluid_newton.py", T + "transport/test_fluid_stability.py",
         T + "transport/test_fluid_configurations.py", T + "transport/test_fluid_mms.py")
COUPLED = (T + "coupling/test_jacobian.py", T + "coupling/test_species.py",
           T + "coupling/test_solvers.py", T + "coupling/test_coupled_mms.py")
TIME = (T + "transport/test_timeint.py", T + "transport/test_collagen_time.py")

# ------------------------------------------------------------------ study groups
MECH = ("mech-3d-*", "mech-axi-*")       # the order studies; mech-locking (2 min) where it
MECH_AXI = ("mech-axi-*",)               # is the study of the changed term
MECH_UPPER = ("mech-*-upper*",)
MECH_LOWER = ("mech-*-lower*",)
SOLUTE_STEADY = ("solute-*-diffusive", "solute-*-advective", "solute-*-neumann", "solute-*-original")
SOLUTE_TIME = ("solute-*-time-*",)
FLUID_SPACE = ("fluid-*-space",)
FLUID_TIME = ("fluid-*-time-*",)
COUPLED_ALL = ("coupled-*",)
COUPLED_UPPER = ("coupled-*-upper*",)
COUPLED_TIME = ("coupled-*-transient", "coupled-*-be", "coupled-*-bdf2",
                "coupled-*-species")
BDF2 = ("*-bdf2", "coupled-*-transient", "coupled-*-species")


# ------------------------------------------------------------------ patch builders
def _network_parameter(name: str, factor: float) -> Callable[[], None]:
    """WormLikeChainNetwork built with parameter ``name`` x factor (every network)."""
    def patch():
        from reference.parameters import TENDON, TissueParameters

        def make(init):
            def __init__(self, params=TENDON, **options):
                if isinstance(params, TissueParameters):
                    params = params.replace(**{name: getattr(params, name) * factor})
                init(self, params, **options)
            return __init__
        replace_method("reference.collagen:WormLikeChainNetwork.__init__", make)
    return patch


def _split(change: str) -> Callable[[], None]:
    """The growth split of the collagen law, (F^e, g, mass) = _split(...), changed."""
    def patch():
        def make(f):
            def wrapper(F, rho0_c, rho0_c_ini, scaling):
                Fe, g, mass = f(F, rho0_c, rho0_c_ini, scaling)
                one = np.ones_like(g)
                if change == "growth-dropped":         # F^e = F
                    return Fe * g[..., None, None], one, mass
                if change == "growth-inverted":        # F^e = F F^gc
                    return Fe * (g * g)[..., None, None], 1.0 / g, mass
                return Fe, g, one                      # the mass factor rho0^c/rho0^c_ini
            return wrapper
        replace_function("reference.collagen:_split", make)
    return patch


def _forced_keyword(dotted: str, name: str, value) -> Callable[[], None]:
    """``dotted`` called with keyword ``name`` = ``value`` whatever the caller passed."""
    def patch():
        def make(f):
            def wrapper(*args, **kwargs):
                kwargs[name] = value
                return f(*args, **kwargs)
            return wrapper
        for d in (dotted,) if isinstance(dotted, str) else dotted:
            replace_function(d, make)
    return patch


def _fluid_cavitation_ignored():
    _forced_keyword(("reference.fluid:fluid_mean_stress",
                     "reference.fluid:fluid_mean_stress_derivative"), "cavitation", False)()


def _lower_bound_sign():
    # P = P^c + s F^-T  ->  P^c - s F^-T, and its tangent, consistently
    replace_function("reference.mechanics.tissue:lower_bound_first_piola",
                     lambda f: lambda P_c, F: 2.0 * P_c - f(P_c, F))
    replace_function("reference.mechanics.tissue:lower_bound_tangent",
                     lambda f: lambda P_c, A_c, F: 2.0 * A_c - f(P_c, A_c, F))


def _mobility(change: str) -> Callable[[], None]:
    def patch():
        def make(f):
            def wrapper(*, D_f, F):
                F = np.asarray(F, dtype=float)
                if change == "identity":              # k = D^f 1: the F F^T dropped
                    F = np.broadcast_to(np.eye(3), F.shape)
                else:                                 # k = D^f F^T F
                    F = np.swapaxes(F, -1, -2)
                return f(D_f=D_f, F=F)
            return wrapper
        replace_function("reference.fluxes:spatial_fluid_mobility", make)
    return patch


def _solute_push_forward_transposed():
    def make(f):
        def wrapper(*, D_s, F, theta, M_s):
            return f(D_s=D_s, F=np.swapaxes(np.asarray(F, float), -1, -2), theta=theta,
                     M_s=M_s)
        return wrapper
    replace_function("reference.fluxes:pushed_forward_solute_diffusivity", make)


def _constant(dotted: str, key: str, factor: float, derivative: str | None = None
              ) -> Callable[[], None]:
    """A source constant x factor where it is validated (so the law and its derivative
    both see it); ``derivative`` a derivative that takes the constant as a keyword."""
    def patch():
        def make(f):
            def wrapper(**kwargs):
                out = dict(f(**kwargs))
                out[key] = out[key] * factor
                return out
            return wrapper
        replace_function(dotted, make)
        if derivative is not None:
            replace_function(derivative, scaled_keyword(key, factor))
    return patch


def _fluid_growth_dropped():
    _forced_keyword("reference.kinematics:fluid_growth", "saturated", False)()


# ---- solute weak form
def _solute_advection_dropped():
    def terms(f):
        def wrapper(self, u, t, alpha0, hist, dt):
            T_ = f(self, u, t, alpha0, hist, dt)
            a_grad = np.einsum("ieq,ieq->eq", T_["a"], T_["grad"])
            return {**T_, "strong": T_["strong"] - a_grad,
                    "galerkin": T_["galerkin"] - a_grad}
        return wrapper

    def jacobian(f):
        def wrapper(self, u, t, alpha0, hist, dt):
            S = self.space
            T_ = self._terms(u, t, alpha0, hist, dt)
            aGw = np.einsum("ieq,nieq->neq", T_["a"], S.G)
            adv = (np.einsum("aeq,beq,eq->eab", S.N, aGw, S.dx)
                   + np.einsum("aeq,beq,eq->eab", aGw, aGw, T_["tau"] * S.dx))
            return f(self, u, t, alpha0, hist, dt) - S.assemble_matrix(adv)
        return wrapper
    replace_method("reference.transport.solute:SoluteProblem._terms", terms)
    replace_method("reference.transport.solute:SoluteProblem.jacobian_matrix", jacobian)


def _solute_reaction_coefficient(change: str) -> Callable[[], None]:
    def patch():
        def make(f):
            def wrapper(self, fl, val, grad):
                c0 = f(self, fl, val, grad)
                if self.form == "standard" and change == "extra-dropped":
                    return c0 + fl.extra_source_coefficient
                if self.form == "standard" and change == "extra-sign":
                    return c0 + 2.0 * fl.extra_source_coefficient
                if self.form == "original" and change == "div-v-dropped":
                    return c0 - fl.div_v
                return c0
            return wrapper
        replace_method("reference.transport.solute:SoluteProblem.advection_operator", make)
    return patch


def _solute_supg_dropped():
    replace_method("reference.transport.solute:SoluteProblem.stabilisation",
                   lambda f: lambda self, fl, dt: np.zeros((1, 1)))


def _solute_hessian_dropped():
    def make(f):
        def wrapper(self):
            f(self)
            self.H = np.zeros_like(self.H)
        return wrapper
    replace_method("reference.transport.solute:SoluteSpace.__post_init__", make)


def _solute_axi_hoop_dropped():
    def make(f):
        def wrapper(self):
            lap = f(self)
            if self.geometry == "axisymmetric":
                return lap - self.G[:, 0] / self.x[0]
            return lap
        return wrapper
    replace_method("reference.transport.solute:SoluteSpace.laplacian_basis", make)


def _tau_transient_doubled():
    def make(f):
        def wrapper(**kwargs):
            t1, t2, t3 = f(**kwargs)
            return t1, 2.0 * t2, t3                   # tau_S2 = dt instead of dt / 2
        return wrapper
    replace_function("reference.transport.supg:tezduyar_tau_components", make)


def _measure_r_dropped():
    replace_function("reference.fem.spaces:measure_weight", lambda f: lambda x, g: f(x, "3d"))


# ---- fluid weak form
def _fluid_div_v_dropped():
    def make(f):
        def wrapper(self, u, t):
            uq, rho, grad_rho, dv, src, dsrc = f(self, u, t)
            return uq, rho, grad_rho, np.zeros_like(dv), src, dsrc
        return wrapper
    replace_method("reference.transport.fluid:MassBalance._fields", make)


def _fluid_reference_pullback_dropped():
    def make(f):
        def wrapper(*args, **kwargs):
            mb = f(*args, **kwargs)
            return dataclasses.replace(mb, s=np.ones_like(mb.s),
                                       grad_s=np.zeros_like(mb.grad_s))
        return wrapper
    replace_function("reference.transport.fluid:reference_configuration_problem", make)


def _fluid_lateral_area_dropped():
    def make(f):
        def wrapper(basis, geometry, **kwargs):
            mb = f(basis, geometry, **kwargs)
            if geometry != "1d":
                return mb
            return dataclasses.replace(
                mb, weight=np.ones_like(mb.weight),
                neumann=[(fb, np.ones_like(w), q) for fb, w, q in mb.neumann])
        return wrapper
    replace_function("reference.transport.fluid:current_configuration_problem", make)


def _fluid_neumann_sign():
    def make(f):
        def wrapper(basis, geometry, neumann):
            return [(fb, w, (lambda x, n, t, q=q: -q(x, n, t)))
                    for fb, w, q in f(basis, geometry, neumann)]
        return wrapper
    replace_function("reference.transport.fluid:_boundary_data", make)


def _fluid_sink_pullback_dropped():
    def make(f):
        def wrapper(*, J, rho0_f_ini, k_f, configuration="current"):
            if configuration == "current":
                J = lambda x: 1.0                     # pi^f(rho) = Pi^f(rho), not Pi^f(J rho)/J
            return f(J=J, rho0_f_ini=rho0_f_ini, k_f=k_f, configuration=configuration)
        return wrapper
    replace_function("reference.transport.fluid:first_order_sink", make)


def _fluid_d2h_dropped():
    def make(f):
        def wrapper(**kwargs):
            law = f(**kwargs)
            return dataclasses.replace(law, d2h=lambda rho: np.zeros(np.shape(rho)))
        return wrapper
    replace_function("reference.transport.fluid:fluid_stress_law", make)


# ---- mechanics
def _hoop(sign: float, virtual_only: bool = False) -> Callable[[], None]:
    def patch():
        set_value("reference.mechanics.assembly:MechanicsAssembler.hoop_sign", sign)
        if virtual_only:    # F keeps 1 + u_r/R, only the virtual hoop strain v_r/R is lost
            def make(f):
                def wrapper(grad_u, *, u_r=None, R=None, hoop_sign=1.0):
                    return f(grad_u, u_r=u_r, R=R, hoop_sign=1.0)
                return wrapper
            replace_function("reference.mechanics.kinematics:deformation_gradient", make)
    return patch


def _mech_fluid_stress_dropped():
    def make(f):
        def wrapper(self, F, fields, what):
            out = f(self, F, fields, what)
            return np.zeros_like(out)
        return wrapper
    replace_method("reference.mechanics.tissue:TissueModel._f", make)


def _tissue_kappa(factor: float) -> Callable[[], None]:
    def patch():
        def make(init):
            def __init__(self, *args, **kwargs):
                init(self, *args, **kwargs)
                self.kappa_f = self.kappa_f * factor
            return __init__
        replace_method("reference.mechanics.tissue:TissueModel.__init__", make)
    return patch


def _fbar_q2_mean_dilatation():
    def make(f):
        def wrapper(self):
            order, self.order = self.order, 1
            try:
                return f(self)
            finally:
                self.order = order
        return wrapper
    replace_method("reference.mechanics.assembly:MechanicsAssembler._projector", make)


def _quadrature_reduced():
    from reference.mechanics import assembly

    assembly.DEFAULT_INTORDER[2] = 3


# ---- coupled problem
def _coupled_Df(factor: float) -> Callable[[], None]:
    def patch():
        def make(f):
            def wrapper(self):
                f(self)
                self.D_f = self.D_f * factor
            return wrapper
        replace_method("reference.coupling.problem:CoupledProblem.__post_init__", make)
    return patch


def _coupled_driver_sign():
    def make(f):
        def wrapper(self, F, fields):
            p, dp_dF, dp_drho = f(self, F, fields)
            return -p, -dp_dF, -dp_drho
        return wrapper
    replace_method("reference.mechanics.tissue:TissueModel.fluid_pressure", make)


def _coupled_solute_advection_dropped():
    def make(f):
        def wrapper(self, *args, **kwargs):
            D_f, self.D_f = self.D_f, 0.0             # M^f = 0 in the solute flux only
            try:
                return f(self, *args, **kwargs)
            finally:
                self.D_f = D_f
        return wrapper
    replace_method("reference.coupling.problem:CoupledProblem._solute_terms", make)


def _coupled_mm_J_dropped():
    def make(f):
        def wrapper(self, q):
            Pi, dPi = f(self, {**q, "J": np.ones_like(q["J"])})
            return Pi, {k: (0.0 * v if k[1] == "J" else v) for k, v in dPi.items()}
        return wrapper
    replace_method("reference.coupling.species:MichaelisMenten.rates", make)


def _coupled_jacobian_block_dropped():
    def make(f):
        def wrapper(self, x, ctx, rows=None, cols=None, *, drop=()):
            return f(self, x, ctx, rows, cols, drop=tuple(drop) + (("u", "rho0_f"),))
        return wrapper
    replace_method("reference.coupling.problem:CoupledProblem.jacobian", make)


# ---- time
def _step_weights(scheme: str, a=None, theta=None) -> Callable[[], None]:
    def patch():
        from reference.fem import timeint

        w = timeint._FORMULAS[scheme]
        timeint._FORMULAS[scheme] = timeint.StepWeights(
            scheme, tuple(a) if a is not None else w.a, w.theta if theta is None else theta)
    return patch


def _increment_history_dropped():
    replace_function("reference.fem.timeint:increment",
                     lambda f: lambda w, rate_new, previous=0.0, rate_old=0.0:
                     f(w, rate_new, 0.0, rate_old))


# ---- solvers
def _newton(change: str) -> Callable[[], None]:
    def patch():
        def make(f):
            def wrapper(residual, jacobian, x0, **kw):
                if change == "loose":                  # stop at 1e-6 of the start
                    kw["rtol"] = max(kw.get("rtol", 1e-10), 1e-6)
                    kw["atol"] = kw.get("atol", 1e-10) * 1e6
                elif change == "frozen-jacobian":      # modified Newton: J(x0) throughout
                    J0 = jacobian(np.array(x0, dtype=float))
                    jacobian = lambda x: J0          # noqa: E731
                elif change == "no-line-search":
                    kw["line_search"] = False
                return f(residual, jacobian, x0, **kw)
            return wrapper
        replace_function("reference.fem.newton:newton", make)
    return patch


def _elimination_rhs_not_updated():
    def make(f):
        def wrapper(K, r):
            A, _b, known = f(K, r)
            return A, np.asarray(r, dtype=float), known
        return wrapper
    replace_function("reference.fem.linsolve:_eliminate", make)


def _monolithic_block_dropped():
    def make(f):
        def wrapper(problem, x0, ctx, **kw):
            kw.setdefault("drop", (("rho0_f", "u"),))
            return f(problem, x0, ctx, **kw)
        return wrapper
    replace_function("reference.coupling.solvers:monolithic", make)


def _staggered_inner(factor: float):
    def patch():
        def make(f):
            def wrapper(problem, x0, ctx, **kw):
                kw["inner"] = kw.get("inner", 0.1) * factor
                return f(problem, x0, ctx, **kw)
            return wrapper
        replace_function("reference.coupling.solvers:staggered", make)
    return patch


def _floor_factor(factor: float):
    def patch():
        from reference.coupling import solvers

        solvers.FLOOR_FACTOR = solvers.FLOOR_FACTOR * factor
    return patch


# ------------------------------------------------------------------ the catalogue
def _m(name, layer, target, change, patch, tests, studies=()):
    return Mutant(name, layer, target, change, patch, tuple(tests), tuple(studies))


def _law_scalings() -> list[Mutant]:
    out = []
    network = (("N", "N (the chain density; N k theta, the network's energy scale)"),
               ("gamma", "gamma (bulk compressibility factor)"),
               ("beta", "beta (bulk compressibility exponent)"),
               ("L", "L (the chain contour length, where the chain locks)"))
    for key, what in network:
        for f in (1.1, 0.9):
            out.append(_m(f"collagen-{key}-x{f}", "law",
                          "reference.collagen:WormLikeChainNetwork.__init__",
                          f"network parameter {what} x{f}", _network_parameter(key, f),
                          COLLAGEN_LAW + MECH_FAST, MECH))
    out.append(_m("collagen-c-x1.1", "law", "reference.collagen:WormLikeChainNetwork.__init__",
                  "unit-cell side c along the tendon axis N_3 x1.1 (the anisotropy)",
                  _network_parameter("c", 1.1), COLLAGEN_LAW + MECH_FAST, MECH))
    for f in (1.1, 0.9):
        out.append(_m(f"fluid-kappa-x{f}", "law", "reference.fluid:_kappa",
                      f"fluid bulk modulus kappa^f x{f} in every fluid law (stress, its "
                      f"derivative, the energy)", replace_kappa(f),
                      FLUID_LAW + MECH_FAST + (T + "transport/test_fluid_newton.py",),
                      MECH_UPPER + FLUID_SPACE + FLUID_TIME + COUPLED_UPPER))
    for f in (1.1, 0.9):
        out.append(_m(f"fluid-mobility-x{f}", "law", "reference.fluxes:spatial_fluid_mobility",
                      f"spatial fluid mobility k = D^f F F^T x{f}",
                      lambda f=f: replace_function("reference.fluxes:spatial_fluid_mobility",
                                                   scaled_keyword("D_f", f)),
                      FLUX_LAW + FLUID, FLUID_SPACE + FLUID_TIME))
        out.append(_m(f"solute-push-forward-x{f}", "law",
                      "reference.fluxes:pushed_forward_solute_diffusivity",
                      f"pushed-forward solute diffusivity (R theta/M_s) F D^s F^T x{f}",
                      lambda f=f: replace_function(
                          "reference.fluxes:pushed_forward_solute_diffusivity",
                          scaled_result(f)),
                      FLUX_LAW + (T + "transport/test_solute_gaps.py",),
                      ("solute-axi-*-tensor-*",)))
        out.append(_m(f"first-order-kf-x{f}", "law", "reference.sources:first_order_constants",
                      f"first-order fluid sink rate k^f x{f} (source and derivative)",
                      _constant("reference.sources:first_order_constants", "k_f", f,
                                "reference.sources:first_order_fluid_sink_derivative"),
                      SOURCE_LAW + (T + "transport/test_fluid_stability.py",
                                    T + "transport/test_fluid_mms.py"),
                      ("fluid-*-time-*", "fluid-ref-*", "collagen-time-*")))
        out.append(_m(f"michaelis-menten-kmax-x{f}", "law",
                      "reference.sources:michaelis_menten_constants",
                      f"Michaelis-Menten maximum rate k_max x{f} (source and derivative)",
                      _constant("reference.sources:michaelis_menten_constants", "k_max", f),
                      SOURCE_LAW + SOLUTE[:1], SOLUTE_STEADY + SOLUTE_TIME))
        out.append(_m(f"michaelis-menten-rhosm-x{f}", "law",
                      "reference.sources:michaelis_menten_constants",
                      f"Michaelis-Menten half-saturation constant rho^s_m x{f}",
                      _constant("reference.sources:michaelis_menten_constants", "rho_s_m", f),
                      SOURCE_LAW + SOLUTE[:1], SOLUTE_STEADY + SOLUTE_TIME))
        out.append(_m(f"strain-energy-kpsi-x{f}", "law",
                      "reference.sources:strain_energy_constants",
                      f"strain-energy source rate constant k_psi x{f}",
                      _constant("reference.sources:strain_energy_constants", "k_psi", f,
                                "reference.sources:strain_energy_source_derivative"),
                      SOURCE_LAW + (T + "coupling/test_species.py",
                                    T + "coupling/test_strain_energy_study.py"),
                      ("coupled-axi-q1-upper-strain-energy",)))
    return out


def replace_kappa(factor: float) -> Callable[[], None]:
    return lambda: replace_function("reference.fluid:_kappa", scaled_result(factor))


def catalogue() -> list[Mutant]:
    """Every mutant, in layer order."""
    L = _law_scalings() + [
        _m("collagen-log-coefficient-x1.1", "law",
           "reference.collagen:WormLikeChainNetwork.log_coefficient",
           "log coefficient kappa of (wlcmeq) x1.1: F^e = 1 no longer stress free (R1)",
           lambda: replace_method("reference.collagen:WormLikeChainNetwork.log_coefficient",
                                  scaled_result(1.1)), COLLAGEN_LAW + MECH_FAST, MECH),
        _m("collagen-growth-dropped", "law", "reference.collagen:_split",
           "growth left out of F^e: F^e = F instead of F (F^gc)^-1 (the mass factor kept)",
           _split("growth-dropped"), COLLAGEN_LAW + MECH_FAST + MECH_MMS, MECH),
        _m("collagen-growth-inverted", "law", "reference.collagen:_split",
           "F^e = F F^gc instead of F (F^gc)^-1", _split("growth-inverted"),
           COLLAGEN_LAW + MECH_FAST + MECH_MMS, MECH),
        _m("collagen-mass-factor-dropped", "law", "reference.collagen:_split",
           "energy per reference volume W(F^e) without the factor rho0^c/rho0^c_ini (R2)",
           _split("mass-dropped"), COLLAGEN_LAW + MECH_FAST + MECH_MMS, MECH),
        _m("collagen-tangent-x0.9", "law", "reference.collagen:WormLikeChainNetwork.tangent",
           "network tangent dP/dF^e x0.9 with the stress unchanged (tangent inconsistent)",
           lambda: replace_method("reference.collagen:WormLikeChainNetwork.tangent",
                                  scaled_result(0.9)), COLLAGEN_LAW + MECH_FAST, MECH),
        _m("fluid-cavitation-ignored", "law", "reference.fluid:fluid_mean_stress",
           "the (cavitation) switch ignored: the fluid bears tension, h = kappa (J^* - 1) "
           "for J^* > 1 too", _fluid_cavitation_ignored,
           FLUID_LAW + MECH_FAST + MECH_MMS, MECH_UPPER + FLUID_SPACE + COUPLED_UPPER),
        _m("lower-bound-sign", "law", "reference.mechanics.tissue:lower_bound_first_piola",
           "lower bound (equalpr): P = P^c - (P^c:F/3) F^-T (the fluid's share with the "
           "wrong sign), stress and tangent", _lower_bound_sign,
           MECH_FAST + (T + "mechanics/test_readings_mechanics.py",) + MECH_MMS,
           MECH_LOWER + ("coupled-*-lower",)),
        _m("fluid-growth-dropped", "law", "reference.kinematics:fluid_growth",
           "(saturation) F^gf = 1 always (the saturated fluid does not grow the mixture)",
           _fluid_growth_dropped, KINEMATICS + FLUID_LAW + MECH_FAST + MECH_MMS,
           MECH_UPPER + COUPLED_UPPER),
        _m("mobility-identity", "law", "reference.fluxes:spatial_fluid_mobility",
           "spatial fluid mobility k = D^f 1 instead of D^f F F^T", _mobility("identity"),
           FLUX_LAW + FLUID, FLUID_SPACE + FLUID_TIME),
        _m("mobility-transposed", "law", "reference.fluxes:spatial_fluid_mobility",
           "spatial fluid mobility D^f F^T F instead of D^f F F^T", _mobility("transposed"),
           FLUX_LAW + FLUID, FLUID_SPACE + FLUID_TIME),
        _m("solute-push-forward-transposed", "law",
           "reference.fluxes:pushed_forward_solute_diffusivity",
           "D-bar^s = (R theta/M_s) F^T D^s F instead of F D^s F^T",
           _solute_push_forward_transposed,
           FLUX_LAW + (T + "transport/test_solute_gaps.py",), ("solute-axi-*-tensor-*",)),
    ]
    W = [
        _m("solute-advection-dropped", "weak-form", "reference.transport.solute:SoluteProblem",
           "advection a . grad rho^s dropped from the Galerkin and the SUPG residual (and "
           "the Jacobian); the streamline test function kept", _solute_advection_dropped,
           SOLUTE, SOLUTE_STEADY + SOLUTE_TIME),
        _m("solute-extra-source-dropped", "weak-form",
           "reference.transport.solute:SoluteProblem.advection_operator",
           "standard form (morestdform) without its extra source rho^s m^f . grad rho^f / "
           "rho^f^2", _solute_reaction_coefficient("extra-dropped"), SOLUTE, SOLUTE_STEADY),
        _m("solute-extra-source-sign", "weak-form",
           "reference.transport.solute:SoluteProblem.advection_operator",
           "standard form's extra source with the wrong sign",
           _solute_reaction_coefficient("extra-sign"), SOLUTE, SOLUTE_STEADY),
        _m("solute-div-v-dropped", "weak-form",
           "reference.transport.solute:SoluteProblem.advection_operator",
           "original form (massbalcurrsol) without rho^s div v",
           _solute_reaction_coefficient("div-v-dropped"), SOLUTE,
           SOLUTE_STEADY + SOLUTE_TIME),
        _m("solute-supg-dropped", "weak-form",
           "reference.transport.solute:SoluteProblem.stabilisation",
           "SUPG term dropped (tau = 0: plain Galerkin)", _solute_supg_dropped, SOLUTE,
           SOLUTE_STEADY + SOLUTE_TIME),
        _m("solute-supg-hessian-dropped", "weak-form",
           "reference.transport.solute:SoluteSpace.__post_init__",
           "second derivatives of the trial functions taken as zero in the SUPG residual "
           "(D : grad grad rho of div[D grad rho]; the axisymmetric (1/r) term kept)",
           _solute_hessian_dropped, SOLUTE, ("solute-*-p2-*", "solute-axi-p1-tensor-*")),
        _m("solute-supg-axi-hoop-dropped", "weak-form",
           "reference.transport.solute:SoluteSpace.laplacian_basis",
           "axisymmetric div grad rho in the SUPG residual without (1/r) d rho/dr",
           _solute_axi_hoop_dropped, SOLUTE,
           ("solute-axi-*-diffusive", "solute-axi-*-advective", "solute-axi-*-neumann",
            "solute-axi-time-*")),
        _m("supg-tau-x2", "weak-form", "reference.transport.supg:tezduyar_tau",
           "Tezduyar-Osawa tau x2", lambda: replace_function(
               "reference.transport.supg:tezduyar_tau", scaled_result(2.0)),
           (T + "transport/test_supg_tau.py",) + SOLUTE, SOLUTE_STEADY + SOLUTE_TIME),
        _m("supg-tau-transient-dt", "weak-form",
           "reference.transport.supg:tezduyar_tau_components",
           "transient limit of tau tau_S2 = dt instead of dt/2", _tau_transient_doubled,
           (T + "transport/test_supg_tau.py",) + SOLUTE, SOLUTE_TIME),
        _m("axisymmetric-measure-r-dropped", "weak-form", "reference.fem.spaces:measure_weight",
           "axisymmetric transport forms integrated with dr dz instead of r dr dz",
           _measure_r_dropped, (T + "verification/test_spaces.py",) + SOLUTE + FLUID,
           ("solute-axi-*", "fluid-axi-*", "fluid-ref-axi-*")),
        _m("fluid-div-v-dropped", "weak-form", "reference.transport.fluid:MassBalance._fields",
           "(massbalcurr) without -rho^f div v", _fluid_div_v_dropped, FLUID,
           FLUID_SPACE + FLUID_TIME),
        _m("fluid-reference-pullback-dropped", "weak-form",
           "reference.transport.fluid:reference_configuration_problem",
           "(massbalance1): the stress law evaluated at rho0^f instead of rho0^f / J",
           _fluid_reference_pullback_dropped, FLUID, ("fluid-ref-*",)),
        _m("fluid-1d-area-ratio-dropped", "weak-form",
           "reference.transport.fluid:current_configuration_problem",
           "1D current configuration without the lateral area ratio J |F^-T e_1|",
           _fluid_lateral_area_dropped, FLUID, ("fluid-1d-*",)),
        _m("fluid-neumann-sign", "weak-form", "reference.transport.fluid:_boundary_data",
           "prescribed fluid flux q_n = m . n with the wrong sign", _fluid_neumann_sign,
           FLUID + (T + "transport/test_fluid_swelling_estimate.py",),
           FLUID_SPACE + FLUID_TIME),
        _m("fluid-sink-pullback-dropped", "weak-form",
           "reference.transport.fluid:first_order_sink",
           "current-configuration sink pi^f = Pi^f(rho^f) instead of Pi^f(J rho^f) / J",
           _fluid_sink_pullback_dropped, FLUID + (T + "verification/test_scene_swelling.py",),
           ("fluid-1d-*", "fluid-axi-*", "fluid-3d-*")),
        _m("mech-hoop-dropped", "weak-form",
           "reference.mechanics.assembly:MechanicsAssembler.hoop_sign",
           "axisymmetric hoop terms dropped: F_theta theta = 1 and no virtual v_r / R",
           _hoop(0.0), MECH_FAST + MECH_MMS, MECH_AXI + ("coupled-axi-*",)),
        _m("mech-hoop-sign", "weak-form",
           "reference.mechanics.assembly:MechanicsAssembler.hoop_sign",
           "axisymmetric hoop terms with the wrong sign (1 - u_r/R, -v_r/R)", _hoop(-1.0),
           MECH_FAST + MECH_MMS, MECH_AXI + ("coupled-axi-*",)),
        _m("mech-hoop-virtual-dropped", "weak-form",
           "reference.mechanics.assembly:MechanicsAssembler.hoop_sign",
           "axisymmetric virtual hoop strain v_r / R dropped (F keeps 1 + u_r/R)",
           _hoop(0.0, virtual_only=True), MECH_FAST + MECH_MMS,
           MECH_AXI + ("coupled-axi-*",)),
        _m("mech-fluid-stress-dropped", "weak-form", "reference.mechanics.tissue:TissueModel._f",
           "upper bound: the fluid stress P^f left out of the momentum balance",
           _mech_fluid_stress_dropped, MECH_FAST + MECH_MMS,
           MECH_UPPER + COUPLED_UPPER + ("mech-locking",)),
        _m("mech-kappa-f-x1.1", "weak-form", "reference.mechanics.tissue:TissueModel.__init__",
           "the fluid bulk modulus the mechanics uses x1.1", _tissue_kappa(1.1),
           MECH_FAST + MECH_MMS, MECH_UPPER + COUPLED_UPPER + ("mech-locking",)),
        _m("mech-kappa-f-x0.9", "weak-form", "reference.mechanics.tissue:TissueModel.__init__",
           "the fluid bulk modulus the mechanics uses x0.9", _tissue_kappa(0.9),
           MECH_FAST + MECH_MMS, MECH_UPPER + COUPLED_UPPER + ("mech-locking",)),
        _m("mech-body-force-sign", "weak-form",
           "reference.mechanics.assembly:MechanicsAssembler.load_vector",
           "body force b0 entering with the wrong sign",
           lambda: replace_method("reference.mechanics.assembly:MechanicsAssembler.load_vector",
                                  scaled_result(-1.0)), MECH_FAST + MECH_MMS, MECH),
        _m("mech-traction-dropped", "weak-form",
           "reference.mechanics.solver:MechanicsSolver._traction_vector",
           "prescribed tractions (dead loads) left out of the external force",
           lambda: replace_method("reference.mechanics.solver:MechanicsSolver._traction_vector",
                                  lambda f: lambda self: np.zeros_like(f(self))),
           MECH_FAST + (T + "mechanics/test_uniaxial_fe.py", T + "mechanics/test_locking.py"),
           ("mech-locking",)),
        _m("coupled-Df-x1.1", "weak-form", "reference.coupling.problem:CoupledProblem.D_f",
           "coupled fluid mobility D^f x1.1 (M^f = D^f J GRAD p)", _coupled_Df(1.1),
           COUPLED, COUPLED_ALL),
        _m("coupled-Df-x0.9", "weak-form", "reference.coupling.problem:CoupledProblem.D_f",
           "coupled fluid mobility D^f x0.9", _coupled_Df(0.9), COUPLED, COUPLED_ALL),
        _m("coupled-driver-sign", "weak-form",
           "reference.mechanics.tissue:TissueModel.fluid_pressure",
           "the stress driving the fluid flux with the wrong sign (pressure for tension)",
           _coupled_driver_sign, COUPLED, COUPLED_ALL),
        _m("coupled-solute-advection-dropped", "weak-form",
           "reference.coupling.problem:CoupledProblem._solute_terms",
           "solute not advected by the fluid flux: M^s without (rho0^s/rho0^f) M^f",
           _coupled_solute_advection_dropped,
           (T + "coupling/test_species.py", T + "coupling/test_coupled_species_mms.py"),
           ("coupled-*-species",)),
        _m("coupled-michaelis-menten-J-dropped", "weak-form",
           "reference.coupling.species:MichaelisMenten.rates",
           "reaction per reference volume Pi = pi instead of J pi (R7)",
           _coupled_mm_J_dropped,
           (T + "coupling/test_species.py", T + "coupling/test_coupled_species_mms.py",
            T + "verification/test_scene_bolus.py"), ("coupled-*-species",)),
    ]
    A = [
        _m("mech-fbar-q2-mean-dilatation", "assembly",
           "reference.mechanics.assembly:MechanicsAssembler._projector",
           "Q2 F-bar: dilatation projected onto constants instead of span{1, X - X_e}",
           _fbar_q2_mean_dilatation, MECH_FAST + MECH_MMS, ("mech-*-q2-*-fbar",)),
        _m("mech-q2-quadrature-reduced", "assembly",
           "reference.mechanics.assembly:DEFAULT_INTORDER",
           "Q2 mechanics quadrature degree 5 -> 3 (Gauss 2 x 2 (x 2) instead of 3 x 3 (x 3))",
           _quadrature_reduced, MECH_FAST + MECH_MMS, ("mech-*-q2-*", "coupled-*-q2-*")),
        _m("fluid-jacobian-d2h-dropped", "assembly",
           "reference.transport.fluid:fluid_stress_law",
           "fluid Jacobian without the h'' grad rho term (residual unchanged)",
           _fluid_d2h_dropped, (T + "transport/test_fluid_newton.py",) + FLUID,
           FLUID_SPACE + FLUID_TIME),
        _m("coupled-jacobian-block-dropped", "assembly",
           "reference.coupling.problem:CoupledProblem.jacobian",
           "coupled Jacobian without the block dR_u/drho0^f", _coupled_jacobian_block_dropped,
           COUPLED, COUPLED_ALL),
    ]
    Tm = [
        _m("bdf2-first-order-weights", "time", "reference.fem.timeint:_FORMULAS",
           "BDF2 weights (1.45, -1.9, 0.45): consistent but first order",
           _step_weights("bdf2", a=(1.45, -1.9, 0.45)), TIME + FLUID[:2] + SOLUTE[:1], BDF2),
        _m("bdf2-a0-x1.1", "time", "reference.fem.timeint:_FORMULAS",
           "BDF2 a[0] = 3/2 x1.1 (inconsistent: sum(a) != 0)",
           _step_weights("bdf2", a=(1.65, -2.0, 0.5)), TIME + FLUID[:2] + SOLUTE[:1], BDF2),
        _m("bdf2-start-cn", "time", "reference.fem.timeint:BDF2_START",
           "BDF2 started by Crank-Nicolson instead of backward Euler",
           lambda: set_value("reference.fem.timeint:BDF2_START", "cn"),
           TIME + FLUID[:2] + SOLUTE[:1], BDF2),
        _m("cn-theta-1", "time", "reference.fem.timeint:_FORMULAS",
           "Crank-Nicolson with theta = 1 (backward Euler)", _step_weights("cn", theta=1.0),
           TIME + FLUID[:2], ("*-time-cn",)),
        _m("be-explicit", "time", "reference.fem.timeint:_FORMULAS",
           "backward Euler with theta = 0 (the rate at t_n: forward Euler)",
           _step_weights("be", theta=0.0), TIME + FLUID[:2] + SOLUTE[:1],
           ("*-time-be", "coupled-*-be")),
        _m("mass-increment-history-dropped", "time", "reference.fem.timeint:increment",
           "BDF2 mass bookkeeping without the previous increment a[2] c_n",
           _increment_history_dropped, TIME + (T + "transport/test_solute_gaps.py",), ()),
    ]
    S = [
        _m("newton-tolerance-loose", "solver", "reference.fem.newton:newton",
           "Newton stops at 1e-6 of the first residual (atol x1e6)", _newton("loose"),
           (T + "verification/test_newton.py",) + MECH_FAST + FLUID[:1] + SOLUTE[:1],
           MECH + FLUID_SPACE + SOLUTE_STEADY),
        _m("newton-frozen-jacobian", "solver", "reference.fem.newton:newton",
           "modified Newton: the Jacobian of the first iterate throughout",
           _newton("frozen-jacobian"),
           (T + "verification/test_newton.py",) + MECH_FAST + FLUID[:1], MECH + FLUID_SPACE),
        _m("newton-no-line-search", "solver", "reference.fem.newton:newton",
           "Newton without its line search (every full step taken)", _newton("no-line-search"),
           (T + "verification/test_newton.py",) + MECH_FAST + FLUID[:2],
           MECH_UPPER + ("mech-locking",)),
        _m("linsolve-elimination-rhs", "solver", "reference.fem.linsolve:_eliminate",
           "known (Dirichlet) rows eliminated without moving their columns to the right side",
           _elimination_rhs_not_updated,
           (T + "fem/test_linsolve.py",) + MECH_FAST, MECH + COUPLED_ALL),
        _m("monolithic-block-dropped", "solver", "reference.coupling.solvers:monolithic",
           "monolithic Newton without the block dR_rho/du (quasi-Newton)",
           _monolithic_block_dropped, (T + "coupling/test_solvers.py",) + COUPLED[3:],
           COUPLED_ALL),
        _m("staggered-inner-x10", "solver", "reference.coupling.solvers:staggered",
           "staggered sub-solves converged to the step's tolerance instead of a decade below",
           _staggered_inner(10.0), (T + "coupling/test_solvers.py",
                                    T + "verification/test_resnorms.py",
                                    T + "verification/test_mutant_kills.py"), ()),
        _m("coupled-floor-x100", "solver", "reference.coupling.solvers:FLOOR_FACTOR",
           "round-off floor of the coupled stopping test x100 (the former floor)",
           _floor_factor(100.0), (T + "coupling/test_solvers.py",) + COUPLED[3:],
           COUPLED_ALL),
    ]
    return L + W + A + Tm + S


EQUIVALENT: tuple[Equivalent, ...] = (
    Equivalent("mech-quadrature-degree-lowered", "assembly",
               "mechanics quadrature degree 3 -> 2 or 1 (Q1), 5 -> 4 (Q2)",
               "scikit-fem's tensor-product Gauss rule of degree p on quadrilaterals and "
               "hexahedra takes ceil((max(p, 2) + 1) / 2) points per direction "
               "(skfem.quadrature.get_quadrature_line): 2 for p = 1, 2, 3 and 3 for p = 4, "
               "5, so the points and weights, hence every residual and Jacobian, are "
               "bit-identical (checked: get_quadrature(RefHex, 1) == get_quadrature(RefHex, 3))."),
    Equivalent("mech-assembly-coo", "assembly",
               "mechanics tangent assembled by COO -> CSR instead of the fixed pattern "
               "(MechanicsAssembler.sparse_assembly = 'coo'), or the dense-B kernel",
               "the same element matrices summed into the same entries in another order: "
               "equal to round-off (held at 1e-12 by tests/mechanics/test_assembly_paths.py), "
               "below every tolerance of the suite and the studies."),
    Equivalent("mech-chunk-size-64", "assembly",
               "mechanics kernel run in chunks of 64 elements instead of 512 "
               "(MechanicsAssembler.chunk)",
               "every element's residual and matrix is computed from that element's data "
               "alone (the F-bar projector is per element), and the matrix is assembled "
               "from the element matrices in element order whatever the chunking; only the "
               "order in which the chunks' residual contributions are added changes: "
               "round-off."),
)

ALIASES: dict[str, str] = {
    "michaelis-menten-rho-cell-x1.1": "michaelis-menten-kmax-x1.1 (pi^s and its derivative "
    "depend on k_max and rho_cell only through the product k_max rho_cell)",
    "michaelis-menten-rho-cell-x0.9": "michaelis-menten-kmax-x0.9 (the same product)",
    "collagen-A-x1.1": "collagen-N-x0.9 to 1 %: with the stress-free log coefficient A enters "
    "(wlcmeq) only through N k theta / (4 A) (chain energy and kappa = W_chain'(r0)/(4 r0)); "
    "the printed coefficient, an option, is the only other place",
    "collagen-A-x0.9": "collagen-N-x1.1 to 1 % (the same ratio N k theta / A)",
}
"""Mutants not catalogued separately: each is another mutant of the catalogue."""


def by_name() -> dict[str, Mutant]:
    """The catalogue keyed by name (names are unique)."""
    out: dict[str, Mutant] = {}
    for m in catalogue():
        if m.name in out:
            raise ValueError(f"mutant {m.name!r} catalogued twice")
        out[m.name] = m
    return out


def apply(name: str) -> Mutant:
    """Apply the mutant ``name`` to the running process; returns it."""
    from verification.mutants.patching import MutantError

    table = by_name()
    if name not in table:
        raise MutantError(f"unknown mutant {name!r}; `growthref mutants --list` lists them")
    m = table[name]
    m.patch()
    return m
