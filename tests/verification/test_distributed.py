"""Studies on dask.distributed give the records of a serial run."""

from __future__ import annotations

import copy
import json

import pytest

pytest.importorskip("distributed")

from reference.cli import main  # noqa: E402
from verification.distributed import comparable, run_studies  # noqa: E402

NAMES = ["solute-1d-p1-diffusive", "fluid-1d-p1-space", "solute-1d-p2-advective"]


def test_two_local_workers_give_the_serial_records():
    serial = run_studies(NAMES, True)
    dist = run_studies(NAMES, True, workers=2)
    assert dist["execution"]["workers"] == 2 and serial["execution"]["workers"] == 1
    assert [r["study"] for r in dist["studies"]] == NAMES
    assert [comparable(r) for r in dist["studies"]] == [comparable(r) for r in serial["studies"]]
    # the comparison sees a change (control): one error of one level off by one ulp
    changed = copy.deepcopy(serial["studies"][0])
    norm = next(iter(changed["levels"][0]["errors"]))
    changed["levels"][0]["errors"][norm] *= 1 + 2**-52
    assert comparable(changed) != comparable(serial["studies"][0])


def test_cli_all_with_workers(tmp_path, capsys):
    js = tmp_path / "all.json"
    assert main(["converge", "--only", *NAMES[:2], "--quick", "--workers", "2", "--quiet",
                 "--json", str(js)]) == 0
    rec = json.loads(js.read_text())
    assert rec["passed"] and rec["execution"]["scheduler"] == "local"
    assert main(["converge", "--only", "no-such", "--quick"]) == 2
    assert main(["converge", "solute-1d-p1-diffusive", "--workers", "2"]) == 2
