"""Scene files (validation before any computation), scene runs (what they write), and
resumed runs (bit-identical to uninterrupted ones, after SIGKILL inside or outside a
checkpoint write)."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import textwrap
from pathlib import Path

import meshio
import numpy as np
import pytest

from verification.paper_scenes import (SceneFileError, SceneRunError, list_scenes, load_scene,
                                       parse_override, run_scene, scene_files)
from verification.paper_scenes.schema import resolve

UPPER = scene_files()["constriction-upper"]


# ------------------------------------------------------------------ scene files
@pytest.mark.parametrize("name", sorted(scene_files()))
@pytest.mark.parametrize("quick", [False, True])
def test_every_shipped_scene_resolves_with_unit_and_source(name, quick):
    s = load_scene(name, quick=quick)
    assert s.name == name
    for group, keys in s.params.items():
        for key, entry in keys.items():
            assert set(entry) == {"value", "unit", "source"}, (group, key)
            assert entry["source"].strip()


def test_list_gives_description_and_run_time():
    rows = list_scenes()
    assert {r["name"] for r in rows} == set(scene_files())
    assert all(r["description"] and r["run_time"] != "?" for r in rows)


def _edited(tmp_path, old: str, new: str) -> Path:
    text = UPPER.read_text()
    assert old in text, old
    p = tmp_path / "edited.toml"
    p.write_text(text.replace(old, new, 1))
    return p


BAD = [  # (old text, new text, what the message must name)
    ('dt = {value = 0.1, unit = "s"', 'dt = {value = 0.1, unit = "ms"', ["time.dt", "'s'"]),
    ('dt = {value = 0.1,', 'dtt = {value = 0.1,', ["time.dtt", "unknown key"]),
    ('n_r = {value = 6,', 'n_r = {value = 6.5,', ["mesh.n_r", "int"]),
    ('n_r = {value = 6,', 'n_r = {value = 0,', ["mesh.n_r", ">= 1"]),
    ('coupling = {value = "upper"', 'coupling = {value = "middle"', ["model.coupling", "upper"]),
    ('[load]', '[loads]', ["[loads]", "unknown table"]),
    ('dt = {value = 0.1, unit = "s", source = "Table resnorms caption: a typical time increment"}',
     'dt = 0.1', ["time.dt", "value = ..."]),
    ('source = "Table parameters"}', 'source = ""}', ["model.kappa_f", "source"]),
    ('ramp_time = {value', 'ramp_time_ = {value', ["load.ramp_time"]),
    ('dt = {value = 0.1,', 'dt = {value = 0.3,', ["t_end / time.dt"]),
    ('[model]\n', '[model]\nviscosity = {value = 1.0, unit = "Pa s", source = "x"}\n',
     ["model.viscosity", "unknown key"]),
    ('kind = "constriction"', 'kind = "bolus2"', ["[scene] kind", "constriction"]),
    ('[model]', '[model\n', ["not valid TOML"]),
]


@pytest.mark.parametrize("old,new,names", BAD, ids=[b[2][0] for b in BAD])
def test_malformed_scene_file_is_named_before_any_computation(tmp_path, old, new, names):
    p = _edited(tmp_path, old, new)
    with pytest.raises(SceneFileError) as exc:
        resolve(p)
    msg = str(exc.value)
    assert str(p) in msg
    for n in names:
        assert n in msg, (n, msg)


def test_lower_bound_with_a_current_bath_is_refused(tmp_path):
    p = _edited(tmp_path, 'coupling = {value = "upper"', 'coupling = {value = "lower"')
    with pytest.raises(SceneFileError, match="model.bath"):
        resolve(p)


def test_overrides_are_checked_and_recorded():
    s = load_scene("constriction-upper", quick=True, overrides=dict(
        [parse_override("mesh.n_r=4"), parse_override("solver.method=staggered")]))
    assert s.value("mesh", "n_r") == 4 and s.value("solver", "method") == "staggered"
    assert s.params["mesh"]["n_r"]["source"].startswith("--set")
    assert s.params["mesh"]["n_z"]["source"].startswith("quick form")
    assert s.overrides == {"mesh.n_r": 4, "solver.method": "staggered"}
    for bad, name in (("mesh.nr=4", "mesh.nr"), ("mesh.n_r=four", "mesh.n_r"),
                      ("n_r=4", "group.key"), ("time.dt", "group.key=value")):
        with pytest.raises(SceneFileError, match=name.replace(".", r"\.")):
            load_scene("constriction-upper", overrides=dict([parse_override(bad)]))


def test_unknown_scene_name_lists_the_shipped_ones():
    with pytest.raises(SceneFileError, match="constriction-upper"):
        load_scene("no-such-scene")


# ------------------------------------------------------------------ a quick run
@pytest.fixture(scope="module")
def quick_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("upper")
    summary = run_scene(load_scene("constriction-upper", quick=True), out, progress=False)
    return out, summary


def test_quick_run_writes_every_output(quick_run):
    out, summary = quick_run
    for name in ("summary.json", "history.csv", "fields.pvd", "topdisp.png", "eg2flux.png",
                 "eg2conc.png", "checkpoint.npz"):
        assert (out / name).stat().st_size > 0, name
    assert not list(out.glob(".partial-*"))
    on_disk = json.loads((out / "summary.json").read_text())
    assert on_disk["scene"]["scene"]["name"] == "constriction-upper"
    assert on_disk["provenance"]["scene"] == "constriction-upper"
    assert on_disk["scene"]["parameters"]["model"]["kappa_f"] == {
        "value": 1.0e9, "unit": "Pa", "source": "Table parameters"}
    # the solver and the mesh that produced the numbers, as the scene file resolved them
    solver, mesh = on_disk["provenance"]["solver"], on_disk["provenance"]["mesh"]
    resolved = on_disk["scene"]["parameters"]
    assert solver["method"] == resolved["solver"]["method"]["value"] == "monolithic"
    assert solver["linear_solver"] == resolved["solver"]["linear_solver"]["value"]
    assert solver["rtol"] == resolved["solver"]["rtol"]["value"] == 1e-10
    for key in ("n_r", "n_z", "order"):
        assert mesh[key] == resolved["mesh"][key]["value"], key
    assert mesh["n_elements"] == mesh["n_r"] * mesh["n_z"]
    dofs_per_node = 2 + 1 + 1                       # u (r, z), rho0^f, p
    nodes = (mesh["order"] * mesh["n_r"] + 1) * (mesh["order"] * mesh["n_z"] + 1)
    assert mesh["unknowns"] == dofs_per_node * nodes
    n_steps = 6                                             # quick form: 1.5 s / 0.25 s
    assert len(on_disk["steps"]) == n_steps and all(r["converged"] for r in on_disk["steps"])
    assert len(on_disk["history"]["t"]) == n_steps + 1
    header = (out / "history.csv").read_text().splitlines()[0].split(",")
    assert header[:2] == ["t", "load_factor"] and "top_uz_centre" in header
    pvd = (out / "fields.pvd").read_text()
    vtus = on_disk["outputs"]["vtu"]
    assert len(vtus) == 3 and all(f'file="{v}"' in pvd for v in vtus)
    m = meshio.read(out / vtus[-1])
    assert {"displacement", "rho0_f", "p"} <= set(m.point_data)
    assert {"J", "theta", "rho_f", "flux_reference", "flux_current"} <= set(m.cell_data)
    assert m.point_data["displacement"].shape == (m.points.shape[0], 3)


def test_quick_run_meets_the_papers_qualitative_claims(quick_run):
    """Section pinching: "The current concentrations do not change" (undrained upper bound:
    |h| / kappa^f ~ 1e-6; bound 1e-4 leaves a margin of 50 over the 2e-6 seen, while a
    fluid that did not follow the solid, rho^f = rho0^f / 1, would change by the 10 %
    strain); figure eg2flux: the vertical flux is positive above the central plane."""
    _, s = quick_run
    h = s["headline"]
    assert h["rho_f_max_rel_change"] < 1e-4
    assert h["vertical_flux_reference"]["positive_fraction"] == 1.0
    assert h["vertical_flux_reference"]["max"] > 0.0
    # the top face rises under the constriction (the half model's top, relative to the
    # mid-plane): 10 % radial strain at the mid-plane, about 0.5-1.5 mm
    assert 0.3e-3 < h["top_uz_centre_end_of_ramp_m"] < 2e-3


def test_rerun_into_a_used_directory_is_refused(quick_run):
    out, _ = quick_run
    with pytest.raises(SceneRunError, match="--resume"):
        run_scene(load_scene("constriction-upper", quick=True), out, progress=False)


# ------------------------------------------------------------------ resumed runs
def _numbers(out: Path) -> dict:
    """What must be bit-identical: the summary without provenance and wall times, and
    every array of every VTU."""
    s = json.loads((out / "summary.json").read_text())
    s.pop("provenance")
    for r in s["steps"]:
        r.pop("wall_s")
    vt = {}
    for f in s["outputs"]["vtu"]:
        m = meshio.read(out / f)
        vt[f] = ({k: v.tobytes() for k, v in m.point_data.items()},
                 {k: v[0].tobytes() for k, v in m.cell_data.items()}, m.points.tobytes())
    return {"summary": s, "vtu": vt, "csv": (out / "history.csv").read_text()}


def test_stop_and_resume_is_bit_identical(quick_run, tmp_path):
    ref, _ = quick_run
    scene = load_scene("constriction-upper", quick=True)
    r = run_scene(scene, tmp_path, progress=False, stop_after=2)
    assert r == {"stopped_at_step": 2} and not (tmp_path / "summary.json").exists()
    run_scene(scene, tmp_path, progress=False, resume=True)
    assert _numbers(tmp_path) == _numbers(ref)


def test_resume_with_other_parameters_is_refused(tmp_path):
    run_scene(load_scene("constriction-upper", quick=True), tmp_path, progress=False,
              stop_after=1)
    other = load_scene("constriction-upper", quick=True,
                       overrides=dict([parse_override("model.D_f=2e-14")]))
    with pytest.raises(SceneRunError, match="another scene or other parameters"):
        run_scene(other, tmp_path, progress=False, resume=True)
    with pytest.raises(SceneRunError, match="no checkpoint"):
        run_scene(other, tmp_path / "empty", progress=False, resume=True)


KILLER = textwrap.dedent("""
    import os, signal, sys
    import numpy as np
    from verification.paper_scenes import load_scene, run_scene
    from verification.paper_scenes import runner
    mode, at, out = sys.argv[1], int(sys.argv[2]), sys.argv[3]
    calls = [0]
    real_savez, real_write = np.savez, runner._write_checkpoint

    def savez(path, **arrays):          # half a file, then SIGKILL inside the write
        calls[0] += 1
        if mode == "inside" and calls[0] == at:
            with open(path, "wb") as fh:
                fh.write(b"PK\\x03\\x04 half a checkpoint")
            os.kill(os.getpid(), signal.SIGKILL)
        real_savez(path, **arrays)

    def write(path, **arrays):          # SIGKILL just after a complete checkpoint
        real_write(path, **arrays)
        if mode == "after" and calls[0] == at:
            os.kill(os.getpid(), signal.SIGKILL)
    np.savez = savez
    runner._write_checkpoint = write
    run_scene(load_scene("constriction-upper", quick=True), out, progress=False)
""")


@pytest.mark.parametrize("mode,at", [("inside", 3), ("after", 2)])
def test_sigkill_then_resume_is_bit_identical(quick_run, tmp_path, mode, at):
    ref, _ = quick_run
    out = tmp_path / "run"
    p = subprocess.run([sys.executable, "-c", KILLER, mode, str(at), str(out)],
                       capture_output=True, text=True, timeout=300,
                       env={**os.environ, "OMP_NUM_THREADS": "1"})
    assert p.returncode == -signal.SIGKILL, p.stderr[-2000:]
    assert not (out / "summary.json").exists()
    if mode == "inside":
        assert list(out.glob(".partial-*")), "the killed write should leave its temporary"
    with np.load(out / "checkpoint.npz") as z:            # the last complete one
        assert int(z["step"]) == (at - 1 if mode == "inside" else at)
    run_scene(load_scene("constriction-upper", quick=True), out, progress=False, resume=True)
    assert not list(out.glob(".partial-*"))
    assert _numbers(out) == _numbers(ref)


# ------------------------------------------------------------------ Table resnorms
def test_resnorms_quick_splits_as_the_register_says(tmp_path):
    """The quick S4: the weakly coupled split converges in one pass (note N2 of
    docs/paper-vs-ours.md: under LB-a the lower-bound mechanics does not read rho0^f), the
    strong one contracts linearly per pass (R91: ~0.6-0.7 on these coarse meshes, 0.977
    printed), and the table is written in the printed layout."""
    s = run_scene(load_scene("resnorms", quick=True), tmp_path, progress=False)
    (c,) = s["result"]["comparison"]
    assert c["passes_to_tolerance"]["weak"] == 1
    strong = s["result"]["cases"]["strong"][0]
    assert strong["table"]["passes"] == 8 and not strong["table"]["converged"]
    assert strong["converged"]["converged"] and strong["converged"]["passes"] > 8
    assert 0.3 < c["contraction"]["strong"] < 0.99
    rows = (tmp_path / "resnorms.csv").read_text().splitlines()
    assert rows[0].startswith("case,scene,step_start_s,pass,iteration,residual")
    assert sum(r.startswith("strong,") for r in rows) == len(strong["table"]["rows"])
    assert (tmp_path / "resnorms.png").stat().st_size > 0
    with pytest.raises(SceneRunError, match="nothing to resume"):
        run_scene(load_scene("resnorms", quick=True), tmp_path, progress=False, resume=True)


def test_a_scene_assembles_only_its_blocks_and_extra_ones_change_nothing():
    """The constriction needs u, rho0^f, p; carrying a zero solute and a source-free
    collagen as unknowns (what a solver that assembles everything would do) gives the
    same solution to the Newton tolerance (1e-10 relative), at a cost measured by
    ``python -m verification.bench_scenes``."""
    from reference.coupling.march import march
    from verification.constriction import constriction_problem

    times = np.linspace(0.0, 0.5, 3)
    out = {}
    for extra in ((), ("rho_s", "rho0_c")):
        pb = constriction_problem(n_r=3, n_z=12, extra_blocks=extra)
        run = march(pb, pb.initial_state(rho0_f=500.0), times, solver="monolithic")
        out[extra] = (pb.names, pb.layout.split(run.states[-1]))
    (n1, a), (n2, b) = out[()], out[("rho_s", "rho0_c")]
    assert n1 == ("u", "rho0_f", "p") and set(n2) == {"u", "rho0_f", "p", "rho_s", "rho0_c"}
    assert np.max(np.abs(a["u"] - b["u"])) <= 1e-9 * np.max(np.abs(a["u"]))
    assert np.max(np.abs(a["rho0_f"] - b["rho0_f"])) <= 1e-9 * 500.0
    assert np.all(b["rho_s"] == 0.0) and np.allclose(b["rho0_c"], 500.0, rtol=1e-12)
    with pytest.raises(ValueError, match="extra_blocks"):
        constriction_problem(n_r=3, n_z=12, extra_blocks=("rho_x",))


@pytest.mark.parametrize("name", sorted(scene_files()))
def test_every_shipped_scene_runs_its_quick_form(name, tmp_path):
    """Each scene file's quick form runs to the end and writes its summary and figures."""
    s = run_scene(load_scene(name, quick=True), tmp_path, progress=False)
    assert (tmp_path / "summary.json").exists()
    assert all(r["converged"] for r in s.get("steps", []))
    for f in s["outputs"]["figures"]:
        assert (tmp_path / f).stat().st_size > 0
    assert ({Path(f).stem for f in s["outputs"]["figures"]}
            == set(load_scene(name).meta.get("figures", [])))


def test_a_failed_run_names_the_culprit_and_keeps_what_it_computed(tmp_path, monkeypatch):
    """Every solve of the third step fails: after the dt cuts the run stops with
    SceneRunError naming step and time, failure.json (growthref.scene-failure/1) holds the
    history up to the last converged step, and the checkpoint that state."""
    import importlib

    from verification.schemas import validate

    marching = importlib.import_module("reference.coupling.march")   # the module

    real = marching.solve_step
    calls = {"n": 0}

    def failing_after_two_steps(solver, problem, x0, ctx, **options):
        rec = real(solver, problem, x0, ctx, **options)
        if ctx.t > 0.5 + 1e-12:               # the quick form's third step onwards
            rec.converged, rec.x = False, None
            calls["n"] += 1
        return rec
    monkeypatch.setattr(marching, "solve_step", failing_after_two_steps)
    with pytest.raises(SceneRunError, match=r"step 3 \(t = 0.75 s\) failed"):
        run_scene(load_scene("constriction-upper", quick=True), tmp_path, progress=False)
    f = json.loads((tmp_path / "failure.json").read_text())
    validate(f)
    assert f["last_converged_s"] == 0.5 and f["failed_at_s"] == 0.75
    assert f["history"]["t"] == [0.0, 0.25, 0.5] and len(f["steps"]) == 2
    assert calls["n"] == 5                    # the attempt and four dt cuts
    with np.load(tmp_path / "checkpoint.npz") as z:
        assert int(z["step"]) == 2
    assert not (tmp_path / "summary.json").exists()
