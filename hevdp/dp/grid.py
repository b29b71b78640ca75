"""General engine: 1-3 continuous state dimensions on per-stage uniform rectilinear grids,
an optional discrete state with model-given transitions, one or two control dimensions.

The model supplies one numba function (see ``template_nd.py``)::

    transition(k, x, z, u0, u1, w, p, t, xn) -> (cost, zn)

The cost-to-go is interpolated multilinearly over the continuous dimensions; the discrete
state is never interpolated. Infeasible transitions return +inf; a node with no feasible
control is unreachable (+inf); interpolation touching an unreachable node is infeasible
(conservative at the edge of the feasible region; the boundary-line treatment of the shift
engine is specific to one continuous dimension). The cost-to-go of every stage is kept for
the forward reconstruction (N+1 x nz x prod(n) float64).

For one continuous state with a state-independent increment prefer ``hevdp.dp.shift``, which
is much faster and treats the edge of the feasible region exactly.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from ..errors import InfeasibleError
from .blocks import backward_in_blocks
from .codegen import ModelFunctions, load_kernels
from .memory import check_grid

MAX_DIMS = 3


@dataclass(frozen=True)
class GridWindows:
    """Per-stage windows: stage k, dimension d has nodes g0[k, d] + i * dx[d], i < nx[d]."""

    g0: np.ndarray   # (N + 1, 3)
    dx: np.ndarray   # (3,)
    nx: np.ndarray   # (3,) int64, 1 for unused dimensions

    @classmethod
    def full(cls, lo, hi, step, n_stages: int) -> "GridWindows":
        lo, hi, step = (np.atleast_1d(np.asarray(a, dtype=float)) for a in (lo, hi, step))
        D = lo.size
        if D > MAX_DIMS:
            raise ValueError(f"at most {MAX_DIMS} continuous state dimensions")
        nx = np.ones(3, dtype=np.int64)
        dx = np.ones(3)
        g0 = np.zeros((n_stages + 1, 3))
        for d in range(D):
            nx[d] = int(round((hi[d] - lo[d]) / step[d])) + 1 if hi[d] > lo[d] else 1
            dx[d] = (hi[d] - lo[d]) / (nx[d] - 1) if nx[d] > 1 else 1.0
            g0[:, d] = lo[d]
        return cls(g0, dx, nx)

    @classmethod
    def tube(cls, prev: "GridWindows", center: np.ndarray, refine: list[bool], reduction: float, lo, hi) -> "GridWindows":
        """IDP: for each refined dimension, a window of ``reduction`` x the previous width
        around ``center[:, d]``, the same number of nodes, shifted to stay within [lo, hi]."""
        g0 = prev.g0.copy()
        dx = prev.dx.copy()
        for d, ref in enumerate(refine):
            if not ref or prev.nx[d] == 1:
                continue
            width = min((prev.nx[d] - 1) * prev.dx[d] * reduction, hi[d] - lo[d])
            dx[d] = width / (prev.nx[d] - 1)
            g0[:, d] = np.clip(center[:, d] - 0.5 * width, lo[d], hi[d] - width)
        return cls(g0, dx, prev.nx.copy())

    def axis(self, k: int, d: int) -> np.ndarray:
        return self.g0[k, d] + self.dx[d] * np.arange(self.nx[d])


@dataclass(frozen=True)
class GridProblem:
    functions: ModelFunctions
    n_dims: int
    controls: np.ndarray                 # first control grid
    exo: np.ndarray                      # (N, nw)
    params: np.ndarray
    tables: np.ndarray
    x0: np.ndarray                       # (D,)
    x_bounds: tuple[np.ndarray, np.ndarray]
    terminal: Callable[[GridWindows], np.ndarray]   # -> J_N of shape (nz, prod(nx))
    controls2: np.ndarray | None = None  # second control grid (None: one control)
    n_discrete: int = 1                  # values of the discrete state (1: none)
    z0: int = 0
    explain: Callable[[int, float, float], str] | None = field(default=None, compare=False)  # as in shift

    @property
    def n_stages(self) -> int:
        return self.exo.shape[0]


def band_terminal(x_final, tol, z_allowed=None) -> Callable[[GridWindows], np.ndarray]:
    """J_N = 0 at nodes within ``tol`` of ``x_final`` per dimension (None: free), else +inf.
    The band must contain nodes: choose tol >= half the final grid spacing (or use a penalty)."""

    def make(win: GridWindows) -> np.ndarray:
        N = win.g0.shape[0] - 1
        axes = [win.axis(N, d) if win.nx[d] > 1 or d < len(x_final) else np.zeros(1) for d in range(3)]
        ok = np.ones([a.size for a in axes], dtype=bool)
        for d, (xf, t) in enumerate(zip(x_final, tol)):
            if xf is None:
                continue
            sel = np.abs(axes[d] - xf) <= t + 1e-12
            shape = [1, 1, 1]
            shape[d] = -1
            ok &= sel.reshape(shape)
        layer = np.where(ok, 0.0, np.inf).ravel()
        nz = 1 if z_allowed is None else len(z_allowed)
        return np.tile(layer, (nz, 1)) if z_allowed is None else np.array(
            [layer if a else np.full_like(layer, np.inf) for a in z_allowed])

    return make


@dataclass
class GridSolution:
    x: np.ndarray          # (N + 1, D)
    z: np.ndarray          # (N + 1,)
    control: np.ndarray    # (N,)
    control2: np.ndarray | None
    stage_cost: np.ndarray
    cost: float
    transitions: int
    runtime_s: float
    windows: GridWindows


def solve_grid(problem: GridProblem, win: GridWindows) -> GridSolution:
    check_grid(problem.n_stages, problem.n_discrete, int(np.prod(win.nx)))  # before any allocation
    k = load_kernels("template_nd", problem.functions)
    D, N = problem.n_dims, problem.n_stages
    U0 = np.ascontiguousarray(problem.controls, dtype=np.float64)
    U1 = np.zeros(1) if problem.controls2 is None else np.ascontiguousarray(problem.controls2, dtype=np.float64)
    W = np.ascontiguousarray(problem.exo, dtype=np.float64)
    P = np.ascontiguousarray(problem.params, dtype=np.float64)
    T = np.ascontiguousarray(problem.tables, dtype=np.float64)
    nz = problem.n_discrete
    nnode = int(np.prod(win.nx))
    t0 = time.perf_counter()
    J = np.full((N + 1, nz, nnode), np.inf)
    J[N] = problem.terminal(win)
    if not np.any(np.isfinite(J[N])):
        raise InfeasibleError("the final-state band contains no grid node of the last stage; "
                              "widen the tolerance or use a terminal penalty", stage=N)
    g0 = np.ascontiguousarray(win.g0)
    transitions, bad = backward_in_blocks(N, lambda lo, hi: k.backward(
        D, nz, g0, win.dx, win.nx, U0, U1, W, P, T, J, lo, hi))
    if bad >= 0:
        raise _infeasible(problem, bad, "no grid node can reach the final state from this stage on")
    x0 = np.zeros(3)
    x0[:D] = problem.x0
    X, Z, A, B, L, fail = k.forward(D, x0, problem.z0, g0, win.dx, win.nx, U0, U1, W, P, T, J)
    if fail >= 0:
        raise _infeasible(problem, fail, "no admissible control from the optimal trajectory's state")
    return GridSolution(
        x=X[:, :D].copy(), z=Z, control=U0[A], control2=None if problem.controls2 is None else U1[B],
        stage_cost=L, cost=float(L.sum()), transitions=int(transitions),
        runtime_s=time.perf_counter() - t0, windows=win,
    )


def _infeasible(problem: GridProblem, stage: int, what: str) -> InfeasibleError:
    lo, hi = (np.atleast_1d(np.asarray(b, dtype=float)) for b in problem.x_bounds)
    reason = problem.explain(stage, float(lo[0]), float(hi[0])) if problem.explain else None
    return InfeasibleError(f"infeasible problem: {what} (time step {stage})" + (f": {reason}" if reason else ""),
                           stage=stage, reason=reason)


def solve_grid_idp(problem: GridProblem, step, iterations: int, reduction: float,
                   refine: list[bool] | None = None) -> list[GridSolution]:
    """IDP over the continuous dimensions marked in ``refine`` (default: all)."""
    lo, hi = (np.atleast_1d(np.asarray(b, dtype=float)) for b in problem.x_bounds)
    win = GridWindows.full(lo, hi, step, problem.n_stages)
    refine = refine or [True] * problem.n_dims
    sols = []
    for it in range(iterations):
        if it > 0:
            win = GridWindows.tube(win, sols[-1].x, refine, reduction, lo, hi)
        sols.append(solve_grid(problem, win))
    return sols
