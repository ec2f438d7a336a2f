"""Every JSON record the command line writes meets its versioned schema (docs/schemas.md)."""

from __future__ import annotations

import csv
import json

import jsonschema
import pytest

from reference.cli import main
from verification import schemas


def test_schemas_doc_matches_the_module():
    from pathlib import Path

    doc = Path(schemas.__file__).resolve().parents[1] / "docs" / "schemas.md"
    assert doc.read_text() == schemas.markdown(), (
        "docs/schemas.md is stale: python -c 'from verification.schemas import markdown; "
        "open(\"docs/schemas.md\", \"w\").write(markdown())'")


def _fipy_csv(path):
    from verification import fipy_crosscheck as fc

    x, u = fc.fipy_steady(81, "exponential")
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["x", "u"])
        w.writerows(zip(x, u))
    return str(path)


@pytest.fixture(scope="module")
def records(tmp_path_factory):
    d = tmp_path_factory.mktemp("records")
    runs = {
        "growthref.study/1": ["converge", "solute-1d-p1-diffusive", "--quick", "--quiet",
                              "--json", str(d / "study.json")],
        "growthref.studies/1": ["converge", "--only", "solute-1d-p1-diffusive", "--quick",
                                "--quiet", "--json", str(d / "studies.json")],
        "growthref.scene/1": ["run", "constriction-upper", "--quick", "--quiet", "--out",
                              str(d / "scene")],
        "growthref.scene-analysis/1": ["run", "resnorms", "--quick", "--quiet", "--out",
                                       str(d / "analysis")],
        "growthref.reference/1": ["reference", "constriction-upper", "--json",
                                  str(d / "reference.json")],
        "growthref.uniaxial/1": ["run", "uniaxial", "--quick", "--quiet", "--json",
                                 str(d / "uniaxial.json")],
        "growthref.mms-export/1": ["mms", "export", "solute-1d-p1-diffusive", "--format",
                                   "json", "--out", str(d / "mms")],
        "growthref.compare/1": ["compare", _fipy_csv(d / "fipy.csv"), "--against",
                                "crosscheck:steady-layer-source", "--tol", "1e-2", "--json",
                                str(d / "compare.json")],
    }
    paths = {"growthref.scene/1": d / "scene" / "summary.json",
             "growthref.scene-analysis/1": d / "analysis" / "summary.json"}
    out = {}
    for kind, argv in runs.items():
        assert main(argv) in (0, 1), kind
        if kind == "growthref.mms-export/1":
            (p,) = (d / "mms").glob("*.json")
        else:
            p = paths.get(kind) or next(d / a for a in [argv[argv.index("--json") + 1]])
        out[kind] = json.loads(open(p).read())
    return out


# the cross-check and the confined-compression records are validated by their own tests
# (tests/verification/test_fipy_crosscheck.py, test_confined.py: tens of seconds each)
KINDS_WRITTEN_HERE = ["growthref.study/1", "growthref.studies/1", "growthref.scene/1",
                      "growthref.scene-analysis/1", "growthref.reference/1",
                      "growthref.uniaxial/1", "growthref.mms-export/1", "growthref.compare/1"]


@pytest.mark.parametrize("kind", KINDS_WRITTEN_HERE)
def test_a_record_of_each_kind_meets_its_schema(records, kind):
    rec = records[kind]
    assert rec["schema"] == kind
    schemas.validate(rec)


def test_a_record_missing_a_required_key_fails(records):
    """Negative control: the validation can fail."""
    rec = dict(records["growthref.scene/1"])
    del rec["steps"]
    with pytest.raises(jsonschema.ValidationError, match="steps"):
        schemas.validate(rec)
    with pytest.raises(ValueError, match="schema"):
        schemas.validate({"study": "x"})
