"""The ``growthref`` command line.

    growthref --version
    growthref equations                 every implemented equation, its label, module, function
    growthref converge --list           the registered convergence studies
    growthref converge STUDY [--quick] [--json PATH|-] [--plot PATH] [--quiet]
    growthref converge --all|--only STUDY... [--quick] [--workers N | --scheduler ADDR]
                       [--json PATH|-]
    growthref crosscheck fipy [--quick] [--json PATH|-] [--plot PATH]
    growthref run --list                the scenes: the paper's examples and checks of the laws
    growthref run NAME|FILE.toml [--set GROUP.KEY=VALUE ...] [--quick] [--out DIR]
                  [--resume DIR] [--convergence [--workers N | --scheduler ADDR]] [--quiet]
    growthref run uniaxial [--quick] [--json PATH|-] [--csv PATH] [--plot PATH] [--quiet]
    growthref run confined-compression [--quick] --out DIR
    growthref reference --list | NAME [--json PATH|-]
    growthref compare RESULT [RESULT ...] --against STUDY|crosscheck:CASE|scene:DIR
                  [--field NAME=OURS[:UNIT] ...] [--time T] [--tol T] [--json PATH|-] [--plot PATH]
    growthref mms export --list | STUDY [--format json|python|c] --out DIR
                                        a study's manufactured problem, for other codes
    growthref mutants --list | [--quick | --studies-only] [--only NAME ...] [--json PATH]
                  [--quiet] [--workers N | --scheduler ADDR]
                                        the mutation catalogue and its kill score

Exit codes: 0 success; 1 a study, scene or cross-check ran and failed its criteria;
2 usage or bad input (unknown name, bad option, an output path that cannot be written,
checked before anything is computed); 3 a solver or runtime failure during the run.
Plots are PNG, PDF or SVG by extension; ``--json -`` writes the record to standard output
and everything else to standard error. Progress goes to standard error (``--quiet``: none).
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import sys
import tempfile

EXIT_OK = 0
EXIT_FAILED = 1      # ran, and failed its criteria
EXIT_USAGE = 2       # usage or bad input
EXIT_RUNTIME = 3     # a solver or runtime failure during the run

PLOT_EXTENSIONS = (".png", ".pdf", ".svg")   # = verification.convergence.PLOT_FORMATS


class UsageError(Exception):
    """Bad input on the command line (exit code 2)."""


def _version() -> str:
    from reference import __version__

    line = f"growthref {__version__}"
    try:
        from verification.provenance import running_revision

        rev = running_revision()
    except Exception:                        # the version must print whatever else fails
        return line
    if rev["git_revision"]:
        line += f" (git {rev['git_revision'][:12]}{', modified' if rev['git_dirty'] else ''})"
    return line


class _VersionAction(argparse.Action):
    def __init__(self, option_strings, dest, **kwargs):
        super().__init__(option_strings, dest, nargs=0, help="print the version and exit")

    def __call__(self, parser, namespace, values, option_string=None):
        print(_version())
        parser.exit(EXIT_OK)


# ----------------------------------------------------------------- output paths


def _nearest_existing(directory: str) -> str:
    while not os.path.exists(directory):
        parent = os.path.dirname(directory)
        if parent == directory:
            break
        directory = parent
    return directory


def _check_directory_writable(directory: str, option: str, path: str) -> None:
    """``directory`` (created on write if missing) can be written."""
    base = _nearest_existing(os.path.abspath(directory))
    if not os.path.isdir(base):
        raise UsageError(f"{option} {path}: {base} is not a directory")
    try:                                     # a probe: permissions, read-only mounts
        with tempfile.TemporaryFile(dir=base):
            pass
    except OSError as exc:
        raise UsageError(f"{option} {path}: cannot write to the directory {base} "
                         f"({exc.strerror or exc})") from None


def check_output_file(path: str | None, option: str, *, extensions=None,
                      stdout: bool = False) -> None:
    """Raise :class:`UsageError` naming ``path`` unless a file can be written there:
    not a directory, its directory writable (or creatable), its extension among
    ``extensions``; ``-`` (standard output) only where ``stdout``."""
    if path is None:
        return
    if path == "-":
        if stdout:
            return
        raise UsageError(f"{option} -: only --json can write to standard output")
    if not path or path.endswith(os.sep) or os.path.isdir(path):
        raise UsageError(f"{option} {path}: is a directory, not a file")
    if extensions is not None:
        ext = os.path.splitext(path)[1].lower()
        if ext not in extensions:
            raise UsageError(f"{option} {path}: unknown format {ext or '(no extension)'!r}; "
                             f"the format follows the extension: {', '.join(extensions)}")
    _check_directory_writable(os.path.dirname(os.path.abspath(path)), option, path)


def check_output_dir(path: str | None, option: str) -> None:
    """Raise :class:`UsageError` naming ``path`` unless it is (or can be made) a writable
    directory."""
    if path is None:
        return
    if os.path.exists(path) and not os.path.isdir(path):
        raise UsageError(f"{option} {path}: exists and is not a directory")
    _check_directory_writable(path, option, path)


def _check_outputs(args: argparse.Namespace) -> None:
    check_output_file(getattr(args, "json", None), "--json", stdout=True)
    check_output_file(getattr(args, "plot", None), "--plot", extensions=PLOT_EXTENSIONS)
    check_output_file(getattr(args, "csv", None), "--csv")
    check_output_dir(getattr(args, "out", None), "--out")
    paths = [(o, os.path.abspath(p)) for o in ("json", "plot", "csv")
             if (p := getattr(args, o, None)) not in (None, "-")]
    seen: dict[str, str] = {}
    for option, p in paths:
        if p in seen:
            raise UsageError(f"--{seen[p]} and --{option} name the same file {p}")
        seen[p] = option


@contextlib.contextmanager
def _record_streams(json_path: str | None):
    """With ``--json -``: the record to standard output, every other line to standard
    error."""
    if json_path != "-":
        yield
        return
    from verification.convergence import records_to

    with records_to(sys.stdout), contextlib.redirect_stdout(sys.stderr):
        yield


def _wrote(path: str) -> None:
    if path != "-":
        print(f"wrote {path}")


# ----------------------------------------------------------------- commands


def _cmd_equations(args: argparse.Namespace) -> int:
    from reference.registry import all_equations

    eqs = all_equations()
    w_label = max([len(e.label) for e in eqs] + [5]) + 2
    w_mod = max([len(e.module) for e in eqs] + [6])
    print(f"{'label':<{w_label}} {'module':<{w_mod}} {'function':<44} departs  description")
    for e in eqs:
        label = f"({e.label})" if e.label else "-"
        dep = f"yes {e.reading}" if e.departs else (e.reading or "")
        print(f"{label:<{w_label}} {e.module:<{w_mod}} {e.function:<44} {dep:<8} {e.name}")
    n_dep = sum(e.departs for e in eqs)
    print(f"\n{len(eqs)} equations; {n_dep} depart from the printed form "
          "(see docs/interpretation.md)")
    return EXIT_OK


class _LevelProgress:
    """Each completed level of a study on standard error: a tqdm counter (on a terminal)
    and the level's table row, so a killed run shows how far it got."""

    def __init__(self, study: str, quiet: bool):
        from tqdm import tqdm

        self.quiet, self.norms, self.n = quiet, None, 0
        self.bar = tqdm(desc=study, unit="level", file=sys.stderr, leave=False,
                        disable=True if quiet else None)

    def __call__(self, level) -> None:
        from verification.convergence import level_header, level_row

        if self.quiet:
            return
        if self.norms is None:
            self.norms = list(level.errors)
            self.bar.write(level_header(self.norms), file=sys.stderr)
        self.bar.write(level_row(self.n, level, self.norms), file=sys.stderr)
        self.n += 1
        self.bar.update()

    def close(self) -> None:
        self.bar.close()


class _ItemProgress:
    """Each completed item of a long command (a mutant, ...) on standard error: a tqdm bar
    (on a terminal) and the item's line, so a killed run shows how far it got."""

    def __init__(self, desc: str, total: int, unit: str, quiet: bool):
        from tqdm import tqdm

        self.quiet = quiet
        self.bar = tqdm(desc=desc, total=total, unit=unit, file=sys.stderr, leave=False,
                        disable=True if quiet else None)

    def __call__(self, line: str) -> None:
        if self.quiet:
            return
        self.bar.write(line, file=sys.stderr)
        self.bar.update(1)

    def close(self) -> None:
        self.bar.close()


def _converge_all(args: argparse.Namespace, studies: dict) -> int:
    """Every study (or ``--only``), serially or on dask.distributed
    (``verification.distributed``)."""
    from verification.distributed import run_studies
    from verification.provenance import provenance, running_revision

    names = args.only or list(studies)
    unknown = [n for n in names if n not in studies]
    if unknown:
        raise UsageError(f"unknown studies {unknown}; `growthref converge --list` lists them")
    _check_dask_options(args, "--all or --only", True)
    if args.plot:
        raise UsageError("--plot: one plot per study; use `growthref converge STUDY --plot`")
    _check_outputs(args)
    running_revision()

    def progress(name, rec):
        if not args.quiet:
            print(f"{name:<40} {'pass' if rec['passed'] else 'FAIL'} "
                  f"{rec['run']['wall_s']:7.1f} s (pid {rec['run']['pid']})",
                  file=sys.stderr, flush=True)
    with _record_streams(args.json):
        out = run_studies(names, args.quick, scheduler=args.scheduler, workers=args.workers,
                          progress=progress)
        ex = out["execution"]
        failed = [r["study"] for r in out["studies"] if not r["passed"]]
        print(f"{len(names)} studies, {len(names) - len(failed)} passed"
              + (f", failed: {', '.join(failed)}" if failed else "")
              + f"; {ex['wall_s']:.1f} s on {ex['workers']} worker(s)"
              + (f" ({ex['scheduler']})" if ex["scheduler"] else " (serial)"))
        if args.json:
            from verification.convergence import write_json_atomic

            from verification.schemas import tagged

            out["provenance"] = provenance(command="converge --all", quick=args.quick,
                                           scheduler=args.scheduler, workers=args.workers)
            write_json_atomic(args.json, tagged("growthref.studies/1", out))
            _wrote(args.json)
    return EXIT_OK if out["passed"] else EXIT_FAILED


def _check_dask_options(args: argparse.Namespace, needs: str, given: bool) -> None:
    """--workers / --scheduler only where the command runs independent tasks."""
    if getattr(args, "workers", None) is None and getattr(args, "scheduler", None) is None:
        return
    if not given:
        raise UsageError(f"--workers/--scheduler run independent tasks: use them with {needs}")
    if args.workers is not None and args.workers < 1:
        raise UsageError(f"--workers {args.workers}: expected >= 1")


def _cmd_converge(args: argparse.Namespace) -> int:
    from verification.convergence import load_studies

    if args.all or args.only:
        return _converge_all(args, load_studies())
    _check_dask_options(args, "--all or --only", False)
    if not args.list and args.study:
        _check_outputs(args)
    studies = load_studies()
    if args.list or not args.study:
        from verification.study_times import format_time, load_times

        times = load_times()
        print(f"{'study':<40} {'equation':<28} {'quick':>7} {'full':>8}  description")
        for s in studies.values():
            t = times.get(s.name, {})
            print(f"{s.name:<40} {s.equation:<28} {format_time(t.get('quick_s')):>7} "
                  f"{format_time(t.get('full_s')):>8}  {s.description}")
        print("quick, full: wall time measured serially on a shared 2-core machine "
              "(python -m verification.study_times); '?': not measured", file=sys.stderr)
        return EXIT_OK
    if args.study not in studies:
        raise UsageError(f"unknown study {args.study!r}; `growthref converge --list` lists them")
    from verification.convergence import observe_levels
    from verification.provenance import provenance, readings_in_force, running_revision

    running_revision()                       # the revision of the code as the run starts
    progress = _LevelProgress(args.study, args.quiet)
    try:
        with _record_streams(args.json), observe_levels(progress):
            result = studies[args.study].run(args.quick)
            progress.close()
            record = provenance(study=args.study, quick=args.quick)
            record.update(result.provenance or {})
            record.setdefault("readings_in_force", readings_in_force())
            result.provenance = record
            print(result.table())
            if args.json:
                result.write_json(args.json)
                _wrote(args.json)
            if args.plot:
                result.plot(args.plot)
                _wrote(args.plot)
    finally:
        progress.close()
    return EXIT_OK if result.passed else EXIT_FAILED


def _cmd_crosscheck(args: argparse.Namespace) -> int:
    _check_outputs(args)
    from verification.fipy_crosscheck import main as crosscheck_main

    with _record_streams(args.json):
        return crosscheck_main(json_path=args.json, plot_path=args.plot, quick=args.quick,
                               progress=not args.quiet)


def _cmd_run(args: argparse.Namespace) -> int:
    import inspect

    from verification.scenes import SCENES

    if args.list or not args.scene:
        return _list_scenes(SCENES)
    if args.scene not in SCENES:
        return _run_scene_file(args)
    if args.set or args.resume:
        raise UsageError(f"scene {args.scene!r} takes no --set or --resume (the scene files "
                         f"of `growthref run --list` do)")
    params = inspect.signature(SCENES[args.scene]).parameters
    kwargs = dict(json_path=args.json, csv_path=args.csv, plot_path=args.plot, quick=args.quick)
    if args.out is not None:
        if "out_dir" not in params:
            takes = sorted(n for n, f in SCENES.items()
                           if "out_dir" in inspect.signature(f).parameters)
            raise UsageError(f"scene {args.scene!r} does not take --out; use --json, --csv "
                             f"and --plot (--out: {', '.join(takes)})")
        kwargs["out_dir"] = args.out
    if "progress" in params:
        kwargs["progress"] = not args.quiet
    _check_outputs(args)
    with _record_streams(args.json):
        return SCENES[args.scene](**kwargs)


def _list_scenes(legacy: dict) -> int:
    from verification.paper_scenes import list_scenes

    rows = list_scenes()
    w = max(len(r["name"]) for r in rows) + 2
    print("the paper's examples (scene files; --set, --quick, --out, --resume):")
    for r in rows:
        print(f"  {r['name']:<{w}} {r['run_time']:<32} {r['description']}")
    print("checks of the laws (--quick, --json, --csv, --plot; --out where noted):")
    for name, f in legacy.items():
        doc = (f.__doc__ or "").strip().splitlines()
        print(f"  {name:<{w}} {doc[0] if doc else ''}")
    return EXIT_OK


def _run_scene_file(args: argparse.Namespace) -> int:
    """A scene file (a shipped name or a path to .toml): resolved and validated, the
    output directory checked, before anything is computed."""
    from verification.paper_scenes import (SceneDirectoryError, SceneFileError, SceneRunError,
                                           load_scene, parse_override, run_scene)

    for opt in ("json", "csv", "plot"):
        if getattr(args, opt):
            raise UsageError(f"--{opt}: a scene file's run writes its files into --out DIR "
                             f"(summary.json, history.csv, figures)")
    try:
        overrides = dict(parse_override(s) for s in args.set)
        scene = load_scene(args.scene, quick=args.quick, overrides=overrides)
    except SceneFileError as exc:
        raise UsageError(str(exc)) from None
    if args.resume and args.out and os.path.abspath(args.resume) != os.path.abspath(args.out):
        raise UsageError(f"--resume {args.resume} and --out {args.out} name different "
                         f"directories (a resumed run writes where it started)")
    out = args.resume or args.out or os.path.join("out", scene.name)
    if args.resume and not os.path.isdir(out):
        raise UsageError(f"--resume {out}: no such directory")
    check_output_dir(out, "--resume" if args.resume else "--out")
    _check_dask_options(args, "--convergence", args.convergence)
    try:
        s = run_scene(scene, out, resume=bool(args.resume), progress=not args.quiet)
        if args.convergence:
            from verification.paper_scenes.bands import add_bands

            s = add_bands(scene, out, s, progress=not args.quiet and args.workers is None
                          and args.scheduler is None,
                          scheduler=args.scheduler, workers=args.workers)
    except SceneDirectoryError as exc:
        raise UsageError(str(exc)) from None
    except SceneRunError as exc:
        print(f"growthref: {exc}", file=sys.stderr)
        return EXIT_RUNTIME
    if "text" in s:                          # a one-step analysis (e.g. resnorms)
        print(f"{scene.name}:")
        for line in s["text"]:
            print(f"  {line}")
        print(f"wrote {out}/: summary.json, " + ", ".join(s["outputs"]["figures"]))
        return EXIT_OK
    h = s["headline"]
    print(f"{scene.name}: {len(s['steps'])} steps, "
          f"{sum(r['iterations'] for r in s['steps'])} {s['steps'][0]['solver']} iterations")
    for key, v in h.items():
        if isinstance(v, dict) and "where_max_m" in v:
            def at(w):
                return "(" + ", ".join(f"{1e3 * c:.3g}" for c in w) + ") mm"
            u = v.get("unit", "")
            print(f"  {key}: max {v['max']:.6g} {u} at {at(v['where_max_m'])}, min "
                  f"{v['min']:.6g} {u} at {at(v['where_min_m'])}")
        elif isinstance(v, float):
            b = s.get("bands", {}).get("quantities", {}).get(key)
            band = ""
            if b is not None:
                vals = ", ".join(f"{x:.4g}" for x in b["values"])
                band = (f"  [meshes x0.5, x1, x2: {vals}; "
                        + (f"GCI +/- {b['band']:.2g}"
                           + (f", order {b['order']:.2f}]" if b["order"] is not None else "]")
                           if b["converging"] else "oscillating]" if b["oscillating"]
                           else "not converging under refinement]"))
            print(f"  {key}: {v:.6g}{band}")
    print(f"wrote {out}/: summary.json, history.csv, fields.pvd, "
          + ", ".join(s["outputs"]["figures"]))
    return EXIT_OK


def _cmd_compare(args: argparse.Namespace) -> int:
    """Another code's output against a manufactured study or a cross-check case
    (``verification.compare``): exit 0 agrees, 1 does not, 2 bad input."""
    from verification import compare as cmp

    _check_outputs(args)
    try:
        field_map = cmp.parse_field_map(args.field)
        snaps = [s for path in args.results for s in cmp.read_result(path, args.time)]
        ref = cmp.reference(args.against)
        report = cmp.compare(snaps, ref, field_map, args.tol)
    except cmp.CompareInputError as exc:
        raise UsageError(str(exc)) from None
    from verification.provenance import provenance

    from verification.schemas import tagged

    report = tagged("growthref.compare/1", report)
    report["provenance"] = provenance(command="compare", against=args.against,
                                      results=args.results, tol=args.tol)
    with _record_streams(args.json):
        for line in cmp.text(report):
            print(line)
        if args.json:
            from verification.convergence import write_json_atomic

            write_json_atomic(args.json, report)
            _wrote(args.json)
        if args.plot:
            cmp.plot(report, snaps, ref, args.plot)
            _wrote(args.plot)
    return EXIT_OK if report["agrees"] else EXIT_FAILED


def _cmd_reference(args: argparse.Namespace) -> int:
    """The reference results shipped with the package (``verification.reference_results``)."""
    from verification.reference_results import describe, references

    refs = references()
    if args.list or not args.name:
        for name, ref in refs.items():
            print(describe(name, ref))
        return EXIT_OK
    if args.name not in refs:
        raise UsageError(f"no reference result {args.name!r}; `growthref reference --list` "
                         f"lists them")
    _check_outputs(args)
    ref = refs[args.name]
    from verification.schemas import tagged

    record = tagged("growthref.reference/1",
                    {"name": args.name, "kind": ref["kind"], **ref["record"]})
    with _record_streams(args.json):
        print(describe(args.name, ref))
        if args.json:
            from verification.convergence import write_json_atomic

            write_json_atomic(args.json, record)
            _wrote(args.json)
        else:
            print(json.dumps(record, indent=1))
    return EXIT_OK


def _cmd_mms(args: argparse.Namespace) -> int:
    """``mms export``: a study's manufactured problem as JSON, a numpy module or C."""
    from verification.mms_export import NOT_EXPORTABLE, exporters, export

    table = exporters()
    if args.list:
        for name, (family, _) in table.items():
            print(f"{name:<40} {family}")
        for name, why in NOT_EXPORTABLE.items():
            print(f"not exportable: {name}: {why}", file=sys.stderr)
        return EXIT_OK
    if not args.study:
        raise UsageError("mms export: name a study (`growthref mms export --list`)")
    if args.study not in table:
        why = NOT_EXPORTABLE.get(args.study)
        raise UsageError(f"study {args.study!r} is not exportable: {why}" if why else
                         f"unknown study {args.study!r}; `growthref mms export --list` "
                         f"lists the exportable ones")
    if args.out is None:
        raise UsageError("mms export: --out DIR is required")
    check_output_dir(args.out, "--out")
    for path in export(args.study, args.format, args.out):
        _wrote(path)
    return EXIT_OK


def _cmd_mutants(args: argparse.Namespace) -> int:
    """The mutation catalogue (``verification.mutants``): each mutant's mapped tests (and,
    without ``--quick``, the quick forms of its studies) in fresh processes; exit 0 when
    every non-equivalent mutant is killed, 1 when one survives."""
    from verification.mutants import by_name
    from verification.mutants.runner import format_row, listing, run_catalogue

    if args.list:
        print("\n".join(listing()))
        return EXIT_OK
    unknown = [n for n in args.only or [] if n not in by_name()]
    if unknown:
        raise UsageError(f"unknown mutants {unknown}; `growthref mutants --list` lists them")
    check_output_file(args.json, "--json")
    progress = _ItemProgress("mutants", len(args.only or by_name()), "mutant", args.quiet)
    try:
        if args.quick and args.studies_only:
            raise UsageError("--quick (the mapped tests only) and --studies-only exclude "
                             "each other")
        _check_dask_options(args, "mutants", True)
        out = run_catalogue(args.only, quick=args.quick, progress=progress,
                            studies_only=args.studies_only, scheduler=args.scheduler,
                            workers=args.workers)
    finally:
        progress.close()
    sc = out["score"]
    print(f"killed {sc['killed']} / {sc['non_equivalent']} non-equivalent mutants "
          f"({sc['equivalent']} equivalent listed) in {out['wall_s']:.0f} s"
          + (f"; survived: {', '.join(sc['survived'])}" if sc["survived"] else "")
          + (f"; errors: {', '.join(sc['errors'])}" if sc["errors"] else ""))
    for rec in out["mutants"]:
        print(format_row(rec))
    if args.json:
        import json

        from reference.atomic import atomic_path

        with atomic_path(args.json) as tmp, open(tmp, "w") as fh:
            json.dump(out, fh, indent=1)
        _wrote(args.json)
    if sc["errors"]:
        return EXIT_RUNTIME
    return EXIT_OK if not sc["survived"] else EXIT_FAILED


# ----------------------------------------------------------------- entry point


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="growthref", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--version", action=_VersionAction)
    parser.add_argument("--traceback", action="store_true",
                        help="on a runtime failure, show the full traceback")
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("equations", help="list every implemented equation")
    p.set_defaults(func=_cmd_equations)

    json_help = "write the JSON record to PATH ('-': standard output)"
    plot_help = f"write the plot to PATH ({', '.join(PLOT_EXTENSIONS)}: format by extension)"
    p = sub.add_parser("converge", help="run a convergence study")
    p.add_argument("study", nargs="?")
    p.add_argument("--list", action="store_true", help="list the studies")
    p.add_argument("--quick", action="store_true", help="fewer, coarser levels")
    p.add_argument("--json", metavar="PATH", help=json_help)
    p.add_argument("--plot", metavar="PATH", help=plot_help)
    p.add_argument("--quiet", action="store_true", help="no progress on standard error")
    p.add_argument("--all", action="store_true", help="run every study")
    p.add_argument("--only", nargs="+", metavar="STUDY", help="run these studies")
    p.add_argument("--workers", type=int, metavar="N",
                   help="with --all/--only: N local dask workers (a LocalCluster)")
    p.add_argument("--scheduler", metavar="local|tcp://HOST:PORT",
                   help="with --all/--only: a dask scheduler (default local with --workers)")
    p.set_defaults(func=_cmd_converge)

    p = sub.add_parser("crosscheck", help="cross-check against another code")
    p.add_argument("target", choices=["fipy"])
    p.add_argument("--quick", action="store_true")
    p.add_argument("--json", metavar="PATH", help=json_help)
    p.add_argument("--plot", metavar="PATH", help=plot_help)
    p.add_argument("--quiet", action="store_true", help="no progress on standard error")
    p.set_defaults(func=_cmd_crosscheck)

    p = sub.add_parser("run", help="run a scene (`growthref run --list`)")
    p.add_argument("scene", nargs="?", help="a scene name, or a scene file (.toml)")
    p.add_argument("--list", action="store_true", help="list the scenes")
    p.add_argument("--quick", action="store_true", help="the scene's quick form")
    p.add_argument("--set", action="append", default=[], metavar="GROUP.KEY=VALUE",
                   help="override a scene file's value (repeatable; checked like the file)")
    p.add_argument("--resume", metavar="DIR",
                   help="continue the run in DIR from its last checkpoint")
    p.add_argument("--convergence", action="store_true",
                   help="also run the mesh halved and doubled (DIR/levels/) and add a GCI "
                        "band to every scalar headline quantity")
    p.add_argument("--json", metavar="PATH", help=json_help)
    p.add_argument("--csv", metavar="PATH")
    p.add_argument("--plot", metavar="PATH", help=plot_help)
    p.add_argument("--out", metavar="DIR",
                   help="the output directory (scene files: default out/NAME/)")
    p.add_argument("--quiet", action="store_true", help="no progress on standard error")
    p.add_argument("--workers", type=int, metavar="N",
                   help="with --convergence: the two refined levels on N local dask workers")
    p.add_argument("--scheduler", metavar="local|tcp://HOST:PORT",
                   help="with --convergence: the refined levels on this dask scheduler")
    p.set_defaults(func=_cmd_run)

    p = sub.add_parser("compare", help="hold another code's output against ours")
    p.add_argument("results", nargs="+", metavar="RESULT",
                   help="CSV (x[,y,z][,t], fields), a mesh file meshio reads, or a .pvd")
    p.add_argument("--against", required=True, metavar="STUDY|crosscheck:CASE|scene:DIR")
    p.add_argument("--field", action="append", default=[], metavar="NAME=OURS[:UNIT]")
    p.add_argument("--time", type=float, default=None, help="the results' time (s)")
    p.add_argument("--tol", type=float, default=0.0,
                   help="absolute tolerance added to our own error band")
    p.add_argument("--json", metavar="PATH", help=json_help)
    p.add_argument("--plot", metavar="PATH", help=plot_help)
    p.set_defaults(func=_cmd_compare)

    p = sub.add_parser("reference", help="the reference results shipped with the package")
    p.add_argument("name", nargs="?")
    p.add_argument("--list", action="store_true")
    p.add_argument("--json", metavar="PATH", help=json_help)
    p.set_defaults(func=_cmd_reference)

    p = sub.add_parser("mms", help="export a study's manufactured problem for other codes")
    p.add_argument("action", choices=["export"], help="export (the only action)")
    p.add_argument("study", nargs="?", help="a study of `growthref mms export --list`")
    p.add_argument("--list", action="store_true", help="list the exportable studies")
    p.add_argument("--format", choices=["json", "python", "c"], default="json",
                   help="json (expressions, symbols, units, parameters), python (a numpy "
                        "module) or c (a header and a source); default json")
    p.add_argument("--out", metavar="DIR", help="the output directory")
    p.set_defaults(func=_cmd_mms)

    p = sub.add_parser("mutants", help="the mutation catalogue and its kill score")
    p.add_argument("--list", action="store_true", help="list the mutants")
    p.add_argument("--quick", action="store_true", help="the mapped tests only, no studies")
    p.add_argument("--only", nargs="+", metavar="NAME", help="run these mutants")
    p.add_argument("--json", metavar="PATH", help="write the record to PATH")
    p.add_argument("--quiet", action="store_true", help="no progress on standard error")
    p.add_argument("--studies-only", action="store_true",
                   help="the quick forms of each mutant's studies alone (which studies see it)")
    p.add_argument("--workers", type=int, metavar="N",
                   help="the mutants as tasks on N local dask workers")
    p.add_argument("--scheduler", metavar="local|tcp://HOST:PORT",
                   help="the mutants as tasks on this dask scheduler")
    p.set_defaults(func=_cmd_mutants)
    return parser


def _what(args: argparse.Namespace) -> str:
    target = getattr(args, "study", None) or getattr(args, "target", None) or \
        getattr(args, "scene", None)
    return f"{args.command} {target}" if target else args.command


def main(argv: list[str] | None = None) -> int:
    """Run the command line; returns the exit code (module docstring)."""
    parser = _parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:                # --help, --version, usage errors (argparse: 2)
        return exc.code if isinstance(exc.code, int) else EXIT_USAGE
    try:
        return args.func(args)
    except UsageError as exc:
        print(f"growthref: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except BrokenPipeError:                  # e.g. `growthref converge --list | head`
        with contextlib.suppress(OSError, ValueError):
            os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return EXIT_OK
    except KeyboardInterrupt:
        print(f"growthref: {_what(args)} interrupted", file=sys.stderr)
        return 130
    except Exception as exc:
        if args.traceback:
            raise
        msg = (str(exc).strip().splitlines() or [""])[0]
        print(f"growthref: {_what(args)} failed: {type(exc).__name__}"
              f"{': ' + msg if msg else ''} (--traceback for details)", file=sys.stderr)
        return EXIT_RUNTIME


if __name__ == "__main__":
    raise SystemExit(main())
