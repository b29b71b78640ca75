"""The quick path for prototypes: a DP problem given as one Python function,
``step(k, x, u, w, params) -> (x_next, cost)`` (DynaProg's interface), solved on the engine's
grids (``StageGrids``), final band / penalty / free end (``core.terminal_cost``), IDP
(``core.solve_idp``) and reconstruction (re-minimisation at the off-grid state), returning the
engine's ``Solution``. Plain NumPy: slower than the kernels and not cached, for a model written
in a notebook before it becomes a ``ModelSpec`` (``docs/extending.md``).

``step`` is called with arrays, x as a column (n, 1) and u as a row (1, nu), and must
broadcast (NumPy arithmetic does; wrap a scalar-only function in ``np.vectorize``); w is row
k of ``exo``. It returns the next state and the stage cost, ``+inf`` for an inadmissible
transition. The increment may depend on the state (no shift structure is needed).

Differences from the kernels: no boundary lines. A next state is admitted inside the next
stage's grid window (and inside the final band at the last stage) and its cost-to-go is the
linear interpolation of the two nodes around it, +inf when either is unreachable; next to the
edge of the feasible region the result is therefore conservative (never below the optimum of
the grid problem). No forward reachable-set diagnosis: an infeasible problem names the stage
from which no node is feasible.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Callable

import numpy as np

from .core import BaseProblem, Solution, StageGrids, infeasible, template_constant, terminal_cost, trajectory_cost

EPS_INDEX = template_constant("EPS_INDEX")   # the kernels' next-state range tolerance (cells)
SNAP = template_constant("SNAP")             # and node snapping


@dataclass(frozen=True)
class StepProblem(BaseProblem):
    """A DP problem given by ``step(k, x, u, w, params) -> (x_next, cost)``.

    controls: the control grid (nu,); params: anything the step reads. exo (row k is the
    step's w), x0, x_bounds, x_final, x_final_tol, terminal_weight, explain: ``core.BaseProblem``."""

    step: Callable
    controls: np.ndarray
    params: object


def _q_values(problem: StepProblem, k: int, x: np.ndarray, J: np.ndarray, grids: StageGrids,
              band: tuple[float, float]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(cost + interpolated J_{k+1}, next state, stage cost) for states x (n,) and every control."""
    U = np.asarray(problem.controls, dtype=float)
    xn, c = problem.step(k, x[:, None], U[None, :], np.asarray(problem.exo)[k], problem.params)
    xn, c = np.broadcast_arrays(np.asarray(xn, dtype=float), np.asarray(c, dtype=float))
    n, d = grids.n, grids.d
    pos = (xn - grids.g0[k + 1]) / d
    tol = EPS_INDEX * d
    ok = (pos >= -EPS_INDEX) & (pos <= n - 1 + EPS_INDEX) & (xn >= band[0] - tol) & (xn <= band[1] + tol)
    p = np.clip(np.nan_to_num(pos, nan=0.0), 0.0, n - 1.0)
    m = np.floor(p).astype(np.int64)
    frac = p - m
    up = frac > 1.0 - SNAP                       # rounding noise just below a node: that node
    m = np.where(up, m + 1, m)
    frac = np.where(up | (frac < SNAP), 0.0, frac)
    a = J[k + 1][np.minimum(m, n - 1)]
    b = J[k + 1][np.minimum(m + 1, n - 1)]
    with np.errstate(invalid="ignore"):
        val = np.where(frac == 0.0, a, a + frac * (b - a))
        q = np.where(ok & (c < np.inf), c + val, np.inf)
    return np.where(np.isnan(q), np.inf, q), xn, c


def backward_pass(problem: StepProblem, grids: StageGrids):
    """(J (N+1, n), bands (N+1, 2), transitions, first infeasible stage or -1)."""
    N, n = problem.n_stages, grids.n
    J = np.full((N + 1, n), np.inf)
    bands = np.empty((N + 1, 2))
    bands[:] = (-np.inf, np.inf)
    JN, lo, hi = terminal_cost(problem, grids)
    J[N] = JN[:n]
    bands[N] = lo, hi
    nu = np.asarray(problem.controls).size
    for k in range(N - 1, -1, -1):
        x = grids.g0[k] + grids.d * np.arange(n)
        q, _, _ = _q_values(problem, k, x, J, grids, tuple(bands[k + 1]))
        J[k] = q.min(axis=1)
        if not np.isfinite(J[k]).any():
            return J, bands, (N - k) * n * nu, k
    return J, bands, N * n * nu, -1


def solve(problem: StepProblem, grids: StageGrids, screen_start: bool = False) -> Solution:
    """One backward pass on ``grids`` and the forward reconstruction from x0 (``screen_start``
    is ignored: a prototype has no forward reach, see ``core.start_fails``)."""
    t0 = time.perf_counter()
    J, bands, transitions, bad = backward_pass(problem, grids)
    lo, hi = problem.x_bounds
    final = f"the final state {problem.x_final} ± {problem.x_final_tol}"
    if bad >= 0:
        raise infeasible(problem, bad, f"from this stage on no state can reach {final}", lo, hi)
    N = problem.n_stages
    U = np.asarray(problem.controls, dtype=float)
    X = np.empty(N + 1)
    X[0] = problem.x0
    jidx = np.empty(N, dtype=np.int64)
    L = np.empty(N)
    for k in range(N):
        q, xn, c = _q_values(problem, k, np.array([X[k]]), J, grids, tuple(bands[k + 1]))
        j = int(np.argmin(q[0]))
        if not q[0, j] < np.inf:
            raise infeasible(problem, k, f"no admissible control keeps the trajectory from x0 = {problem.x0} "
                                         f"able to reach {final}", lo, hi)
        jidx[k], L[k], X[k + 1] = j, c[0, j], xn[0, j]
    cost = trajectory_cost(problem, L, X[-1])
    j0 = float(np.interp(problem.x0, grids.g0[0] + grids.d * np.arange(grids.n), J[0]))
    return Solution(x=X, control_index=jidx, control=U[jidx], stage_cost=L, cost=cost, transitions=transitions,
                    runtime_s=time.perf_counter() - t0, grids=grids, cost_to_go_x0=j0,
                    bounds_lo=bands[:, 0].copy(), bounds_hi=bands[:, 1].copy())
