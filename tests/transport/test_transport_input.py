"""The transport problems check their input where it enters and name the culprit:
Dirichlet dofs, Dirichlet values, initial states, constants of the laws and sources, array
shapes; and the two negative-concentration checks are one shared check."""

from __future__ import annotations

import numpy as np
import pytest

from reference import validation
from reference.fem.spaces import interval_mesh, scalar_basis
from reference.transport import collagen as tc
from reference.transport import fluid as tf
from reference.transport import solute as so

N_EL = 8          # elements of the 1D meshes: dofs 0 .. 8


def _identity_F(x):
    return np.broadcast_to(np.eye(3), x.shape[1:] + (3, 3)).copy()


def _fluid(dofs=None, value=None, **kw):
    basis = scalar_basis(interval_mesh(N_EL), 1)
    law = tf.fluid_stress_law(rho0_f_ini=500.0, kappa_f=1e4)
    if value is None and dofs is not None:
        value = lambda x, t: np.full(x.shape[1], 510.0)   # noqa: E731
    return tf.current_configuration_problem(basis, "1d", F=_identity_F, D_f=1e-6, law=law,
                                            dirichlet_dofs=dofs, dirichlet_value=value, **kw)


def _solute(dofs=None, values=None, **kw):
    space = so.SoluteSpace(scalar_basis(interval_mesh(N_EL), 1), "1d")
    fl = so.uniform_flow(space.dx.shape, 1, velocity=[1e-3])
    if values is None and dofs is not None:
        values = lambda t: 1.0                              # noqa: E731
    return so.SoluteProblem(space, D=1e-3, fluid=lambda t: fl, dirichlet_dofs=dofs,
                            dirichlet_values=values, **kw)


# --------------------------------------------------------------------------- Dirichlet dofs
# before: [10**6] a raw IndexError, [-1] the last dof (a NewtonError or a wrong solution),
# [0.5] silently dof 0
BAD_DOFS = [([10**6], r"'dirichlet_dofs'\[0\] = 1000000 is out of range: the dofs are 0 .. 8"),
            ([0, -1], r"'dirichlet_dofs'\[1\] = -1 is out of range"),
            ([0.5], r"'dirichlet_dofs'\[0\] = 0.5 is not an integer dof index"),
            (np.ones(N_EL + 1, dtype=bool), r"'dirichlet_dofs' must be dof indices, got a "
                                            r"boolean mask")]


@pytest.mark.parametrize("build", [_fluid, _solute], ids=["fluid", "solute"])
@pytest.mark.parametrize("dofs, message", BAD_DOFS, ids=["huge", "negative", "half", "mask"])
def test_bad_dirichlet_dofs_are_named(build, dofs, message):
    with pytest.raises(ValueError, match=message):
        build(dofs)


@pytest.mark.parametrize("build", [_fluid, _solute], ids=["fluid", "solute"])
def test_valid_dirichlet_dofs_are_kept(build):
    """Control: integer and whole-number dofs pass unchanged, in order."""
    p = build(np.array([8, 0]))
    assert p.dirichlet_dofs.tolist() == [8, 0]
    assert build([0.0, 8.0]).dirichlet_dofs.tolist() == [0, 8]
    assert build(None).dirichlet_dofs.size == 0


def test_dirichlet_dofs_without_values_and_values_of_the_wrong_length():
    basis = scalar_basis(interval_mesh(N_EL), 1)
    law = tf.fluid_stress_law(rho0_f_ini=500.0, kappa_f=1e4)
    with pytest.raises(ValueError, match="dirichlet_value must be given"):
        tf.current_configuration_problem(basis, "1d", F=_identity_F, D_f=1e-6, law=law,
                                         dirichlet_dofs=[0])
    with pytest.raises(ValueError, match="dirichlet_values must be given"):
        so.SoluteProblem(_solute().space, D=1.0, fluid=lambda t: None, dirichlet_dofs=[0])
    p = _fluid([0, 8], value=lambda x, t: np.full(3, 510.0))
    with pytest.raises(ValueError, match=r"dirichlet_value\(x, t\) must return a scalar or "
                                         r"shape \(2,\).*got shape \(3,\)"):
        tf.march(p, np.full(N_EL + 1, 500.0), [0.0, 1.0])
    q = _solute([0, 8], values=lambda t: np.ones(3))
    with pytest.raises(ValueError, match=r"dirichlet_values\(t\) must return a scalar or "
                                         r"shape \(2,\).*got shape \(3,\)"):
        q.march(np.zeros(N_EL + 1), t0=0.0, dt=0.1, n_steps=1)


# --------------------------------------------------------------------------- initial states
def test_initial_state_of_the_wrong_length_names_the_expected_length():
    p = _fluid()
    with pytest.raises(ValueError, match=r"'u0' must have shape \(9,\).*got shape \(5,\)"):
        tf.march(p, np.full(5, 500.0), [0.0, 1.0])
    with pytest.raises(ValueError, match=r"'u_guess' must have shape \(9,\)"):
        tf.steady_state(_fluid([0]), np.full(3, 500.0))
    with pytest.raises(ValueError, match=r"'u_old' must have shape \(9,\)"):
        p.step(np.full(4, 500.0), dt=1.0, t_new=1.0)
    q = _solute()
    with pytest.raises(ValueError, match=r"'u0' must have shape \(9,\).*got shape \(5,\)"):
        q.march(np.zeros(5), t0=0.0, dt=0.1, n_steps=1)
    with pytest.raises(ValueError, match=r"'u_guess' must have shape \(9,\)"):
        q.solve_steady(np.zeros(10))
    with pytest.raises(ValueError, match=r"'n_steps' must be an integer >= 1, got 1.5"):
        q.march(np.zeros(9), t0=0.0, dt=0.1, n_steps=1.5)
    # control: the right length marches
    assert len(tf.march(p, np.full(9, 500.0), [0.0, 1.0]).states) == 2
    assert q.march(np.zeros(9), t0=0.0, dt=0.1, n_steps=1).u.shape == (9,)


# --------------------------------------------------------------------------- constants
CONSTANTS = [
    (lambda: tf.fluid_stress_law(rho0_f_ini=500.0, kappa_f=0.0), "'kappa_f'"),
    (lambda: tf.fluid_stress_law(rho0_f_ini=-1.0, kappa_f=1e9), "'rho0_f_ini'"),
    (lambda: tf.first_order_sink(J=None, rho0_f_ini=400.0, k_f=-0.07,
                                 configuration="reference"), "'k_f'"),
    (lambda: tf.first_order_sink(J=None, rho0_f_ini=400.0, k_f=0.07), "J must be a callable"),
    (lambda: so.michaelis_menten_source(rho_cell=0.2, k_max=-5.0, rho_s_m=0.2), "'k_max'"),
    (lambda: so.michaelis_menten_source(rho_cell=0.2, k_max=5.0, rho_s_m=0.0), "'rho_s_m'"),
    (lambda: so.first_order_source(k=np.nan), "'k'"),
    (lambda: _solute(newton_rtol=-1.0), "'newton_rtol' must be >= 0"),
    (lambda: _solute(newton_rtol=0.0), "'newton_rtol' must be > 0 without newton_atol"),
]


@pytest.mark.parametrize("build, name", CONSTANTS, ids=[n for _, n in CONSTANTS])
def test_constants_are_checked_at_construction(build, name):
    """Before, each of these built a law or a source that failed at its first evaluation."""
    with pytest.raises(ValueError, match=name):
        build()


def test_valid_constants_build_and_numpy_scalars_are_accepted():
    law = tf.fluid_stress_law(rho0_f_ini=np.float32(500.0), kappa_f=np.float32(1e9))
    assert float(law.h(np.array([500.0]))[0]) == 0.0
    src = tf.first_order_sink(J=None, rho0_f_ini=400.0, k_f=np.float64(0.07),
                              configuration="reference")
    value, d = src(np.array([410.0]), None, 0.0)
    assert np.isclose(value[0], -0.7) and np.isclose(d[0], -0.07)
    assert so.first_order_source(k=-2.0)(np.ones(2))[0].tolist() == [2.0, 2.0]  # production


# --------------------------------------------------------------------------- shapes
def test_shape_mismatches_name_both_arguments_and_their_shapes():
    with pytest.raises(ValueError, match=r"'Pi_c_new' has shape \(3,\), which does not "
                                         r"broadcast against 'rho0_c' of shape \(4,\)"):
        tc.collagen_step(np.ones(4), Pi_c_new=np.ones(3), dt=0.1)
    with pytest.raises(ValueError, match=r"'Pi_c_old' has shape \(2,\).*'rho0_c'"):
        tc.collagen_step(np.ones(4), Pi_c_new=np.ones(4), Pi_c_old=np.ones(2), dt=0.1,
                         scheme="cn")
    with pytest.raises(ValueError, match=r"'Pi_c_new' has shape \(3,\)"):
        tc.integrate_collagen(np.ones(4), lambda t: np.ones(3), [0.0, 1.0])
    with pytest.raises(ValueError, match=r"'div_m_f' has shape \(4, 2\), which does not "
                                         r"broadcast against 'rho_f' of shape \(4, 3\)"):
        so.FluidField(m_f=np.zeros((1, 4, 3)), rho_f=np.ones((4, 3)),
                      grad_rho_f=np.zeros((1, 4, 3)), div_m_f=np.zeros((4, 2)),
                      div_v=np.zeros((4, 3)))
    with pytest.raises(ValueError, match=r"'velocity' must have 1 components"):
        so.uniform_flow((4, 2), 1, velocity=[1.0, 2.0])
    q = _solute()
    with pytest.raises(ValueError, match=r"'D' has shape \(5,\), which does not broadcast to "
                                         r"the space's \(e, q\)"):
        so.SoluteProblem(q.space, D=np.ones(5), fluid=q.fluid)
    wrong = so.uniform_flow((3, 3), 1, velocity=[1e-3])          # not the space's (8, q)
    p = so.SoluteProblem(q.space, D=1e-3, fluid=lambda t: wrong)
    with pytest.raises(ValueError, match=r"'fluid\(0.1\).m_f' has shape \(1, 3, 3\)"):
        p.march(np.zeros(9), t0=0.0, dt=0.1, n_steps=1)
    # control: broadcastable shapes pass (a scalar history, one rate per point)
    assert tc.collagen_step(500.0, Pi_c_new=np.ones(3), dt=0.1).shape == (3,)


def test_neumann_facets_are_checked():
    with pytest.raises(ValueError, match=r"'neumann\[0\] facets'\[0\] = 99 is out of range: "
                                         r"the facets are"):
        _fluid(neumann=[([99], lambda x, n, t: np.zeros(x.shape[1:]))])
    with pytest.raises(ValueError, match=r"neumann\[0\]: facet 3 is not a boundary facet"):
        _fluid(neumann=[([3], lambda x, n, t: np.zeros(x.shape[1:]))])
    with pytest.raises(ValueError, match=r"'neumann facets'\[0\] = 0.5 is not an integer "
                                         r"facet index"):
        _solute(neumann=[([0.5], lambda x, n, t: np.zeros(x.shape[1:]))])
    with pytest.raises(ValueError, match=r"'neumann facets'\[0\] = 99 is out of range"):
        _solute(neumann=[([99], lambda x, n, t: np.zeros(x.shape[1:]))])
    assert _fluid(neumann=[([0], lambda x, n, t: np.zeros(x.shape[1:]))]).neumann   # control


# --------------------------------------------------------------------------- sign checks
def test_both_concentration_checks_are_the_shared_one(monkeypatch):
    """fluid.check_concentration and SoluteProblem.check call
    reference.validation.nonnegative_concentration, with their round-off tolerances."""
    calls = []
    real = validation.nonnegative_concentration

    def spy(name, u, **kw):
        calls.append((name, kw["rtol"], kw.get("atol", 0.0)))
        return real(name, u, **kw)

    monkeypatch.setattr(validation, "nonnegative_concentration", spy)
    p = _fluid()
    tf.check_concentration(np.full(9, 500.0), p.basis, step=1, t=0.0)
    _solute().check(np.ones(9), 1, 0.0)
    assert calls == [("rho^f", 0.0, 0.0), ("solute concentration", 1e-12, 1e-12)]


def test_shared_check_tolerance_and_messages():
    p, q = _fluid(), _solute()
    u = np.full(9, 500.0)
    u[4] = -1e-12                                    # relative -2e-15: round-off
    with pytest.raises(validation.ConcentrationError,
                       match=r"negative rho\^f -1.000e-12 kg/m\^3 at step 2 \(t = 0.5 s\), "
                             r"dof 4, x = \(0.5,\)"):
        tf.check_concentration(u, p.basis, step=2, t=0.5)
    tf.check_concentration(u, p.basis, step=2, t=0.5, rtol=1e-14)     # tolerated
    v = np.ones(9)
    v[2] = -5e-13                                    # above the 1e-12 kg/m^3 floor
    q.check(v, 3, 1.0)
    v[2] = -2e-12
    with pytest.raises(validation.ConcentrationError,
                       match=r"negative solute concentration -2.000e-12 kg/m\^3 at step 3 "
                             r"\(t = 1 s\), dof 2 at x = \[0.25\]"):
        q.check(v, 3, 1.0)
    v[2] = np.nan
    with pytest.raises(ValueError, match=r"not finite at step 3 \(t = 1 s\), dof 2 .*nan"):
        q.check(v, 3, 1.0)
    assert tf.ConcentrationError is validation.ConcentrationError
