"""The command line: every subcommand answers, the exit codes (0 passed, 1 failed its
criteria, 2 usage or bad input, 3 runtime failure), output paths checked before any
computation, ``--json -``, plot formats, progress, ``--version``."""

import json
import os
import subprocess
import sys

import pytest

from reference import __version__
from reference.cli import EXIT_FAILED, EXIT_OK, EXIT_RUNTIME, EXIT_USAGE, main
from verification.convergence import STUDIES, Level, Study, StudyResult, load_studies

from .synthetic import synthetic_study


def test_equations_lists_labels(capsys):
    assert main(["equations"]) == 0
    out = capsys.readouterr().out
    for label in ("(wlcmeq)", "(cavitation)", "(fluidflux)", "(enzymekineticseq)"):
        assert label in out, f"{label} missing from `growthref equations`"
    assert "depart from the printed form" in out


def test_converge_list(capsys):
    assert main(["converge", "--list"]) == 0
    assert capsys.readouterr().out.strip(), "no studies registered"


def test_converge_list_gives_each_study_its_measured_run_time(capsys):
    """Every registered study has a measured quick wall time in
    verification/data/study_times.json (a new study without one fails here), and the list
    prints it and the full form's (or '?' where the full form was not timed) in the
    study's row."""
    from verification.convergence import load_studies
    from verification.study_times import format_time, load_times

    times = load_times()
    names = list(load_studies())
    missing = [n for n in names if "quick_s" not in times.get(n, {})]
    assert not missing, f"no measured time for {missing}: python -m verification.study_times"
    assert main(["converge", "--list"]) == 0
    rows = {line.split()[0]: line for line in capsys.readouterr().out.splitlines()[1:]}
    for n in names:
        assert format_time(times[n]["quick_s"]) in rows[n]
        assert format_time(times[n].get("full_s")) in rows[n]
    assert format_time(None) == "?" and format_time(0.42) == "0.4 s"
    assert format_time(300.0) == "5.0 min" and format_time(9000.0) == "2.5 h"


def test_unknown_study_is_a_clear_error(capsys):
    assert main(["converge", "no-such-study"]) == 2
    assert "unknown study 'no-such-study'" in capsys.readouterr().err


def test_python_dash_m_reference():
    out = subprocess.run([sys.executable, "-m", "reference", "--help"], capture_output=True,
                         text=True, timeout=60)
    assert out.returncode == 0 and "growthref" in out.stdout


# ----------------------------------------------------------------- the contract

H = (0.5, 0.25, 0.125)


def _result(name: str, expected: float) -> StudyResult:
    return synthetic_study(H, lambda h: {"L2": h**2}, {"L2": expected}, {"L2": 0.1},
                           {"L2": 1.0}, name=name, equation="test")


@pytest.fixture
def fake_studies(monkeypatch):
    """Three registered studies that compute nothing: one meets its order (2), one does
    not (expects 3), one raises after two levels; ``calls`` records which ran."""
    load_studies()
    calls = []

    def passing(quick):
        calls.append("pass")
        return _result("fake-pass", 2.0)

    def failing(quick):
        calls.append("fail")
        return _result("fake-fail", 3.0)

    def crashing(quick):
        calls.append("crash")
        for h in H[:2]:
            Level(h=h, dt=None, dofs=1, errors={"L2": h}, wall_s=0.0)
        raise RuntimeError("Newton did not converge at level 2\nsecond line")

    for name, fn in (("fake-pass", passing), ("fake-fail", failing), ("fake-crash", crashing)):
        monkeypatch.setitem(STUDIES, name, Study(name, "test", fn, "a test study"))
    return calls


def test_version(capsys):
    assert main(["--version"]) == EXIT_OK
    assert capsys.readouterr().out.startswith(f"growthref {__version__}")
    out = subprocess.run([sys.executable, "-m", "reference", "--version"], capture_output=True,
                         text=True, timeout=60)
    assert out.returncode == 0 and out.stdout.startswith(f"growthref {__version__}")


def test_exit_codes_0_1_3(fake_studies, tmp_path, capsys):
    assert main(["converge", "fake-pass", "--quiet"]) == EXIT_OK
    assert main(["converge", "fake-fail", "--quiet"]) == EXIT_FAILED
    capsys.readouterr()
    assert main(["converge", "fake-crash", "--quiet"]) == EXIT_RUNTIME
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["growthref: converge fake-crash failed: RuntimeError: Newton did not "
                   "converge at level 2 (--traceback for details)"]
    with pytest.raises(RuntimeError):
        main(["--traceback", "converge", "fake-crash", "--quiet"])


@pytest.mark.parametrize("argv", [["converge", "no-such"], ["run", "no-such"],
                                  ["converge", "fake-pass", "--bogus"], ["frobnicate"],
                                  ["run", "uniaxial", "--out", "d"]])
def test_exit_code_2_for_usage(argv, fake_studies, capsys):
    assert main(argv) == EXIT_USAGE
    assert capsys.readouterr().err.strip()
    assert not fake_studies


def _bad_paths(tmp_path):
    (tmp_path / "a_file").write_text("x")
    (tmp_path / "a_dir").mkdir()
    return [(["--json", str(tmp_path / "a_dir")], "a_dir"),
            (["--plot", str(tmp_path / "a_dir")], "a_dir"),
            (["--plot", str(tmp_path / "plot.jpg")], "plot.jpg"),
            (["--plot", str(tmp_path / "plot")], "plot"),
            (["--plot", "-"], "-"),
            (["--json", str(tmp_path / "a_file" / "r.json")], "a_file"),
            (["--json", str(tmp_path / "same.png"), "--plot", str(tmp_path / "same.png")],
             "same.png")]


def test_bad_output_paths_exit_2_before_computing(fake_studies, tmp_path, capsys):
    for options, culprit in _bad_paths(tmp_path):
        assert main(["converge", "fake-pass", *options]) == EXIT_USAGE, options
        err = capsys.readouterr().err
        assert culprit in err and "Traceback" not in err, (options, err)
    assert not fake_studies                              # nothing ran
    # negative control: good paths pass the same checks (a missing directory is made)
    good = ["--json", str(tmp_path / "new" / "r.json"), "--plot", str(tmp_path / "r.svg")]
    assert main(["converge", "fake-pass", "--quiet", *good]) == EXIT_OK
    assert fake_studies == ["pass"]


@pytest.mark.skipif(os.geteuid() == 0 if hasattr(os, "geteuid") else True,
                    reason="root writes to any directory")
def test_unwritable_directory_exits_2(fake_studies, tmp_path, capsys):
    locked = tmp_path / "locked"
    locked.mkdir(mode=0o500)
    try:
        assert main(["converge", "fake-pass", "--json", str(locked / "r.json")]) == EXIT_USAGE
    finally:
        locked.chmod(0o700)
    assert "cannot write" in capsys.readouterr().err and not fake_studies


@pytest.mark.skipif(not os.path.isdir("/proc/self"), reason="needs Linux /proc")
def test_unwritable_filesystem_exits_2(fake_studies, capsys):
    assert main(["converge", "fake-pass", "--json", "/proc/growthref/r.json"]) == EXIT_USAGE
    assert "/proc/growthref/r.json" in capsys.readouterr().err and not fake_studies


def test_json_to_stdout_and_plot_formats(fake_studies, tmp_path, capsys):
    magic = {".png": b"\x89PNG", ".pdf": b"%PDF", ".svg": b"<?xml"}
    for ext, head in magic.items():
        plot = tmp_path / f"plot{ext}"
        assert main(["converge", "fake-pass", "--quiet", "--json", "-",
                     "--plot", str(plot)]) == EXIT_OK
        cap = capsys.readouterr()
        record = json.loads(cap.out)                     # stdout holds the record alone
        assert record["study"] == "fake-pass" and record["passed"] is True
        assert "git_revision" in record["provenance"]
        assert "observed" in cap.err                     # the table went to stderr
        assert plot.read_bytes().startswith(head), ext


def test_progress_rows_as_levels_complete_and_quiet(fake_studies, capsys):
    assert main(["converge", "fake-crash"]) == EXIT_RUNTIME
    err = capsys.readouterr().err
    rows = [line.split()[0] for line in err.splitlines() if line[:3].strip().isdigit()]
    assert rows == ["0", "1"], err                       # a failed run shows how far it got
    assert main(["converge", "fake-crash", "--quiet"]) == EXIT_RUNTIME
    err = capsys.readouterr().err
    assert not [line for line in err.splitlines() if line[:3].strip().isdigit()]


def test_a_real_study_end_to_end(tmp_path, capsys):
    path = tmp_path / "out" / "collagen.json"
    assert main(["converge", "collagen-time-bdf2", "--quick", "--json", str(path)]) == EXIT_OK
    cap = capsys.readouterr()
    assert "passed: True" in cap.out and f"wrote {path}" in cap.out
    rec = json.loads(path.read_text())
    assert rec["provenance"]["dependencies"]["numpy"]
    assert oct(path.stat().st_mode & 0o777) == oct(0o666 & ~_umask())


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def test_run_uniaxial_prints_a_summary_and_files_the_rest(tmp_path, capsys):
    j, c = tmp_path / "u.json", tmp_path / "u.csv"
    assert main(["run", "uniaxial", "--quick", "--quiet", "--json", str(j),
                 "--csv", str(c)]) == EXIT_OK
    out = capsys.readouterr().out.strip().splitlines()
    assert len(out) <= 20 and "PASS" in out[-3]
    rows = c.read_text().splitlines()
    assert sum("fe-" in r for r in rows) >= 20          # every FE point is in the CSV
    assert json.loads(j.read_text())["results"][0]["fe"]


# ------------------------------------------------------------------ scene files
def test_run_list_names_every_scene_file_with_its_run_time(capsys):
    from verification.paper_scenes import scene_files

    assert main(["run", "--list"]) == 0
    out = capsys.readouterr().out
    for name in scene_files():
        assert name in out
    assert "uniaxial" in out and "about" in out


@pytest.mark.parametrize("argv,names", [
    (["--set", "mesh.n_r=x"], ["mesh.n_r", "int"]),
    (["--set", "mesh.nr=3"], ["mesh.nr", "unknown key"]),
    (["--json", "x.json"], ["--json", "--out DIR"]),
])
def test_run_scene_bad_input_exits_2_before_computing(tmp_path, capsys, argv, names):
    out = tmp_path / "o"
    assert main(["run", "constriction-upper", "--quick", "--out", str(out), *argv]) == 2
    err = capsys.readouterr().err
    for n in names:
        assert n in err
    assert not out.exists() or not any(out.iterdir())


def test_run_scene_quick_then_resume_and_refusals(tmp_path, capsys):
    out = tmp_path / "o"
    assert main(["run", "constriction-upper", "--quick", "--quiet", "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "vertical_flux_reference" in text and f"wrote {out}/" in text
    assert (out / "summary.json").exists()
    # a second run into the same directory: refused (2), naming --resume
    assert main(["run", "constriction-upper", "--quick", "--quiet", "--out", str(out)]) == 2
    assert "--resume" in capsys.readouterr().err
    # resuming with other parameters: refused (2)
    assert main(["run", "constriction-upper", "--quick", "--quiet", "--resume", str(out),
                 "--set", "model.D_f=2e-14"]) == 2
    assert "other parameters" in capsys.readouterr().err
    assert main(["run", "constriction-upper", "--quick", "--quiet", "--resume", str(out)]) == 0
    assert main(["run", "constriction-upper", "--resume", str(tmp_path / "none")]) == 2


def test_run_scene_convergence_adds_a_band_per_headline(tmp_path, capsys):
    """--convergence: the mesh halved and doubled, a GCI band per scalar headline; the top
    displacement converges (observed order > 0 and a band below 1 % of it)."""
    out = tmp_path / "o"
    argv = ["run", "constriction-upper", "--quick", "--quiet", "--out", str(out),
            "--set", "mesh.n_r=2", "--set", "mesh.n_z=6", "--set", "time.t_end=1.0",
            "--set", "time.output_times=[0.0, 1.0]", "--convergence"]
    assert main(argv) == 0
    assert "GCI" in capsys.readouterr().out
    s = json.loads((out / "summary.json").read_text())
    assert s["bands"]["levels"] == {"n_r": [1, 2, 4], "n_z": [3, 6, 12]}
    b = s["bands"]["quantities"]["top_uz_centre_end_of_ramp_m"]
    assert b["converging"] and b["order"] > 0
    assert b["band"] < 1e-2 * abs(b["values"][2])
    assert (out / "levels" / "x2" / "summary.json").exists()


def _readme_section(heading: str) -> str:
    from pathlib import Path

    text = (Path(__file__).resolve().parents[1] / "README.md").read_text()
    section = text[text.index(f"\n## {heading}\n"):]
    return section[:section.find("\n## ", 1)]


def test_readme_states_the_exit_codes(monkeypatch, capsys):
    """README.md's exit-code table is the code's: the codes of reference.cli and 130 for an
    interrupted run (checked by interrupting one), each with its meaning; and its command
    block shows every subcommand of the parser with every option."""
    import argparse
    import re

    import reference.cli as cli

    section = _readme_section("Command line")
    table = section[section.index("Exit codes:"):]
    rows = dict(re.findall(r"^\| (\d+) \| (.+) \|$", table, re.MULTILINE))
    assert {EXIT_OK, EXIT_FAILED, EXIT_USAGE, EXIT_RUNTIME} == {0, 1, 2, 3}
    assert set(map(int, rows)) == {EXIT_OK, EXIT_FAILED, EXIT_USAGE, EXIT_RUNTIME, 130}
    for code, word in ((EXIT_OK, "success"), (EXIT_FAILED, "failed"), (EXIT_USAGE, "usage"),
                       (EXIT_RUNTIME, "runtime"), (130, "interrupted")):
        assert word in rows[str(code)].lower(), (code, rows[str(code)])

    def interrupted(args):
        raise KeyboardInterrupt
    monkeypatch.setattr(cli, "_cmd_equations", interrupted)
    assert main(["equations"]) == 130
    assert "interrupted" in capsys.readouterr().err

    block = section[section.index("```text\n") + 8:]
    lines = block[:block.index("```")].splitlines()
    parser = cli._parser()
    (sub,) = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    top = [o for a in parser._actions for o in a.option_strings if o not in ("-h", "--help")]
    missing = [o for o in top if not any(ln.startswith(f"growthref {o}") for ln in lines)]
    for name, p in sub.choices.items():
        mine = [ln for ln in lines if ln.startswith(f"growthref {name} ") or
                ln == f"growthref {name}" or ln.startswith(f"growthref {name}  ")]
        if not mine:
            missing.append(name)
            continue
        for a in p._actions:
            shown = [o for o in a.option_strings if o not in ("-h", "--help")]
            shown += list(a.choices or ()) if not a.option_strings else []
            missing += [f"{name} {o}" for o in shown if not any(o in ln for ln in mine)]
    assert not missing, f"README.md's command block lacks {missing}"
