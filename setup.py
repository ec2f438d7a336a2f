"""Build hook: record the git revision of the source tree in the built package.

An installed copy (``pip install .``) is not a git checkout, so the provenance of its
outputs cannot ask git which code runs. ``build_py`` writes
``reference/_build_info.py`` into the build with the revision of the tree it was built
from and whether that tree had uncommitted changes to the code
(``verification.provenance.CODE_PATHS``); None for both when the tree is not a checkout.
Everything else about the package is in ``pyproject.toml``.
"""

import os
import subprocess

from setuptools import setup
from setuptools.command.build_py import build_py

CODE_PATHS = ("reference", "mms", "verification", "pyproject.toml")


def _git(*args):
    here = os.path.dirname(os.path.abspath(__file__))
    try:
        out = subprocess.run(["git", "-C", here, *args], capture_output=True, text=True,
                             timeout=10)
    except (OSError, subprocess.TimeoutExpired):
        return None
    return out.stdout.strip() if out.returncode == 0 else None


class BuildWithRevision(build_py):
    def run(self):
        super().run()
        head = _git("rev-parse", "HEAD")
        status = _git("status", "--porcelain", "--", *CODE_PATHS) if head else None
        dirty = None if status is None else bool(status)
        target = os.path.join(self.build_lib, "reference", "_build_info.py")
        with open(target, "w") as fh:
            fh.write('"""Written by the build (setup.py): the source revision of this copy."""\n'
                     f"GIT_REVISION = {head!r}\nGIT_DIRTY = {dirty!r}\n")


setup(cmdclass={"build_py": BuildWithRevision})
