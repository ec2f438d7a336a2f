"""The register of readings: complete, well-formed, current, and pinned by real tests."""

import re

import pytest

from verification.register import (
    AUDIT_ITEMS,
    REGISTER,
    ROOT,
    SECTIONS,
    build,
    entries,
    entry_id,
    pinned_tests,
)


def test_every_audit_item_has_an_entry():
    ids = {entry_id(f) for f in entries()}
    missing = [i for i in AUDIT_ITEMS if i not in ids]
    assert not missing, f"register entries missing for {missing}"


@pytest.mark.parametrize("path", entries(), ids=lambda p: p.name)
def test_entry_has_all_sections_and_real_pinning_tests(path):
    text = path.read_text()
    for section in SECTIONS:
        assert re.search(rf"^##+ +\**{re.escape(section)}", text, re.MULTILINE), \
            f"{path.name} lacks section {section!r}"
    nodes = pinned_tests(path)
    assert nodes, f"{path.name} names no pinning test (tests/...py::test_name)"
    for node in nodes:
        file, name = node.split("::")
        name = name.split("[")[0]
        src = ROOT / file
        assert src.exists(), f"{path.name}: {file} does not exist"
        assert re.search(rf"def {re.escape(name)}\b", src.read_text()), \
            f"{path.name}: {node} does not exist"


def test_register_is_current():
    assert REGISTER.exists() and REGISTER.read_text() == build(), \
        "docs/interpretation.md is stale: run `python -m verification.register`"


def test_checker_rejects_a_bad_entry(tmp_path):
    # negative control: an entry without sections or pinning tests is caught
    bad = tmp_path / "R99-bad.md"
    bad.write_text("# R99 bad\nno sections here\n")
    assert not pinned_tests(bad)
    assert not re.search(r"^##+ +\**Pinned by", bad.read_text(), re.MULTILINE)


def test_equation_table_is_current():
    from verification.register import EQUATIONS_DOC, with_equation_table

    text = EQUATIONS_DOC.read_text()
    assert with_equation_table(text) == text, \
        "docs/equations.md's equation table is stale: run `python -m verification.register`"
