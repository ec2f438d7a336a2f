"""Reference results shipped with the package: for each scene of the paper and each coupled
study, the numbers at the finest affordable resolution with their error estimate.

    growthref reference --list
    growthref reference NAME [--json PATH|-]

- Scenes (``verification/data/scene_results.json``, written by
  ``python -m verification.paper_vs_ours --run --bands``): the headline quantities of each
  scene's full form and, where the refinement triple was run, for every scalar the three
  values (mesh halved, as given, doubled) and the GCI band of the finest
  (``verification.paper_scenes.bands``).
- Coupled studies (``verification/data/study_results.json``, written by
  ``python -m verification.reference_results --studies [--workers N]``): the full form's
  levels (h or dt, unknowns, errors per norm), the observed orders fitted over all levels
  and over the finest pair, the expected orders and the verdict. The error of each level
  is itself the discretisation error (against the manufactured solution).

The test suite reruns the coarse part of each and holds it against the stored numbers: the
x0.5 level of the fast scenes, and the quick form of two coupled space studies (whose levels
are the full form's coarsest three).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

DATA = Path(__file__).resolve().parent / "data"
SCENES = DATA / "scene_results.json"
STUDIES = DATA / "study_results.json"


def _load(path: Path) -> dict:
    if not path.exists():
        return {}
    with open(path) as fh:
        return json.load(fh)


def references() -> dict[str, dict]:
    """name -> {"kind": "scene" | "study", "record": ...}."""
    out = {n: {"kind": "scene", "record": r} for n, r in _load(SCENES).items()}
    out.update({n: {"kind": "study", "record": r} for n, r in _load(STUDIES).items()})
    return out


def describe(name: str, ref: dict) -> str:
    rec = ref["record"]
    rev = str(rec.get("provenance", {}).get("git_revision"))[:12]
    if ref["kind"] == "scene" and "failed" in rec:
        what = (f"the run fails at {rec['failed']['at_s']:g} s (what it computed until "
                f"{rec['failed']['last_converged_s']:g} s is kept)")
    elif ref["kind"] == "scene" and "growth" in rec:
        what = "tension test before and after uniform growth: force and stress ratios"
    elif ref["kind"] == "scene":
        n_bands = len(rec.get("bands", {}))
        what = ("headline quantities" + (f", {n_bands} with GCI bands" if n_bands else "")
                if "headline" in rec else "one-step analysis")
    else:
        lv = rec["levels"]
        what = (f"{len(lv)} levels, finest {rec['refine']} = {lv[-1]['size']:.3g}, "
                f"{'pass' if rec['passed'] else 'FAIL'}")
    return f"{name:<36} {ref['kind']:<6} {what} (revision {rev})"


def compact_study(record: dict) -> dict:
    """What is shipped of a study's record."""
    refine = record.get("refine", "h")
    levels = [{"size": lv["dt"] if refine == "dt" else lv["h"], "dofs": lv["dofs"],
               "errors": lv["errors"]} for lv in record["levels"]]
    pair = {}
    if len(levels) >= 2:
        a, b = levels[-2], levels[-1]
        for norm in b["errors"]:
            ea, eb = a["errors"][norm], b["errors"][norm]
            if ea > 0 and eb > 0:
                pair[norm] = math.log(ea / eb) / math.log(a["size"] / b["size"])
    prov = record.get("provenance") or {}
    return {"study": record["study"], "equation": record["equation"], "refine": refine,
            "levels": levels, "observed_order": record["observed_order"],
            "observed_order_finest_pair": pair, "expected_order": record["expected_order"],
            "tolerance": record["tolerance"], "passed": record["passed"],
            "provenance": {k: prov.get(k) for k in ("git_revision", "git_dirty", "version")}}


def regenerate_studies(names=None, workers=None, scheduler=None) -> dict:
    from verification.convergence import load_studies
    from verification.distributed import run_studies
    from verification.provenance import provenance

    names = names or [n for n in load_studies() if n.startswith("coupled-")]
    out = run_studies(names, False, workers=workers, scheduler=scheduler,
                      progress=lambda n, r: print(f"{n}: {'pass' if r['passed'] else 'FAIL'} "
                                                  f"{r['run']['wall_s']:.0f} s",
                                                  file=sys.stderr, flush=True))
    prov = provenance(script="verification.reference_results")
    results = {}
    for r in out["studies"]:
        r["provenance"] = prov
        results[r["study"]] = compact_study(r)
    return results


def main(argv=None) -> int:
    from reference.atomic import atomic_path

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--studies", action="store_true", help="rerun the coupled studies' "
                                                           "full forms and store them")
    ap.add_argument("--only", nargs="*")
    ap.add_argument("--workers", type=int)
    ap.add_argument("--from-json", help="store the records of `growthref converge --all "
                                        "--json PATH` instead of rerunning")
    args = ap.parse_args(argv)
    stored = _load(STUDIES)
    if args.from_json:
        with open(args.from_json) as fh:
            rec = json.load(fh)
        for r in rec["studies"]:
            r["provenance"] = rec.get("provenance", {})
            stored[r["study"]] = compact_study(r)
    elif args.studies:
        stored.update(regenerate_studies(args.only, workers=args.workers))
    else:
        for name, ref in references().items():
            print(describe(name, ref))
        return 0
    from verification.convergence import _json_default

    with atomic_path(str(STUDIES), suffix=".json") as tmp, open(tmp, "w") as fh:
        json.dump(stored, fh, indent=1, sort_keys=True, default=_json_default)
    print(f"wrote {STUDIES}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
