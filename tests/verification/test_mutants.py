"""The mutation machinery (``verification.mutants``): a mutant applied in a fresh process is
seen by a test that checks the changed law, the same test passes unmutated (the control),
a from-imported name is replaced too, a bad name is a usage error, the catalogue is
well-formed, and ``growthref mutants`` lists and runs it."""

from __future__ import annotations

import dataclasses
import json
import os
import subprocess
import sys

import pytest

import verification.mutants as mutants
from reference.cli import main
from verification.mutants import runner
from verification.mutants.catalogue import ALIASES, EQUIVALENT, LAYERS

ROOT = runner.repository_root()
# a fast test that pins the BDF2 weights, and a mutant that perturbs them
PINNING_TEST = "tests/transport/test_timeint.py::test_formulas"
MUTANT = "bdf2-a0-x1.1"


def _python(code: str, mutant: str | None) -> subprocess.CompletedProcess:
    env = {k: v for k, v in os.environ.items() if k != mutants.ENV_VAR}
    if mutant:
        env[mutants.ENV_VAR] = mutant
    return subprocess.run([sys.executable, "-c", code], cwd=ROOT, env=env,
                          capture_output=True, text=True, timeout=120)


def test_the_plugin_applies_a_mutant_and_a_known_test_sees_it():
    out = runner.run_tests(MUTANT, [PINNING_TEST], root=ROOT)
    assert out["outcome"] == "killed" and out["killed"] is True
    assert out["killed_by"] == PINNING_TEST


def test_control_the_same_test_passes_unmutated():
    out = runner.run_tests(None, [PINNING_TEST], root=ROOT)
    assert out["outcome"] == "survived" and out["killed"] is False and out["killed_by"] is None


def test_a_name_imported_with_from_is_replaced_too():
    # reference.fluid does `from reference.kinematics import fluid_growth`: the mutant must
    # reach that copy, and leave everything alone without the variable
    code = ("import reference.fluid as f, reference.kinematics as k, numpy as np\n"
            "from verification.mutants import apply_requested\n"
            "apply_requested()\n"
            "print(f.fluid_growth is k.fluid_growth)\n"
            "Fgf = f.fluid_growth(np.array(800.0), rho0_f_sat=np.array(500.0), saturated=True)\n"
            "print(round(float(np.linalg.det(Fgf)), 12))")
    mutated, control = _python(code, "fluid-growth-dropped"), _python(code, None)
    assert mutated.returncode == 0 and control.returncode == 0, mutated.stderr + control.stderr
    assert mutated.stdout.split() == ["True", "1.0"]
    assert control.stdout.split() == ["True", "1.6"]


def test_an_unknown_mutant_is_a_usage_error_not_a_kill():
    out = runner.run_tests("no-such-mutant", [PINNING_TEST], root=ROOT)
    assert out["outcome"] == "error" and out["killed"] is None
    assert "no-such-mutant" in out["error"]


def test_the_catalogue_is_well_formed():
    table = mutants.by_name()                       # raises on a repeated name
    names = runner.study_names()
    assert 40 <= len(table) <= 80
    assert {m.layer for m in table.values()} == set(LAYERS)
    for m in table.values():
        assert m.tests, m.name
        for path in m.tests:
            assert (ROOT / path).is_file(), (m.name, path)
        for pattern in m.studies:
            assert runner.resolve_studies([pattern], names), (m.name, pattern)
        assert m.change and m.target.count(":") == 1, m.name
    for e in EQUIVALENT:
        assert e.name not in table and e.layer in LAYERS and len(e.proof) > 80
    assert not set(ALIASES) & set(table)


def test_score_counts_killed_over_non_equivalent():
    recs = [{"name": "a", "equivalent": False, "killed": True},
            {"name": "b", "equivalent": False, "killed": False},
            {"name": "c", "equivalent": False, "killed": None},
            {"name": "d", "equivalent": True, "killed": None}]
    assert runner.score(recs) == {"killed": 1, "non_equivalent": 3, "survived": ["b"],
                                  "errors": ["c"], "equivalent": 1}


def test_cli_lists_the_catalogue(capsys):
    assert main(["mutants", "--list"]) == 0
    out = capsys.readouterr().out.splitlines()
    assert len(out) == len(mutants.by_name()) + len(EQUIVALENT)
    assert any(line.startswith(MUTANT + " ") and " time " in line for line in out)
    assert main(["mutants", "--only", "no-such-mutant"]) == 2


def test_cli_runs_one_mutant_and_writes_json(tmp_path, monkeypatch, capsys):
    # the real mutant (the subprocesses apply it by name) mapped to one test and one
    # cheap study, to keep this under a minute
    m = dataclasses.replace(mutants.by_name()[MUTANT], tests=(PINNING_TEST,),
                            studies=("collagen-time-bdf2",))
    table = {MUTANT: m}
    monkeypatch.setattr(mutants, "by_name", lambda: table)
    monkeypatch.setattr(runner, "by_name", lambda: table)
    path = tmp_path / "mutants.json"
    assert main(["mutants", "--only", MUTANT, "--json", str(path)]) == 0
    rec = json.loads(path.read_text())
    (mut,) = rec["mutants"]
    assert {k: mut[k] for k in ("name", "layer", "killed", "equivalent", "killed_by")} == {
        "name": MUTANT, "layer": "time", "killed": True, "equivalent": False,
        "killed_by": PINNING_TEST}
    assert mut["studies_seeing"] == ["collagen-time-bdf2"]
    assert rec["score"]["killed"] == 1 and rec["provenance"]["package"] == "growthref"
    err = capsys.readouterr().err
    assert f"[1/1] {MUTANT}" in err and "killed" in err      # the row as it completes


@pytest.mark.parametrize("quiet", [False, True])
def test_cli_mutants_progress_on_stderr_and_quiet(monkeypatch, capsys, quiet):
    """Each mutant's row goes to standard error as it completes; --quiet: nothing there."""
    def fake_catalogue(only, *, quick, progress, studies_only=False, **dask):
        rec = {"name": MUTANT, "layer": "time", "killed": True, "equivalent": False,
               "killed_by": PINNING_TEST, "outcome": "killed", "wall_s": 0.0,
               "studies_seeing": None, "studies": []}
        progress(runner.format_row(rec, "[1/1] "))
        return {"mutants": [rec], "score": runner.score([rec]), "wall_s": 0.0}
    monkeypatch.setattr(runner, "run_catalogue", fake_catalogue)
    assert main(["mutants", "--only", MUTANT] + (["--quiet"] if quiet else [])) == 0
    out = capsys.readouterr()
    assert (f"[1/1] {MUTANT}" in out.err) is not quiet
    assert "killed 1 / 1" in out.out


@pytest.mark.parametrize("layer", LAYERS)
def test_every_layer_has_mutants(layer):
    assert sum(m.layer == layer for m in mutants.catalogue()) >= 4


def test_studies_only_counts_a_mutant_killed_when_a_study_sees_it(monkeypatch):
    """--studies-only: the mutant's studies alone; killed when one of them fails (here the
    BDF2 coefficient mutant against the collagen BDF2 time study), and --quick excludes it."""
    m = dataclasses.replace(mutants.by_name()[MUTANT], tests=(PINNING_TEST,),
                            studies=("collagen-time-bdf2",))
    monkeypatch.setattr(runner, "by_name", lambda: {MUTANT: m})
    out = runner.run_catalogue([MUTANT], studies_only=True)
    (rec,) = out["mutants"]
    assert rec["killed"] is True and rec["killed_by"] == "study collagen-time-bdf2"
    assert rec["studies_seeing"] == ["collagen-time-bdf2"] and "tests_wall_s" not in rec
    with pytest.raises(ValueError, match="exclude"):
        runner.run_catalogue([MUTANT], quick=True, studies_only=True)
    assert main(["mutants", "--quick", "--studies-only", "--only", MUTANT]) == 2
