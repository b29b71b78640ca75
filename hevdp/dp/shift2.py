"""Two-state shift engine: the shift state x of ``hevdp.dp.shift`` (state-independent increment,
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

The model plugs in through three numba functions (``features``, ``cost``, ``next``; see
``template_shift2.py``). Memory: (N + 1) x layers x (n + 1) float64 for the cost-to-go plus two
boundary states per stage and layer; no control-index matrix (the forward pass re-minimises).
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
from .shift import IDPResult, StageGrids, final_out_of_reach
from .shift import solve_idp as _solve_idp

BISECT_ITERS = 16  # boundary states to 2**-16 of a grid cell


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
class Shift2Problem:
    """A two-state DP problem (see the module docstring).

    controls, controls2: grids of u (shifts x) and v; shift: (N, nu) increments of x.
    layers: the secondary grid; y_bounds: physical range of y for stages 1..N-1;
    y0: initial secondary value; y_final_band: (lo, hi) admissible final y (None: y_bounds).
    discrete: the model only returns layer values (no interpolation in y, no boundary lines in y).
    resets: the model's class function marks "reset" transitions (same cost and next y from
            every layer); the kernel then evaluates them once per state, not once per layer.
    y_next_independent_of_x: the model's next y depends on (y, u, v) but not on x (a
            temperature heated by I^2 R, a gear); the kernel then computes it once per layer and
            control pair and skips the pairs that leave the admissible y range. The engine
            spot-checks the promise (next y at both ends of the x range, a few samples) and
            raises ValueError when it is broken.
    cost_independent_of_y: with y_next_independent_of_x, the stage cost does not depend on y
            either (a constant battery resistance); the kernel then evaluates each (x, u, v)
            cost once for all layers. Spot-checked like the other promise.
    cost_lower_bound: the model's ``cost_lb`` function bounds its stage cost from below over an
            interval of u. With y_next_independent_of_x (and not cost_independent_of_y; ignored
            otherwise) the kernel then runs a branch and bound per stage: a probe (every 16th
            u) gives each state an upper bound, blocks of 8 controls whose bound (cost bound +
            the smallest cost-to-go they can read) cannot beat it are skipped, the rest
            evaluated. The same cost-to-go bit for bit, fewer evaluations (docs/engine.md).
            Spot-checked.
    x0, x_bounds, x_final, x_final_tol, terminal_weight, control_range: as ShiftProblem.
    explain: optional callable(stage, x_lo, x_hi) -> str with the physical reason of an
    infeasible stage.
    control_range_fn: optional callable(x_lo[N], x_hi[N]) -> (N, 2) control range that can be
    admissible from states in [x_lo, x_hi] (a superset; used per IDP window, intersected with
    control_range).
    """

    functions: ModelFunctions
    controls: np.ndarray
    controls2: np.ndarray
    shift: np.ndarray
    exo: np.ndarray
    params: np.ndarray
    tables: np.ndarray
    n_features: int
    layers: LayerGrid
    x0: float
    y0: float
    x_bounds: tuple[float, float]
    y_bounds: tuple[float, float]
    x_final: float | None
    x_final_tol: float = 1e-5
    y_final_band: tuple[float, float] | None = None
    discrete: bool = False
    resets: bool = False
    y_next_independent_of_x: bool = False
    cost_independent_of_y: bool = False
    cost_lower_bound: bool = False
    terminal_weight: float | None = None
    control_range: np.ndarray | None = None
    explain: Callable[[int, float, float], str] | None = field(default=None, compare=False)
    control_range_fn: Callable[[np.ndarray, np.ndarray], np.ndarray] | None = field(default=None, compare=False)

    @property
    def n_stages(self) -> int:
        return self.exo.shape[0]


@dataclass
class Shift2Solution:
    x: np.ndarray              # N + 1
    y: np.ndarray              # N + 1
    control_index: np.ndarray  # N (u)
    control2_index: np.ndarray  # N (v)
    control: np.ndarray
    control2: np.ndarray
    stage_cost: np.ndarray
    cost: float
    transitions: int
    runtime_s: float
    grids: StageGrids
    bounds: int = 0            # (state, control block) lower bounds evaluated (cost_lower_bound)


def _kernels(problem: Shift2Problem):
    return load_kernels("template_shift2", problem.functions)


def _arrays(problem: Shift2Problem):
    return tuple(np.ascontiguousarray(a, dtype=np.float64) for a in (
        problem.shift, problem.controls, problem.controls2, problem.exo, problem.params, problem.tables))


def _y_ranges(problem: Shift2Problem) -> tuple[np.ndarray, np.ndarray]:
    N = problem.n_stages
    lo, hi = problem.y_bounds
    YL = np.full(N + 1, float(lo))
    YH = np.full(N + 1, float(hi))
    if problem.y_final_band is not None:
        YL[N], YH[N] = problem.y_final_band
    # stage 0: only used to check that a layer next to y0 is feasible
    YL[0], YH[0] = problem.y0 - problem.layers.dy, problem.y0 + problem.layers.dy
    return YL, YH


def _terminal(problem: Shift2Problem, grids: StageGrids, Jext, BL, BH) -> None:
    N = problem.n_stages
    L = problem.layers
    x = grids.g0[N] + grids.d * np.arange(grids.n)
    lo_win, hi_win = x[0], x[-1]
    if problem.terminal_weight is not None:
        J = problem.terminal_weight * (x - problem.x_final) ** 2
        Jext[N, :, : grids.n] = J
        Jext[N, :, grids.n] = J[-1]
        BL[N, :], BH[N, :] = lo_win, hi_win
    elif problem.x_final is None:
        Jext[N] = 0.0
        BL[N, :], BH[N, :] = lo_win, hi_win
    else:
        lo = max(problem.x_final - problem.x_final_tol, lo_win)
        hi = min(problem.x_final + problem.x_final_tol, hi_win)
        if lo > hi:
            raise InfeasibleError(
                f"final state {problem.x_final} lies outside the state grid of the last stage "
                f"[{lo_win:.6g}, {hi_win:.6g}]", stage=N)
        inside = (x >= lo - grids.d) & (x <= hi + grids.d)
        Jext[N, :, : grids.n] = np.where(inside, 0.0, np.inf)
        Jext[N, :, grids.n] = Jext[N, :, grids.n - 1]
        BL[N, :], BH[N, :] = lo, hi
    # layers farther than one layer spacing from the final y band are unreachable; the ones
    # within it carry J = 0 so that interpolation inside the band is exact (the y range test
    # keeps everything outside the band out)
    ylo, yhi = problem.y_final_band if problem.y_final_band is not None else problem.y_bounds
    yv = L.values
    far = (yv < ylo - L.dy * (1 - 1e-9)) | (yv > yhi + L.dy * (1 - 1e-9))
    Jext[N, far, :] = np.inf
    BL[N, far], BH[N, far] = np.inf, -np.inf


def _control_range(problem: Shift2Problem, grids: StageGrids | None = None) -> np.ndarray:
    if problem.control_range is None:
        JR = np.zeros((problem.n_stages, 2), dtype=np.int64)
        JR[:, 1] = problem.controls.shape[0] - 1
    else:
        JR = np.array(problem.control_range, dtype=np.int64)
    if problem.control_range_fn is not None and grids is not None:
        lo = grids.g0[:-1]
        W = np.asarray(problem.control_range_fn(lo, lo + grids.d * (grids.n - 1)), dtype=np.int64)
        JR[:, 0] = np.maximum(JR[:, 0], W[:, 0])
        JR[:, 1] = np.minimum(JR[:, 1], W[:, 1])
        bad = JR[:, 0] > JR[:, 1]          # keep a stage with no candidate reportable
        JR[bad, 0] = 0
        JR[bad, 1] = problem.controls.shape[0] - 1
    return np.ascontiguousarray(JR)


def _same(a: float, b: float) -> bool:
    return a == b or (np.isnan(a) and np.isnan(b))


def _check_promises(problem: Shift2Problem, k, U, V, W, P, T, samples: int = 16) -> None:
    """Spot check of ``y_next_independent_of_x`` (the model's next y at both ends of the x range),
    ``cost_independent_of_y`` (the stage cost at the lowest and highest layer) and
    ``cost_lower_bound`` (the bound over an interval of u at most the finite costs inside it)
    for a few (stage, layer, u, v). The fast kernels would otherwise compute wrong costs-to-go
    without any sign. A few model calls from Python per backward pass."""
    lo, hi = problem.x_bounds
    nf = problem.n_features
    F = np.empty((nf, 2))
    col = np.empty(nf)
    for i, x in enumerate((lo, hi)):
        k.MODEL_FEATURES(float(x), P, T, col)
        F[:, i] = col
    rng = np.random.default_rng(0)
    yv = problem.layers.values
    for _ in range(samples):
        st = int(rng.integers(problem.n_stages))
        y = float(yv[rng.integers(yv.size)])
        u = float(U[rng.integers(U.size)])
        v = float(V[rng.integers(V.size)])
        if problem.cost_independent_of_y:
            c0 = k.MODEL_COST(st, F, 0, float(yv[0]), u, v, W[st], P, T)
            c1 = k.MODEL_COST(st, F, 0, float(yv[-1]), u, v, W[st], P, T)
            if not _same(c0, c1):
                raise ValueError(
                    f"the problem says its stage cost does not depend on y (cost_independent_of_y), but the "
                    f"model gives {c0!r} at y = {yv[0]} and {c1!r} at y = {yv[-1]} (stage {st})")
        if problem.cost_lower_bound:
            j = int(rng.integers(U.size))
            ua, ub = float(U[j]), float(U[min(j + 8, U.size - 1)])
            for i in range(2):
                lb = k.MODEL_COST_LB(st, F, i, y, ua, ub, v, W[st], P, T)
                for uu in np.linspace(ua, ub, 5):
                    c = k.MODEL_COST(st, F, i, y, float(uu), v, W[st], P, T)
                    if c < np.inf and not lb <= c:
                        raise ValueError(
                            f"the problem says its model bounds the stage cost from below (cost_lower_bound), "
                            f"but the model gives the bound {lb!r} over u in [{ua}, {ub}] above the cost {c!r} "
                            f"at u = {uu} (stage {st}, x = {(lo, hi)[i]}, y = {y}, v = {v})")
        a = k.MODEL_NEXT(st, F, 0, y, u, v, W[st], P, T)
        b = k.MODEL_NEXT(st, F, 1, y, u, v, W[st], P, T)
        if not _same(a, b):
            raise ValueError(
                f"the problem says its next secondary state does not depend on x "
                f"(y_next_independent_of_x), but the model gives {a!r} at x = {lo} and {b!r} at x = {hi} "
                f"(stage {st})")


def backward_pass(problem: Shift2Problem, grids: StageGrids):
    """(Jext (N+1, ny, n+1), BL, BH (N+1, ny), YL, YH (N+1), transitions, first empty stage or -1,
    bounds evaluated).
    YL/YH: admissible secondary range per stage, narrowed by the boundary lines in y."""
    check_problem(problem, grids.n)  # before any allocation (and before the kernel load)
    k = _kernels(problem)
    S, U, V, W, P, T = _arrays(problem)
    N = problem.n_stages
    L = problem.layers
    if S.shape != (N, U.shape[0]):
        raise ValueError(f"shift must have shape (N, nu) = {(N, U.shape[0])}, got {S.shape}")
    dS = np.diff(S, axis=1)
    if not (np.all(dS >= 0) or np.all(dS <= 0)):
        raise ValueError("the two-state engine needs increments S[k, :] monotone in the control index")
    if not np.all(np.diff(U) > 0):
        raise ValueError("the two-state engine needs strictly ascending controls u")
    if problem.cost_independent_of_y and not problem.y_next_independent_of_x:
        raise ValueError("cost_independent_of_y needs y_next_independent_of_x")
    if problem.y_next_independent_of_x:
        _check_promises(problem, k, U, V, W, P, T)
    Jext = np.full((N + 1, L.n, grids.n + 1), np.inf)
    BL = np.full((N + 1, L.n), np.inf)
    BH = np.full((N + 1, L.n), -np.inf)
    _terminal(problem, grids, Jext, BL, BH)
    YL, YH = _y_ranges(problem)
    JR = _control_range(problem, grids)
    g0 = np.ascontiguousarray(grids.g0, dtype=np.float64)
    # the branch and bound is part of _stage_yfix (the shared-cost and general kernels have none)
    prune = problem.cost_lower_bound and problem.y_next_independent_of_x and not problem.cost_independent_of_y
    transitions, bounds, bad = backward_in_blocks(N, lambda lo, hi: k.backward(
        S, U, V, W, P, T, problem.n_features, g0, grids.d, grids.n, float(L.y0), float(L.dy), L.n, YL, YH, Jext,
        BL, BH, BISECT_ITERS, JR, not problem.discrete, problem.resets, problem.y_next_independent_of_x,
        problem.cost_independent_of_y, prune, lo, hi))
    return Jext, BL, BH, YL, YH, int(transitions), int(bad), int(bounds)


def solve(problem: Shift2Problem, grids: StageGrids) -> Shift2Solution:
    check_problem(problem, grids.n)
    k = _kernels(problem)
    S, U, V, W, P, T = _arrays(problem)
    L = problem.layers
    t0 = time.perf_counter()
    Jext, BL, BH, YL, YH, transitions, bad, bounds = backward_pass(problem, grids)
    if bad >= 0:
        raise _diagnose(problem, k, bad)
    g0 = np.ascontiguousarray(grids.g0, dtype=np.float64)
    X, Y, ju, jv, Lc, fail = k.forward(problem.x0, problem.y0, S, U, V, W, P, T, problem.n_features, g0,
                                       grids.d, grids.n, float(L.y0), float(L.dy), L.n, YL, YH, Jext, BL, BH,
                                       _control_range(problem, grids))
    if fail >= 0:
        raise _diagnose(problem, k, fail, from_start=True)
    runtime = time.perf_counter() - t0
    cost = float(Lc.sum())
    if problem.terminal_weight is not None:
        cost += problem.terminal_weight * (X[-1] - problem.x_final) ** 2
    return Shift2Solution(x=X, y=Y, control_index=ju, control2_index=jv, control=U[ju], control2=V[jv],
                          stage_cost=Lc, cost=cost, transitions=transitions, runtime_s=runtime, grids=grids,
                          bounds=bounds)


def _diagnose(problem: Shift2Problem, k, stage: int, from_start: bool = False) -> InfeasibleError:
    S, U, V, W, P, T = _arrays(problem)
    lo, hi = problem.x_bounds
    L = problem.layers
    LO, HI, empty = k.reach_forward(problem.x0, problem.y0, S, U, V, W, P, T, problem.n_features, lo, hi,
                                    float(L.y0), float(L.dy), L.n)
    final = final_out_of_reach(problem, LO, HI) if empty < 0 else None
    if empty >= 0:
        stage, what, xl, xh = empty, "no admissible control from any reachable state", LO[empty], HI[empty]
    elif final:
        stage, what, xl, xh = problem.n_stages, final, LO[-1], HI[-1]
    elif from_start:
        what, xl, xh = (f"no admissible control keeps the trajectory from x0 = {problem.x0}, y0 = {problem.y0} "
                        f"able to reach the final state"), lo, hi
    else:
        what, xl, xh = "from this stage on no state can reach the final state", lo, hi
    reason = problem.explain(stage, xl, xh) if problem.explain is not None else None
    msg = f"infeasible problem: {what} (time step {stage})"
    if reason:
        msg += f": {reason}"
    return InfeasibleError(msg, stage=stage, reason=reason)


IDP2Result = IDPResult  # the same container: passes of the IDP, the last one final


def solve_idp(problem: Shift2Problem, dx0: float, iterations: int = 5, reduction: float = 0.5,
              on_iteration: Callable[[int, Shift2Solution], None] | None = None) -> IDPResult:
    """Iterative DP on the shift state x (the layers stay fixed): see ``shift.solve_idp``."""
    return _solve_idp(problem, dx0, iterations, reduction, on_iteration, solve_fn=solve)
