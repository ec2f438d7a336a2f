"""The three coupled solvers on the constriction: agreement, conservation, records, and the
fixes of the stopping test, the fixed-stress split and the cavitation safeguard.

Small axisymmetric meshes (4 x 16 Q1 upper half unless stated), Table ``parameters``
(kappa^f = 1 GPa, D^f = 1e-14 s), cavitation off unless stated. Each fix has a negative
control that reproduces the old behaviour with an option.
"""

import numpy as np
import pytest
import scipy.sparse.linalg as spla

from reference.coupling.march import CoupledStepError, march
from reference.coupling.solvers import (SOLVERS, CoupledNorm, mechanics_reads,
                                        round_off_floor, solve_step)
from reference.fem.field import StepContext
from verification.bench_coupled import pass_map_radius
from verification.constriction import constriction_problem


def _problem(fluid, bath=True, n_r=4, n_z=16, cavitation=False):
    pb = constriction_problem(fluid=fluid, n_r=n_r, n_z=n_z, lateral_bath=bath)
    pb.model.cavitation = cavitation
    if not bath:          # no-flux everywhere: drop the top bath too
        pb.constraints = [c for c in pb.constraints if c.field not in ("p", "rho0_f")]
        pb.__post_init__()
    return pb


def _state(fluid, n_r=4, n_z=16, steps=2, cavitation=False):
    """(problem, x at t = 0.1 steps, ctx of the next BE step of 0.1 s)."""
    pb = _problem(fluid, n_r=n_r, n_z=n_z, cavitation=cavitation)
    t = 0.1 * np.arange(steps + 1)
    run = march(pb, pb.initial_state(rho0_f=500.0), t, solver="monolithic")
    ctx = StepContext(t=t[-1] + 0.1, dt=0.1, scheme="be", step=1, history=(run.states[-1],))
    return pb, run.states[-1], ctx


def _newton_error(pb, x, ctx):
    """max |dx_b| of the Newton correction dx = -K^-1 R at x: the first-order distance of x
    from the discrete solution, per block."""
    R = pb.residual(x, ctx)
    dx = spla.spsolve(pb.jacobian(x, ctx).tocsc(), -np.concatenate([R[n] for n in pb.names]))
    return {b: float(np.abs(v).max()) for b, v in pb.layout.split(dx).items()}


@pytest.mark.parametrize("fluid", ["upper", "lower"])
def test_three_solvers_agree_to_their_error_estimates(fluid):
    """Each block of each solver's state is within the Newton-correction estimate of its own
    and the monolithic state's error: |x_s - x_m| <= 2 (|dx_s| + |dx_m|) + 8 eps |x_m|
    (2: the estimate is first order; 8 eps: the representation of both states). Upper
    bound: also p to kappa^f x 1e-10 = 0.1 Pa (agreement of J^* to 1e-10). Old
    behaviour: one combined tolerance at 100 eps |K| |x| let the staggered split stop
    after one pass with the mechanics 1e-6 short, and p differed by 24 Pa of 300 Pa."""
    pb, x0, ctx = _state(fluid)
    recs = {s: solve_step(s, pb, x0.copy(), ctx) for s in SOLVERS}
    assert all(r.converged for r in recs.values()), {s: r.notes for s, r in recs.items()}
    ref = pb.layout.split(recs["monolithic"].x)
    em = _newton_error(pb, recs["monolithic"].x, ctx)
    eps = np.finfo(float).eps
    for s, r in recs.items():
        es = _newton_error(pb, r.x, ctx)
        for b, a in pb.layout.split(r.x).items():
            d = np.abs(a - ref[b]).max()
            bound = 2.0 * (es[b] + em[b]) + 8 * eps * np.abs(ref[b]).max()
            assert d <= bound, (s, b, d, bound)
        if fluid == "upper":
            dp = np.abs(pb.layout.split(r.x)["p"] - ref["p"]).max()
            assert dp <= 1e-10 * pb.model.kappa_f, (s, dp)


def test_agreement_check_sees_a_split_stopped_early():
    """Negative control: the staggered split stopped after one pass (its old stopping
    point) is reported unconverged and its p is 10 Pa or more from the monolithic one."""
    pb, x0, ctx = _state("upper")
    ref = solve_step("monolithic", pb, x0.copy(), ctx).x
    one = solve_step("staggered", pb, x0.copy(), ctx, max_passes=1)
    assert not one.converged
    dp = np.abs(pb.layout.split(one.x)["p"] - pb.layout.split(ref)["p"]).max()
    assert dp > 10.0, dp


def test_round_off_floor_bounds_the_residual_noise():
    """The floor eps |K| |x| per block is what a change of x by one unit in the last place
    can do to the residual: a random ulp perturbation moves every block by at most it
    (measured 0.4-0.6 of it), so no solver is asked for less."""
    pb, x0, ctx = _state("upper")
    x = solve_step("monolithic", pb, x0.copy(), ctx).x
    norm = CoupledNorm(pb, pb.residual_scales(x0, ctx))
    floor = round_off_floor(pb, x, ctx, norm)
    R = pb.residual(x, ctx)
    rng = np.random.default_rng(1)
    for _ in range(3):
        xp = x * (1.0 + np.finfo(float).eps * rng.choice([-1.0, 1.0], x.size))
        Rp = pb.residual(xp, ctx)
        moved = norm.blocks({b: Rp[b] - R[b] for b in R})
        assert all(moved[b] <= floor[b] for b in R), (moved, floor)


@pytest.mark.parametrize("fluid", ["upper", "lower"])
def test_every_block_meets_its_tolerance(fluid):
    pb, x0, ctx = _state(fluid)
    for s in SOLVERS:
        r = solve_step(s, pb, x0.copy(), ctx)
        assert r.converged
        assert all(r.blocks[b] <= r.tolerances[b] for b in pb.names), (s, r.blocks,
                                                                        r.tolerances)


def _impermeable_state(n_r=6, n_z=24, steps=5):
    pb = _problem("upper", bath=False, n_r=n_r, n_z=n_z)
    t = 0.1 * np.arange(steps + 1)
    run = march(pb, pb.initial_state(rho0_f=500.0), t, solver="monolithic")
    ctx = StepContext(t=t[-1] + 0.1, dt=0.1, scheme="be", step=1, history=(run.states[-1],))
    return pb, run.states[-1], ctx


def test_fixed_stress_must_act_on_the_projected_dilatation():
    """Spectral radius of the linearised pass map on the constriction step without a bath
    (no drainage): the paper's split contracts (radius < 1), the pointwise fixed-stress law
    diverges (> 1: the F-bar dilatation is one value per element, so a fluid content
    varying inside an element keeps the fluid's slope kappa^f, which the pointwise law
    replaces by K^c), the projected one is nearly exact (< 1e-3; measured 1.4e-6), the
    drained split diverges."""
    pb, x0, ctx = _impermeable_state()
    x = solve_step("monolithic", pb, x0.copy(), ctx).x
    q = {s: pass_map_radius(pb, x, ctx, s) for s in
         ("undrained", "pointwise", "projected", "drained")}
    assert q["projected"] < 1e-3 < q["undrained"] < 1.0 < min(q["pointwise"], q["drained"]), q


def test_with_a_bath_the_slow_mode_is_the_drainage_layer():
    """With the bath on the top and lateral faces the slow mode of the split is the
    drainage boundary layer, thinner than an element (sqrt(D_eff dt) = 45 um against
    h = 94 um radially): the element-mean fixed stress cannot anticipate it (it is not
    applied on the bath's rows, where the fluid stress is held), so the projected law
    contracts no faster than the undrained split (measured 0.724 vs 0.716 on 6 x 24)."""
    pb, x0, ctx = _state("upper", n_r=6, n_z=24, steps=5)
    x = solve_step("monolithic", pb, x0.copy(), ctx).x
    q = {s: pass_map_radius(pb, x, ctx, s) for s in ("undrained", "projected")}
    assert 0.5 < q["undrained"] < 1.0 and 0.5 < q["projected"] < 1.0, q


def test_accelerated_converges_in_two_or_three_passes():
    """Without drainage the projected fixed-stress split with the finishing transport
    solve takes 2 passes (measured on 6 x 24); control (old behaviour): the pointwise law
    without the finishing solve needs >= 3x as many. With the bath (the drainage layer,
    previous test) Anderson does the work: at most 10 passes (measured 7), the bound
    this project sets for a coupled solver."""
    pb, x0, ctx = _impermeable_state()
    new = solve_step("accelerated", pb, x0.copy(), ctx)
    old = solve_step("accelerated", pb, x0.copy(), ctx, fixed_stress="pointwise",
                     finish=False)
    assert new.converged and new.iterations <= 3, new.iterations
    assert old.converged and old.iterations >= 3 * new.iterations, old.iterations
    pb, x0, ctx = _state("upper", n_r=6, n_z=24, steps=5)
    bathed = solve_step("accelerated", pb, x0.copy(), ctx)
    assert bathed.converged and bathed.iterations <= 10, bathed.iterations


def test_lower_bound_split_is_exact_in_one_pass():
    """The lower bound's momentum balance does not read the fluid content
    (``(equalpr)``, ``TissueModel.fluid_content_derivative`` = 0): one pass solves it."""
    pb, x0, ctx = _state("lower")
    assert mechanics_reads(pb) == ()
    r = solve_step("staggered", pb, x0.copy(), ctx)
    assert r.converged and r.iterations == 1


def test_drained_split_diverges():
    """``frozen="current"`` (mechanics at fixed fluid stress, i.e. fixed current
    concentration of the upper bound): the mechanics residual at the start of a pass grows
    and the step fails -- it is not the paper's split, which converges."""
    pb, x0, ctx = _state("upper")
    r = solve_step("staggered", pb, x0.copy(), ctx, frozen="current", max_passes=4)
    assert not r.converged
    # the mechanics residual at the start of pass 2 is far above the step's start, or the
    # frozen-stress mechanics of a pass itself diverges (both seen, depending on the floor)
    grew = len(r.pass_start) >= 2 and r.pass_start[-1] > 1e3 * r.pass_start[0]
    diverged = any("no convergence" in n for n in r.notes)
    assert grew or diverged, (r.pass_start, r.notes)


def test_monolithic_safeguard_breaks_the_cavitation_two_cycle():
    """With ``(cavitation)`` on the step 0.5 -> 0.6 s has quadrature points within 1e-8 of
    the kink J^* = 1; plain Newton two-cycles (control: not converged in 30 iterations),
    the safeguarded one converges in at most 10 coupled iterations, to the same state as
    the accelerated split."""
    pb, x0, ctx = _state("upper", n_r=6, n_z=24, steps=5, cavitation=True)
    plain = solve_step("monolithic", pb, x0.copy(), ctx, safeguard=None)
    assert not plain.converged
    r = solve_step("monolithic", pb, x0.copy(), ctx)
    assert r.converged and r.iterations <= 10, r.notes
    assert any("split pass" in n for n in r.notes)
    a = solve_step("accelerated", pb, x0.copy(), ctx)
    assert a.converged
    em, ea = _newton_error(pb, r.x, ctx), _newton_error(pb, a.x, ctx)
    for b, v in pb.layout.split(r.x).items():
        w = pb.layout.split(a.x)[b]
        assert np.abs(v - w).max() <= 2.0 * (em[b] + ea[b]) + 8e-16 * np.abs(v).max(), b


@pytest.mark.parametrize("solver", SOLVERS)
def test_fluid_mass_conserved_without_flux_boundaries(solver):
    pb = _problem("upper", bath=False)
    run = march(pb, pb.initial_state(rho0_f=500.0), [0.0, 0.1, 0.2, 0.3], solver=solver)
    m = [pb.total_fluid_mass(x) for x in run.states]
    assert np.max(np.abs(np.array(m) - m[0])) <= 1e-12 * m[0], m


def test_staggered_records_table_resnorms_quantities():
    pb = _problem("upper")
    run = march(pb, pb.initial_state(rho0_f=500.0), [0.0, 0.1], solver="monolithic")
    ctx = StepContext(t=0.2, dt=0.1, scheme="be", step=1, history=(run.states[-1],))
    rec = solve_step("staggered", pb, run.states[-1].copy(), ctx)
    assert rec.converged and rec.rows
    walls = [w for _, _, w in rec.rows]
    assert all(b >= a for a, b in zip(walls, walls[1:]))       # cumulative (R17)
    assert {p for p, _, _ in rec.rows} == set(range(1, rec.iterations + 1))
    assert len(rec.pass_start) == rec.iterations


def test_a_step_that_does_not_converge_names_the_block_farthest_from_its_tolerance():
    """No inadmissible state, Newton out of iterations: the culprit is the block with the
    largest ||R_b|| / (S_b tau_b) at the solver's last iterate (the record's own numbers),
    not None; control: the record of the same step says which block that is."""
    pb = _problem("upper")
    x0 = pb.initial_state(rho0_f=500.0)
    with pytest.raises(CoupledStepError) as err:
        march(pb, x0, [0.0, 0.1], solver="monolithic", max_cuts=0, max_iter=1)
    ctx = StepContext(t=0.1, dt=0.1, scheme="be", step=1, history=(x0,))
    rec = solve_step("monolithic", pb, x0.copy(), ctx, max_iter=1)
    assert not rec.converged
    ratios = {b: rec.blocks[b] / rec.tolerances[b] for b in rec.blocks}
    assert max(ratios.values()) > 1.0
    assert err.value.field == max(ratios, key=ratios.get) in pb.names
    assert f"culprit: field {err.value.field!r}" in str(err.value)


def test_failed_step_names_the_culprit(tmp_path):
    pb = _problem("upper")
    x0 = pb.initial_state(rho0_f=500.0)
    x0[pb.layout.slice("rho0_f")] = -1.0                      # inadmissible
    ck = tmp_path / "last.npz"
    with pytest.raises(CoupledStepError) as err:
        march(pb, x0, [0.0, 0.1], solver="monolithic", max_cuts=1, checkpoint=str(ck))
    assert err.value.field == "rho0_f" and err.value.element is not None
    assert ck.exists() and np.array_equal(np.load(ck)["x"], x0)
