"""One-state engine: deterministic DP for one continuous state whose increment does not depend
on the state (``x_{k+1} = x_k + S[k, j]``, e.g. a state of charge by Coulomb counting).

For such problems the next state of control j is the same shift of every grid node, so the
cost-to-go lookup is a contiguous read at a constant offset and weight: the kernel
(``template_onestate.py``) loops over controls outside and states inside (vectorised, parallel
over blocks of states). The edge of the feasible region is treated with the boundary-line
method: per stage the lowest and highest feasible states are found by bisection and the
cost-to-go is interpolated only inside them (see ``docs/engine.md``).

Memory: the engine keeps, per stage, the cost-to-go on the stage's grid (with the two virtual
boundary nodes) and the two boundary states: N x (n + 1) float64 plus 2 N. This is all the
forward reconstruction needs (it re-minimises stage cost plus interpolated cost-to-go, thesis
section 4.1.2, ref. [113]); no control index matrix is stored.
"""

from __future__ import annotations

import time
from functools import partial
from dataclasses import dataclass, field
from typing import Callable, ClassVar

import numpy as np

from .blocks import backward_in_blocks
from .core import (BISECT_ITERS, BaseProblem, Solution, StageGrids, check_shift, diagnose, empty_stage, kernels,
                   prepared, screened_reach, terminal_cost, trajectory_cost, window_control_range)
from .model import ModelSpec


@dataclass(frozen=True)
class OneStateProblem(BaseProblem):
    """A one-state DP problem.

    model     : the model (``ModelSpec``: features, cost, n_features).
    controls  : control grid values, shape (nu,).
    shift     : state increment per stage and control, shape (N, nu).
    params, tables: the model's parameters and tables (a float64 array each, or NamedTuples of
                floats and arrays), passed to its functions as p and t.
    control_range: optional (N, 2) first/last control index that can be admissible per stage,
                a superset the model guarantees (lets the kernel skip hopeless controls); first
                > last (``core.empty_range``): no control is admissible at that stage from any
                state, and the problem is reported infeasible before the backward pass.
    control_range_fn: optional callable(x_lo[N], x_hi[N]) -> (N, 2) control range that can be
                admissible from states in [x_lo, x_hi] (a superset; used per IDP window,
                intersected with control_range, ``core.window_control_range``).
    exo, x0, x_bounds, x_final, x_final_tol, terminal_weight, explain: ``core.BaseProblem``.
    """

    model: ModelSpec
    controls: np.ndarray
    shift: np.ndarray
    params: object
    tables: object
    control_range: np.ndarray | None = None
    control_range_fn: Callable[[np.ndarray, np.ndarray], np.ndarray] | None = field(default=None, compare=False)

    # its kernel template and the fields of the kernels' model group (S, U, W): core.kernels,
    # core.kernel_model
    KERNEL_TEMPLATE: ClassVar[str] = "template_onestate"
    KERNEL_ARRAYS: ClassVar[tuple[str, ...]] = ("shift", "controls", "exo")
    STAGE_FIELDS: ClassVar[tuple[str, ...]] = ("exo", "shift", "control_range")


def backward_pass(problem: OneStateProblem, grids: StageGrids, ready: tuple | None = None,
                  JR: np.ndarray | None = None):
    """The backward recursion alone: (Jext (N+1, n+1), BL, BH, transitions, first bad stage or -1).
    ``ready``: ``core.prepared(problem, grids)``, ``JR``: ``core.window_control_range(problem,
    grids)``, when the caller has them already."""
    k, (model, P, T) = ready or prepared(problem, grids)
    check_shift(problem, model[0])
    N = problem.n_stages
    Jext = np.full((N + 1, grids.n + 1), np.inf)
    BL = np.full(N + 1, np.nan)
    BH = np.full(N + 1, np.nan)
    Jext[N], BL[N], BH[N] = terminal_cost(problem, grids)
    JR = window_control_range(problem, grids) if JR is None else JR
    bad = empty_stage(JR)
    if bad >= 0:   # no admissible control at any state of some stage: infeasible, no stage run
        return Jext, BL, BH, 0, bad
    grid = grids.kernel_grid()
    store = (Jext, BL, BH)
    transitions, bad = backward_in_blocks(N, lambda lo, hi: k.backward(model, P, T, grid, store, BISECT_ITERS, JR, lo, hi))
    return Jext, BL, BH, int(transitions), int(bad)


def solve(problem: OneStateProblem, grids: StageGrids, screen_start: bool = False) -> Solution:
    """Backward recursion on ``grids`` and forward reconstruction from ``problem.x0``;
    ``screen_start``: first ``core.screened_reach``."""
    k, data = ready = prepared(problem, grids)
    model, P, T = data
    start, final = f"x0 = {problem.x0}", f"the final state {problem.x_final} ± {problem.x_final_tol}"
    reach_fn = partial(k.reach_forward, problem.x0, *data, *problem.x_bounds)   # the forward reach from x0
    reach = screened_reach(problem, grids, reach_fn, solve, start, final) if screen_start else None
    t0 = time.perf_counter()
    JR = window_control_range(problem, grids)
    Jext, BL, BH, transitions, bad = backward_pass(problem, grids, ready, JR)
    g0, d, n = grid = grids.kernel_grid()
    fail = -1
    if bad < 0:
        X, jidx, L, fail = k.forward(problem.x0, model, P, T, grid, (Jext, BL, BH), JR)
    if bad >= 0 or fail >= 0:
        raise diagnose(problem, reach_fn() if reach is None else reach, max(bad, fail), bad < 0, start, final)
    runtime = time.perf_counter() - t0
    cost = trajectory_cost(problem, L, X[-1])
    pos = (problem.x0 - g0[0]) / d
    m = int(np.clip(np.floor(pos), 0, n - 1))
    j0 = float(Jext[0, m] + (pos - m) * (Jext[0, m + 1] - Jext[0, m])) if (pos - m) > 0 else float(Jext[0, m])
    return Solution(
        x=X, control_index=jidx, control=model[1][jidx], stage_cost=L, cost=cost,
        transitions=int(transitions), runtime_s=runtime, grids=grids,
        cost_to_go_x0=j0, bounds_lo=BL, bounds_hi=BH,
    )

