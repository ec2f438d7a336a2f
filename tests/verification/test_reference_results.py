"""The shipped reference results: listed, printed, and their coarse part reproduced by a
fresh run (the x0.5 level of the fast scenes; the quick form of coupled space studies)."""

from __future__ import annotations

import json
import math

import pytest

from reference.cli import main
from verification import reference_results as rr
from verification.paper_scenes import load_scene, run_scene
from verification.paper_scenes.bands import flat_scalars

# deterministic runs (SuperLU): equal on the machine that stored them; the margin is for
# another BLAS build's round-off amplified by the Newton tolerance (1e-10 relative)
RTOL = 1e-6
# lengths are also compared to 1e-12 m absolute (1e-7 of the constriction's top-face rise,
# ~1e-5 m): a quantity that is zero by the model (the lower bound's relaxation after the
# ramp, (equalpr)) is stored as round-off, ~2e-16 m, whose relative change means nothing
ABS_TOL_M = 1e-12


def test_list_and_show(tmp_path, capsys):
    refs = rr.references()
    assert {"constriction-upper", "constriction-lower", "resnorms", "bolus"} <= set(refs)
    assert main(["reference", "--list"]) == 0
    out = capsys.readouterr().out
    assert all(n in out for n in refs)
    js = tmp_path / "r.json"
    assert main(["reference", "constriction-upper", "--json", str(js)]) == 0
    rec = json.loads(js.read_text())
    assert rec["kind"] == "scene" and "headline" in rec and "bands" in rec
    assert main(["reference", "no-such"]) == 2


@pytest.mark.parametrize("name", ["constriction-upper", "constriction-lower",
                                  "constriction-reference-bath"])
def test_the_coarse_level_of_a_scene_is_reproduced(name, tmp_path):
    stored = rr.references()[name]["record"]
    bands, levels = stored["bands"], stored["bands_levels"]
    coarse = load_scene(name, overrides={"mesh.n_r": levels["n_r"][0],
                                         "mesh.n_z": levels["n_z"][0]})
    fresh = flat_scalars(run_scene(coarse, tmp_path, progress=False)["headline"])
    bad = [k for k, b in bands.items() if k in fresh
           and not math.isclose(b["values"][0], fresh[k], rel_tol=RTOL,
                                abs_tol=ABS_TOL_M if k.endswith("_m") else 1e-300)]
    assert bad == [] and len(set(bands) & set(fresh)) > 10


@pytest.mark.parametrize("study", ["coupled-axi-q1-upper", "coupled-axi-q1-lower"])
def test_the_coarse_levels_of_a_coupled_study_are_reproduced(study):
    from verification.convergence import load_studies

    stored = rr.references()[study]["record"]
    quick = load_studies()[study].run(True).to_json()
    full = {round(lv["size"], 12): lv for lv in stored["levels"]}
    matched = 0
    for lv in quick["levels"]:
        ref = full.get(round(lv["h"], 12))
        if ref is None:
            continue
        matched += 1
        for norm, e in lv["errors"].items():
            assert math.isclose(e, ref["errors"][norm], rel_tol=RTOL), (study, lv["h"], norm)
    assert matched == len(quick["levels"]) >= 3
