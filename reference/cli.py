"""The ``growthref`` command line.

    growthref equations                 every implemented equation, its label, module, function
    growthref converge --list           the registered convergence studies
    growthref converge STUDY [--quick] [--json PATH] [--plot PATH]
    growthref crosscheck fipy [--json PATH] [--plot PATH]
    growthref run SCENE [--quick] [--json PATH] [--csv PATH] [--plot PATH]
    growthref run confined-compression [--quick] --out DIR
"""

from __future__ import annotations

import argparse
import sys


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
    return 0


def _cmd_converge(args: argparse.Namespace) -> int:
    from verification.convergence import load_studies

    studies = load_studies()
    if args.list or not args.study:
        for s in studies.values():
            print(f"{s.name:<40} {s.equation:<28} {s.description}")
        return 0
    if args.study not in studies:
        print(f"growthref: unknown study {args.study!r}; `growthref converge --list` lists them",
              file=sys.stderr)
        return 2
    from verification.provenance import provenance, readings_in_force

    result = studies[args.study].run(args.quick)
    record = provenance(study=args.study, quick=args.quick)
    record.update(result.provenance or {})
    record.setdefault("readings_in_force", readings_in_force())
    result.provenance = record
    print(result.table())
    if args.json:
        result.write_json(args.json)
        print(f"wrote {args.json}")
    if args.plot:
        result.plot(args.plot)
        print(f"wrote {args.plot}")
    return 0 if result.passed else 1


def _cmd_crosscheck(args: argparse.Namespace) -> int:
    if args.target != "fipy":
        print(f"growthref: unknown cross-check {args.target!r} (only 'fipy')", file=sys.stderr)
        return 2
    from verification.fipy_crosscheck import main as crosscheck_main

    return crosscheck_main(json_path=args.json, plot_path=args.plot, quick=args.quick)


def _cmd_run(args: argparse.Namespace) -> int:
    import inspect

    from verification.scenes import SCENES

    if args.scene not in SCENES:
        print(f"growthref: unknown scene {args.scene!r}; known: {', '.join(sorted(SCENES))}",
              file=sys.stderr)
        return 2
    kwargs = dict(json_path=args.json, csv_path=args.csv, plot_path=args.plot, quick=args.quick)
    if args.out is not None:
        if "out_dir" not in inspect.signature(SCENES[args.scene]).parameters:
            takes = sorted(n for n, f in SCENES.items()
                           if "out_dir" in inspect.signature(f).parameters)
            print(f"growthref: scene {args.scene!r} does not take --out; use --json, --csv "
                  f"and --plot (--out: {', '.join(takes)})", file=sys.stderr)
            return 2
        kwargs["out_dir"] = args.out
    return SCENES[args.scene](**kwargs)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="growthref", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("equations", help="list every implemented equation")
    p.set_defaults(func=_cmd_equations)

    p = sub.add_parser("converge", help="run a convergence study")
    p.add_argument("study", nargs="?")
    p.add_argument("--list", action="store_true")
    p.add_argument("--quick", action="store_true", help="fewer, coarser levels")
    p.add_argument("--json")
    p.add_argument("--plot")
    p.set_defaults(func=_cmd_converge)

    p = sub.add_parser("crosscheck", help="cross-check against another code")
    p.add_argument("target", choices=["fipy"])
    p.add_argument("--quick", action="store_true")
    p.add_argument("--json")
    p.add_argument("--plot")
    p.set_defaults(func=_cmd_crosscheck)

    p = sub.add_parser("run", help="run a scene")
    p.add_argument("scene")
    p.add_argument("--quick", action="store_true")
    p.add_argument("--json")
    p.add_argument("--csv")
    p.add_argument("--plot")
    p.add_argument("--out", metavar="DIR",
                   help="write DIR/summary.json, DIR/history.csv and a PNG (scenes that take it)")
    p.set_defaults(func=_cmd_run)

    args = parser.parse_args(argv)
    return args.func(args)


if __name__ == "__main__":
    raise SystemExit(main())
