"""Provenance recorded with every output: version, source revision, dependencies, readings.

The revision is that of the code that runs: the git checkout that holds the imported
``reference`` package's own files (not the working directory's repository), with a flag
for uncommitted changes to the code. An installed copy (a wheel in site-packages, even
inside a checkout's virtual environment) is not a checkout of itself: its revision is
``None``.
"""

from __future__ import annotations

import dataclasses
import datetime
import functools
import platform
import subprocess
from importlib import metadata
from pathlib import Path

# distributions whose versions can change the numbers (solvers, quadrature, meshes, FiPy)
DEPENDENCIES = ("numpy", "scipy", "sympy", "scikit-fem", "meshio", "fipy", "pyamg",
                "matplotlib", "pypardiso", "mkl")
# what a dirty flag looks at: the code, not outputs or notes lying in the tree
CODE_PATHS = ("reference", "mms", "verification", "pyproject.toml")


def _git(directory: Path, *args: str) -> str | None:
    """``git -C directory args`` stdout, or None when git fails or is missing."""
    try:
        out = subprocess.run(["git", "-C", str(directory), *args], capture_output=True,
                             text=True, timeout=10)
    except (OSError, subprocess.TimeoutExpired):
        return None
    return out.stdout if out.returncode == 0 else None


def source_revision(package_dir: Path | str | None = None) -> dict:
    """The git revision of the source tree ``package_dir`` (default: the imported
    ``reference`` package's directory) belongs to.

    Returns ``{"git_revision": sha or None, "git_dirty": bool or None, "source_dir": str}``:
    None when the package's ``__init__.py`` is not a file tracked by a git checkout (an
    installed copy, or git missing). ``git_dirty`` is True when the checkout has uncommitted
    changes, tracked or untracked, under :data:`CODE_PATHS`.
    """
    if package_dir is None:
        import reference

        package_dir = Path(reference.__file__).resolve().parent
    package_dir = Path(package_dir).resolve()
    out = {"git_revision": None, "git_dirty": None, "source_dir": str(package_dir.parent)}
    # the package's own file must be tracked: a copy in a checkout's .venv is not the code
    if _git(package_dir, "ls-files", "--error-unmatch", "__init__.py") is None:
        return out
    head = _git(package_dir, "rev-parse", "HEAD")
    top = _git(package_dir, "rev-parse", "--show-toplevel")
    if not head or not top:
        return out
    status = _git(Path(top.strip()), "status", "--porcelain", "--", *CODE_PATHS)
    out.update(git_revision=head.strip(),
               git_dirty=None if status is None else bool(status.strip()))
    return out


def build_revision() -> dict | None:
    """The revision recorded when this copy was built (``setup.py``'s build hook writes
    ``reference/_build_info.py`` into an installed copy), or None (a source checkout, or a
    build outside a checkout)."""
    try:
        from reference import _build_info
    except ImportError:
        return None
    if _build_info.GIT_REVISION is None:
        return None
    return {"git_revision": _build_info.GIT_REVISION, "git_dirty": _build_info.GIT_DIRTY,
            "revision_source": "recorded at build"}


@functools.cache
def running_revision() -> dict:
    """:func:`source_revision` of the running code, taken once per process (call it before
    a long run so that an edit made while it runs is not attributed to it); for an
    installed copy, the revision its build recorded (:func:`build_revision`)."""
    out = source_revision()
    if out["git_revision"] is None:
        built = build_revision()
        if built is not None:
            out.update(built)
    else:
        out["revision_source"] = "git checkout"
    return out


def git_revision() -> str | None:
    """The git revision of the running code (:func:`running_revision`), or None."""
    return running_revision()["git_revision"]


def dependency_versions(names=DEPENDENCIES) -> dict[str, str | None]:
    """Installed versions of ``names`` (distribution names), None when absent."""
    out: dict[str, str | None] = {}
    for name in names:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = None
    return out


def readings_in_force() -> dict[str, list[str]]:
    """The register items (``docs/interpretation.md``) the implemented laws follow:
    reading id -> the functions that follow it (departures from print marked '*')."""
    from reference.registry import all_equations

    out: dict[str, list[str]] = {}
    for e in all_equations():
        if e.reading:
            out.setdefault(e.reading, []).append(
                f"{e.module}.{e.function}{'*' if e.departs else ''}")
    return out


def settings_of(fn, **overrides) -> dict:
    """The keyword defaults of ``fn`` (a solver: its tolerances, iteration caps, linear
    solver) with ``overrides`` applied, as JSON values (others by ``repr``), for the
    records of what a run used."""
    import inspect

    out = {name: p.default for name, p in inspect.signature(fn).parameters.items()
           if p.default is not inspect.Parameter.empty}
    out.update(overrides)
    return {k: (v if isinstance(v, (int, float, str, bool, type(None))) else repr(v))
            for k, v in out.items()}


def provenance(**extra) -> dict:
    """A provenance record: package version, source revision and dirty flag, Python,
    platform, dependency versions, time, and ``extra`` (dataclasses become dicts)."""
    from reference import __version__

    deps = dependency_versions()
    rec = {
        "package": "growthref",
        "version": __version__,
        **running_revision(),
        "python": platform.python_version(),
        "platform": platform.platform(),
        "numpy": deps["numpy"],
        "scipy": deps["scipy"],
        "dependencies": deps,
        "created_utc": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
    }
    for k, v in extra.items():
        rec[k] = dataclasses.asdict(v) if dataclasses.is_dataclass(v) else v
    return rec
