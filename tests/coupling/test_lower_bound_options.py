"""The lower bound's additive options, each block of their Jacobians against central
differences of the coupled residual (``fd_check``), each with a negative control.

- ``TissueModel(lower_flux="fluid")`` (reading LB-c): (equalpr) in the momentum balance, the
  fluid's own h(J^*) of (Pf) as the flux driver; it takes the p bath of the upper bound.
- ``TissueModel(lower_growth="product")`` (R16 "product"): F^g = F^gc F^gf in the collagen's
  kinematics, so the momentum balance and (LB-a) the driving stress depend on rho0^f.
- ``Constraint("rho0_f", ..., current=True)``: a current bath rho0^f_a = J_a rho_bath.

The problems carry the collagen block and the swelling example's first-order reaction
(section ``swelling``), so every block of the scene's Jacobian is checked. Defaults leave the
existing lower bound unchanged (checked on the residual and the Jacobian, bit for bit).
"""

import numpy as np
import pytest

from reference.coupling.problem import Constraint, CoupledProblem
from reference.coupling.species import FirstOrderFluid
from reference.fem.field import StepContext
from reference.fem.spaces import rectangle_mesh
from reference.mechanics import TissueModel, WLCCollagen
from reference.mechanics.tissue import QuadratureFields

from . import fd_check

SCALE = {"u": 1e-3, "rho0_f": 5.0, "p": 100.0, "rho0_c": 5.0}
TOL = 1e-5                      # relative, central differences (as test_jacobian)
L = 1e-3


def top(X):
    return np.isclose(X[1], L)


def build(*, flux="mean-stress", growth="collagen", bath="reference", order=1, n=3,
          formulation="fbar", cavitation=True):
    model = TissueModel(WLCCollagen(), fluid="lower", kappa_f=2e4, cavitation=cavitation,
                        lower_flux=flux, lower_growth=growth)
    cons = [Constraint("u", lambda X: np.isclose(X[1], 0.0), 0.0, 1)]
    if bath == "p":                       # LB-c: p = h(rho0_sat / rho_bath), as the upper bound
        cons.append(Constraint("p", top, -300.0))
    else:
        cons.append(Constraint("rho0_f", top, 410.0, current=(bath == "current")))
    mesh = rectangle_mesh(n, n, lx=L, ly=L, x0=2e-4)
    return CoupledProblem(mesh=mesh, geometry="axisymmetric", order=order, model=model,
                          D_f=1e-10, fields={"rho0_c": 500.0, "rho0_c_ini": 500.0,
                                             "rho0_f_sat": 400.0},
                          constraints=cons, formulation=formulation, collagen=True,
                          reactions=(FirstOrderFluid(k_f=0.07, rho0_f_ini=400.0),))


def random_state(pb, seed=1):
    rng = np.random.default_rng(seed)
    X = pb.asm.basis.doflocs
    u = np.zeros((pb.dim, X.shape[1]))
    u[0] = -0.03 * X[0] * (1 + 0.3 * np.sin(3e3 * X[1]))
    u[1] = 0.02 * X[1] + 1e-6 * rng.standard_normal(X.shape[1])
    rho = 405 * (1 + 0.03 * np.cos(6e3 * X[1]) + 0.002 * rng.standard_normal(X.shape[1]))
    p = 300 * np.sin(2e3 * X[0]) + 50 * rng.standard_normal(X.shape[1])
    c = 520 * (1 + 0.05 * np.sin(4e3 * X[0]) + 0.002 * rng.standard_normal(X.shape[1]))
    return pb.layout.join({"u": u.T.ravel(), "rho0_f": rho, "p": p, "rho0_c": c})


def errors(pb, x, drop=()):
    ctx = StepContext(t=0.5, dt=0.1, scheme="be", step=1, history=(x * 0.999,))
    return fd_check.block_errors(pb, x, ctx, SCALE, drop)


CASES = {  # name: (build kwargs, the block the option adds or changes: the control drops it)
    "LB-c, p bath": (dict(flux="fluid", bath="p"), ("p", "rho0_f")),
    "LB-c, reference bath": (dict(flux="fluid"), ("p", "u")),
    "LB-a, product": (dict(growth="product"), ("u", "rho0_f")),
    "LB-a, product, p row": (dict(growth="product"), ("p", "rho0_f")),
    "LB-c, product, p bath": (dict(flux="fluid", growth="product", bath="p"), ("u", "rho0_f")),
    "LB-a, current bath": (dict(bath="current"), ("rho0_f", "u")),
    "LB-c, product, current bath, Q2": (dict(flux="fluid", growth="product", bath="current",
                                             order=2, n=2), ("rho0_f", "u")),
    "LB-a, product, current bath, plain": (dict(growth="product", bath="current",
                                                formulation="plain"), ("u", "rho0_c")),
}


@pytest.mark.parametrize("name", CASES)
def test_every_block_matches_central_differences(name):
    kw, _ = CASES[name]
    pb = build(**kw)
    errs = errors(pb, random_state(pb))
    assert max(errs.values()) < TOL, {k: f"{v:.2e}" for k, v in errs.items()}


@pytest.mark.parametrize("name", CASES)
def test_negative_control_the_options_block_dropped_is_detected(name):
    kw, pair = CASES[name]
    pb = build(**kw)
    errs = errors(pb, random_state(pb), drop=(pair,))
    assert errs[pair] > 1e3 * TOL, errs[pair]


def test_negative_control_current_bath_without_its_dilatation_term(monkeypatch):
    """The (rho0_f, u) block of a current bath's rows is -k rho_bath dJ_a/du and nothing
    else: leaving that term out (the rows then look like a reference bath's) is detected."""
    pb = build(bath="current")
    x = random_state(pb)
    assert max(errors(pb, x).values()) < TOL
    monkeypatch.setattr(pb, "_current_bath_entries",
                        lambda x, ctx: 0.0 * CoupledProblem._current_bath_entries(pb, x, ctx))
    assert errors(pb, x)["rho0_f", "u"] > 1e3 * TOL


def test_defaults_are_the_existing_lower_bound_bit_for_bit():
    """Explicit defaults and a reference bath given with current=False reproduce the
    existing lower bound exactly (residual and Jacobian)."""
    ctx = StepContext(t=0.5, dt=0.1, scheme="be", step=1, history=())
    mesh = rectangle_mesh(3, 3, lx=L, ly=L, x0=2e-4)

    def problem(**opts):
        model = TissueModel(WLCCollagen(), fluid="lower", kappa_f=2e4, **opts)
        cons = [Constraint("u", lambda X: np.isclose(X[1], 0.0), 0.0, 1),
                Constraint("rho0_f", top, 410.0, **({"current": False} if opts else {}))]
        return CoupledProblem(mesh=mesh, geometry="axisymmetric", order=1, model=model,
                              D_f=1e-10, fields={"rho0_c": 500.0, "rho0_c_ini": 500.0,
                                                 "rho0_f_sat": 400.0}, constraints=cons,
                              collagen=True,
                              reactions=(FirstOrderFluid(k_f=0.07, rho0_f_ini=400.0),))
    a, b = problem(), problem(lower_flux="mean-stress", lower_growth="collagen")
    x = random_state(a)
    Ra, Rb = a.residual(x, ctx), b.residual(x, ctx)
    assert all(np.array_equal(Ra[k], Rb[k]) for k in Ra)
    Ka, Kb = a.jacobian(x, ctx), b.jacobian(x, ctx)
    assert np.array_equal(Ka.data, Kb.data) and np.array_equal(Ka.indices, Kb.indices)


def test_current_bath_holds_J_times_the_bath_under_a_uniform_dilatation():
    """u = e X (F = (1 + e) 1, J = (1 + e)^3 everywhere): the current bath's rows are
    k (rho0^f - J rho_bath) with J_a = J at every node; control: the reference bath's rows
    hold rho_bath."""
    e = 0.02
    ctx = StepContext(t=0.5, dt=0.1, scheme="be", step=1, history=())
    for current, target in ((True, (1 + e) ** 3 * 410.0), (False, 410.0)):
        pb = build(bath="current" if current else "reference")
        X = pb.asm.basis.doflocs
        x = pb.initial_state(rho0_f=400.0, u=(e * X).T.ravel())
        assert np.allclose(pb.nodal_dilatation(x), (1 + e) ** 3, rtol=1e-12)
        d = pb.constrained["rho0_f"]
        assert d.size and np.array_equal(pb.current_bath, d if current else d[:0])
        k = pb.dirichlet_scale("rho0_f", ctx)
        R = pb.residual(x, ctx)["rho0_f"][d]
        assert np.allclose(R, k * (400.0 - target), rtol=1e-12)


def test_p_bath_refused_for_lb_a_and_taken_by_lb_c():
    with pytest.raises(ValueError, match="lower bound"):
        build(bath="p")
    pb = build(flux="fluid", bath="p")
    assert pb.bath.size > 0


def test_option_checks():
    with pytest.raises(ValueError, match="lower_flux"):
        TissueModel(fluid="lower", lower_flux="LB-b")
    with pytest.raises(ValueError, match="lower_growth"):
        TissueModel(fluid="lower", lower_growth="mixture")
    with pytest.raises(ValueError, match="options of fluid='lower'"):
        TissueModel(fluid="upper", lower_growth="product")
    with pytest.raises(ValueError, match="current=True"):
        CoupledProblem(mesh=rectangle_mesh(2, 2), geometry="axisymmetric", order=1,
                       model=TissueModel(fluid="lower"), D_f=1e-10,
                       fields={"rho0_c": 500.0, "rho0_f_sat": 400.0},
                       constraints=[Constraint("p", top, 0.0, current=True)])


# ---------------------------------------------------------------- the pointwise laws
def _fields(rho_c, rho_f):
    return QuadratureFields(rho0_c=np.asarray(rho_c), rho0_c_ini=500.0, rho0_f=np.asarray(rho_f),
                            rho0_f_sat=400.0, axes=np.eye(3))


def test_lb_c_is_the_lower_bound_stress_with_the_upper_bound_driver():
    rng = np.random.default_rng(3)
    F = np.eye(3) + 0.03 * rng.standard_normal((5, 3, 3))
    f = _fields(np.full(5, 520.0), 400.0 + 10 * rng.random(5))
    lbc = TissueModel(fluid="lower", lower_flux="fluid")
    lba, ub = TissueModel(fluid="lower"), TissueModel(fluid="upper")
    assert np.array_equal(lbc.first_piola(F, f), lba.first_piola(F, f))
    for a, b in zip(lbc.fluid_pressure(F, f), ub.fluid_pressure(F, f)):
        assert np.array_equal(a, b)
    assert not np.allclose(lba.fluid_pressure(F, f)[0], ub.fluid_pressure(F, f)[0])


def test_product_growth_is_stress_free_at_the_swollen_state():
    """With F^g = F^gc F^gf the collagen is stress-free at F = (J^gc J^gf)^(1/3) 1 (the R1
    stress-free coefficient); control: with F^g = F^gc it is not (it is in tension)."""
    Jgc, Jgf = 530.0 / 500.0, 410.0 / 400.0
    F = np.cbrt(Jgc * Jgf) * np.eye(3)
    f = _fields(530.0, 410.0)
    prod = TissueModel(fluid="lower", lower_growth="product").first_piola(F, f)
    coll = TissueModel(fluid="lower").first_piola(F, f)
    assert np.max(np.abs(prod)) < 1e-9
    assert np.trace(coll) > 10.0                                     # Pa: visibly not free


@pytest.mark.parametrize("flux", ["mean-stress", "fluid"])
def test_product_content_derivatives_match_finite_differences(flux):
    rng = np.random.default_rng(5)
    F = np.eye(3) + 0.03 * rng.standard_normal((4, 3, 3))
    rc, rf = 500 + 40 * rng.random(4), 400 + 10 * rng.random(4)
    m = TissueModel(fluid="lower", lower_growth="product", lower_flux=flux)
    h = 1e-4
    for name, Q, dp in (("f", m.fluid_content_derivative(F, _fields(rc, rf)),
                         m.fluid_pressure(F, _fields(rc, rf))[2]),
                        ("c",) + m.collagen_content_derivative(F, _fields(rc, rf))):
        dc = (h, 0.0) if name == "c" else (0.0, h)
        fp, fm = _fields(rc + dc[0], rf + dc[1]), _fields(rc - dc[0], rf - dc[1])
        fdP = (m.first_piola(F, fp) - m.first_piola(F, fm)) / (2 * h)
        fdp = (m.fluid_pressure(F, fp)[0] - m.fluid_pressure(F, fm)[0]) / (2 * h)
        assert np.allclose(Q, fdP, rtol=1e-6, atol=1e-8 * np.max(np.abs(fdP))), name
        assert np.allclose(dp, fdp, rtol=1e-6, atol=1e-9 * (np.max(np.abs(fdp)) + 1.0)), name
