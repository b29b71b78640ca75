"""The front door for a model of one's own: a DP problem given as one step function,
``step(k, x, u, w, params) -> (x_next, cost)`` (DynaProg's interface), and its NumPy engine.

``StepProblem`` holds the step function, its controls (one grid, or several by name: the
engine tries every combination), the stage inputs, the initial and final state and, for a
second continuous state, a ``SecondState``. The same problem runs

* as a NumPy prototype (``engine="prototype"``, the default; this module): ``step`` is called
  with arrays, the states as columns (n, 1) and the controls as rows (1, nc), so NumPy
  arithmetic evaluates a whole stage at once (a function that only takes floats, one with an
  ``if`` on a value, is called point by point: slower, the same result);
* compiled (``engine="compiled"``, ``hevdp.dp.general``): numba compiles the same function
  into a kernel that calls it with floats, cached on disk; a one-state model whose increment
  does not depend on the state runs on the one-state shift engine (``hevdp.dp.shift_step``).

Both engines follow one rule, so they give the same optimum (to rounding of the model's own
arithmetic): the next state may be any function of state, control and inputs; the cost-to-go
of the next stage is interpolated at it, linearly in each state. The edge of the feasible
region in the (first) state by boundary lines (the lowest and highest feasible state of each
stage by bisection, and virtual nodes that make the interpolation exact up to them, as the
one-state engine, ``docs/engine.md``), so that a problem whose steps move the state by less
than a grid cell is solved; with two states one pair per stage and node of the second state
(a layer; a discrete second state, whose step returns only node values, reads one layer),
as the layered engine. The second state's own edge is a node (conservative).
``penalty`` (a finite cost) instead gives every inadmissible transition that cost and caps the
cost-to-go at it (DPM's rule): nothing is infeasible in the backward pass, the trajectory is
checked afterwards.

x: one state, a float; two states, a pair (x1, x2). u: one control, a float; several, a tuple
in the order of ``controls``. w: row k of ``exo``. cost: ``inf`` (or NaN) marks an
inadmissible transition. The results (``Solution``) carry the states and controls by the
model's own names as well (``sol["soc"]``).
"""

from __future__ import annotations

import itertools
import time
from dataclasses import dataclass
from typing import Callable, Mapping

import numpy as np

from ..errors import InfeasibleError, InputError
from .core import BISECT_ITERS, BaseProblem, Solution, StageGrids, infeasible, template_constant, terminal_cost, \
    trajectory_cost

EPS_INDEX = template_constant("EPS_INDEX")   # the kernels' next-state range tolerance (cells)
SNAP = template_constant("SNAP")             # and node snapping
SUBCELL_SAMPLES = int(template_constant("SUBCELL_SAMPLES"))
ENGINES = ("prototype", "compiled", "general")


@dataclass(frozen=True)
class SecondState:
    """A second continuous state on one fixed uniform grid of ``nodes`` nodes over ``bounds``
    (the same at every stage; IDP tubes narrow the first state only). ``x0``: its initial
    value; ``final``: its final value (None: free) with the hard tolerance ``final_tol``."""

    name: str
    bounds: tuple[float, float]
    nodes: int
    x0: float
    final: float | None = None
    final_tol: float = 1e-5

    def __post_init__(self):
        lo, hi = self.bounds
        if not (hi > lo) or int(self.nodes) < 2:
            raise InputError(f"second state {self.name!r}: bounds must be (lo, hi) with lo < hi and at "
                             f"least 2 nodes, got {self.bounds} and {self.nodes}")

    @property
    def grid(self) -> tuple[float, float, int]:
        """(first node, spacing, nodes)."""
        lo, hi = self.bounds
        return float(lo), (hi - lo) / (int(self.nodes) - 1), int(self.nodes)

    @property
    def node_values(self) -> np.ndarray:
        y0, dy, ny = self.grid
        return y0 + dy * np.arange(ny)


@dataclass(frozen=True)
class StepProblem(BaseProblem):
    """A DP problem given by ``step(k, x, u, w, params) -> (x_next, cost)`` (module docstring).

    controls: the control grid (nu,) of a model with one control, or a mapping name -> grid
    (the engine tries every combination, the first name varying slowest). params: anything the
    step reads (None when it reads nothing). state: the name of the (first) state, for the
    results. second: a second continuous state (``SecondState``) or None. engine: "prototype"
    (NumPy), "compiled" (the one-state shift engine when the increment does not depend on the
    state, ``hevdp.dp.shift_step``, else the general kernel, ``hevdp.dp.general``) or "general"
    (the general kernel). increment_independent_of_x: a promise that x_next - x does not
    depend on x (spot-checked; None: the spot check decides; False: never the shift engine).
    boundary_lines: the exact edge of the feasible region in the first state (per layer of a
    second state; False: the conservative interpolation next to infeasible nodes). penalty: a
    finite cost for inadmissible transitions instead of +inf (None: off).
    exo (row k is the step's w; an int N: N stages without inputs), x0, x_bounds, x_final,
    x_final_tol, terminal_weight, explain: ``core.BaseProblem``."""

    step: Callable
    controls: object
    params: object = None
    state: str = "x"
    second: SecondState | None = None
    engine: str = "prototype"
    boundary_lines: bool = True
    penalty: float | None = None
    increment_independent_of_x: bool | None = None

    def __post_init__(self):
        if isinstance(self.exo, (int, np.integer)):
            object.__setattr__(self, "exo", np.zeros((int(self.exo), 0)))
        if self.engine not in ENGINES:
            raise InputError(f"engine must be one of {ENGINES}, got {self.engine!r}")
        if self.penalty is not None and not (0 < float(self.penalty) < np.inf):
            raise InputError(f"penalty must be a positive finite cost, got {self.penalty!r}")
        if not callable(self.step):
            raise InputError(f"step must be a function step(k, x, u, w, params), got {self.step!r}")
        names, table = control_table(self.controls)
        if table.shape[0] == 0:
            raise InputError("the control grid is empty")
        if self.state in names or (self.second is not None and self.second.name in (*names, self.state)):
            raise InputError(f"states and controls need distinct names, got states {self.state_names} and "
                             f"controls {names}")

    @property
    def state_names(self) -> tuple[str, ...]:
        return (self.state,) if self.second is None else (self.state, self.second.name)

    @property
    def control_names(self) -> tuple[str, ...]:
        return control_table(self.controls)[0]

    def compiled(self) -> "StepProblem":
        """The same problem on the compiled engine."""
        from dataclasses import replace
        return replace(self, engine="compiled")

    @property
    def pen(self) -> float:
        """The value of an inadmissible transition: the penalty, or +inf."""
        return np.inf if self.penalty is None else float(self.penalty)


def control_table(controls) -> tuple[tuple[str, ...], np.ndarray]:
    """(names, table (nc, nu)) of a problem's controls: every combination, the first name
    varying slowest (one grid: the name "u")."""
    if isinstance(controls, Mapping):
        names = tuple(str(n) for n in controls)
        grids = [np.atleast_1d(np.asarray(g, dtype=float)) for g in controls.values()]
    else:
        names, grids = ("u",), [np.atleast_1d(np.asarray(controls, dtype=float))]
    if not names or any(g.ndim != 1 for g in grids):
        raise InputError("controls: a 1-D grid or a mapping name -> 1-D grid")
    table = np.array(list(itertools.product(*grids)), dtype=float).reshape(-1, len(grids))
    return names, np.ascontiguousarray(table)


# --- calling the model -------------------------------------------------------------------------

def _controls_arg(U: np.ndarray):
    """The control argument for a whole stage: one control a row (1, nc), several a tuple of rows."""
    if U.shape[1] == 1:
        return U[None, :, 0]
    return tuple(U[None, :, q] for q in range(U.shape[1]))


def call_step(problem: StepProblem, k: int, states: tuple, U: np.ndarray) -> tuple:
    """(next states (tuple of (m, nc) arrays), costs (m, nc)) for the states ``states`` (a tuple
    of (m,) arrays, one per state) and every control combination of U. A step that fails, or
    returns the wrong shapes, is an InputError naming the time step."""
    w = np.asarray(problem.exo)[k]
    m, nc, ns = states[0].shape[0], U.shape[0], len(states)
    xs = states[0][:, None] if ns == 1 else tuple(s[:, None] for s in states)
    try:
        with np.errstate(all="ignore"):
            out = _broadcast(problem.step(k, xs, _controls_arg(U), w, problem.params), ns, m, nc)
    except (ValueError, TypeError) as exc:        # a function of floats only: point by point
        try:
            out = _pointwise(problem, k, states, U, w)
        except Exception as exc2:
            raise InputError(f"step() failed at time step {k}: {type(exc2).__name__}: {exc2} "
                             f"(called with arrays first: {type(exc).__name__}: {exc})") from exc2
    except Exception as exc:
        raise InputError(f"step() failed at time step {k}: {type(exc).__name__}: {exc}") from exc
    return out


def _broadcast(res, ns: int, m: int, nc: int) -> tuple:
    xn, c = res
    parts = (xn,) if ns == 1 else tuple(xn)
    if len(parts) != ns:
        raise ValueError(f"step returned {len(parts)} next states for {ns} states")
    arrs = [np.broadcast_to(np.asarray(p, dtype=float), (m, nc)) for p in parts]
    return tuple(arrs), np.broadcast_to(np.asarray(c, dtype=float), (m, nc))


def _pointwise(problem: StepProblem, k: int, states: tuple, U: np.ndarray, w) -> tuple:
    m, nc, ns = states[0].shape[0], U.shape[0], len(states)
    X = [np.empty((m, nc)) for _ in range(ns)]
    C = np.empty((m, nc))
    for i in range(m):
        x = float(states[0][i]) if ns == 1 else tuple(float(s[i]) for s in states)
        for j in range(nc):
            u = float(U[j, 0]) if U.shape[1] == 1 else tuple(float(v) for v in U[j])
            xn, c = problem.step(k, x, u, w, problem.params)
            parts = (xn,) if ns == 1 else tuple(xn)
            for q in range(ns):
                X[q][i, j] = float(np.asarray(parts[q]))
            C[i, j] = float(np.asarray(c))
    return tuple(X), C


# --- the interpolation rule (template_general._value1 / _value2, in NumPy) --------------------

def split_positions(pos: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Node and fraction of grid positions, snapped and clamped (template_general._clamped_split)."""
    p = np.nan_to_num(pos, nan=0.0, posinf=n, neginf=-1.0)
    m = np.floor(p).astype(np.int64)
    frac = p - m
    low = frac < SNAP
    up = ~low & (frac > 1.0 - SNAP)
    m = np.where(up, m + 1, m)
    frac = np.where(low | up, 0.0, frac)
    out = (m < 0) | (m > n - 1)
    return np.clip(m, 0, n - 1), np.where(out, 0.0, frac)


def lerp_rows(a: np.ndarray, b: np.ndarray, frac: np.ndarray) -> np.ndarray:
    with np.errstate(invalid="ignore"):
        return np.where(frac == 0.0, a, a + frac * (b - a))


def values1(problem: StepProblem, k: int, x: np.ndarray, U: np.ndarray, nxt: tuple, pen: float) -> tuple:
    """(value, stage cost, next state), each (m, nc), of the transitions from states x (m,);
    nxt = (Jn (n + 1), g0n, bl, bh, d, n) of stage k + 1."""
    Jn, g0n, bl, bh, d, n = nxt
    (xn,), c = call_step(problem, k, (x,), U)
    tol = EPS_INDEX * d
    with np.errstate(invalid="ignore"):
        ok = (c < np.inf) & (xn >= bl - tol) & (xn <= bh + tol)
        m, frac = split_positions((xn - g0n) / d, n)
        q = c + lerp_rows(Jn[m], Jn[np.minimum(m + 1, n)], frac)
    q = np.where(q < np.inf, q, np.inf)
    return np.where(ok, q, pen), c, xn


def values2(problem: StepProblem, k: int, x: np.ndarray, y: np.ndarray, U: np.ndarray, nxt: tuple,
            pen: float) -> tuple:
    """``values1`` for two states (m,) each: (value, cost, next x, next y); nxt = (Jn (n + 1,
    ny + 1), g0n, BLn, BHn (ny + 1: the boundary lines per layer), d, n, (Y0, dy, ny), yl, yh)."""
    Jn, g0n, bl, bh, d, n, (Y0, dy, ny), yl, yh = nxt
    (xn, yn), c = call_step(problem, k, (x, y), U)
    tx, ty = EPS_INDEX * d, EPS_INDEX * dy
    with np.errstate(invalid="ignore"):
        mx, fx = split_positions((xn - g0n) / d, n)
        my, fy = split_positions((yn - Y0) / dy, ny)
        in0 = (xn >= bl[my] - tx) & (xn <= bh[my] + tx)
        in1 = (fy == 0.0) | ((xn >= bl[my + 1] - tx) & (xn <= bh[my + 1] + tx))
        ok = (c < np.inf) & (yn >= yl - ty) & (yn <= yh + ty) & in0 & in1
        v0 = lerp_rows(Jn[mx, my], Jn[mx + 1, my], fx)
        v1 = lerp_rows(Jn[mx, my + 1], Jn[mx + 1, my + 1], fx)
        v = np.where(fy != 0.0, v0 + fy * (v1 - v0), v0)
        q = c + v
    q = np.where(q < np.inf, q, np.inf)
    return np.where(ok, q, pen), c, xn, yn


# --- what both engines share: terminal arrays, the pass's arrays, diagnosis, results -----------

def terminal_arrays(problem: StepProblem, grids: StageGrids) -> tuple:
    """(Jext (N + 1, n + 1[, ny + 1]) with the last stage filled, BL, BH (N + 1[, ny + 1]), YL, YH (N + 1)):
    the last stage's cost-to-go (``core.terminal_cost`` in x; a hard band or a free end in the
    second state) and bands; the other stages' bands are their grid windows. Inadmissible nodes
    carry the penalty when there is one."""
    N, n = problem.n_stages, grids.n
    JN, lo, hi = terminal_cost(problem, grids)
    BL = np.asarray(grids.g0, dtype=float).copy()
    BH = BL + grids.d * (n - 1)
    BL[N], BH[N] = lo, hi
    if problem.second is not None:      # one pair per layer, and the padding layer
        BL = np.repeat(BL[:, None], problem.second.nodes + 1, axis=1)
        BH = np.repeat(BH[:, None], problem.second.nodes + 1, axis=1)
    YL = YH = None
    if problem.second is None:
        Jext = np.full((N + 1, n + 1), np.inf)
        Jext[N] = JN
    else:
        s = problem.second
        y0, dy, ny = s.grid
        yv = s.node_values
        YL, YH = np.full(N + 1, yv[0]), np.full(N + 1, yv[-1])
        JY = np.zeros(ny + 1)
        if s.final is not None:
            ylo, yhi = max(s.final - s.final_tol, yv[0]), min(s.final + s.final_tol, yv[-1])
            if ylo > yhi:
                raise InfeasibleError(f"final {s.name} {s.final} lies outside its grid [{yv[0]:.6g}, {yv[-1]:.6g}]",
                                      stage=N)
            JY[:ny] = np.where((yv >= ylo - dy) & (yv <= yhi + dy), 0.0, np.inf)
            JY[ny] = JY[ny - 1]
            YL[N], YH[N] = ylo, yhi
        Jext = np.full((N + 1, n + 1, ny + 1), np.inf)
        Jext[N] = JN[:, None] + JY[None, :]
    if problem.penalty is not None:
        Jext[N] = np.minimum(Jext[N], problem.pen)
    return Jext, BL, BH, YL, YH


def use_boundary_lines(problem: StepProblem) -> bool:
    return problem.boundary_lines and problem.penalty is None


def pad(Jk: np.ndarray) -> np.ndarray:
    """A stage's node values with the padding node(s) (copies of the last ones)."""
    if Jk.ndim == 1:
        return np.append(Jk, Jk[-1])
    out = np.empty((Jk.shape[0] + 1, Jk.shape[1] + 1))
    out[:-1, :-1] = Jk
    out[-1, :-1] = Jk[-1]
    out[:, -1] = out[:, -2]
    return out


def grid_hint(problem: StepProblem, grids: StageGrids, k: int) -> str:
    """What to change when the cause of an infeasible stage k may be the grid: the largest
    change of the (first) state over one step from the stage's nodes against the grid spacing
    (empty when a step moves it by a cell or more)."""
    U = control_table(problem.controls)[1]
    x = grids.g0[k] + grids.d * np.arange(grids.n)
    states = (x,) if problem.second is None else (x, np.full(grids.n, problem.second.node_values[problem.second.nodes // 2]))
    try:
        (xn, *_), c = call_step(problem, k, states, U)
    except InputError:
        return ""
    with np.errstate(invalid="ignore"):
        moves = np.abs(np.where(np.isfinite(c), xn - x[:, None], 0.0))
    move = float(np.nanmax(moves)) if moves.size else 0.0
    if move >= grids.d:
        return ""
    fixes = []
    if not problem.boundary_lines:
        fixes.append("solve with boundary_lines=True")
    if problem.penalty is None:
        fixes.append("give a finite penalty (penalty=...)")
    fixes += [f"refine the grid below a spacing of {move:.3g}", "or widen the final window (x_final_tol)"]
    return (f"; the cause may be the grid: one step moves {problem.state} by at most {move:.3g}, "
            f"{move / grids.d:.2g} of a grid cell ({grids.d:.3g}), so next to the final window no node "
            f"can reach it: " + ", ".join(fixes))


def backward_infeasible(problem: StepProblem, grids: StageGrids, k: int) -> InfeasibleError:
    lo, hi = problem.x_bounds
    final = f"the final state {problem.x_final} ± {problem.x_final_tol}"
    return infeasible(problem, k, f"from this stage on no state can reach {final}{grid_hint(problem, grids, k)}",
                      lo, hi)


def check_trajectory(problem: StepProblem, grids: StageGrids, X: np.ndarray, Y, L: np.ndarray, fail: int) -> None:
    """Raise the InfeasibleError of a forward pass that failed at ``fail`` (>= 0) or, with a
    penalty, of a trajectory that is not admissible (a stage cost not finite, a state outside
    its bounds or the final band)."""
    lo, hi = problem.x_bounds
    final = f"the final state {problem.x_final} ± {problem.x_final_tol}"
    start = f"x0 = {problem.x0}"
    if fail >= 0:
        raise infeasible(problem, fail, f"no admissible control keeps the trajectory from {start} able to reach "
                                        f"{final}{grid_hint(problem, grids, fail)}", lo, hi)
    if problem.penalty is None:
        return
    tol = EPS_INDEX * grids.d
    bad = ~np.isfinite(L) | (X[1:] < lo - tol) | (X[1:] > hi + tol)
    if Y is not None:
        ylo, yhi = problem.second.bounds
        bad |= (Y[1:] < ylo - tol) | (Y[1:] > yhi + tol)
    if problem.x_final is not None and problem.terminal_weight is None:
        bad[-1] |= abs(X[-1] - problem.x_final) > problem.x_final_tol + tol
    if Y is not None and problem.second.final is not None:
        bad[-1] |= abs(Y[-1] - problem.second.final) > problem.second.final_tol + tol
    if bad.any():
        k = int(np.flatnonzero(bad)[0])
        raise infeasible(problem, k, f"with the penalty {problem.penalty} the best trajectory from {start} is not "
                                     f"admissible (an infinite stage cost, a state out of bounds or a missed final "
                                     f"band){grid_hint(problem, grids, k)}", lo, hi)


def solution(problem: StepProblem, grids: StageGrids, X, Y, jidx, L, transitions: int, t0: float, J0: np.ndarray,
             BL, BH) -> Solution:
    """The engine's Solution of a forward pass, with the states and controls by their names."""
    names, U = control_table(problem.controls)
    cost = trajectory_cost(problem, L, X[-1])
    named = {problem.state: X}
    if Y is not None:
        named[problem.second.name] = Y
    for q, name in enumerate(names):
        named[name] = U[jidx, q]
    x = grids.g0[0] + grids.d * np.arange(grids.n)
    j0 = float(np.interp(problem.x0, x, J0[: grids.n])) if J0.ndim == 1 else float("nan")
    if BL.ndim == 2:                   # per layer, without the padding one
        BL, BH = BL[:, :-1], BH[:, :-1]
    return Solution(x=X, control_index=jidx, control=U[jidx, 0], stage_cost=L, cost=cost, transitions=transitions,
                    runtime_s=time.perf_counter() - t0, grids=grids, cost_to_go_x0=j0,
                    bounds_lo=BL, bounds_hi=BH, y=Y,
                    control2=U[jidx, 1] if U.shape[1] > 1 else None, named=named)


# --- the NumPy engine --------------------------------------------------------------------------

def feasible_here(vals, x: float) -> bool:
    """Whether some control is admitted at state x; vals(xs) -> values (m, nc) of one row."""
    return bool((vals(np.array([x])) < np.inf).any())


def best_here(vals, x: float) -> float:
    return float(vals(np.array([x])).min())


def bisect_edge(vals, out: float, inside: float) -> float:
    """template_common._bisect in x."""
    a, b = out, inside
    for _ in range(BISECT_ITERS):
        mid = 0.5 * (a + b)
        if feasible_here(vals, mid):
            b = mid
        else:
            a = mid
    return b


def row_edges(vals, g0k, d, n, Jk, subcell: bool) -> tuple[bool, np.ndarray, float, float]:
    """template_general._row_edges in NumPy: (feasible, Jext row, lower, upper boundary state)
    of one row (the nodes of a stage at one y) with node values Jk; vals(xs) -> the values (m,
    nc) of the transitions from the states xs of that row (infeasible +inf)."""
    row = np.full(n + 1, np.inf)
    fin = np.flatnonzero(Jk < np.inf)
    if fin.size == 0 and not subcell:
        return False, row, np.inf, -np.inf
    if fin.size == 0:                                     # template_common._subcell_interval
        h, total = d / SUBCELL_SAMPLES, (n - 1) * SUBCELL_SAMPLES
        qs = np.arange(1, total)
        pts = g0k + qs * h
        ok = (vals(pts) < np.inf).any(axis=1)
        if not ok.any():
            return False, row, np.inf, -np.inf
        first = int(np.flatnonzero(ok)[0])
        r = first
        while r + 1 < ok.size and ok[r + 1]:
            r += 1
        qa, qr = int(qs[first]), int(qs[r])
        blo = bisect_edge(vals, g0k + qa * h - h, g0k + qa * h)
        bhi = bisect_edge(vals, g0k + (qr + 1) * h, g0k + qr * h)
        Jblo, Jbhi = best_here(vals, blo), best_here(vals, bhi)
        if not (Jblo < np.inf and Jbhi < np.inf):
            return False, row, np.inf, -np.inf
        m = min(max(int(np.floor((blo - g0k) / d)), 0), n - 2)     # template_common._cell_line
        slope = (Jbhi - Jblo) / (bhi - blo) if bhi - blo > 1e-15 else 0.0
        xm = g0k + m * d
        row[m] = Jblo + slope * (xm - blo)
        row[m + 1] = Jblo + slope * (xm + d - blo)
        return True, row, blo, bhi
    ilo, ihi = int(fin[0]), int(fin[-1])                  # template_common._boundary_lines
    xlo, xhi = g0k + ilo * d, g0k + ihi * d
    blo, Jblo = xlo, Jk[ilo]
    if ilo > 0:
        blo = bisect_edge(vals, xlo - d, xlo)
        Jblo = best_here(vals, blo)
    bhi, Jbhi = xhi, Jk[ihi]
    if ihi < n - 1:
        bhi = bisect_edge(vals, xhi + d, xhi)
        Jbhi = best_here(vals, bhi)
    if not Jblo < np.inf:
        blo, Jblo = xlo, Jk[ilo]
    if not Jbhi < np.inf:
        bhi, Jbhi = xhi, Jk[ihi]
    row[:n] = Jk                                          # template_common._virtual_nodes
    if ilo > 0:
        row[ilo - 1] = Jk[ilo] + (Jblo - Jk[ilo]) * d / (xlo - blo) if xlo - blo > 1e-12 * d else Jk[ilo]
    if ihi < n - 1:
        row[ihi + 1] = Jk[ihi] + (Jbhi - Jk[ihi]) * d / (bhi - xhi) if bhi - xhi > 1e-12 * d else Jk[ihi]
    else:
        row[n] = Jk[n - 1]
    return True, row, blo, bhi


def stage_edges2(problem, k, g0k, d, n, Jk, U, nxt) -> tuple[bool, np.ndarray, np.ndarray, np.ndarray]:
    """template_general.edges2 in NumPy: (feasible, Jext (n + 1, ny + 1), BL, BH (ny + 1)): the
    boundary lines of every layer; the scan between the nodes only when no layer has a
    feasible node."""
    yv = problem.second.node_values
    ny = yv.size
    Jext, BL, BH = np.full((n + 1, ny + 1), np.inf), np.full(ny + 1, np.inf), np.full(ny + 1, -np.inf)
    some = False
    for subcell in (False, True):
        if subcell and some:
            break
        for m in range(ny):
            def vals(xs, y=yv[m]):
                return values2(problem, k, xs, np.full(xs.shape, y), U, nxt, np.inf)[0]
            ok, Jext[:, m], BL[m], BH[m] = row_edges(vals, g0k, d, n, Jk[:, m], subcell)
            some = some or ok
    Jext[:, ny], BL[ny], BH[ny] = Jext[:, ny - 1], BL[ny - 1], BH[ny - 1]
    return some, Jext, BL, BH


def backward_pass(problem: StepProblem, grids: StageGrids):
    """(Jext, BL, BH, YL, YH, transitions, first infeasible stage or -1)."""
    N, n, d, pen = problem.n_stages, grids.n, grids.d, problem.pen
    U = control_table(problem.controls)[1]
    Jext, BL, BH, YL, YH = terminal_arrays(problem, grids)
    edges = use_boundary_lines(problem)
    ny = 1 if problem.second is None else problem.second.nodes
    for k in range(N - 1, -1, -1):
        g0k = grids.g0[k]
        x = g0k + d * np.arange(n)
        if problem.second is None:
            q, _, _ = values1(problem, k, x, U, (Jext[k + 1], grids.g0[k + 1], BL[k + 1], BH[k + 1], d, n), pen)
            Jk = np.minimum(q.min(axis=1), pen)
        else:
            yg = problem.second.grid
            X, Y = np.repeat(x, ny), np.tile(problem.second.node_values, n)
            nxt = (Jext[k + 1], grids.g0[k + 1], BL[k + 1], BH[k + 1], d, n, yg, YL[k + 1], YH[k + 1])
            q, _, _, _ = values2(problem, k, X, Y, U, nxt, pen)
            Jk = np.minimum(q.min(axis=1), pen).reshape(n, ny)
        if edges and problem.second is None:
            nxt = (Jext[k + 1], grids.g0[k + 1], BL[k + 1], BH[k + 1], d, n)
            ok, Jext[k], BL[k], BH[k] = row_edges(lambda xs: values1(problem, k, xs, U, nxt, np.inf)[0], g0k, d, n,
                                                  Jk, True)
        elif edges:
            ok, Jext[k], BL[k], BH[k] = stage_edges2(problem, k, g0k, d, n, Jk, U, nxt)
        else:
            ok = bool((Jk < np.inf).any())
            Jext[k] = pad(Jk)
        if not ok:
            return Jext, BL, BH, YL, YH, (N - k) * n * ny * U.shape[0], k
    return Jext, BL, BH, YL, YH, N * n * ny * U.shape[0], -1


def forward(problem: StepProblem, grids: StageGrids, Jext, BL, BH, YL, YH) -> tuple:
    """(X, Y or None, control index, stage costs, failing stage or -1): the compiled engine's
    forward1 / forward2 in NumPy."""
    N, n, d, pen = problem.n_stages, grids.n, grids.d, problem.pen
    U = control_table(problem.controls)[1]
    X, L, jidx = np.empty(N + 1), np.zeros(N), np.full(N, -1, dtype=np.int64)
    X[0] = problem.x0
    Y = None
    if problem.second is not None:
        Y = np.empty(N + 1)
        Y[0] = problem.second.x0
    for k in range(N):
        if Y is None:
            q, c, xn = values1(problem, k, np.array([X[k]]), U, (Jext[k + 1], grids.g0[k + 1], BL[k + 1], BH[k + 1],
                                                                  d, n), pen)
        else:
            nxt = (Jext[k + 1], grids.g0[k + 1], BL[k + 1], BH[k + 1], d, n, problem.second.grid, YL[k + 1], YH[k + 1])
            q, c, xn, yn = values2(problem, k, np.array([X[k]]), np.array([Y[k]]), U, nxt, pen)
        j = int(np.argmin(q[0]))
        if not q[0, j] < np.inf:
            return X, Y, jidx, L, k
        jidx[k], L[k], X[k + 1] = j, c[0, j], xn[0, j]
        if Y is not None:
            Y[k + 1] = yn[0, j]
    return X, Y, jidx, L, -1


def solve(problem: StepProblem, grids: StageGrids, screen_start: bool = False) -> Solution:
    """One backward pass on ``grids`` and the forward reconstruction from x0 (``screen_start``
    is ignored: a step problem has no forward reach, see ``core.start_fails``)."""
    t0 = time.perf_counter()
    Jext, BL, BH, YL, YH, transitions, bad = backward_pass(problem, grids)
    if bad >= 0:
        raise backward_infeasible(problem, grids, bad)
    X, Y, jidx, L, fail = forward(problem, grids, Jext, BL, BH, YL, YH)
    check_trajectory(problem, grids, X, Y, L, fail)
    return solution(problem, grids, X, Y, jidx, L, transitions, t0, Jext[0], BL, BH)
