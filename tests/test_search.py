"""The sizing searches alone (``hevdp.studies.search``), without a DP."""

import pytest

from hevdp.studies.search import smallest_feasible


@pytest.mark.parametrize("threshold", [1.0, 17.3, 99.99, 600.0])
def test_smallest_feasible_brackets_the_threshold(threshold):
    calls = []

    def ok(x):
        calls.append(x)
        return x >= threshold

    x, runs = smallest_feasible(ok, 1.0, 600.0, 0.5)
    assert runs == len(calls) and 1.0 not in calls and 600.0 not in calls
    assert threshold <= x <= threshold + 0.5
    assert ok(x)


def test_smallest_feasible_returns_the_upper_end_when_nothing_inside_holds():
    assert smallest_feasible(lambda x: False, 0.0, 8.0, 1.0) == (8.0, 3)


def test_a_bracket_within_the_tolerance_is_not_searched():
    assert smallest_feasible(lambda x: pytest.fail("called"), 2.0, 2.4, 0.5) == (2.4, 0)


# ---------------------------------------------------------------- the fixed point of 6.3.2
from hevdp.studies.search import Verdict, fixed_point  # noqa: E402


def _voltage_toy(floor=None):
    """A toy of the motor study's fixed point: the "solution" at voltage ratio r draws the
    current 1 - r / 2, its terminal voltage ratio is 1 - 0.2 * current (fixed point r* = 0.8 / 0.9
    = 0.888...); accepted once within 1e-3 of its own voltage, rejected below ``floor``."""
    solved = []

    def solve(r):
        solved.append(r)
        return {"r": r, "current": 1.0 - r / 2}

    def verdict(res, r_own):
        if floor is not None and r_own < floor:
            return Verdict.REJECT
        return Verdict.ACCEPT if abs(r_own - res["r"]) < 1e-3 else Verdict.AGAIN

    return solve, (lambda res: 1.0 - 0.2 * res["current"]), verdict, solved


def test_fixed_point_converges_to_the_self_consistent_solution():
    solve, implied, verdict, solved = _voltage_toy()
    res, passes = fixed_point(solve, implied, verdict, 1.0, 20)
    assert passes == len(solved) and solved[0] == 1.0 and passes > 2
    assert res["r"] == pytest.approx(0.8 / 0.9, abs=1e-3)
    assert solved[1] == pytest.approx(0.9)   # each pass at the previous solution's own voltage


def test_fixed_point_out_of_passes_has_no_answer_unless_the_last_stands():
    solve, implied, verdict, solved = _voltage_toy()
    assert fixed_point(solve, implied, verdict, 1.0, 2) == (None, 2) and len(solved) == 2
    res, passes = fixed_point(solve, implied, verdict, 1.0, 2, keep_last=True)
    assert passes == 2 and res["r"] == pytest.approx(0.9)


def test_fixed_point_stops_on_a_rejected_or_infeasible_solution():
    solve, implied, verdict, solved = _voltage_toy(floor=0.95)
    assert fixed_point(solve, implied, verdict, 1.0, 20, keep_last=True) == (None, 1)
    assert fixed_point(lambda r: None, implied, verdict, 1.0, 20, keep_last=True) == (None, 1)
