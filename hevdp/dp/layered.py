"""Layered engine: the shift state x of ``hevdp.dp.onestate`` (state-independent increment,
e.g. SOC by Coulomb counting) times a secondary state y on a fixed uniform grid of layers, and
two controls (u shifts x; v is a second control such as a cooling power or a gear).

The secondary state may be

* continuous (a temperature): the model returns any next value, the cost-to-go is interpolated
  linearly between the two neighbouring layers;
* discrete (an engine on/off timer, a gear): the model only ever returns layer values, which
  are never interpolated.

Per layer the engine keeps the boundary lines of the one-state engine (exact lowest/highest
feasible x by bisection, virtual nodes), so a narrow final band of x (SOC_f +- 2e-5) holds
exactly on a coarse grid. The next secondary value must lie within [YL, YH] of the next stage:
the physical range for interior stages, the final band for stage N.

The model plugs in through numba functions (``features``, ``cost``, ``next`` and optional ones;
see ``template_layered.py``). Memory: (N + 1) x layers x (n + 1) float64 for the cost-to-go plus two
boundary states per stage and layer; no control-index matrix (the forward pass re-minimises).
"""

from __future__ import annotations

import time
from functools import partial
from dataclasses import dataclass, field, replace
from typing import Callable, ClassVar

import numpy as np

from .blocks import backward_in_blocks
from .core import (BISECT_ITERS, BaseProblem, Solution, StageGrids, check_shift, diagnose, empty_stage,
                   features_at_ends, kernels, prepared, same_value, screened_reach, terminal_cost,
                   trajectory_cost, window_control_range)
from .model import ModelSpec


@dataclass(frozen=True)
class LayerGrid:
    """Secondary-state layers y_m = y0 + m * dy, m < n (dy = 1 and y0 = 0 for a discrete state)."""

    y0: float
    dy: float
    n: int

    @classmethod
    def between(cls, lo: float, hi: float, step: float) -> "LayerGrid":
        n = int(round((hi - lo) / step)) + 1
        if n < 1:
            raise ValueError("empty secondary grid")
        return cls(lo, (hi - lo) / (n - 1) if n > 1 else 1.0, n)

    @property
    def values(self) -> np.ndarray:
        return self.y0 + self.dy * np.arange(self.n)


@dataclass(frozen=True)
class LayeredProblem(BaseProblem):
    """A two-state DP problem (see the module docstring).

    model: the model (``ModelSpec``: its functions, optional parts and promises).
    controls, controls2: grids of u (shifts x) and v; shift: (N, nu) increments of x.
    params, tables: the model's parameters and tables (arrays or NamedTuples, as p and t).
    layers: the secondary grid; y_bounds: physical range of y for stages 1..N-1;
    y0: initial secondary value; y_final_band: (lo, hi) admissible final y (None: y_bounds).
    discrete: the model only returns layer values (no interpolation in y, no boundary lines in y).
    resets: use the model's ``reset_class`` (when it has one): reset transitions (same cost
            and next y from every layer) are evaluated once per state, not once per layer.
            False: the general kernel (the same cost-to-go; for checks).
    cost_lower_bound: use the model's ``cost_lower_bound`` (when it has one, with
            y_next_independent_of_x): a branch and bound per stage: a probe (every 16th u)
            gives each state an upper bound, blocks of 32 controls whose bound (the cost's
            line and the cost-to-go they can read, taken together) cannot beat it are
            skipped, the rest evaluated. The same cost-to-go bit for bit, fewer
            evaluations (docs/engine.md). Spot-checked. False: no branch and bound.
    control_range: as OneStateProblem.
    exo, x0, x_bounds, x_final, x_final_tol, terminal_weight, explain: ``core.BaseProblem``.
    control_range_fn: optional callable(x_lo[N], x_hi[N]) -> (N, 2) control range that can be
    admissible from states in [x_lo, x_hi] (a superset; used per IDP window, intersected with
    control_range).
    """

    model: ModelSpec
    controls: np.ndarray
    controls2: np.ndarray
    shift: np.ndarray
    params: object
    tables: object
    layers: LayerGrid
    y0: float
    y_bounds: tuple[float, float]
    y_final_band: tuple[float, float] | None = None
    discrete: bool = False
    resets: bool = True
    cost_lower_bound: bool = True
    control_range: np.ndarray | None = None
    control_range_fn: Callable[[np.ndarray, np.ndarray], np.ndarray] | None = field(default=None, compare=False)

    # its kernel template and the fields of the kernels' model group (S, U, V, W): core.kernels,
    # core.kernel_model
    KERNEL_TEMPLATE: ClassVar[str] = "template_layered"
    KERNEL_ARRAYS: ClassVar[tuple[str, ...]] = ("shift", "controls", "controls2", "exo")
    STAGE_FIELDS: ClassVar[tuple[str, ...]] = ("exo", "shift", "control_range")

    def head(self, stages: int) -> "LayeredProblem":
        """``BaseProblem.head``, free in y too."""
        return replace(super().head(stages), y_final_band=None)

    @property
    def uses_resets(self) -> bool:
        return self.resets and self.model.reset_class is not None

    @property
    def uses_lower_bound(self) -> bool:
        """Whether the kernel runs its branch and bound (see ``cost_lower_bound``)."""
        return self.cost_lower_bound and self.model.prunes


def _layers(problem: LayeredProblem) -> tuple:
    L = problem.layers
    return float(L.y0), float(L.dy), int(L.n)


def _y_ranges(problem: LayeredProblem) -> tuple[np.ndarray, np.ndarray]:
    N = problem.n_stages
    lo, hi = problem.y_bounds
    YL = np.full(N + 1, float(lo))
    YH = np.full(N + 1, float(hi))
    if problem.y_final_band is not None:
        YL[N], YH[N] = problem.y_final_band
    # stage 0: only used to check that a layer next to y0 is feasible
    YL[0], YH[0] = problem.y0 - problem.layers.dy, problem.y0 + problem.layers.dy
    return YL, YH


def _terminal(problem: LayeredProblem, grids: StageGrids, Jext, BL, BH) -> None:
    N = problem.n_stages
    L = problem.layers
    J, lo, hi = terminal_cost(problem, grids)
    Jext[N, :, :] = J
    BL[N, :], BH[N, :] = lo, hi
    # layers farther than one layer spacing from the final y band are unreachable; the ones
    # within it carry J = 0 so that interpolation inside the band is exact (the y range test
    # keeps everything outside the band out)
    ylo, yhi = problem.y_final_band if problem.y_final_band is not None else problem.y_bounds
    yv = L.values
    far = (yv < ylo - L.dy * (1 - 1e-9)) | (yv > yhi + L.dy * (1 - 1e-9))
    Jext[N, far, :] = np.inf
    BL[N, far], BH[N, far] = np.inf, -np.inf


def _check_promises(problem: LayeredProblem, k, data, samples: int = 16) -> None:
    """Spot check of ``y_next_independent_of_x`` (the model's next y at both ends of the x range),
    ``cost_independent_of_y`` (the stage cost at the lowest and highest layer) and
    ``cost_lower_bound`` (the bound over an interval of u at most the finite costs inside it)
    for a few (stage, layer, u, v). The fast kernels would otherwise compute wrong costs-to-go
    without any sign. A few model calls from Python per backward pass."""
    (S, U, V, W, nf), P, T = data
    lo, hi = problem.x_bounds
    F = features_at_ends(k, problem, nf, P, T)
    rng = np.random.default_rng(0)
    yv = problem.layers.values
    for _ in range(samples):
        st = int(rng.integers(problem.n_stages))
        y = float(yv[rng.integers(yv.size)])
        u = float(U[rng.integers(U.size)])
        v = float(V[rng.integers(V.size)])
        if problem.model.cost_independent_of_y:
            c0 = k.MODEL_COST(st, F, 0, float(yv[0]), u, v, W[st], P, T)
            c1 = k.MODEL_COST(st, F, 0, float(yv[-1]), u, v, W[st], P, T)
            if not same_value(c0, c1):
                raise ValueError(
                    f"the problem says its stage cost does not depend on y (cost_independent_of_y), but the "
                    f"model gives {c0!r} at y = {yv[0]} and {c1!r} at y = {yv[-1]} (stage {st})")
        if problem.cost_lower_bound and problem.model.cost_lower_bound is not None:
            j = int(rng.integers(U.size))
            ua, ub = float(U[j]), float(U[min(j + 8, U.size - 1)])
            for i in range(2):
                la, lb_ = k.MODEL_COST_LB(st, F, i, y, ua, ub, v, W[st], P, T)
                for uu in np.linspace(ua, ub, 5):
                    c = k.MODEL_COST(st, F, i, y, float(uu), v, W[st], P, T)
                    lb = la + (uu - ua) / (ub - ua) * (lb_ - la) if ub > ua else lb_
                    if c < np.inf and not lb <= c + 1e-12 * abs(c):
                        raise ValueError(
                            f"the problem says its model bounds the stage cost from below (cost_lower_bound), "
                            f"but the model gives the bound {lb!r} over u in [{ua}, {ub}] above the cost {c!r} "
                            f"at u = {uu} (stage {st}, x = {(lo, hi)[i]}, y = {y}, v = {v})")
        if problem.uses_resets:
            for i in range(2):
                c = int(k.MODEL_CLASS(st, F, i, u, v, W[st], P, T))
                if c in (1, 2):
                    a = k.MODEL_NEXT(st, F, i, y, u, v, W[st], P, T)
                    b = k.MODEL_NEXT_OF_CLASS(st, c, y, v, W[st], P, T)
                    if not same_value(a, b):
                        raise ValueError(
                            f"the model says its next secondary state depends on x and u only through the "
                            f"transition class (next_of_class), but next gives {a!r} and next_of_class {b!r} "
                            f"for class {c} (stage {st}, x = {(lo, hi)[i]}, y = {y}, u = {u}, v = {v})")
        if not problem.model.y_next_independent_of_x:
            continue
        a = k.MODEL_NEXT(st, F, 0, y, u, v, W[st], P, T)
        b = k.MODEL_NEXT(st, F, 1, y, u, v, W[st], P, T)
        if not same_value(a, b):
            raise ValueError(
                f"the problem says its next secondary state does not depend on x "
                f"(y_next_independent_of_x), but the model gives {a!r} at x = {lo} and {b!r} at x = {hi} "
                f"(stage {st})")


def affine_rows(S: np.ndarray, U: np.ndarray) -> bool:
    """Whether every row of S is an affine function of U (to 1e-12 of its range): then the
    branch and bound may follow a block's controls along one line (``_block_flags``)."""
    if U.size < 2:
        return False   # (one control: no block to follow)
    rows = np.unique(S, axis=0) if S.strides[0] else S[:1]
    fit = rows[:, :1] + (U - U[0]) * ((rows[:, -1:] - rows[:, :1]) / (U[-1] - U[0]))
    scale = np.abs(rows[:, -1:] - rows[:, :1]) + np.abs(rows).max(axis=1, keepdims=True)
    return bool(np.all(np.abs(rows - fit) <= 1e-12 * scale))


def backward_pass(problem: LayeredProblem, grids: StageGrids, ready: tuple | None = None,
                  JR: np.ndarray | None = None):
    """(Jext (N+1, ny, n+1), BL, BH (N+1, ny), YL, YH (N+1), transitions, first empty stage or -1,
    bounds evaluated).
    YL/YH: admissible secondary range per stage, narrowed by the boundary lines in y.
    ``ready``: ``core.prepared(problem, grids)``, ``JR``: ``core.window_control_range(problem,
    grids)``, when the caller has them already."""
    k, data = ready or prepared(problem, grids)
    model, P, T = data
    S, U = model[0], model[1]
    N = problem.n_stages
    L = problem.layers
    check_shift(problem, S)
    dS = np.diff(S, axis=1)
    if not (np.all(dS >= 0) or np.all(dS <= 0)):
        raise ValueError("the two-state engine needs increments S[k, :] monotone in the control index")
    if not np.all(np.diff(U) > 0):
        raise ValueError("the two-state engine needs strictly ascending controls u")
    m = problem.model
    if m.cost_independent_of_y and not m.y_next_independent_of_x:
        raise ValueError("cost_independent_of_y needs y_next_independent_of_x")
    if m.y_next_independent_of_x or problem.uses_resets:
        _check_promises(problem, k, data)
    Jext = np.full((N + 1, L.n, grids.n + 1), np.inf)
    BL = np.full((N + 1, L.n), np.inf)
    BH = np.full((N + 1, L.n), -np.inf)
    _terminal(problem, grids, Jext, BL, BH)
    YL, YH = _y_ranges(problem)
    JR = window_control_range(problem, grids) if JR is None else JR
    bad = empty_stage(JR)
    if bad >= 0:   # no admissible control at any state of some stage: infeasible, no stage run
        return Jext, BL, BH, YL, YH, 0, bad, 0
    grid = grids.kernel_grid()
    # the branch and bound is part of _stage_yfix and _stage_yshared (the general kernel has none)
    opts = (not problem.discrete, problem.uses_resets, problem.uses_lower_bound, affine_rows(S, U))
    store = (Jext, BL, BH)
    transitions, bounds, bad = backward_in_blocks(N, lambda lo, hi: k.backward(
        model, P, T, grid, _layers(problem), (YL, YH), store, BISECT_ITERS, JR, opts, lo, hi))
    return Jext, BL, BH, YL, YH, int(transitions), int(bad), int(bounds)


def solve(problem: LayeredProblem, grids: StageGrids, screen_start: bool = False) -> Solution:
    """Backward recursion on ``grids`` and forward reconstruction from (x0, y0);
    ``screen_start``: first ``core.screened_reach``."""
    k, data = ready = prepared(problem, grids)
    model, P, T = data
    start, final = f"x0 = {problem.x0}, y0 = {problem.y0}", "the final state"
    reach_fn = partial(k.reach_forward, problem.x0, problem.y0, *data, *problem.x_bounds, _layers(problem))   # the forward reach from x0
    reach = screened_reach(problem, grids, reach_fn, solve, start, final) if screen_start else None
    t0 = time.perf_counter()
    JR = window_control_range(problem, grids)
    Jext, BL, BH, YL, YH, transitions, bad, bounds = backward_pass(problem, grids, ready, JR)
    fail = -1
    if bad < 0:
        X, Y, ju, jv, Lc, fail = k.forward(problem.x0, problem.y0, model, P, T, grids.kernel_grid(),
                                           _layers(problem), (YL, YH), (Jext, BL, BH), JR)
    if bad >= 0 or fail >= 0:
        raise diagnose(problem, reach_fn() if reach is None else reach, max(bad, fail), bad < 0, start, final)
    runtime = time.perf_counter() - t0
    cost = trajectory_cost(problem, Lc, X[-1])
    U, V = model[1], model[2]
    return Solution(x=X, y=Y, control_index=ju, control2_index=jv, control=U[ju], control2=V[jv],
                    stage_cost=Lc, cost=cost, transitions=transitions, runtime_s=runtime, grids=grids,
                    bounds=bounds)

