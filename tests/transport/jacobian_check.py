"""Central-difference checks of Jacobians, shared by the transport tests.

``fluid_step_fd_error(step, u)``: a fluid step's Jacobian against the central difference of
its residual along a random direction (zero on the Dirichlet dofs), relative.

``assert_jacobian_matches(prob, seed=...)`` draws a state u and a history in
1 + 0.3 [0, 1), a direction du ~ N(0, 1), and asserts that the assembled Jacobian
applied to du equals the central difference of the residual along du,
(R(u + eps du) - R(u - eps du)) / (2 eps), at t = 0, alpha0 = 1.5, dt = 0.1.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np


def assert_jacobian_matches(prob, *, seed: int, eps: float = 1e-6,
                            jacobian: Callable | None = None) -> None:
    """Assert J du == central difference of the residual along du (``prob``: a
    :class:`reference.transport.solute.SoluteProblem`; ``jacobian(u, t, alpha0, hist, dt)``
    replaces ``prob.jacobian_matrix``, for a negative control)."""
    jac = prob.jacobian_matrix if jacobian is None else jacobian
    n = prob.space.ndofs
    t, alpha0, dt = 0.0, 1.5, 0.1
    rng = np.random.default_rng(seed)
    u = 1 + 0.3 * rng.random(n)
    hist = 1 + 0.3 * rng.random(n)
    J = jac(u, t, alpha0, hist, dt).toarray()
    du = rng.standard_normal(n)
    fd = (prob.residual_vector(u + eps * du, t, alpha0, hist, dt)
          - prob.residual_vector(u - eps * du, t, alpha0, hist, dt)) / (2 * eps)
    # central differences: O(eps^2) truncation + round-off ~1e-10 relative
    np.testing.assert_allclose(J @ du, fd, rtol=1e-6, atol=1e-8 * np.abs(fd).max())


def jacobian_without_rate_term(prob) -> Callable:
    """Negative control: the Jacobian with its rate term (alpha0 / dt) M dropped."""
    return lambda u, t, alpha0, hist, dt: prob.jacobian_matrix(u, t, 0.0, hist, dt)


def fluid_step_fd_error(step, u: np.ndarray, seed: int = 0, eps: float = 1e-6) -> float:
    """||J v - (R(u + eps v) - R(u - eps v)) / (2 eps)|| / ||J v|| for a fluid step
    (``residual(u)``, ``jacobian(u)``, ``problem.dirichlet_dofs``), v ~ N(0, 1) 1e-2 max|u|."""
    rng = np.random.default_rng(seed)
    v = rng.standard_normal(u.size) * 1e-2 * np.abs(u).max()
    v[step.problem.dirichlet_dofs] = 0.0
    fd = (step.residual(u + eps * v) - step.residual(u - eps * v)) / (2 * eps)
    Jv = step.jacobian(u) @ v
    return float(np.linalg.norm(fd - Jv) / np.linalg.norm(Jv))
