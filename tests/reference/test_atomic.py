"""Outputs are written whole or not at all, with the umask's permissions."""

import os
import stat
import tempfile

import pytest

from reference.atomic import atomic_path
from verification.convergence import write_json_atomic


def mode(path) -> int:
    return stat.S_IMODE(os.stat(path).st_mode)


def test_written_file_has_the_umask_mode(tmp_path):
    old = os.umask(0o022)
    try:
        write_json_atomic(str(tmp_path / "a.json"), {"x": 1})
        with atomic_path(str(tmp_path / "b.txt")) as tmp, open(tmp, "w") as fh:
            fh.write("b")
        # control: what a bare temporary file gets (the old behaviour)
        fd, bare = tempfile.mkstemp(dir=tmp_path)
        os.close(fd)
    finally:
        os.umask(old)
    assert mode(tmp_path / "a.json") == 0o644 and mode(tmp_path / "b.txt") == 0o644
    assert mode(bare) == 0o600


def test_failed_write_leaves_neither_file_nor_temporary(tmp_path):
    target = tmp_path / "c.txt"
    target.write_text("old")
    with pytest.raises(RuntimeError):
        with atomic_path(str(target)) as tmp, open(tmp, "w") as fh:
            fh.write("half")
            raise RuntimeError("interrupted")
    assert target.read_text() == "old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["c.txt"]
