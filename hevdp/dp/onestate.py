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
from dataclasses import dataclass, field, fields, replace
from typing import Callable, ClassVar

import numba
import numpy as np

from ..errors import InfeasibleError
from ..limits import SizeError, require_memory
from .blocks import backward_in_blocks
from .core import (BISECT_ITERS, BaseProblem, Solution, StageGrids, check_shift, diagnose, empty_stage,
                   features_at_ends, kernel_data, kernels, prepared, same_value, screened_reach,
                   terminal_cost, trajectory_cost, window_control_range)
from .memory import GENERIC_HINT, onestate_bytes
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
    transitions, bad = backward_in_blocks(N, lambda lo, hi: k.backward(model, P, T, grid, store, BISECT_ITERS, JR, lo,
                                                                       hi, numba.get_num_threads()))
    return Jext, BL, BH, int(transitions), int(bad)


def solve(problem: OneStateProblem, grids: StageGrids, screen_start: bool = False) -> Solution:
    """Backward recursion on ``grids`` and forward reconstruction from ``problem.x0``;
    ``screen_start``: first ``core.screened_reach``."""
    k, data = ready = prepared(problem, grids)
    start, final = _ends(problem)
    reach_fn = partial(k.reach_forward, problem.x0, *data, *problem.x_bounds)   # the forward reach from x0
    reach = screened_reach(problem, grids, reach_fn, solve, start, final) if screen_start else None
    t0 = time.perf_counter()
    JR = window_control_range(problem, grids)
    Jext, BL, BH, transitions, bad = backward_pass(problem, grids, ready, JR)
    sol, fail = _reconstruct(problem, grids, k, data, (Jext, BL, BH), JR, transitions) if bad < 0 else (None, -1)
    if sol is None:
        raise diagnose(problem, reach_fn() if reach is None else reach, max(bad, fail), bad < 0, start, final)
    return replace(sol, runtime_s=time.perf_counter() - t0)


def _ends(problem: OneStateProblem) -> tuple[str, str]:
    """The initial and the final state in words, for ``core.diagnose``."""
    return f"x0 = {problem.x0}", f"the final state {problem.x_final} ± {problem.x_final_tol}"


def _reconstruct(problem: OneStateProblem, grids: StageGrids, k, data, store, JR, transitions: int):
    """The forward reconstruction from x0 on a backward pass's ``store`` (Jext, BL, BH): (the
    Solution, its runtime_s 0, and -1) or (None, the stage where it failed)."""
    model, P, T = data
    Jext = store[0]
    g0, d, n = grid = grids.kernel_grid()
    X, jidx, L, fail = k.forward(problem.x0, model, P, T, grid, store, JR)
    if fail >= 0:
        return None, fail
    cost = trajectory_cost(problem, L, X[-1])
    pos = (problem.x0 - g0[0]) / d
    m = int(np.clip(np.floor(pos), 0, n - 1))
    j0 = float(Jext[0, m] + (pos - m) * (Jext[0, m + 1] - Jext[0, m])) if (pos - m) > 0 else float(Jext[0, m])
    return Solution(
        x=X, control_index=jidx, control=model[1][jidx], stage_cost=L, cost=cost,
        transitions=int(transitions), runtime_s=0.0, grids=grids,
        cost_to_go_x0=j0, bounds_lo=store[1], bounds_hi=store[2],
    ), -1


# --- families ---------------------------------------------------------------------------------

def family_of(problems) -> bool:
    """Whether ``problems`` form a family that ``solve_family`` solves in one backward pass: two
    or more one-state problems of one model with a cost split (``ModelSpec.family_parameter``),
    NamedTuple params that differ in that field only, and everything else (controls,
    increments, exogenous inputs, tables, x0, bounds, final band, control ranges) equal. The
    first member's ``control_range_fn`` and ``explain`` serve all (the ranges are supersets of
    the admissible controls, which the family parameter does not change)."""
    if len(problems) < 2 or not all(isinstance(p, OneStateProblem) for p in problems):
        return False
    p0 = problems[0]
    name = p0.model.family_parameter
    if name is None or not hasattr(p0.params, "_fields") or name not in p0.params._fields:
        return False
    base = p0.params._replace(**{name: 0.0})
    for p in problems[1:]:
        if p.model != p0.model or type(p.params) is not type(p0.params) or not same_value(p.params._replace(**{name: 0.0}), base):
            return False
        if not all(same_value(getattr(p0, f.name), getattr(p, f.name)) for f in fields(OneStateProblem)
                   if f.compare and f.name not in ("params", "model")):
            return False
    return True


def _check_family(problems, k, data, Q: np.ndarray, samples: int = 16) -> None:
    """Spot check of the model's cost split: at a few (stage, control) and both ends of the
    state range, each member's ``cost`` equals ``cost_finish(cost_shared(...), u, q)`` bit for
    bit (the family kernel would otherwise give wrong costs-to-go without any sign)."""
    (S, U, W, nf), P, T = data
    lo, hi = problems[0].x_bounds
    F = features_at_ends(k, problems[0], nf, P, T)
    Ps = [kernel_data(p.params) for p in problems]
    rng = np.random.default_rng(0)
    for _ in range(samples):
        st, u = int(rng.integers(problems[0].n_stages)), float(U[rng.integers(U.size)])
        for i in range(2):
            s = k.MODEL_COST_SHARED(st, F, i, u, W[st], P, T)
            for Pv, q in zip(Ps, Q):
                c = k.MODEL_COST(st, F, i, u, W[st], Pv, T)
                f = k.MODEL_COST_FINISH(s, u, float(q), P)
                if not same_value(float(c), float(f)):
                    raise ValueError(
                        f"the model's cost split (cost_shared, cost_finish) does not give its cost: {f!r} "
                        f"instead of {c!r} at {problems[0].model.family_parameter} = {q}, stage {st}, u = {u}, "
                        f"x = {(lo, hi)[i]}")


def solve_family(problems, grids: StageGrids) -> list[Solution] | None:
    """One DP pass on ``grids`` for every member of a family (``family_of``): one backward
    recursion with the shared part of each stage cost evaluated once for all members
    (``backward_family`` of the template), then each member's forward reconstruction. Each
    member's solution is bit for bit the one ``solve`` gives it (the same operations on the
    same numbers, tests/test_family.py); its ``runtime_s`` is the shared pass's time divided
    among the members plus its own reconstruction. None when the problems are no family, the
    family's cost-to-go would not fit in memory, or the pass fails or the members' feasible
    sets come apart at a numerical corner: the caller then solves them one by one (which also
    reports a failure as ``solve`` does)."""
    if not family_of(problems):
        return None
    V, N, p0 = len(problems), problems[0].n_stages, problems[0]
    try:
        require_memory(V * onestate_bytes(N, grids.n), f"a family of {V} DP passes", GENERIC_HINT)
    except SizeError:
        return None
    k, data = prepared(p0, grids)
    model, P, T = data
    check_shift(p0, model[0])
    Q = np.array([float(getattr(p.params, p0.model.family_parameter)) for p in problems])
    _check_family(problems, k, data, Q)
    t0 = time.perf_counter()
    JR = window_control_range(p0, grids)
    if empty_stage(JR) >= 0:
        return None
    Jext = np.full((N + 1, V, grids.n + 1), np.inf)
    BL = np.full(N + 1, np.nan)
    BH = np.full(N + 1, np.nan)
    try:
        for v, p in enumerate(problems):
            Jext[N, v], BL[N], BH[N] = terminal_cost(p, grids)
    except InfeasibleError:   # the final band misses the grid: solve says so
        return None
    grid = grids.kernel_grid()
    transitions, apart, bad = backward_in_blocks(
        N, lambda lo, hi: k.backward_family(model, P, T, Q, grid, (Jext, BL, BH), BISECT_ITERS, JR, lo, hi,
                                            numba.get_num_threads()))
    if apart or bad >= 0:
        return None
    shared = (time.perf_counter() - t0) / V
    out = []
    for v, p in enumerate(problems):
        t1 = time.perf_counter()
        store = (np.ascontiguousarray(Jext[:, v, :]), BL, BH)
        # the member's parameters; its arrays and tables are the family's
        sol, _ = _reconstruct(p, grids, k, (model, kernel_data(p.params), T), store, JR, transitions)
        if sol is None:
            return None
        out.append(replace(sol, runtime_s=shared + time.perf_counter() - t1))
    return out


# --- starts: one problem from several initial states --------------------------------------------

def starts_of(problems) -> bool:
    """Whether ``problems`` are one problem from several initial states: two or more one-state
    problems equal in everything but ``x0`` (model, parameters, tables, controls, increments,
    exogenous inputs, bounds, final band, control ranges). The backward recursion does not read
    x0, so ``solve_starts`` runs it once for all of them; the first problem's
    ``control_range_fn`` and ``explain`` serve all, as for a family."""
    if len(problems) < 2 or not all(isinstance(p, OneStateProblem) for p in problems):
        return False
    p0 = problems[0]
    return all(p.model == p0.model and all(same_value(getattr(p0, f.name), getattr(p, f.name))
                                           for f in fields(OneStateProblem)
                                           if f.compare and f.name not in ("x0", "model"))
               for p in problems[1:])


def solve_starts(problems, grids: StageGrids) -> "list[Solution | InfeasibleError] | None":
    """One DP pass on ``grids`` for problems that differ only in their initial state
    (``starts_of``): one backward recursion, then a forward reconstruction from each x0. Each
    solution is bit for bit the one ``solve`` gives its problem (``solve`` is the same backward
    pass and the same reconstruction, tests/test_family.py); its ``runtime_s`` is the shared
    pass's time divided among the problems plus its own reconstruction. A member without a
    feasible trajectory from its x0 gets, in place of a solution, the error ``solve`` raises
    for it (``run(first=)`` raises it). None when the problems are no such group or the
    backward pass fails: solve them one by one."""
    if not starts_of(problems):
        return None
    p0 = problems[0]
    k, data = ready = prepared(p0, grids)
    t0 = time.perf_counter()
    JR = window_control_range(p0, grids)
    try:
        Jext, BL, BH, transitions, bad = backward_pass(p0, grids, ready, JR)
    except InfeasibleError:   # the final band misses the grid: solve says so
        return None
    if bad >= 0:
        return None
    shared = (time.perf_counter() - t0) / len(problems)
    out = []
    for p in problems:
        t1 = time.perf_counter()
        sol, fail = _reconstruct(p, grids, k, data, (Jext, BL, BH), JR, transitions)
        if sol is None:   # as solve reports it: the reach from this x0, the stage where it failed
            reach = k.reach_forward(p.x0, *data, *p.x_bounds)
            out.append(diagnose(p, reach, fail, True, *_ends(p)))
        else:
            out.append(replace(sol, runtime_s=shared + time.perf_counter() - t1))
    return out
