"""Scene S6 ``swelling`` in its quick forms: what the runs must conserve, the transport
stage's time scale under the two flux drivers, the two-stage time grid, the volume measure,
and a negative control for each check."""

from __future__ import annotations

import numpy as np
import pytest

from reference.coupling.march import march
from reference.fem.field import StepContext
from verification.paper_scenes import SceneFileError, load_scene, run_scene
from verification.paper_scenes.swelling import SwellingKind, graded, time_grid

from ..wrong_laws import LeakyFirstOrder


def _quick(tmp_path_factory, name, **model):
    out = tmp_path_factory.mktemp(name)
    scene = load_scene(name, quick=True, overrides={f"model.{k}": v for k, v in model.items()})
    return out, run_scene(scene, out, progress=False)


@pytest.fixture(scope="module")
def lba(tmp_path_factory):
    """The shipped default (LB-a, collagen-only, reference bath: rho0^f rows)."""
    return _quick(tmp_path_factory, "swelling")


@pytest.fixture(scope="module")
def lba_current(tmp_path_factory):
    """LB-a with the current bath (rows rho0^f_a = J_a 410)."""
    return _quick(tmp_path_factory, "swelling", bath="current")


@pytest.fixture(scope="module")
def lbc(tmp_path_factory):
    """LB-c, reference bath (swelling-lbc.toml)."""
    return _quick(tmp_path_factory, "swelling-lbc")


@pytest.fixture(scope="module")
def lbc_current(tmp_path_factory):
    """LB-c with the current bath (p = h(400/410): the fluid balance's bath rows)."""
    return _quick(tmp_path_factory, "swelling-lbc", bath="current")


def test_quick_run_writes_the_figures_and_the_headline(lba):
    out, summary = lba
    for name in ("summary.json", "history.csv", "fields.pvd", "volume_evolution.png",
                 "before_growth.png", "after_growth.png"):
        assert (out / name).stat().st_size > 0, name
    h = summary["headline"]
    assert h["paper"]["volume_change_total"] == 0.084
    assert h["readings"] == {"flux_driver": "LB-a", "growth": "collagen-only",
                             "bath": "reference", "cavitation": True}
    assert np.isclose(h["V0_m3"], 1.2e-8, rtol=1e-12)        # A H, the quarter times 4 pi
    assert np.isclose(h["volume_change_total"],
                      h["volume_change_transport"] + h["volume_change_growth"], rtol=1e-12)
    assert h["collagen_end"]["max"] > 500.0


@pytest.mark.parametrize("run", ["lba", "lba_current", "lbc", "lbc_current"])
def test_collagen_gained_is_fluid_consumed_and_the_bath_supplies_both(run, request):
    """Pi^c = -Pi^f at the same quadrature points: the collagen gained is the sink's
    consumption; the fluid gained plus the collagen gained is the bath's inflow (the reaction
    of the bath rows, of each of the three kinds of bath), both to round-off."""
    _, summary = request.getfixturevalue(run)
    mb = summary["headline"]["mass_balance_kg"]
    assert mb["steps_without_cuts"]
    assert mb["collagen_gained"] > 0 and mb["bath_inflow"] > 0
    assert abs(mb["collagen_minus_consumed_rel"]) < 1e-10, mb
    assert abs(mb["total_minus_inflow_rel"]) < 1e-9, mb


def _march(kind, n_steps):
    """The runner's loop without its files: one march per step, the kind's observations."""
    times = kind.times()[: n_steps + 1]
    x = kind.initial_state()
    hist = {k: [v] for k, v in kind.observe(x, 0.0, None, None).items()}
    for n in range(1, times.size):
        run = march(kind.problem, x, times[n - 1:n + 1], solver=kind.solver, **kind.options)
        ctx = StepContext(t=float(times[n]), dt=float(times[n] - times[n - 1]), scheme="be",
                          step=1, history=(x,))
        x = run.states[-1]
        for k, v in kind.observe(x, float(times[n]), ctx, run.records[-1]).items():
            hist[k].append(v)
    return hist


def test_negative_control_a_leaky_source_breaks_the_balance():
    kind = SwellingKind(load_scene("swelling", quick=True))
    kind.problem.reactions = (LeakyFirstOrder(k_f=0.07, rho0_f_ini=400.0),)
    mb = kind.headline({}, _march(kind, 3))["mass_balance_kg"]
    assert abs(mb["collagen_minus_consumed_rel"] - (0.9 - 1.0) / 0.9) < 1e-9, mb
    lost = 0.1 * mb["sink_consumed"] / mb["bath_inflow"]
    assert abs(mb["total_minus_inflow_rel"] + lost) < 1e-9, mb


def test_transport_stage_time_scale_lb_c_fills_the_tendon_lb_a_does_not(lba, lbc):
    """LB-c (the fluid's own h drives the flux, D_eff = D^f kappa^f rho0_sat / rho^2 =
    2.5e-8 m^2/s, R0^2 / D_eff = 12.7 s) brings the bath to the axis within the transport
    stage; LB-a (p = tr(sigma^c)/3: the bath's concentration does not drive anything, N3)
    leaves the axis at the initial 400 kg/m^3: the control."""
    out = {}
    for name, (_, summary) in (("LB-a", lba), ("LB-c", lbc)):
        h = summary["history"]
        i10 = h["t"].index(10.0)
        out[name] = (h["rho0_f_axis"][i10] - 400.0) / (410.0 - 400.0)
    assert out["LB-c"] > 0.4, out
    assert out["LB-a"] < 0.1, out
    tau = lbc[1]["headline"]["transport_time_scale_s"]
    assert tau["63%"] <= 10.0 and tau["90%"] <= 12.7, tau


def test_two_stage_time_grid_and_its_checks(tmp_path):
    full = load_scene("swelling")
    t = SwellingKind(full).times()
    assert t.size == 51 + 71 and t[50] == 25.0 and t[-1] == 1800.0
    assert np.allclose(np.diff(t[:51]), 0.5) and np.allclose(np.diff(t[50:]), 25.0)
    assert np.array_equal(time_grid(20.0, 0.5, 25.0, 5.0), np.linspace(0, 20, 41))
    text = open(full.path).read()
    for old, new, name in (('t_switch = {value = 25.0', 't_switch = {value = 25.2', "t_switch"),
                           ('[0.0, 5.0, 25.0, 100.0, 600.0, 1800.0]',
                            '[0.0, 5.0, 25.0, 102.0, 1800.0]', "output_times")):
        p = tmp_path / "edited.toml"
        p.write_text(text.replace(old, new, 1))
        with pytest.raises(SceneFileError, match=name):
            load_scene(str(p))


def test_graded_coordinates_and_the_volume_of_a_uniform_dilatation():
    x = graded(12, 1.0, 4.0)
    h = np.diff(x)
    assert np.isclose(x[-1], 1.0) and np.isclose(h[0] / h[-1], 4.0) and np.all(np.diff(h) < 0)
    kind = SwellingKind(load_scene("swelling", quick=True))
    X = kind.problem.asm.basis.doflocs
    e = 0.01
    x0 = kind.initial_state()
    parts = kind.problem.layout.split(x0)
    parts["u"] = (e * X).T.ravel()
    V = kind.volume(kind.problem.layout.join(parts))
    assert np.isclose(V, (1 + e) ** 3 * 1.2e-8, rtol=1e-12)


def test_each_reading_builds_its_own_bath():
    """current bath: LB-a holds rho0^f_a = J_a 410 (current_bath rows), LB-c holds p at
    h(400/410) (the bath rows of the fluid balance); reference bath: rho0^f = 410."""
    def kind(**o):
        return SwellingKind(load_scene("swelling", quick=True,
                                       overrides={f"model.{k}": v for k, v in o.items()}))
    a = kind(bath="current").problem
    assert a.current_bath.size and not a.bath.size
    c = kind(flux_driver="LB-c", bath="current").problem
    assert c.bath.size and not c.current_bath.size
    assert np.allclose(c.bath_values(1.0), 1e9 * (400 / 410 - 1))
    r = kind().problem
    assert not r.current_bath.size and not r.bath.size and r.constrained["rho0_f"].size
    assert kind(growth="product").problem.model.fluid_growth


def _lbc_to(t_end, storage):
    """swelling-lbc's quick form (4 x 6 Q1) marched to ``t_end`` in 50 s late steps, with
    the given storage of the fluid and collagen balances (the runner's loop, no files)."""
    over = {"model.storage": storage, "time.t_end": t_end, "time.dt_late": 50.0,
            "time.output_times": [0.0, 25.0, t_end], "time.figure_time": t_end}
    kind = SwellingKind(load_scene("swelling-lbc", quick=True, overrides=over))
    return _march(kind, kind.times().size - 1)


def test_lb_c_collagen_consumed_under_the_consistent_mass_not_under_the_lumped():
    """R93: once the pores cavitate and the flux stops, the consistent mass drives a node
    next to the held bath below 400, where Pi^c = k^f (rho0^f - 400) < 0 consumes collagen
    (the seed of swelling-lbc's collapse, which this mesh reaches at 300 s); with the lumped
    storage every free node stays at >= 400 and no collagen is consumed. The consistent run
    is the control (the same mesh, steps and reading)."""
    cons, lump = (_lbc_to(175.0, s) for s in ("consistent", "lumped"))
    assert cons["t"][-1] == lump["t"][-1] == 175.0
    assert min(cons["rho0_c_min"]) < 500.0 - 5.0, min(cons["rho0_c_min"])
    assert min(lump["rho0_c_min"]) > 500.0 - 1e-6, min(lump["rho0_c_min"])
    # the transport stage is the same reading: the volume at 25 s within 0.1 % of V0
    i = cons["t"].index(25.0)
    assert abs(cons["volume_change"][i] - lump["volume_change"][i]) < 1e-3


def test_lumped_scene_file_is_swelling_lbc_with_the_lumped_storage():
    a, b = load_scene("swelling-lbc"), load_scene("swelling-lbc-lumped")
    assert b.value("model", "storage") == "lumped" and a.value("model", "storage") == "consistent"
    for g in a.params:
        for k in a.params[g]:
            if (g, k) != ("model", "storage"):
                assert a.value(g, k) == b.value(g, k), (g, k)
    assert SwellingKind(b).problem.storage == "lumped"
