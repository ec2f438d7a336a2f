"""Provenance: the revision is that of the code that runs (the package's own checkout,
with a dirty flag), not the working directory's repository; None for an installed copy
unless its build recorded one (setup.py's build hook, run here as a build runs it); the
versions of the dependencies that affect the numbers are recorded."""

from __future__ import annotations

import ast
import importlib.util
import os
import re
import shutil
import subprocess
import sys
import tomllib
from importlib import metadata
from pathlib import Path

import pytest

import reference
from verification.provenance import CODE_PATHS, DEPENDENCIES, provenance, source_revision

ROOT = Path(__file__).resolve().parents[2]

pytestmark = pytest.mark.skipif(shutil.which("git") is None, reason="needs git")


def _git(cwd: Path, *args: str) -> str:
    return subprocess.run(["git", "-c", "user.name=t", "-c", "user.email=t@t", *args],
                          cwd=cwd, check=True, capture_output=True, text=True).stdout.strip()


def _checkout(root: Path) -> str:
    """A git checkout holding a package ``reference/``; returns its HEAD."""
    pkg = root / "reference"
    pkg.mkdir(parents=True)
    (pkg / "__init__.py").write_text("x = 1\n")
    (root / ".gitignore").write_text(".venv/\n")
    _git(root, "init", "-q")
    _git(root, "add", ".")
    _git(root, "commit", "-q", "-m", "init")
    return _git(root, "rev-parse", "HEAD")


def test_revision_and_dirty_flag_of_the_package_checkout(tmp_path):
    head = _checkout(tmp_path / "repo")
    pkg = tmp_path / "repo" / "reference"
    assert source_revision(pkg) == {"git_revision": head, "git_dirty": False,
                                    "source_dir": str(tmp_path / "repo")}
    (pkg / "__init__.py").write_text("x = 2\n")           # an uncommitted edit of the code
    assert source_revision(pkg)["git_dirty"] is True
    (pkg / "__init__.py").write_text("x = 1\n")
    (tmp_path / "repo" / "notes.txt").write_text("outputs, not code")
    assert source_revision(pkg)["git_dirty"] is False     # files outside the code do not count


def test_an_installed_copy_has_no_revision(tmp_path):
    _checkout(tmp_path / "repo")
    # a copy in the checkout's (ignored) virtual environment is not the checkout's code
    copy = tmp_path / "repo" / ".venv" / "site-packages" / "reference"
    shutil.copytree(tmp_path / "repo" / "reference", copy)
    assert source_revision(copy)["git_revision"] is None
    elsewhere = tmp_path / "site-packages" / "reference"   # and outside any checkout
    shutil.copytree(tmp_path / "repo" / "reference", elsewhere)
    assert source_revision(elsewhere) == {"git_revision": None, "git_dirty": None,
                                          "source_dir": str(elsewhere.parent)}


def test_the_working_directory_repository_is_not_recorded(tmp_path, monkeypatch):
    other = _checkout(tmp_path / "other")                 # run from another repository
    monkeypatch.chdir(tmp_path / "other")
    rec = source_revision()
    pkg = Path(reference.__file__).resolve().parent
    assert rec["git_revision"] != other
    assert rec == source_revision(pkg)                    # the running package's own


# the distributions whose versions can change the numbers: the array and sparse kernels,
# the symbolic twins, the finite elements, the meshes, the cross-check code and the linear
# solvers (AMG, PARDISO)
AFFECT_THE_NUMBERS = {"numpy", "scipy", "sympy", "scikit-fem", "meshio", "fipy", "pyamg",
                      "pypardiso"}
NOT_NUMERICAL = {"tqdm"}          # progress bars only


def _requirement_names(requirements) -> set[str]:
    return {re.split(r"[<>=!~;\[ ]", r, maxsplit=1)[0].strip().lower() for r in requirements}


def test_record_has_dependency_versions():
    """Dropping a numerical dependency from DEPENDENCIES (fipy, pyamg, pypardiso, ...)
    fails here: the list is checked against a fixed set and against pyproject.toml's
    dependencies, and every required one must have a version in the record."""
    assert AFFECT_THE_NUMBERS <= set(DEPENDENCIES)
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    required = _requirement_names(project["dependencies"]) - NOT_NUMERICAL
    optional = _requirement_names(project["optional-dependencies"]["pardiso"])
    assert required | optional <= set(DEPENDENCIES), \
        f"not recorded: {sorted((required | optional) - set(DEPENDENCIES))}"
    rec = provenance(study="x")
    assert set(rec["dependencies"]) == set(DEPENDENCIES)
    for name in sorted(required):                          # installed with the package
        assert rec["dependencies"][name] == metadata.version(name), name
    assert rec["dependencies"]["fipy"]
    assert {"git_revision", "git_dirty", "version", "python", "created_utc"} <= set(rec)
    assert rec["study"] == "x"


def test_requirement_names_are_parsed():
    # the parser the previous test relies on (a control: names, not version specifiers)
    assert _requirement_names(["numpy>=1.26", "scikit-fem>=10.0", "pypardiso",
                               "foo[bar]==1; python_version>'3'"]) == {
        "numpy", "scikit-fem", "pypardiso", "foo"}


def test_an_installed_copy_reports_the_revision_its_build_recorded(monkeypatch):
    """``pip install .`` runs setup.py's build hook, which writes reference/_build_info.py;
    a copy that is not a checkout then reports that revision (and says where it came
    from); with nothing recorded it stays None (control)."""
    import sys
    import types

    from verification import provenance as pv

    def not_a_checkout(package_dir=None):
        return {"git_revision": None, "git_dirty": None, "source_dir": "/site-packages"}
    monkeypatch.setattr(pv, "source_revision", not_a_checkout)
    for rev, dirty, expect in (("0123abc", False, "0123abc"), (None, None, None)):
        info = types.ModuleType("reference._build_info")
        info.GIT_REVISION, info.GIT_DIRTY = rev, dirty
        monkeypatch.setitem(sys.modules, "reference._build_info", info)
        pv.running_revision.cache_clear()
        out = pv.running_revision()
        assert out["git_revision"] == expect
        assert (out.get("revision_source") == "recorded at build") == (rev is not None)
    pv.running_revision.cache_clear()


# --------------------------------------------------------------------------- the build hook
def _built_info(build_lib: Path) -> tuple:
    """(GIT_REVISION, GIT_DIRTY) of the ``reference/_build_info.py`` a build wrote."""
    spec = importlib.util.spec_from_file_location(
        "built_info", build_lib / "reference" / "_build_info.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod.GIT_REVISION, mod.GIT_DIRTY


def _build(src: Path, build_lib: Path) -> None:
    """``python setup.py build_py`` in ``src``, into ``build_lib`` (what ``pip install .``
    runs; no network: setuptools is that of this environment)."""
    env = {**os.environ, "GIT_CEILING_DIRECTORIES": str(src.parent)}   # no outer checkout
    out = subprocess.run([sys.executable, "setup.py", "-q", "build_py", "--build-lib",
                          str(build_lib)], cwd=src, env=env, capture_output=True, text=True,
                         timeout=120)
    assert out.returncode == 0, out.stderr


def _source_tree(root: Path) -> Path:
    """A copy of this project's setup.py and pyproject.toml with a one-file package."""
    root.mkdir(parents=True)
    for name in ("setup.py", "pyproject.toml"):
        shutil.copy(ROOT / name, root / name)
    (root / "README.md").write_text("# growthref\n")
    (root / "reference").mkdir()
    (root / "reference" / "__init__.py").write_text("x = 1\n")
    (root / ".gitignore").write_text("*.egg-info/\n")
    return root


def test_setup_build_hook_writes_build_info(tmp_path):
    """setup.py's BuildWithRevision, run as the build runs it: the built copy records the
    HEAD of the checkout it was built from and whether the code had uncommitted changes
    (files outside the code do not count); a tree that is not a checkout records None."""
    src = _source_tree(tmp_path / "repo")
    _git(src, "init", "-q")
    _git(src, "add", ".")
    _git(src, "commit", "-q", "-m", "init")
    head = _git(src, "rev-parse", "HEAD")
    _build(src, tmp_path / "clean")
    assert _built_info(tmp_path / "clean") == (head, False)
    (src / "notes.txt").write_text("not code")
    _build(src, tmp_path / "notes")
    assert _built_info(tmp_path / "notes") == (head, False)
    (src / "reference" / "__init__.py").write_text("x = 2\n")   # an uncommitted edit
    _build(src, tmp_path / "dirty")
    assert _built_info(tmp_path / "dirty") == (head, True)
    plain = _source_tree(tmp_path / "plain")                     # control: no checkout
    _build(plain, tmp_path / "none")
    assert _built_info(tmp_path / "none") == (None, None)


def test_setup_build_hook_looks_at_the_same_code_as_the_provenance():
    """setup.py cannot import the package it builds, so it repeats CODE_PATHS: the two
    lists must agree, or a built copy and a checkout would disagree about 'dirty'."""
    tree = ast.parse((ROOT / "setup.py").read_text())
    (value,) = [node.value for node in tree.body if isinstance(node, ast.Assign)
                and [t.id for t in node.targets if isinstance(t, ast.Name)] == ["CODE_PATHS"]]
    assert ast.literal_eval(value) == CODE_PATHS
