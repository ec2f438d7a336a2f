"""Input checks shared by the laws, the meshes and the solvers.

Each returns its argument validated (a float array, an int, a float, dof indices), or
raises ``ValueError`` naming the parameter and the first offending index or value: the
laws never return NaN for bad input and never clamp, the solvers never pass bad input on
to numpy (a bare broadcast or index error) or round it silently.

- arrays of a law: :func:`finite`, :func:`positive`, :func:`nonnegative`, :func:`tensor`,
  :func:`vector`; shapes of several arguments together: :func:`broadcast_shape`;
- scalars of a constructor: :func:`count` (element counts), :func:`number`;
- solver entries: :func:`state_vector` (an initial state), :func:`dof_indices`
  (Dirichlet dofs);
- states after a step: :func:`nonnegative_concentration`, the one negative-concentration
  check of the transport solvers (raises :class:`ConcentrationError`).
"""

from __future__ import annotations

import numpy as np


def first_bad(mask) -> tuple[int, ...]:
    """The index of the first True entry of ``mask`` (``()`` for a scalar)."""
    mask = np.asarray(mask)
    if mask.ndim == 0:
        return ()
    return tuple(int(i) for i in np.argwhere(mask)[0])


def finite(name: str, x) -> np.ndarray:
    """``x`` as a float array; every entry finite."""
    x = np.asarray(x, dtype=float)
    bad = ~np.isfinite(x)
    if bad.any():
        raise ValueError(f"{name!r} is not finite at index {first_bad(bad)}")
    return x


def _bounded_below(name: str, x, *, strict: bool) -> np.ndarray:
    x = np.asarray(x, dtype=float)
    ok = (x > 0.0) if strict else (x >= 0.0)
    bad = ~(np.isfinite(x) & ok)
    if bad.any():
        i = first_bad(bad)
        op = ">" if strict else ">="
        at = f" at index {i}" if i else ""
        raise ValueError(f"{name!r} must be finite and {op} 0, got {x[i].item()!r}{at}")
    return x


def positive(name: str, x) -> np.ndarray:
    """``x`` as a float array; every entry finite and > 0."""
    return _bounded_below(name, x, strict=True)


def nonnegative(name: str, x) -> np.ndarray:
    """``x`` as a float array; every entry finite and >= 0."""
    return _bounded_below(name, x, strict=False)


def tensor(name: str, A) -> np.ndarray:
    """``A`` as a float array of shape (..., 3, 3), every entry finite."""
    A = np.asarray(A, dtype=float)
    if A.ndim < 2 or A.shape[-2:] != (3, 3):
        raise ValueError(f"{name!r} must have shape (..., 3, 3), got {A.shape}")
    bad = ~np.isfinite(A).all(axis=(-2, -1))
    if bad.any():
        raise ValueError(f"{name!r} is not finite at batch index {first_bad(bad)}")
    return A


def vector(name: str, v) -> np.ndarray:
    """``v`` as a float array of shape (..., 3), every entry finite."""
    v = np.asarray(v, dtype=float)
    if v.ndim < 1 or v.shape[-1] != 3:
        raise ValueError(f"{name!r} must have shape (..., 3), got {v.shape}")
    bad = ~np.isfinite(v).all(axis=-1)
    if bad.any():
        raise ValueError(f"{name!r} is not finite at batch index {first_bad(bad)}")
    return v


# --------------------------------------------------------------------------- scalars

def _is_bool(x) -> bool:
    return isinstance(x, (bool, np.bool_))


def count(name: str, n, *, minimum: int = 1) -> int:
    """``n`` as an int: an integer (Python or numpy, not a bool) >= ``minimum``.

    Raises ``ValueError`` naming ``name`` otherwise (``2.0``, ``2.5``, ``True`` included:
    a count is never rounded).
    """
    if _is_bool(n) or not isinstance(n, (int, np.integer)) or n < minimum:
        raise ValueError(f"{name!r} must be an integer >= {minimum}, got {n!r}")
    return int(n)


def number(name: str, x, *, positive: bool = False) -> float:
    """``x`` as a float: a finite real scalar (Python or numpy, not a bool), > 0 if
    ``positive``. Raises ``ValueError`` naming ``name`` otherwise."""
    if isinstance(x, np.ndarray) and x.ndim == 0:
        x = x[()]
    ok = (not _is_bool(x) and isinstance(x, (int, float, np.integer, np.floating))
          and bool(np.isfinite(x)) and (not positive or x > 0))
    if not ok:
        cond = "a finite real number > 0" if positive else "a finite real number"
        raise ValueError(f"{name!r} must be {cond}, got {x!r}")
    return float(x)


# --------------------------------------------------------------------------- arrays

def broadcast_shape(**arrays) -> tuple[int, ...]:
    """The common broadcast shape of the named arrays; ``ValueError`` naming two arguments
    whose shapes do not broadcast together, with both shapes (never numpy's bare message).
    """
    shapes = {k: np.shape(v) for k, v in arrays.items()}
    names = list(shapes)
    for j, k in enumerate(names):
        for other in names[:j]:
            try:
                np.broadcast_shapes(shapes[other], shapes[k])
            except ValueError:
                raise ValueError(f"{k!r} has shape {shapes[k]}, which does not broadcast "
                                 f"against {other!r} of shape {shapes[other]}") from None
    return np.broadcast_shapes(*shapes.values())


def state_vector(name: str, u, n: int, *, finite: bool = True) -> np.ndarray:
    """``u`` as a float array of shape (n,) (one value per dof), every entry finite (unless
    ``finite=False``: a caller that checks the values itself, e.g. as concentrations).

    Raises ``ValueError`` naming ``name``, the expected length and the shape given.
    """
    u = np.asarray(u, dtype=float)
    if u.shape != (n,):
        raise ValueError(f"{name!r} must have shape ({n},) (one value per dof), "
                         f"got shape {u.shape}")
    bad = ~np.isfinite(u)
    if finite and bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise ValueError(f"{name!r} is not finite at dof {i} ({u[i]!r})")
    return u


def dof_indices(name: str, dofs, n: int, *, what: str = "dof") -> np.ndarray:
    """``dofs`` as a 1D int array of indices in [0, n) (of dofs, or of ``what``: "facet").

    Integer values only: a float that is not a whole number (``0.5``), a negative index
    (numpy would count it from the end) or one >= n raises ``ValueError`` naming ``name``,
    the position and the value; so does a boolean mask (pass ``np.flatnonzero(mask)``).
    Whole-number floats (``2.0``) are accepted as the integers they equal; None is no dofs.
    """
    a = np.asarray([] if dofs is None else dofs)
    if a.ndim == 0:
        a = a.reshape(1)
    if a.ndim != 1:
        raise ValueError(f"{name!r} must be a 1D sequence of {what} indices, "
                         f"got shape {a.shape}")
    if a.size == 0:
        return np.zeros(0, dtype=int)
    if a.dtype == bool:
        raise ValueError(f"{name!r} must be {what} indices, got a boolean mask "
                         f"(use np.flatnonzero(mask))")
    if not (np.issubdtype(a.dtype, np.integer) or np.issubdtype(a.dtype, np.floating)):
        raise ValueError(f"{name!r} must be integer {what} indices, got dtype {a.dtype}")
    if np.issubdtype(a.dtype, np.floating):
        bad = ~np.isfinite(a) | (a != np.round(a))
        if bad.any():
            i = int(np.flatnonzero(bad)[0])
            raise ValueError(f"{name!r}[{i}] = {a[i].item()!r} is not an integer {what} index")
    bad = (a < 0) | (a >= n)
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise ValueError(f"{name!r}[{i}] = {a[i].item()!r} is out of range: the {what}s are "
                         f"0 .. {n - 1}")
    return a.astype(int)


# --------------------------------------------------------------------------- concentrations

class ConcentrationError(ValueError):
    """A negative or non-finite concentration: names the quantity, the place and when."""


def nonnegative_concentration(name: str, u, *, rtol: float = 0.0, atol: float = 0.0,
                              context: str = "", location=None) -> None:
    """Raise :class:`ConcentrationError` if a concentration vector ``u`` (kg/m^3) has a
    non-finite entry or one below -max(atol, rtol max|u|).

    ``rtol`` is the relative round-off tolerance (a solver's converged state may dip below
    zero by a few ulps of its largest value); ``atol`` an absolute floor, kg/m^3. The first
    non-finite entry is named, else the most negative one. ``context`` (e.g. "step 3
    (t = 1.2 s)") and ``location(i) -> str`` (e.g. "dof 7 at x = [0.875]") complete the
    message: "negative {name} -2.500e-01 kg/m^3 at {context}, {location}".
    """
    rtol = number("rtol", rtol)
    atol = number("atol", atol)
    if rtol < 0 or atol < 0:
        raise ValueError(f"'rtol' and 'atol' must be >= 0, got {rtol!r}, {atol!r}")
    u = np.asarray(u, dtype=float)
    at = f" at {context}" if context else ""
    where = (lambda i: f"index {i}") if location is None else location
    bad = ~np.isfinite(u)
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise ConcentrationError(f"{name} not finite{at}, {where(i)}: got {float(u.flat[i])!r}")
    if u.size == 0:
        return
    tol = max(atol, rtol * float(np.max(np.abs(u))))
    if np.min(u) < -tol:
        i = int(np.argmin(u))
        raise ConcentrationError(f"negative {name} {u.flat[i]:.3e} kg/m^3{at}, {where(i)}")
