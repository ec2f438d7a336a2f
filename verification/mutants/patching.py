"""How a mutant is applied: replace one object of the running process, never a file.

A mutant is applied once, at the start of a fresh process (a pytest session through the
plugin hook in ``tests/conftest.py``, or a study run by :mod:`verification.mutants.runner`),
selected by the environment variable :data:`ENV_VAR`. Three kinds of replacement:

- :func:`replace_function`: a module-level function (or any module attribute) replaced by
  a wrapper of it, in its module and in every loaded module namespace that holds the same
  object (``from module import name`` copies the reference); modules imported later read
  the module's attribute, which is already the wrapper;
- :func:`replace_method`: a class attribute (method, property, static value), so that every
  instance and every caller sees it;
- the wrappers :func:`scaled_keyword` and :func:`scaled_result`, which change one
  argument or the result of the function they wrap (a coefficient x1.1, a sign flipped),
  so that a mutant is a small change of the real code, not a second implementation.
"""

from __future__ import annotations

import functools
import importlib
import os
import sys
from collections.abc import Callable
from typing import Any

ENV_VAR = "GROWTHREF_MUTANT"
"""The environment variable naming the mutant to apply (unset or empty: none)."""


class MutantError(RuntimeError):
    """A mutant cannot be applied (unknown name, or its target is missing)."""


def _resolve(dotted: str) -> tuple[Any, str]:
    """(owner, attribute) of ``"package.module:Class.attr"`` or ``"package.module:attr"``."""
    module_name, _, path = dotted.partition(":")
    if not path:
        raise MutantError(f"target {dotted!r}: expected 'module:attribute'")
    owner: Any = importlib.import_module(module_name)
    *parents, attr = path.split(".")
    for p in parents:
        owner = getattr(owner, p)
    if not hasattr(owner, attr):
        raise MutantError(f"target {dotted!r}: {owner!r} has no attribute {attr!r}")
    return owner, attr


def replace_everywhere(old: Any, new: Any) -> int:
    """Rebind every module-level name that holds ``old`` to ``new``; the count rebound."""
    n = 0
    for module in list(sys.modules.values()):
        namespace = getattr(module, "__dict__", None)
        if not isinstance(namespace, dict):
            continue
        for key, value in list(namespace.items()):
            if value is old:
                namespace[key] = new
                n += 1
    return n


def replace_function(dotted: str, make: Callable[[Callable], Callable]) -> None:
    """Replace the module attribute ``dotted`` ("module:name") by ``make(original)``,
    in its module and wherever else it was imported by name."""
    owner, attr = _resolve(dotted)
    old = getattr(owner, attr)
    new = make(old)
    if callable(old) and callable(new) and new is not old:
        functools.update_wrapper(new, old)
    setattr(owner, attr, new)
    replace_everywhere(old, new)


def replace_method(dotted: str, make: Callable[[Any], Any]) -> None:
    """Replace the class attribute ``dotted`` ("module:Class.attr") by ``make(original)``;
    a property's getter is wrapped (``make`` receives and returns the getter)."""
    owner, attr = _resolve(dotted)
    if not isinstance(owner, type):
        raise MutantError(f"target {dotted!r}: {owner!r} is not a class")
    raw = owner.__dict__.get(attr)
    if raw is None:                              # inherited: wrap what the class sees
        raw = getattr(owner, attr)
    if isinstance(raw, property):
        setattr(owner, attr, property(make(raw.fget), raw.fset, raw.fdel, raw.__doc__))
    elif isinstance(raw, staticmethod):
        setattr(owner, attr, staticmethod(make(raw.__func__)))
    else:
        setattr(owner, attr, make(raw))


def set_value(dotted: str, value: Any) -> None:
    """Set the attribute ``dotted`` ("module:attr" or "module:Class.attr") to ``value``."""
    owner, attr = _resolve(dotted)
    old = getattr(owner, attr)
    setattr(owner, attr, value)
    if isinstance(owner, type(sys)):
        replace_everywhere(old, value) if callable(old) else None


def scaled_keyword(name: str, factor: float) -> Callable[[Callable], Callable]:
    """A wrapper maker: the keyword argument ``name`` multiplied by ``factor``."""
    def make(f):
        @functools.wraps(f)
        def wrapper(*args, **kwargs):
            if name in kwargs:
                kwargs[name] = kwargs[name] * factor
            return f(*args, **kwargs)
        return wrapper
    return make


def scaled_result(factor: float) -> Callable[[Callable], Callable]:
    """A wrapper maker: the result multiplied by ``factor``."""
    def make(f):
        @functools.wraps(f)
        def wrapper(*args, **kwargs):
            return f(*args, **kwargs) * factor
        return wrapper
    return make


def requested() -> str | None:
    """The mutant named by :data:`ENV_VAR`, or None."""
    return os.environ.get(ENV_VAR) or None
