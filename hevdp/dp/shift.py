"""Shift engine: deterministic DP for one continuous state whose increment does not depend on
the state (``x_{k+1} = x_k + S[k, j]``, e.g. a state of charge by Coulomb counting).

For such problems the next state of control j is the same shift of every grid node, so the
cost-to-go lookup is a contiguous read at a constant offset and weight: the kernel loops over
controls outside and states inside (vectorised, parallel over blocks of states). The edge of
the feasible region is treated with the boundary-line method: per stage the lowest and
highest feasible states are found by bisection and the cost-to-go is interpolated only inside
them (see ``docs/engine.md``).

Memory: the engine keeps, per stage, the cost-to-go on the stage's grid (with the two virtual
boundary nodes) and the two boundary states: N x (n + 1) float64 plus 2 N. This is all the
forward reconstruction needs (it re-minimises stage cost plus interpolated cost-to-go, thesis
section 4.1.2, ref. [113]); no control index matrix is stored.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from ..errors import InfeasibleError
from .blocks import backward_in_blocks
from .codegen import ModelFunctions, load_kernels
from .memory import check_problem

BISECT_ITERS = 32  # boundary states to 2**-32 of a grid cell


@dataclass(frozen=True)
class ShiftProblem:
    """A one-state DP problem.

    functions : the model's numba functions (features, cost).
    controls  : control grid values, shape (nu,).
    shift     : state increment per stage and control, shape (N, nu).
    exo       : exogenous inputs per stage, shape (N, nw).
    params    : scalar model parameters; tables: model tables (1-D float64).
    n_features: number of per-state features the model's feature function fills.
    x0        : initial state; x_bounds: physical state range (lo, hi).
    x_final   : target final state (None: free); x_final_tol: hard tolerance band half-width.
    terminal_weight: if set, a soft terminal cost weight * (x_N - x_final)^2 replaces the band.
    control_range: optional (N, 2) first/last control index that can be admissible per stage,
                a superset the model guarantees (lets the kernel skip hopeless controls).
    explain   : optional callable(stage, x_lo, x_hi) -> str giving the physical reason why no
                control is admissible at ``stage`` from states in [x_lo, x_hi].
    """

    functions: ModelFunctions
    controls: np.ndarray
    shift: np.ndarray
    exo: np.ndarray
    params: np.ndarray
    tables: np.ndarray
    n_features: int
    x0: float
    x_bounds: tuple[float, float]
    x_final: float | None
    x_final_tol: float = 1e-5
    terminal_weight: float | None = None
    control_range: np.ndarray | None = None
    explain: Callable[[int, float, float], str] | None = field(default=None, compare=False)

    @property
    def n_stages(self) -> int:
        return self.exo.shape[0]


@dataclass(frozen=True)
class StageGrids:
    """Uniform grids of n nodes with spacing d; stage k starts at g0[k] (N + 1 stages)."""

    g0: np.ndarray
    d: float
    n: int

    @staticmethod
    def nodes(lo: float, hi: float, d: float) -> int:
        """Nodes of the full grid of spacing about ``d`` on [lo, hi]."""
        return int(round((hi - lo) / d)) + 1

    @classmethod
    def full(cls, lo: float, hi: float, d: float, n_stages: int) -> "StageGrids":
        n = cls.nodes(lo, hi, d)
        return cls(np.full(n_stages + 1, lo), (hi - lo) / (n - 1), n)

    @classmethod
    def tube(cls, center: np.ndarray, width: float, n: int, lo: float, hi: float) -> "StageGrids":
        """Window of the given width around ``center`` per stage, shifted to stay in [lo, hi]."""
        width = min(width, hi - lo)
        g0 = np.clip(center - 0.5 * width, lo, hi - width)
        return cls(g0, width / (n - 1), n)


@dataclass
class ShiftSolution:
    x: np.ndarray            # optimal state trajectory, N + 1
    control_index: np.ndarray  # N
    control: np.ndarray      # N
    stage_cost: np.ndarray   # N
    cost: float              # sum of stage costs along the trajectory (+ terminal cost)
    cost_to_go_x0: float     # interpolated J(0, x0); equals ``cost`` up to interpolation error
    transitions: int         # evaluated (state, control) pairs in the backward pass
    runtime_s: float
    grids: StageGrids
    bounds_lo: np.ndarray    # feasible-region boundary lines, N + 1
    bounds_hi: np.ndarray


def _kernels(problem: ShiftProblem):
    return load_kernels("template_shift", problem.functions)


def _terminal(problem: ShiftProblem, grids: StageGrids, Jext, BL, BH) -> None:
    N = problem.n_stages
    x = grids.g0[N] + grids.d * np.arange(grids.n)
    lo_win, hi_win = x[0], x[-1]
    if problem.terminal_weight is not None:
        J = problem.terminal_weight * (x - problem.x_final) ** 2
        Jext[N, : grids.n] = J
        Jext[N, grids.n] = J[-1]
        BL[N], BH[N] = lo_win, hi_win
        return
    if problem.x_final is None:  # free final state
        Jext[N, :] = 0.0
        BL[N], BH[N] = lo_win, hi_win
        return
    lo = max(problem.x_final - problem.x_final_tol, lo_win)
    hi = min(problem.x_final + problem.x_final_tol, hi_win)
    if lo > hi:
        raise InfeasibleError(
            f"final state {problem.x_final} lies outside the state grid of the last stage "
            f"[{lo_win:.6g}, {hi_win:.6g}]",
            stage=N,
        )
    # J_N = 0 on the band; nodes within one cell of it carry 0 so that interpolation inside
    # the band is exact (the next-state range test keeps everything outside the band out).
    inside = (x >= lo - grids.d) & (x <= hi + grids.d)
    Jext[N, : grids.n] = np.where(inside, 0.0, np.inf)
    Jext[N, grids.n] = Jext[N, grids.n - 1]
    BL[N], BH[N] = lo, hi


def _arrays(problem: ShiftProblem):
    return (
        np.ascontiguousarray(problem.shift, dtype=np.float64),
        np.ascontiguousarray(problem.controls, dtype=np.float64),
        np.ascontiguousarray(problem.exo, dtype=np.float64),
        np.ascontiguousarray(problem.params, dtype=np.float64),
        np.ascontiguousarray(problem.tables, dtype=np.float64),
    )


def _infeasible(problem: ShiftProblem, stage: int, what: str, x_lo: float | None = None,
                x_hi: float | None = None) -> InfeasibleError:
    lo, hi = problem.x_bounds
    x_lo = lo if x_lo is None else x_lo
    x_hi = hi if x_hi is None else x_hi
    reason = problem.explain(stage, x_lo, x_hi) if problem.explain is not None else None
    msg = f"infeasible problem: {what} (time step {stage})"
    if reason:
        msg += f": {reason}"
    return InfeasibleError(msg, stage=stage, reason=reason)


def backward_pass(problem: ShiftProblem, grids: StageGrids):
    """The backward recursion alone: (Jext (N+1, n+1), BL, BH, transitions, first bad stage or -1)."""
    check_problem(problem, grids.n)  # before any allocation (and before the kernel load)
    k = _kernels(problem)
    S, U, W, P, T = _arrays(problem)
    N = problem.n_stages
    if S.shape != (N, U.shape[0]):
        raise ValueError(f"shift must have shape (N, nu) = {(N, U.shape[0])}, got {S.shape}")
    Jext = np.full((N + 1, grids.n + 1), np.inf)
    BL = np.full(N + 1, np.nan)
    BH = np.full(N + 1, np.nan)
    _terminal(problem, grids, Jext, BL, BH)
    if problem.control_range is None:
        JR = np.zeros((N, 2), dtype=np.int64)
        JR[:, 1] = U.shape[0] - 1
    else:
        JR = np.ascontiguousarray(problem.control_range, dtype=np.int64)
    g0 = np.ascontiguousarray(grids.g0, dtype=np.float64)
    transitions, bad = backward_in_blocks(N, lambda lo, hi: k.backward(
        S, U, W, P, T, problem.n_features, g0, grids.d, grids.n, Jext, BL, BH, BISECT_ITERS, JR, lo, hi))
    return Jext, BL, BH, int(transitions), int(bad)


def solve(problem: ShiftProblem, grids: StageGrids) -> ShiftSolution:
    """Backward recursion on ``grids`` and forward reconstruction from ``problem.x0``."""
    check_problem(problem, grids.n)
    k = _kernels(problem)
    S, U, W, P, T = _arrays(problem)
    t0 = time.perf_counter()
    Jext, BL, BH, transitions, bad = backward_pass(problem, grids)
    if bad >= 0:
        raise _diagnose(problem, k, bad)
    g0 = np.ascontiguousarray(grids.g0, dtype=np.float64)
    X, jidx, L, fail = k.forward(
        problem.x0, S, U, W, P, T, problem.n_features, g0, grids.d, grids.n, Jext, BL, BH
    )
    if fail >= 0:
        raise _diagnose(problem, k, fail, from_start=True)
    runtime = time.perf_counter() - t0
    cost = float(L.sum())
    if problem.terminal_weight is not None:
        cost += problem.terminal_weight * (X[-1] - problem.x_final) ** 2
    pos = (problem.x0 - g0[0]) / grids.d
    m = int(np.clip(np.floor(pos), 0, grids.n - 1))
    j0 = float(Jext[0, m] + (pos - m) * (Jext[0, m + 1] - Jext[0, m])) if (pos - m) > 0 else float(Jext[0, m])
    return ShiftSolution(
        x=X, control_index=jidx, control=U[jidx], stage_cost=L, cost=cost,
        cost_to_go_x0=j0, transitions=int(transitions), runtime_s=runtime,
        grids=grids, bounds_lo=BL, bounds_hi=BH,
    )


def final_out_of_reach(problem, LO: np.ndarray, HI: np.ndarray) -> str | None:
    """Why a hard final band cannot be met when it lies outside the states reachable at the
    last stage (LO[N]..HI[N] of ``reach_forward``); None when it does not."""
    if problem.x_final is None or problem.terminal_weight is not None:
        return None
    lo, hi = problem.x_final - problem.x_final_tol, problem.x_final + problem.x_final_tol
    if LO[-1] <= hi and lo <= HI[-1]:
        return None
    return (f"the final state {problem.x_final} ± {problem.x_final_tol} lies outside the states reachable "
            f"from x0 = {problem.x0}, {LO[-1]:.6g}..{HI[-1]:.6g} at the last stage")


def _diagnose(problem: ShiftProblem, k, stage: int, from_start: bool = False) -> InfeasibleError:
    """Turn a failing stage into the first stage from which the problem is infeasible."""
    S, U, W, P, T = _arrays(problem)
    lo, hi = problem.x_bounds
    LO, HI, empty = k.reach_forward(problem.x0, S, U, W, P, T, problem.n_features, lo, hi)
    if empty >= 0:
        return _infeasible(problem, empty, "no admissible control from any reachable state",
                           LO[empty], HI[empty])
    what = final_out_of_reach(problem, LO, HI)
    if what:
        return _infeasible(problem, problem.n_stages, what, LO[-1], HI[-1])
    if from_start:
        return _infeasible(
            problem, stage,
            f"no admissible control keeps the trajectory from x0 = {problem.x0} able to reach "
            f"the final state {problem.x_final} ± {problem.x_final_tol}",
        )
    return _infeasible(
        problem, stage,
        f"from this stage on no state can reach the final state {problem.x_final} "
        f"± {problem.x_final_tol}",
    )


@dataclass
class IDPResult:
    iterations: list[ShiftSolution]

    @property
    def final(self) -> ShiftSolution:
        return self.iterations[-1]

    @property
    def runtime_s(self) -> float:
        return sum(s.runtime_s for s in self.iterations)

    @property
    def transitions(self) -> int:
        return sum(s.transitions for s in self.iterations)


def solve_idp(
    problem: ShiftProblem,
    dx0: float,
    iterations: int = 5,
    reduction: float = 0.5,
    on_iteration: Callable[[int, ShiftSolution], None] | None = None,
    solve_fn: Callable | None = None,
) -> IDPResult:
    """Iterative DP (thesis 4.1.2): a full grid of spacing ``dx0``, then ``iterations - 1``
    passes on a tube around the last trajectory whose width shrinks by ``reduction`` while
    the number of nodes stays the same (so the spacing shrinks by ``reduction`` too).
    ``solve_fn(problem, grids)`` is the one-pass solver (default: this engine's ``solve``;
    the two-state engine passes its own, the tube being on the shift state x)."""
    solve_fn = solve_fn or solve
    lo, hi = problem.x_bounds
    grids = StageGrids.full(lo, hi, dx0, problem.n_stages)
    sols: list[ShiftSolution] = []
    width = hi - lo
    for it in range(iterations):
        if it > 0:
            width *= reduction
            grids = StageGrids.tube(sols[-1].x, width, grids.n, lo, hi)
        sol = solve_fn(problem, grids)
        sols.append(sol)
        if on_iteration is not None:
            on_iteration(it, sol)
    return IDPResult(sols)
