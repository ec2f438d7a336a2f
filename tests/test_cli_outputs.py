"""Every command checks its output paths before it computes anything: a path that is a
directory, an unknown plot format, an --out that is a file exit 2 at once naming the path
(the entry that would compute is replaced by one that fails the test if reached)."""

from __future__ import annotations

import json

import pytest

from reference.cli import EXIT_USAGE, main


def _forbid(monkeypatch, target: str, attr: str):
    import importlib

    mod = importlib.import_module(target)

    def computed(*a, **k):
        raise AssertionError(f"{target}.{attr} ran before the output check")
    monkeypatch.setattr(mod, attr, computed)


@pytest.fixture
def paths(tmp_path):
    (tmp_path / "adir").mkdir()
    (tmp_path / "afile").write_text("x")
    return tmp_path


CASES = {   # argv (paths: {d} a directory, {f} a file, {p} the directory of both), entry
    "run uniaxial --csv DIR": (["run", "uniaxial", "--quick", "--csv", "{d}"],
                               ("verification.scenes", "SCENES"), "{d}"),
    "crosscheck --plot .gif": (["crosscheck", "fipy", "--quick", "--plot", "{p}/x.gif"],
                               ("verification.fipy_crosscheck", "main"), "x.gif"),
    "compare --plot .bmp": (["compare", "{f}", "--against", "solute-1d-p1-diffusive",
                             "--plot", "{p}/q.bmp"],
                            ("verification.compare", "read_result"), "q.bmp"),
    "run scene --out FILE": (["run", "constriction-upper", "--quick", "--out", "{f}"],
                             ("verification.paper_scenes", "run_scene"), "{f}"),
    "mms export --out FILE": (["mms", "export", "solute-1d-p1-diffusive", "--out", "{f}"],
                              ("verification.mms_export", "export"), "{f}"),
    "mutants --json DIR": (["mutants", "--quick", "--only", "collagen-beta-x1.1", "--json",
                            "{d}"], ("verification.mutants.runner", "run_catalogue"), "{d}"),
    "converge --json DIR": (["converge", "solute-1d-p1-diffusive", "--json", "{d}"],
                            ("verification.convergence", "observe_levels"), "{d}"),
    "reference --json DIR": (["reference", "bolus", "--json", "{d}"],
                             ("verification.schemas", "tagged"), "{d}"),
}


@pytest.mark.parametrize("case", list(CASES))
def test_every_command_checks_its_output_paths_first(case, paths, monkeypatch, capsys):
    argv, (module, attr), named = CASES[case]
    fill = {"d": str(paths / "adir"), "f": str(paths / "afile"), "p": str(paths)}
    argv = [a.format(**fill) for a in argv]
    if module != "verification.scenes":
        _forbid(monkeypatch, module, attr)
    code = main(argv)
    err = capsys.readouterr().err
    assert code == EXIT_USAGE, err
    assert named.format(**fill) in err, err


def test_crosscheck_json_dash_writes_only_the_record(monkeypatch, capsys):
    """``--json -``: standard output holds the JSON record alone (the cross-check's own
    lines go to standard error)."""
    import verification.fipy_crosscheck as fc

    def fake_main(*, json_path, plot_path, quick, progress):
        print("a progress line")
        from verification.convergence import write_json_atomic
        write_json_atomic(json_path, {"cases": [], "passed": True})
        return 0
    monkeypatch.setattr(fc, "main", fake_main)
    assert main(["crosscheck", "fipy", "--quick", "--json", "-"]) == 0
    out = capsys.readouterr()
    assert json.loads(out.out) == {"cases": [], "passed": True}
    assert "a progress line" in out.err


@pytest.mark.parametrize("quiet", [False, True])
def test_scene_progress_on_stderr_and_quiet(quiet, tmp_path, capsys):
    """A scene run counts its steps on standard error; --quiet: none (one quick step)."""
    argv = ["run", "constriction-upper", "--quick", "--set", "time.t_end=0.25",
            "--set", "time.output_times=[0.25]", "--set", "time.figure_time=0.25",
            "--out", str(tmp_path / "out")] + (["--quiet"] if quiet else [])
    assert main(argv) == 0
    err = capsys.readouterr().err
    assert ("step" in err) is not quiet, err
    assert (tmp_path / "out" / "summary.json").is_file()
