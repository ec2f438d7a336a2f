"""The documentation runs: every ```python block of README.md and docs/*.md, as written,
each in a fresh interpreter with an empty working directory.

Blocks fenced ```text, ```console or bare ``` are not run. ``docs/readings/`` holds the
register's entries (no code). A block that needs an earlier one would have to say so; none
does, so each block is run alone.
"""

from __future__ import annotations

import re
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
BLOCK_TIMEOUT = 60.0          # s; every block is meant to take well under 10 s
FENCE = re.compile(r"^```([\w+-]*)[ \t]*\n(.*?)^```[ \t]*$", re.DOTALL | re.MULTILINE)


@dataclass(frozen=True)
class Block:
    """One fenced code block: its file, first line of code (1-based) and text."""

    path: Path
    line: int
    code: str

    def __str__(self) -> str:
        try:
            name = self.path.relative_to(ROOT)
        except ValueError:
            name = self.path
        return f"{name}:{self.line}"


def python_blocks(path: Path) -> list[Block]:
    """The ```python blocks of a Markdown file, in order (other fences are skipped)."""
    text = path.read_text()
    return [Block(path, text.count("\n", 0, m.start(2)) + 1, m.group(2))
            for m in FENCE.finditer(text) if m.group(1) == "python"]


def run_block(block: Block, cwd: Path, timeout: float = BLOCK_TIMEOUT) -> str | None:
    """Run ``block`` in a fresh interpreter in ``cwd``; None if it exits 0, else the
    failure (the file and line of the block, the exit code and the end of stderr)."""
    try:
        out = subprocess.run([sys.executable, "-c", block.code], cwd=cwd, capture_output=True,
                             text=True, timeout=timeout)
    except subprocess.TimeoutExpired:
        return f"{block}: did not finish in {timeout:.0f} s"
    if out.returncode == 0:
        return None
    tail = "\n".join(out.stderr.strip().splitlines()[-6:])
    return f"{block}: exit code {out.returncode}\n{tail}"


ALL_BLOCKS = [b for path in DOCS for b in python_blocks(path)]


def test_the_documentation_has_examples():
    files = {b.path.name for b in ALL_BLOCKS}
    assert "README.md" in files
    for name in ("api-fluid.md", "api-solute.md", "api-mechanics.md", "api-coupled.md"):
        assert name in files, f"docs/{name} has no ```python example"


@pytest.mark.parametrize("block", ALL_BLOCKS, ids=str)
def test_block_runs_as_written(block, tmp_path):
    failure = run_block(block, tmp_path)
    assert failure is None, failure


# negative controls: the runner reports what fails, and only ```python blocks are run


def test_runner_reports_a_broken_block_with_its_line(tmp_path):
    doc = tmp_path / "broken.md"
    doc.write_text("# A guide\n\n```python\nimport numpy as np\nprint(undefined_name)\n```\n")
    (block,) = python_blocks(doc)
    assert block.line == 4
    work = tmp_path / "work"
    work.mkdir()
    failure = run_block(block, work)
    assert failure is not None and "broken.md:4" in failure and "NameError" in failure


def test_runner_reports_a_missing_import(tmp_path):
    doc = tmp_path / "stale.md"
    doc.write_text("```python\nfrom reference.mechanics import NoSuchName\n```\n")
    failure = run_block(python_blocks(doc)[0], tmp_path)
    assert failure is not None and "ImportError" in failure


def test_only_python_fences_are_collected(tmp_path):
    doc = tmp_path / "mixed.md"
    doc.write_text("```text\nnot code\n```\n\n```console\n$ growthref --version\n```\n\n"
                   "```\nbare\n```\n\n```python\nx = 1\n```\n\n```python\ny = 2\n```\n")
    assert [b.code for b in python_blocks(doc)] == ["x = 1\n", "y = 2\n"]


def test_each_block_runs_in_a_fresh_process_and_an_empty_directory(tmp_path):
    doc = tmp_path / "state.md"
    doc.write_text("```python\nimport os\nassert os.listdir('.') == []\n"
                   "open('left.txt', 'w').write('x')\nshared = 1\n```\n\n"
                   "```python\nprint(shared)\n```\n")
    first, second = python_blocks(doc)
    a, b = tmp_path / "a", tmp_path / "b"
    a.mkdir()
    b.mkdir()
    assert run_block(first, a) is None
    assert run_block(first, a) is not None            # the directory is no longer empty
    assert "NameError" in run_block(second, b)        # nothing carries over between blocks
