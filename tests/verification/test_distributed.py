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


MUTANTS = ["first-order-kf-x1.1", "solute-push-forward-x1.1"]   # quick to kill


def _without_times(rec: dict) -> dict:
    drop = ("wall_s", "tests_wall_s", "studies_wall_s", "provenance")
    return {k: v for k, v in rec.items() if k not in drop}


def test_mutants_on_two_local_workers_give_the_serial_records():
    """Each mutant a dask task (its tests still in a fresh subprocess): the same records,
    in catalogue order."""
    from verification.mutants.runner import run_catalogue

    serial = run_catalogue(MUTANTS, quick=True)
    dist = run_catalogue(MUTANTS, quick=True, workers=2)
    assert [m["name"] for m in dist["mutants"]] == MUTANTS
    assert [_without_times(m) for m in dist["mutants"]] == \
        [_without_times(m) for m in serial["mutants"]]
    assert dist["score"] == serial["score"] and serial["score"]["killed"] == 2


def test_scene_triple_on_two_local_workers_gives_the_serial_bands(tmp_path):
    """The refinement triple of a scene (`growthref run ... --convergence --workers 2`): the
    two refined levels as dask tasks give the bands of a serial run, bit for bit."""
    argv = ["run", "constriction-upper", "--quick", "--set", "time.t_end=0.25",
            "--set", "time.output_times=[0.25]", "--set", "time.figure_time=0.25",
            "--convergence", "--quiet"]
    assert main(argv + ["--out", str(tmp_path / "serial")]) == 0
    assert main(argv + ["--out", str(tmp_path / "dask"), "--workers", "2"]) == 0
    bands = [json.loads((tmp_path / d / "summary.json").read_text())["bands"]
             for d in ("serial", "dask")]
    assert bands[0] == bands[1] and bands[0]["quantities"]
    assert main(["run", "constriction-upper", "--quick", "--workers", "2",
                 "--out", str(tmp_path / "x")]) == 2            # no --convergence: usage
