"""Measured run times of every convergence study, quick and full form, for
``growthref converge --list``.

    python -m verification.study_times [--quick-only] [--only NAME ...]

runs each study serially in this process (``verification.distributed.run_one_study``) and
stores its wall time in ``verification/data/study_times.json`` after each study (a killed
measurement keeps what it had measured). The times are those of the machine in the file's
provenance; they are a guide to what a run costs, not a benchmark (the machine is shared).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

TIMES = Path(__file__).resolve().parent / "data" / "study_times.json"


def load_times(path: Path = TIMES) -> dict[str, dict[str, float]]:
    """{study: {"quick_s": float, "full_s": float}} (either key may be missing)."""
    if not path.exists():
        return {}
    with open(path) as fh:
        return json.load(fh)["studies"]


def format_time(seconds: float | None) -> str:
    """A rough duration: '0.4 s', '12 s', '3.5 min', '1.2 h'; '?' when not measured."""
    if seconds is None:
        return "?"
    if seconds < 10:
        return f"{seconds:.1f} s"
    if seconds < 120:
        return f"{seconds:.0f} s"
    if seconds < 7200:
        return f"{seconds / 60:.1f} min"
    return f"{seconds / 3600:.1f} h"


def _write(studies: dict, path: Path) -> None:
    from verification.convergence import write_json_atomic
    from verification.provenance import provenance

    write_json_atomic(str(path), {"studies": dict(sorted(studies.items())),
                                  "provenance": provenance(command="study_times")})


def measure(names: list[str], forms: tuple[bool, ...], path: Path = TIMES) -> dict:
    from verification.distributed import run_one_study

    studies = load_times(path)
    for quick in forms:
        for n in names:
            rec = run_one_study(n, quick)
            key = "quick_s" if quick else "full_s"
            studies.setdefault(n, {})[key] = round(rec["run"]["wall_s"], 3)
            print(f"{n:<40} {'quick' if quick else 'full ':<5} {rec['run']['wall_s']:9.1f} s "
                  f"{'pass' if rec['passed'] else 'FAIL'}", file=sys.stderr, flush=True)
            _write(studies, path)
    return studies


def main(argv: list[str] | None = None) -> int:
    from verification.convergence import load_studies

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick-only", action="store_true")
    ap.add_argument("--only", nargs="+", metavar="NAME")
    args = ap.parse_args(argv)
    names = args.only or list(load_studies())
    measure(names, (True,) if args.quick_only else (True, False))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
