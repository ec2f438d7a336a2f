"""Provenance: the revision is that of the code that runs (the package's own checkout,
with a dirty flag), not the working directory's repository; None for an installed copy;
the versions of the dependencies that affect the numbers are recorded."""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import pytest

import reference
from verification.provenance import DEPENDENCIES, provenance, source_revision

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


def test_record_has_dependency_versions():
    rec = provenance(study="x")
    assert set(DEPENDENCIES) <= set(rec["dependencies"])
    for name in ("numpy", "scipy", "sympy", "scikit-fem", "meshio"):
        assert rec["dependencies"][name], name
    assert {"git_revision", "git_dirty", "version", "python", "created_utc"} <= set(rec)
    assert rec["study"] == "x"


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
