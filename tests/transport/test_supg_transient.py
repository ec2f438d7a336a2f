"""Transient SUPG on a travelling front (``verification.supg_transient``): the order at a
fixed Courant number with and without the transient limit dt/2 in tau, and the overshoot
of BDF2 on an unresolved front.

The front: u = erfc((x - 0.25 - t) / w(t)) / 2, w(0) = 0.2, D = 1e-2 m^2/s, a = 1 m/s, to
t = 0.5 s on n = 50, 100, 200 P1 elements (Pe_h = a h / 2D = 1, 0.5, 0.25) at C = a dt / h
= 0.25, BDF2: the paper's tau is capped by dt/2 = C h / (2a) while Pe_h > C, i.e. on all
three meshes; the steady tau reaches its diffusive limit h^2 / (4D) for Pe_h < 1, i.e. on
the finer two. Every march is deterministic: the margins below cover the distance from the
asymptotic rate, not noise.
"""

from __future__ import annotations

import pytest

from verification import supg_transient as tr

LEVELS = (50, 100, 200)
COURANT = 0.25


@pytest.fixture(scope="module")
def orders():
    rows = tr.convergence_table(D=1e-2, courants=(COURANT,), schemes=("bdf2",),
                                options=("galerkin", "paper", "steady"), levels=LEVELS)
    return {r["option"]: r for r in rows}


def _show(r):
    return (f"{r['option']}: order {r['order']:.3f}, rates {r['rates']}, finest L2 "
            f"{r['finest_L2']:.3e}")


def test_galerkin_bdf2_second_order_at_fixed_courant(orders):
    """Galerkin P1 + BDF2, dt = C h / a: O(h^2) + O(dt^2) = O(h^2). +- 0.1: a smooth front
    resolved by 10 ... 40 elements across w is in the asymptotic range (observed 2.01)."""
    r = orders["galerkin"]
    assert abs(r["order"] - 2.0) <= 0.1, _show(r)


def test_paper_tau_p1_drops_towards_first_order(orders):
    """The paper's tau (with dt/2): for P1 the SUPG residual lacks D u_xx (zero on every
    element), an inconsistency sum_K tau (a . grad w) D u_xx = O(tau D); with tau ~ dt/2 =
    C h / (2a), O(h) at a fixed Courant number, it dominates the O(h^2) Galerkin error on
    these meshes (Pe_h > C). Bound 1.5, midway between 1 and 2: below it the first-order
    term dominates (observed 1.26, per pair 1.21, 1.30)."""
    r = orders["paper"]
    assert r["order"] < 1.5, _show(r)
    assert r["order"] < orders["galerkin"]["order"] - 0.5, _show(r)


def test_steady_tau_restores_second_order(orders):
    """tau without dt/2 goes to h^2 / (4D) once Pe_h < 1, making the inconsistency O(h^2):
    the rate climbs back to 2 (observed fit 1.75, per pair 1.63, 1.87: the coarsest mesh,
    Pe_h = 1, is at the transition). Asserted: fit >= 1.6 and the finest pair (Pe_h 0.5 ->
    0.25, inside the O(h^2) regime) >= 1.75."""
    r = orders["steady"]
    assert r["order"] >= 1.6, _show(r)
    assert r["rates"][-1] >= 1.75, _show(r)
    assert r["order"] > orders["paper"]["order"] + 0.3, _show(r)


def test_order_is_not_the_error(orders):
    """The paper's tau converges more slowly but is the more accurate of the two on every
    mesh here (finest L2 6.7e-5 against 9.5e-5; Galerkin 1.8e-5): its O(h) term has the
    small constant C D / (2a). Pinned so that the register does not call the steady tau
    "more accurate" on the strength of its order alone."""
    for p_row, s_row in zip(orders["paper"]["rows"], orders["steady"]["rows"]):
        assert p_row["L2"] < s_row["L2"], (p_row, s_row)
    assert orders["galerkin"]["finest_L2"] < orders["paper"]["finest_L2"]


def test_steady_tau_loses_the_order_where_pe_h_exceeds_one():
    """D = 1e-3 (Pe_h = 10, 5, 2.5 on n = 50, 100, 200), C = 0.25: the steady tau stays at
    h/(2a) on every mesh and carries the O(h) term with the full constant D/(2a) (observed
    1.49), the paper's tau is ~ dt/2 = C h/(2a), the same term C = 0.25 times smaller,
    below the O(h^2) error here (observed 2.08). Bounds 1.7 / 1.9: a clear 0.2 from each."""
    rows = {r["option"]: r for r in tr.convergence_table(
        D=1e-3, courants=(COURANT,), schemes=("bdf2",), options=("paper", "steady"),
        levels=LEVELS)}
    assert rows["steady"]["order"] < 1.7, _show(rows["steady"])
    assert rows["paper"]["order"] > 1.9, _show(rows["paper"])


def test_paper_tau_p2_keeps_second_order():
    """The mechanism, not the time term: with P2 the Hessian term completes the residual,
    SUPG is consistent for any tau, and the paper's tau (dt/2 included) keeps the Galerkin
    order 2 (observed 2.00, time-limited: BDF2) on the same front and Courant number."""
    rows = tr.convergence_table(D=1e-2, courants=(COURANT,), schemes=("bdf2",),
                                options=("paper",), levels=(25, 50, 100), order=2)
    assert abs(rows[0]["order"] - 2.0) <= 0.1, _show(rows[0])


@pytest.fixture(scope="module")
def unresolved():
    front = tr.Front(D=1e-5, w0=tr.FRONTS["unresolved"])

    def run(scheme, option):
        return tr.run_case(front=front, n=25, courant=0.5, scheme=scheme, option=option)

    return {(s, o): run(s, o) for s, o in (("bdf2", "paper"), ("be", "paper"),
                                           ("bdf2", "galerkin"), ("bdf2", "yzbeta1"))}


def test_bdf2_overshoots_unresolved_front(unresolved):
    """w(0) = 0.01 on h = 0.04 (a quarter element), Pe_h = 2000, C = 0.5: a linear scheme of
    second order cannot be monotone (Godunov), and SUPG does not make BDF2 so: with the
    paper's tau the overshoot above the upstream state is several percent
    (observed 11.6 %), well above backward Euler's (4.3 %, its numerical diffusion
    dt a^2 / 2 damps the wiggle) and below Galerkin's (16.2 %). Bounds: > 5 %, and
    each ordering by a factor >= 1.3."""
    p_bdf2 = unresolved[("bdf2", "paper")]["overshoot_pct"]
    p_be = unresolved[("be", "paper")]["overshoot_pct"]
    g_bdf2 = unresolved[("bdf2", "galerkin")]["overshoot_pct"]
    assert p_bdf2 > 5.0, unresolved
    assert p_bdf2 > 1.3 * p_be, unresolved
    assert g_bdf2 > 1.3 * p_bdf2, unresolved


def test_yzbeta_cuts_the_bdf2_overshoot(unresolved):
    """YZbeta (beta = 1) adds nu = |Z| h / (2 |u_x|) where the residual Z is large, i.e. at
    the under-resolved front: the BDF2 overshoot falls below half of the paper's SUPG one
    (observed 2.9 % against 11.6 %)."""
    dc = unresolved[("bdf2", "yzbeta1")]["overshoot_pct"]
    assert dc < 0.5 * unresolved[("bdf2", "paper")]["overshoot_pct"], unresolved
