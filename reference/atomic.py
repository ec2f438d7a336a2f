"""Outputs written whole or not at all, with the permissions of an ordinary file.

:func:`atomic_path` yields a temporary path next to the target; when the block completes
the file gets the mode an ``open(path, "w")`` would give (0o666 less the process umask;
``tempfile.mkstemp`` alone leaves 0o600) and is renamed onto the target in one step, so a
reader never sees half a file; on any error the temporary file is removed and the error
propagates.
"""

from __future__ import annotations

import contextlib
import os
import tempfile

PARTIAL_PREFIX = ".partial-"
"""The name prefix of the temporary files: a process killed during a write leaves one, which
a resumed run recognises and removes (the complete files are never touched)."""


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


@contextlib.contextmanager
def atomic_path(path: str, suffix: str = ".tmp"):
    """``with atomic_path(path) as tmp: write(tmp)``: ``path`` appears complete or not at
    all (its directory is created if missing)."""
    directory = os.path.dirname(os.path.abspath(path))
    os.makedirs(directory, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=directory, prefix=PARTIAL_PREFIX, suffix=suffix)
    os.close(fd)
    try:
        yield tmp
        os.chmod(tmp, 0o666 & ~_umask())
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
