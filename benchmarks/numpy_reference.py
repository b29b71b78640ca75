"""Plain NumPy-vectorised reference of the shift engine's backward recursion (benchmark only).

Same problem, same model: the arrays P (params), T (tables), W (exogenous), S (shift) and U
(controls) are read from a ``OneStateProblem`` built by ``hevdp.vehicles.series.problems``, and the
stage cost below is a line-by-line NumPy transcription of ``hevdp.vehicles.series.dp_model``
(``soc_features`` / ``soc_cost``). What differs from the engine is only the DP machinery:

* per stage one dense (n_states x n_controls) array of stage costs is formed, every pair is
  evaluated (no range test, no blocking, no threads);
* the cost-to-go of the next stage is read with ``np.interp`` on the state grid; a next state
  outside the grid, or in a cell with an infeasible (+inf) end, is infeasible. There are no
  boundary lines (thesis 4.1.2 / ``docs/engine.md``), so the feasible region is resolved only
  to whole grid cells: slightly conservative near the edge of the feasible region;
* the final state is free (J_N = 0 on the grid), soft (J_N = terminal_weight * (x - x_f)^2
  on the grid, as the engine's ``terminal_weight``) or banded: at the last stage a transition
  is admissible when its next state lies in [x_f - tol, x_f + tol] (J_N = 0 there).
  Caveat: without boundary lines a narrow band makes the feasible region shrink by up to a
  grid cell per stage where it is bounded (its edge is rounded inwards to a node each stage);
  with dSOC = 1e-3 on Braunschweig this leaves x0 = 0.85 infeasible, so the benchmark compares
  on the soft (or free) final state, where the optimum stays away from such edges.

The forward pass re-minimises stage cost + interpolated cost-to-go from x0, as the engine does.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from hevdp.vehicles.series import dp_model as sd

INF = np.inf


@dataclass
class NumpySolution:
    x: np.ndarray             # N + 1 states
    control_index: np.ndarray  # N
    stage_cost: np.ndarray    # N
    cost: float               # sum of stage costs along the trajectory
    cost_to_go_x0: float      # interpolated J(0, x0)
    evaluated: int            # (state, control) pairs evaluated in the backward pass (all)
    in_range: int             # of these, pairs with a finite cost-to-go at the next state
    runtime_s: float          # backward + forward
    backward_s: float
    n_states: int
    n_controls: int


def features(x: np.ndarray, P: np.ndarray, T: np.ndarray):
    """(U_oc, most negative admissible current, largest admissible current) per state."""
    n = T.ocv.size
    # ocv_table.ocv_at: linear in a table uniform in SOC, clamped at both ends
    uoc = np.interp(x * (n - 1), np.arange(n, dtype=float), T.ocv)
    r = P.r
    imin = -np.minimum(P.imax_ch, np.maximum((P.uocmax - uoc) / r, 0.0))
    imax = np.minimum(P.imax_dis, np.maximum((uoc - P.umin) / r, 0.0))
    return uoc, imin, imax


def stage_cost(uoc, imin, imax, U, w, P, T) -> np.ndarray:
    """Stage cost (n_states x n_controls), +inf where infeasible: ``series_dp.soc_cost``, term
    by term (``tests/test_numpy_reference.py`` compares the two on random points)."""
    u = U[None, :]
    pb = uoc[:, None] * u - P.r * (u * u)
    pg = np.maximum(w[0] - pb, 0.0)
    pos = np.minimum(pg * P.fuel_inv_dp, T.fuel.size - 1.000001)
    m = pos.astype(np.int64)  # pos >= 0: truncation = floor
    t0 = T.fuel[m]
    fr = t0 + (pos - m) * (T.fuel[m + 1] - t0)
    fr = np.where(pg > 0.0, fr, P.fuel_zero)   # EGU at zero power: idling or off
    c = (fr + P.beta * (u * u) * 1e-5) * P.dt
    ok = (u >= imin[:, None]) & (u <= imax[:, None]) & (pb <= w[1] + P.surplus) & (pg <= P.egu_max)
    return np.where(ok, c, INF)


def _interp_ctg(xn: np.ndarray, xg: np.ndarray, Jn: np.ndarray, lo: float, d: float) -> np.ndarray:
    """Cost-to-go at next states ``xn`` by np.interp; +inf outside the grid or next to an
    infeasible node (np.interp returns NaN for inf - inf and for 0 * inf at a node)."""
    J = np.interp(xn, xg, Jn, left=INF, right=INF)
    bad = np.isnan(J)
    if bad.any():
        pos = (xn[bad] - lo) / d
        r = np.clip(np.rint(pos).astype(np.int64), 0, Jn.size - 1)
        J[bad] = np.where(np.abs(pos - r) < 1e-9, Jn[r], INF)  # exactly on a node: its value
    return J


def _banded(problem) -> bool:
    return problem.terminal_weight is None and problem.x_final is not None


def _terminal_grid(problem, xg: np.ndarray) -> np.ndarray:
    """J_N on the grid for a soft (terminal_weight) or free final state (as the engine)."""
    if problem.terminal_weight is not None:
        return problem.terminal_weight * (xg - problem.x_final) ** 2
    return np.zeros_like(xg)


def _ctg(k, N, xn, problem, xg, J, lo, hi, d):
    """Cost-to-go of stage k + 1 at next states xn. Banded final state: at the last stage 0
    inside [x_f - tol, x_f + tol] (clipped to the grid), inf elsewhere."""
    if k == N - 1 and _banded(problem):
        a = max(problem.x_final - problem.x_final_tol, lo)
        b = min(problem.x_final + problem.x_final_tol, hi)
        return np.where((xn >= a) & (xn <= b), 0.0, INF)
    return _interp_ctg(xn.ravel(), xg, J[k + 1], lo, d).reshape(xn.shape)


def solve_numpy(problem, dx: float) -> NumpySolution:
    """Backward recursion on the full uniform grid of spacing ``dx`` (as ``StageGrids.full``),
    then the forward reconstruction from ``problem.x0``."""
    S = np.ascontiguousarray(problem.shift, dtype=float)
    U = np.ascontiguousarray(problem.controls, dtype=float)
    W = np.ascontiguousarray(problem.exo, dtype=float)
    P, T = problem.params, problem.tables   # NamedTuples (series_dp.SeriesParams, SeriesTables)
    N = W.shape[0]
    lo, hi = problem.x_bounds
    n = int(round((hi - lo) / dx)) + 1
    d = (hi - lo) / (n - 1)
    xg = lo + d * np.arange(n)
    nu = U.size

    t0 = time.perf_counter()
    J = np.empty((N + 1, n))
    J[N] = _terminal_grid(problem, xg)  # not read when banded
    uoc, imin, imax = features(xg, P, T)  # same grid at every stage
    in_range = 0
    for k in range(N - 1, -1, -1):
        c = stage_cost(uoc, imin, imax, U, W[k], P, T)
        xn = xg[:, None] + S[k][None, :]
        jn = _ctg(k, N, xn, problem, xg, J, lo, hi, d)
        in_range += int(np.count_nonzero(jn < INF))
        c += jn
        J[k] = c.min(axis=1)
    t_back = time.perf_counter() - t0

    # forward reconstruction
    X = np.empty(N + 1)
    X[0] = problem.x0
    jidx = np.full(N, -1, dtype=np.int64)
    L = np.zeros(N)
    for k in range(N):
        xa = np.array([X[k]])
        f = features(xa, P, T)
        c = stage_cost(*f, U, W[k], P, T)[0]
        xn = X[k] + S[k]
        jn = _ctg(k, N, xn, problem, xg, J, lo, hi, d)
        tot = c + jn
        j = int(np.argmin(tot))
        if not tot[j] < INF:
            raise RuntimeError(f"NumPy reference: no admissible control from x0 at stage {k} "
                               "(see the caveat on banded final states in the module docstring)")
        jidx[k] = j
        L[k] = c[j]
        X[k + 1] = xn[j]
    runtime = time.perf_counter() - t0
    j0 = float(_interp_ctg(np.array([problem.x0]), xg, J[0], lo, d)[0])
    cost = float(L.sum())
    if problem.terminal_weight is not None:
        cost += problem.terminal_weight * (X[-1] - problem.x_final) ** 2
    return NumpySolution(
        x=X, control_index=jidx, stage_cost=L, cost=cost, cost_to_go_x0=j0,
        evaluated=int(N) * n * nu, in_range=in_range, runtime_s=runtime, backward_s=t_back,
        n_states=n, n_controls=nu,
    )

