"""The searches of the sizing studies, apart from any DP so that they can be tested alone:
the smallest size for which a case is feasible, by bisection on a monotone predicate (the
source power of thesis 6.2, the motors' S2 and S1 torques of 6.3.2, the supercap's capacitance
of 6.3.3), and the fixed point of a solution and the parameter it implies (the motors'
envelope at the storage's terminal voltage along the solution, 6.3.2)."""

from __future__ import annotations

from enum import Enum
from typing import Callable, TypeVar

R = TypeVar("R")
P = TypeVar("P")


def smallest_feasible(ok: Callable[[float], bool], lo: float, hi: float, tol: float) -> tuple[float, int]:
    """The smallest value in [lo, hi] (to ``tol``) for which ``ok`` holds, ``ok`` false below it
    and true above (monotone), and the number of calls of ``ok``: the bracket is halved until it
    is at most ``tol`` wide; its upper end is returned (``ok`` there is true, or it is ``hi``,
    which the caller has checked). The ends themselves are not evaluated."""
    runs = 0
    while hi - lo > tol:
        mid = 0.5 * (lo + hi)
        runs += 1
        if ok(mid):
            hi = mid
        else:
            lo = mid
    return hi, runs


class Verdict(Enum):
    """What a fixed-point pass decides about its solution at the parameter it implies."""

    ACCEPT = "accept"   # consistent: the solution is the answer
    REJECT = "reject"   # no answer (e.g. the solution violates a constraint at its own parameter)
    AGAIN = "again"     # not yet consistent: solve again at the implied parameter


def fixed_point(solve: Callable[[P], R | None], implied: Callable[[R], P], verdict: Callable[[R, P], Verdict],
                start: P, passes: int, keep_last: bool = False) -> tuple[R | None, int]:
    """A solution consistent with the parameter it implies, by fixed-point iteration: solve at
    ``start``; from each solution the parameter it implies (``implied``; the terminal voltage
    along a trajectory); ``verdict(solution, implied parameter)`` accepts it, rejects it, or
    asks for another pass at the implied parameter; at most ``passes`` passes. ``solve``
    returning None (infeasible) ends the search without an answer; so do passes run out,
    unless ``keep_last`` (then the last solution is the answer). Returns (answer or None,
    passes run)."""
    res, x = None, start
    for k in range(1, passes + 1):
        res = solve(x)
        if res is None:
            return None, k
        x = implied(res)
        v = verdict(res, x)
        if v is Verdict.ACCEPT:
            return res, k
        if v is Verdict.REJECT:
            return None, k
    return (res if keep_last else None), passes
