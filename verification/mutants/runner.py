"""Run the mutation catalogue: each mutant against its mapped tests and its studies.

Per mutant, in fresh subprocesses with ``GROWTHREF_MUTANT`` set:

1. ``python -m pytest -x -q -p no:cacheprovider -rfE FILES`` on the test files mapped to
   it: *killed* when a test fails or errors (the first one is ``killed_by``), *survived*
   when every test passes; any other outcome (a usage or internal error, a timeout) is
   reported as such and counts as neither.
2. (unless ``quick``) the quick form of every study it maps to
   (``verification.convergence.load_studies()[name].run(quick=True)``), in one process
   (``python -m verification.mutants.runner --studies OUT NAME ...``): a study *sees* the
   mutant when it fails its criteria or raises.

The score is killed / non-equivalent (the mutants of
:data:`verification.mutants.catalogue.EQUIVALENT` are listed with their proofs, not run).
"""

from __future__ import annotations

import fnmatch
import json
import os
import re
import subprocess
import sys
import tempfile
import time
import traceback
from collections.abc import Callable, Iterable
from pathlib import Path

from verification.mutants.catalogue import EQUIVALENT, Mutant, by_name
from verification.mutants.patching import ENV_VAR

TEST_TIMEOUT = 1800.0    # s per mutant's test run (a hung solver is reported, not waited for)
STUDY_TIMEOUT = 3600.0   # s per mutant's studies
_FIRST_FAILURE = re.compile(r"^(FAILED|ERROR) (\S+)(?: - (.*))?$", re.MULTILINE)


def repository_root() -> Path:
    """The checkout holding ``tests/`` next to the ``verification`` package."""
    import verification

    root = Path(verification.__file__).resolve().parent.parent
    if not (root / "tests" / "conftest.py").is_file():
        raise FileNotFoundError(f"no tests/conftest.py under {root}: mutants run against a "
                                f"source checkout")
    return root


def study_names() -> list[str]:
    """Every registered study name (``growthref converge --list``)."""
    from verification.convergence import load_studies

    return list(load_studies())


def resolve_studies(patterns: Iterable[str], names: Iterable[str]) -> list[str]:
    """The study names matching any of ``patterns`` (fnmatch), in registry order."""
    patterns = tuple(patterns)
    return [n for n in names if any(fnmatch.fnmatchcase(n, p) for p in patterns)]


def _env(name: str | None) -> dict[str, str]:
    env = {**os.environ, "OMP_NUM_THREADS": os.environ.get("OMP_NUM_THREADS", "1")}
    env.pop(ENV_VAR, None)
    if name:
        env[ENV_VAR] = name
    return env


def _first_failure_message(junit: str) -> str:
    """The message of the first failing or erroring test case of a junit XML file."""
    import xml.etree.ElementTree as ET

    try:
        tree = ET.parse(junit)
    except (OSError, ET.ParseError):
        return ""
    for case in tree.iter("testcase"):
        for tag in ("failure", "error"):
            node = case.find(tag)
            if node is not None:
                msg = node.get("message") or (node.text or "").strip().splitlines()[-1:][0]
                msg = re.sub(r" at 0x[0-9a-fA-F]+", "", msg)     # object addresses vary
                return " ".join(msg.split())[:400]
    return ""


def run_tests(mutant: str | None, files: Iterable[str], *, root: Path | None = None,
              timeout: float = TEST_TIMEOUT) -> dict:
    """The mapped test files under ``mutant`` (None: the unmutated control).

    Returns {"killed": bool | None, "killed_by": str | None, "reason", "returncode",
    "wall_s", "outcome": "killed" | "survived" | "error" | "timeout"}.
    """
    root = root or repository_root()
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="growthref-mutant-") as tmp:
        junit = os.path.join(tmp, "junit.xml")
        cmd = [sys.executable, "-m", "pytest", "-x", "-q", "-p", "no:cacheprovider", "-rfE",
               f"--junitxml={junit}", *files]
        try:
            out = subprocess.run(cmd, cwd=root, env=_env(mutant), capture_output=True,
                                 text=True, timeout=timeout)
        except subprocess.TimeoutExpired:
            return {"killed": True, "killed_by": f"timeout after {timeout:.0f} s",
                    "reason": "timeout", "returncode": None,
                    "wall_s": time.perf_counter() - t0, "outcome": "timeout"}
        reason = _first_failure_message(junit)
    wall = time.perf_counter() - t0
    first = _FIRST_FAILURE.search(out.stdout)
    rec = {"returncode": out.returncode, "wall_s": wall}
    if out.returncode == 0:
        return {**rec, "killed": False, "killed_by": None, "outcome": "survived"}
    if out.returncode in (1, 2) and first:
        where = first.group(2) + (" (collection)" if "::" not in first.group(2) else "")
        return {**rec, "killed": True, "killed_by": where, "outcome": "killed",
                "reason": reason or (first.group(3) or "")[:400]}
    tail = (out.stdout + out.stderr).strip().splitlines()[-5:]
    return {**rec, "killed": None, "killed_by": None, "outcome": "error",
            "error": " | ".join(tail)}


def run_studies(mutant: str | None, studies: list[str], *,
                timeout: float = STUDY_TIMEOUT) -> dict:
    """The quick forms of ``studies`` under ``mutant`` in one fresh process.

    Returns {"studies_seeing": [...], "studies_blind": [...], "results": {name: {...}},
    "wall_s"}; a study sees the mutant when it fails or raises."""
    if not studies:
        return {"studies_seeing": [], "studies_blind": [], "results": {}, "wall_s": 0.0}
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="growthref-mutant-") as tmp:
        out_path = os.path.join(tmp, "studies.json")
        cmd = [sys.executable, "-m", "verification.mutants.runner", "--studies", out_path,
               *studies]
        try:
            proc = subprocess.run(cmd, env=_env(mutant), capture_output=True, text=True,
                                  timeout=timeout)
        except subprocess.TimeoutExpired:
            results = {s: {"passed": False, "error": f"timeout after {timeout:.0f} s"}
                       for s in studies}
        else:
            if proc.returncode != 0 or not os.path.exists(out_path):
                tail = (proc.stdout + proc.stderr).strip().splitlines()[-3:]
                raise RuntimeError(f"studies of mutant {mutant!r} did not run: "
                                   + " | ".join(tail))
            with open(out_path) as fh:
                results = json.load(fh)
    seeing = [s for s in studies if not results[s]["passed"]]
    return {"studies_seeing": seeing, "studies_blind": [s for s in studies if s not in seeing],
            "results": results, "wall_s": time.perf_counter() - t0}


def _study_records(names: list[str]) -> dict:
    """Run the quick form of each study here (the mutant already applied); per study
    {"passed", "observed_order", "finest", "cap", "failing", "error"}."""
    from verification.convergence import load_studies

    table = load_studies()
    out = {}
    for name in names:
        t0 = time.perf_counter()
        try:
            r = table[name].run(quick=True)
        except Exception as exc:       # a study that breaks under the mutant sees it
            out[name] = {"passed": False, "error": f"{type(exc).__name__}: {exc}",
                         "wall_s": time.perf_counter() - t0}
            continue
        norms = list(r.expected_order)
        out[name] = {"passed": bool(r.passed), "error": None,
                     "observed_order": {k: float(v) for k, v in r.observed_order.items()},
                     "expected_order": dict(r.expected_order),
                     "finest": {k: r.finest_error(k) for k in norms},
                     "cap": {k: (float(r.finest_cap[k]) if k in r.finest_cap else None)
                             for k in norms},
                     "failing": sorted(r.failing_norms()),
                     "wall_s": time.perf_counter() - t0}
    return out


def mutant_record(m: Mutant, names: list[str], *, quick: bool, root: Path,
                  test_timeout: float = TEST_TIMEOUT, studies_only: bool = False) -> dict:
    """Tests and (unless ``quick``) studies of one mutant. ``studies_only``: the studies
    alone, and the mutant counts as killed when one of them sees it."""
    studies = resolve_studies(m.studies, names)
    if studies_only:
        st = run_studies(m.name, studies)
        seeing = st["studies_seeing"]
        return {"name": m.name, "layer": m.layer, "target": m.target, "change": m.change,
                "equivalent": False, "killed": bool(seeing),
                "killed_by": f"study {seeing[0]}" if seeing else None,
                "outcome": ("killed" if seeing else "survived" if studies else "no studies")
                           + " (studies)",
                "tests": list(m.tests), "studies": studies, "studies_seeing": seeing,
                "studies_blind": st["studies_blind"], "study_results": st["results"],
                "studies_wall_s": st["wall_s"]}
    tests = run_tests(m.name, m.tests, root=root, timeout=test_timeout)
    rec = {"name": m.name, "layer": m.layer, "target": m.target, "change": m.change,
           "equivalent": False, "killed": tests["killed"], "killed_by": tests["killed_by"],
           "outcome": tests["outcome"], "tests": list(m.tests), "tests_wall_s": tests["wall_s"],
           "studies": studies, "studies_seeing": None, "studies_blind": None}
    for key in ("error", "reason"):
        if key in tests:
            rec[key] = tests[key]
    if not quick:
        st = run_studies(m.name, studies)
        rec.update(studies_seeing=st["studies_seeing"], studies_blind=st["studies_blind"],
                   study_results=st["results"], studies_wall_s=st["wall_s"])
    return rec


def equivalent_records() -> list[dict]:
    return [{"name": e.name, "layer": e.layer, "change": e.change, "equivalent": True,
             "killed": None, "killed_by": None, "proof": e.proof, "studies_seeing": None}
            for e in EQUIVALENT]


def score(records: list[dict]) -> dict:
    """killed / non-equivalent, and the survivors and errors by name."""
    run = [r for r in records if not r["equivalent"]]
    killed = [r["name"] for r in run if r["killed"] is True]
    survived = [r["name"] for r in run if r["killed"] is False]
    errors = [r["name"] for r in run if r["killed"] is None]
    return {"killed": len(killed), "non_equivalent": len(run), "survived": survived,
            "errors": errors, "equivalent": sum(r["equivalent"] for r in records)}


def record_by_name(name: str, all_studies: list[str], quick: bool, root: str,
                   test_timeout: float, studies_only: bool) -> dict:
    """:func:`mutant_record` of the catalogue's mutant ``name`` (a dask task: the mutant's
    patch functions are looked up where it runs, not shipped)."""
    return mutant_record(by_name()[name], all_studies, quick=quick, root=Path(root),
                         test_timeout=test_timeout, studies_only=studies_only)


def run_catalogue(only: Iterable[str] | None = None, *, quick: bool = False,
                  progress: Callable[[str], None] | None = None,
                  test_timeout: float = TEST_TIMEOUT, studies_only: bool = False,
                  scheduler: str | None = None, workers: int | None = None) -> dict:
    """Run the catalogue (or the mutants ``only``); the JSON record of ``--json``.
    ``studies_only``: each mutant against the quick forms of its studies alone.
    ``scheduler`` / ``workers``: each mutant a task on dask.distributed
    (``verification.distributed.map_tasks``); every mutant still runs its tests and
    studies in fresh subprocesses, so the records are those of a serial run."""
    if quick and studies_only:
        raise ValueError("quick (tests only) and studies_only exclude each other")
    from verification.provenance import provenance, running_revision

    table = by_name()
    names = list(only) if only else list(table)
    unknown = [n for n in names if n not in table]
    if unknown:
        raise KeyError(f"unknown mutants {unknown}")
    running_revision()
    root = repository_root()
    all_studies = [] if quick else study_names()
    t0 = time.perf_counter()
    from verification.distributed import map_tasks

    finished = []

    def done(i, rec):
        finished.append(i)
        if progress:
            progress(format_row(rec, f"[{len(finished)}/{len(names)}] "))
    records, _ = map_tasks(record_by_name,
                           [(n, all_studies, quick, str(root), test_timeout, studies_only)
                            for n in names], scheduler=scheduler, workers=workers,
                           keys=[f"mutant-{n}" for n in names], done=done)
    if not only:
        records += equivalent_records()
    return {"mutants": records, "score": score(records), "wall_s": time.perf_counter() - t0,
            "provenance": provenance(command="mutants", quick=quick, studies_only=studies_only,
                                     only=list(only or []))}


def format_row(rec: dict, prefix: str = "") -> str:
    """One line per mutant: outcome, the test that killed it, the studies that saw it."""
    if rec["equivalent"]:
        return f"{prefix}{rec['name']:<36} equivalent"
    state = {True: "killed", False: "SURVIVED", None: rec.get("outcome", "error").upper()}
    line = (f"{prefix}{rec['name']:<36} {state[rec['killed']]:<8} "
            f"{rec['killed_by'] or rec.get('error', '-')}")
    if rec["studies_seeing"] is not None:
        line += (f"  studies seeing {len(rec['studies_seeing'])}/{len(rec['studies'])}"
                 + (f": {', '.join(rec['studies_seeing'])}" if rec["studies_seeing"] else ""))
    return line


def listing() -> list[str]:
    """``growthref mutants --list``: name, layer, what it changes; then the equivalent ones."""
    lines = [f"{m.name:<36} {m.layer:<10} {m.change}" for m in by_name().values()]
    lines += [f"{e.name:<36} {e.layer:<10} EQUIVALENT: {e.change}" for e in EQUIVALENT]
    return lines


def _studies_main(out: str, names: list[str]) -> int:
    """The study subprocess: apply the mutant of the environment, run, write JSON."""
    from verification.mutants import apply_requested

    apply_requested()
    try:
        results = _study_records(names)
    except Exception:                  # pragma: no cover - reported by the parent
        traceback.print_exc()
        return 3
    from reference.atomic import atomic_path

    with atomic_path(out) as tmp, open(tmp, "w") as fh:
        json.dump(results, fh, indent=1)
    return 0


if __name__ == "__main__":
    if len(sys.argv) >= 3 and sys.argv[1] == "--studies":
        sys.exit(_studies_main(sys.argv[2], sys.argv[3:]))
    print("usage: python -m verification.mutants.runner --studies OUT STUDY ... "
          "(or `growthref mutants`)", file=sys.stderr)
    sys.exit(2)
