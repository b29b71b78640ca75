# Kernel template of the one-state engine (one continuous state, state-independent increment).
#
# This file is a TEMPLATE: ``hevdp.dp.codegen`` copies it into the kernel cache with the model
# imports bound to a model's numba functions (``hevdp.dp.model.ModelSpec``) and
# ``template_common.py`` pasted in, so that numba can inline the model into the loops *and*
# cache the compiled result on disk (numba cannot cache kernels that receive functions as
# arguments). It is never imported as it stands.
#
# Model contract (p, t: the model's parameters and tables, any numba type; the others plain
# numbers and float64 arrays):
#   MODEL_FEATURES(x, p, t, out)          -> None; fills out[:] with per-state features of x
#   MODEL_COST(k, F, i, u, w, p, t)       -> float; stage cost at stage k, for the state whose
#                                            features are column i of F, and control value u;
#                                            +inf when the transition is infeasible.
#   w = exogenous inputs of stage k (row of W), p = scalar parameters, t = model tables.
# Dynamics: x_{k+1} = x_k + S[k, j] for control j (S is precomputed by the model).
#
# Infeasibility marker: +inf, never NaN in results. No fastmath (it assumes no inf/nan).
# Interpolation of the cost-to-go is linear between grid nodes and, at the edge of the
# feasible region, between the outermost feasible node and the exact boundary state
# (boundary-line method; see docs/engine.md).
#
# Grouped arguments: model = (S, U, W, nf) (increments, controls, exogenous inputs, number of
# features; the parameters P and tables T are arguments of their own, see template_common.py);
# stage = (g0k, d, n) (the x grid of stage k);
# nxt = (Jn, g0n, bl, bh) (cost-to-go, first node and boundary lines of stage k + 1); grid and
# store as in template_common.py.

import numpy as np
from numba import njit, prange

#include model imports
#include template_common


@njit(cache=True, inline="always")
def _lerp(Jn, m, frac):
    """Linear interpolation that never touches the upper node with weight 0 (0 * inf = NaN)."""
    a = Jn[m]
    if frac == 0.0:
        return a
    return a + frac * (Jn[m + 1] - a)


@njit(cache=True)
def _scan_shift(k, x, y, ctx, first):
    """The one-state ENGINE_SCAN (template_common.py): every control j of the stage's range
    ja..jb (the superset ``JR[k]`` of the admissible ones: outside it every cost is infinite)
    whose next state x + S[k, j] lies in the next stage's band [bl, bh]; value = cost + linear
    interpolation of J_{k+1}; y is ignored. ctx = (model, P, T, nxt, d, n, ja, jb). Returns
    (value, j, 0)."""
    model, P, T, nxt, d, nn, ja, jb = ctx
    S, U, W, nf = model
    Jn, g0n, bl, bh = nxt
    F = _features_at(x, nf, P, T)
    best = INF
    arg = -1
    w = W[k]
    for j in range(ja, jb + 1):
        xn = x + S[k, j]
        if xn < bl or xn > bh:
            continue
        cost = MODEL_COST(k, F, 0, U[j], w, P, T)
        if first:
            if cost < INF:
                return cost, j, 0
            continue
        m, frac = _split((xn - g0n) / d)
        if m < 0:
            m, frac = 0, 0.0
        if m > nn - 1:
            m, frac = nn - 1, 0.0
        c = cost + _lerp(Jn, m, frac)
        if c < best:
            best = c
            arg = j
    return best, arg, 0


ENGINE_SCAN = _scan_shift


@njit(cache=True, parallel=True)
def _stage(k, model, P, T, F, stage, nxt, Jk, ja, jb):
    """One backward stage over all n nodes and controls ja..jb; returns the number of
    evaluated transitions."""
    S, U, W, nf = model
    g0k, d, n = stage
    Jn, g0n, bl, bh = nxt
    nblocks = (n + BLOCK - 1) // BLOCK
    counts = np.zeros(nblocks, dtype=np.int64)
    w = W[k]
    for b in prange(nblocks):
        i0 = b * BLOCK
        i1 = min(n, i0 + BLOCK)
        best = np.full(i1 - i0, INF)
        cnt = 0
        for j in range(ja, jb + 1):
            # states i whose next state lies in [bl, bh]
            mf, frac, ia, ib = _band_nodes(bl, bh, S[k, j], g0k, g0n, d, n, i0, i1, EPS_INDEX)
            if ib < ia:
                continue
            cnt += ib - ia + 1
            u = U[j]
            # On-node shifts (frac == 0) read the node itself as the "upper" neighbour, which
            # may be unreachable (0 * inf = NaN). Unsigned indices: numba then emits no
            # negative-index wraparound, and the loop vectorises (gathers for the model's
            # table lookups); one loop body for both cases keeps it so.
            up = np.uint64(0) if frac == 0.0 else np.uint64(1)
            for i in range(ia, ib + 1):
                q = np.uint64(mf + i)
                a = Jn[q]
                c = MODEL_COST(k, F, np.uint64(i), u, w, P, T) + (a + frac * (Jn[q + up] - a))
                r = np.uint64(i - i0)
                b0 = best[r]
                best[r] = c if c < b0 else b0
        for r in range(i1 - i0):
            Jk[i0 + r] = best[r]
        counts[b] = cnt
    return counts.sum()


@njit(cache=True)
def backward(model, P, T, grid, store, bisect_iters, JR, k_lo, k_hi):
    """Backward recursion over the stages k_hi - 1 down to k_lo (0 <= k_lo < k_hi <= N: the
    Python driver calls it block by block so that an interrupt is seen between blocks);
    JR[k] = (first, last) control index that can be admissible at stage k (a superset the
    model guarantees; (0, nu - 1) when unknown).

    grid = (G0, d, n): G0[k] first grid node of stage k (uniform spacing d, n nodes); store =
    (Jext, BL, BH): Jext[k_hi], BL[k_hi], BH[k_hi] hold the cost-to-go and band of stage k_hi
    on entry (the terminal ones for k_hi = N). Fills Jext[k], BL[k], BH[k] for k_lo <= k < k_hi.
    Returns (number of evaluated transitions, first infeasible stage or -1)."""
    S, U, W, nf = model
    G0, d, n = grid
    Jext, BL, BH = store
    F = np.empty((nf, n))
    Jk = np.empty(n)
    total = 0
    for k in range(k_hi - 1, k_lo - 1, -1):
        g0k = G0[k]
        _features_grid(g0k, d, n, nf, P, T, F)
        nxt = (Jext[k + 1], G0[k + 1], BL[k + 1], BH[k + 1])
        total += _stage(k, model, P, T, F, (g0k, d, n), nxt, Jk, JR[k, 0], JR[k, 1])
        ctx = (model, P, T, nxt, d, n, JR[k, 0], JR[k, 1])
        ilo, ihi = _feasible_nodes(Jk, n)
        if ilo < 0:
            samples = SUBCELL_SAMPLES
            found, blo, bhi = _subcell_interval(k, 0.0, g0k, d / samples, 1, (n - 1) * samples - 1,
                                                (n - 1) * samples, ctx, bisect_iters)
            if not found:
                return total, k
            Jblo, _, _ = _best_at(k, blo, 0.0, ctx)
            Jbhi, _, _ = _best_at(k, bhi, 0.0, ctx)
            if not (Jblo < INF and Jbhi < INF):
                return total, k
            BL[k] = blo
            BH[k] = bhi
            _cell_line(g0k, d, n, blo, Jblo, bhi, Jbhi, Jext[k])
            continue
        BL[k], BH[k] = _boundary_lines(k, 0.0, g0k, d, n, ilo, ihi, Jk, Jext[k], ctx, bisect_iters)
    return total, -1


@njit(cache=True)
def forward(x0, model, P, T, grid, store, JR):
    """Optimal trajectory from x0 by re-minimising stage cost + interpolated cost-to-go over
    the controls JR[k, 0]..JR[k, 1] of each stage (those of the backward pass).

    Returns (X[N+1], J index per stage[N], stage costs[N], first failing stage or -1)."""
    S, U, W, nf = model
    G0, d, n = grid
    Jext, BL, BH = store
    N = W.shape[0]
    X = np.empty(N + 1)
    Jidx = np.full(N, -1, dtype=np.int64)
    L = np.zeros(N)
    X[0] = x0
    for k in range(N):
        nxt = (Jext[k + 1], G0[k + 1], BL[k + 1], BH[k + 1])
        c, j, _ = _best_at(k, X[k], 0.0, (model, P, T, nxt, d, n, JR[k, 0], JR[k, 1]))
        if j < 0 or not (c < INF):
            return X, Jidx, L, k
        Jidx[k] = j
        F = _features_at(X[k], nf, P, T)
        L[k] = MODEL_COST(k, F, 0, U[j], W[k], P, T)
        X[k + 1] = X[k] + S[k, j]
    return X, Jidx, L, -1


@njit(cache=True)
def reach_forward(x0, model, P, T, xmin, xmax):
    """Interval of states reachable from x0 (extreme controls from the interval ends,
    assumes the reachable set is an interval). Returns (LO[N+1], HI[N+1], first empty stage or -1)."""
    S, U, W, nf = model
    N = W.shape[0]
    LO = np.empty(N + 1)
    HI = np.empty(N + 1)
    LO[0] = x0
    HI[0] = x0
    for k in range(N):
        lo = INF
        hi = -INF
        for e in range(2):
            x = LO[k] if e == 0 else HI[k]
            F = _features_at(x, nf, P, T)
            for j in range(U.shape[0]):
                if MODEL_COST(k, F, 0, U[j], W[k], P, T) < INF:
                    xn = x + S[k, j]
                    if xn < lo:
                        lo = xn
                    if xn > hi:
                        hi = xn
        lo = max(lo, xmin)
        hi = min(hi, xmax)
        if lo > hi:
            return LO, HI, k
        LO[k + 1] = lo
        HI[k + 1] = hi
    return LO, HI, -1
