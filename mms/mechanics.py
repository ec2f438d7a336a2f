"""Manufactured solutions for the summed momentum balance DIV[P] + b0 = 0.

Given a displacement u(X) (sympy expressions), the concentration fields and the unit-cell
axes as sympy expressions of X, and a sympy stress law P(F; fields, axes) built from the
``mms`` twins (``mms.collagen``, ``mms.fluid``, :func:`lower_bound_first_piola` below), the
body force that makes u exact is b0 = -DIV P(F(u)), with

- 3D: (DIV P)_i = dP_iJ/dX_J;
- axisymmetric (components (r, z, theta), no twist):
      (DIV P)_r = dP_rR/dR + dP_rZ/dZ + (P_rR - P_thTh)/R,
      (DIV P)_z = dP_zR/dR + dP_zZ/dZ + P_zR/R.

The stress is always the symbolic law itself (never typed by hand), compiled with
``lambdify(cse=True)``. Its X-derivative is taken either by the exact symbolic chain rule
dP/dX_J = dP/dF : dF/dX_J + dP/dq . dq/dX_J + dP/dN : dN/dX_J (``method="symbolic"``,
every partial from ``sympy.diff``) or by complex-step differentiation of the compiled law
(``method="complex-step"``, exact to rounding, much faster to build for the WLC law).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import sympy as sp

FIELD_SYMBOLS = ("rho0_c", "rho0_c_ini", "rho0_f", "rho0_f_sat")


def deformation_gradient(u, X, geometry: str, hoop_sign: int = 1) -> sp.Matrix:
    """F of u(X): 3D 1 + GRAD u; axisymmetric with the hoop stretch 1 + u_r/R (basis r, z, theta)."""
    if geometry == "3d":
        return sp.eye(3) + sp.Matrix(3, 3, lambda i, j: sp.diff(u[i], X[j]))
    R, Z = X
    F = sp.zeros(3, 3)
    for i in range(2):
        for j in range(2):
            F[i, j] = sp.KroneckerDelta(i, j) + sp.diff(u[i], X[j])
    F[2, 2] = 1 + hoop_sign * u[0] / R
    return F


def lower_bound_first_piola(P_c: sp.Matrix, F: sp.Matrix) -> sp.Matrix:
    """Sympy twin of ``reference.mechanics.tissue.lower_bound_first_piola``:
    P = P^c + (P^c : F / 3) F^-T, ``(equalpr)`` with sigma^f = tr(sigma^c)/3 1 (R14)."""
    s = sum(P_c[i, j] * F[i, j] for i in range(3) for j in range(3)) / 3
    return P_c + s * F.inv().T


@dataclass
class ManufacturedMechanics:
    """Exact displacement, its gradient and the body force, as numpy callables of X.

    Each callable takes X in scikit-fem layout (dim, ...) (then the values of the builder's
    ``parameters``, if any) and returns
    u: (dim, ...), grad_u: (dim, dim, ...), body_force: (dim, ...), F: (3, 3, ...).
    """

    geometry: str
    displacement: Callable
    grad_displacement: Callable
    body_force: Callable
    deformation_gradient: Callable
    fields: dict
    first_piola: Callable | None = None      # X -> (3, 3, ...) P of the exact solution

    def traction(self, X, normal, *params) -> np.ndarray:
        """T0 = P N on a boundary with reference unit normal ``normal`` (dim,), (dim, ...);
        ``params``: values of the builder's ``parameters`` (e.g. t), if any."""
        P = self.first_piola(X, *params)
        d = len(normal)
        return np.einsum("iJ...,J->i...", P[:d, :d], np.asarray(normal, float))


def _compile(exprs, args, dtype=float):
    f = sp.lambdify(args, list(exprs), modules="numpy", cse=True)

    def call(*vals):
        shape = np.broadcast_shapes(*[np.shape(v) for v in vals]) if vals else ()
        out = f(*vals)
        return np.stack([np.broadcast_to(np.asarray(o, dtype=dtype), shape) for o in out])
    return call


def manufactured_mechanics(u, X, *, geometry: str, first_piola, fields: dict,
                           axes: sp.Matrix, hoop_sign: int = 1,
                           method: str = "complex-step",
                           parameters: tuple = ()) -> ManufacturedMechanics:
    """Build the manufactured problem for displacement ``u`` (list of sympy exprs of ``X``).

    Parameters
    ----------
    u : dim sympy expressions; X : dim sympy symbols ((x, y, z) or (R, Z)).
    first_piola : callable (F, q, N) -> 3x3 sympy Matrix P, with q a dict of the field
        symbols ``FIELD_SYMBOLS`` and N a 3x3 Matrix of axes symbols (rows N_1, N_2, N_3).
    fields : dict name -> sympy expression of X (or a number) for each of FIELD_SYMBOLS.
    axes : 3x3 sympy Matrix of expressions of X (rows N_1, N_2, N_3) in the geometry's basis.
    method : how dP/dX is taken. ``"symbolic"``: the chain rule with every partial
        derivative from ``sympy.diff`` of the law (exact; slow for the WLC law, tens of
        seconds). ``"complex-step"`` (default): the compiled sympy law P(F(X), q(X), N(X))
        evaluated at X + i h E_J, dP/dX_J = Im P / h with h = 1e-30 (no subtraction, so
        exact to rounding; Squire & Trapp 1998). A test holds the two against each other.
    parameters : extra sympy symbols (e.g. the time t) that u, ``fields`` and ``axes`` may
        depend on. Every compiled callable then takes their values after X,
        ``f(X, *values)`` (scalars or arrays broadcastable to X.shape[1:]); DIV is still
        taken in X only. Default (): the callables take X alone, as before.
    """
    if method not in ("symbolic", "complex-step"):
        raise ValueError(f"method must be 'symbolic' or 'complex-step', got {method!r}")
    dim = len(X)
    Fs = sp.Matrix(3, 3, lambda i, j: sp.Symbol(f"F_{i}{j}", real=True))
    qs = {n: sp.Symbol(n, positive=True) for n in FIELD_SYMBOLS}
    Ns = sp.Matrix(3, 3, lambda i, j: sp.Symbol(f"N_{i}{j}", real=True))
    P = first_piola(Fs, qs, Ns)
    q_X = [sp.sympify(fields[n]) for n in FIELD_SYMBOLS]
    N_X = sp.Matrix(axes)
    F_X = deformation_gradient(u, X, geometry, hoop_sign)
    Xp = list(X) + list(parameters)
    args = list(Fs) + [qs[n] for n in FIELD_SYMBOLS] + list(Ns)
    values = list(F_X) + q_X + list(N_X)
    n_a = len(args)

    if method == "symbolic":
        varying = [k for k, e in enumerate(values) if sp.sympify(e).free_symbols & set(X)]
        dPda = [sp.diff(P[i, J], args[k]) for i in range(3) for J in range(3) for k in varying]
        law = _compile(list(P) + dPda, args)
        kin = _compile(values + [sp.diff(values[k], x) for k in varying for x in X], Xp)
        n_v = len(varying)

        def P_and_grad(Xv, pv=()):
            vals = kin(*Xv, *pv)
            a, dadX = vals[:n_a], vals[n_a:].reshape((n_v, dim) + vals.shape[1:])
            out = law(*a)
            Pv = out[:9].reshape((3, 3) + out.shape[1:])
            D = out[9:].reshape((3, 3, n_v) + out.shape[1:])   # dP_iJ/d(varying arg)
            return Pv, np.einsum("iJa...,aJ...->i...", D[:, :dim], dadX)
    else:
        law = _compile(list(P), args, dtype=complex)
        kin = _compile(values, Xp, dtype=complex)
        h = 1e-30

        def P_and_grad(Xv, pv=()):
            out = law(*kin(*Xv, *pv))
            Pv = out.real.reshape((3, 3) + out.shape[1:])
            dP = np.zeros((3,) + out.shape[1:])
            for J in range(dim):
                Xc = Xv.astype(complex)
                Xc[J] += 1j * h
                dP += law(*kin(*Xc, *pv)).imag.reshape((3, 3) + out.shape[1:])[:, J] / h
            return Pv, dP

    def body_force(Xv, *pv):
        Xv = np.asarray(Xv, dtype=float)
        Pv, dP = P_and_grad(Xv, pv)
        if geometry == "axisymmetric":
            R = Xv[0]
            div = np.stack([dP[0] + (Pv[0, 0] - Pv[2, 2]) / R, dP[1] + Pv[1, 0] / R])
        else:
            div = dP
        return -div

    u_f = _compile(list(u), Xp)
    gu_f = _compile([sp.diff(ui, x) for ui in u for x in X], Xp)
    F_f = _compile(list(F_X), Xp)

    def _tensor(f, n):
        def call(Xv, *pv):
            out = f(*np.asarray(Xv, float), *pv)
            return out.reshape((n, n) + out.shape[1:])
        return call

    return ManufacturedMechanics(
        geometry=geometry,
        displacement=lambda Xv, *pv: u_f(*np.asarray(Xv, float), *pv),
        grad_displacement=_tensor(gu_f, dim),
        body_force=body_force,
        deformation_gradient=_tensor(F_f, 3),
        fields={n: sp.sympify(fields[n]) for n in FIELD_SYMBOLS},
        first_piola=lambda Xv, *pv: P_and_grad(np.asarray(Xv, dtype=float), pv)[0],
    )
