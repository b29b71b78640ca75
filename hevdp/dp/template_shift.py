# Kernel template of the shift engine (one continuous state, state-independent increment).
#
# This file is a TEMPLATE: ``hevdp.dp.codegen`` copies it into the kernel cache with the two
# placeholder names below bound to a model's numba functions, so that numba can inline the
# model into the loops *and* cache the compiled result on disk (numba cannot cache kernels
# that receive functions as arguments). It is never imported as it stands.
#
# Model contract (all arguments are plain numbers and float64 arrays):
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

import numpy as np
from numba import njit, prange

from __MODEL_MODULE__ import __MODEL_FEATURES__ as MODEL_FEATURES
from __MODEL_MODULE__ import __MODEL_COST__ as MODEL_COST

INF = np.inf
BLOCK = 256
EPS_INDEX = 1e-9  # tolerance (in grid cells) of the next-state range test
SUBCELL_SAMPLES = 64  # scan density (per cell) for a feasible interval between nodes


@njit(cache=True)
def _features_grid(g0, d, n, nf, p, t, F):
    col = np.empty(nf)
    for i in range(n):
        MODEL_FEATURES(g0 + i * d, p, t, col)
        for q in range(nf):
            F[q, i] = col[q]


SNAP = 1e-12  # positions within this fraction of a cell from a node are on the node


@njit(cache=True, inline="always")
def _split(pos):
    """(node index, fraction) of a grid position, snapping rounding noise onto the node."""
    m = int(np.floor(pos))
    frac = pos - m
    if frac < SNAP:
        frac = 0.0
    elif frac > 1.0 - SNAP:
        m += 1
        frac = 0.0
    return m, frac


@njit(cache=True, inline="always")
def _lerp(Jn, m, frac):
    """Linear interpolation that never touches the upper node with weight 0 (0 * inf = NaN)."""
    a = Jn[m]
    if frac == 0.0:
        return a
    return a + frac * (Jn[m + 1] - a)


@njit(cache=True)
def _best_at(k, x, S, U, W, P, T, nf, Jn, g0n, d, nn, bl, bh):
    """min over controls of cost + J_{k+1} at a single state x; returns (cost, j)."""
    F = np.empty((nf, 1))
    col = np.empty(nf)
    MODEL_FEATURES(x, P, T, col)
    for q in range(nf):
        F[q, 0] = col[q]
    best = INF
    arg = -1
    w = W[k]
    for j in range(U.shape[0]):
        xn = x + S[k, j]
        if xn < bl or xn > bh:
            continue
        m, frac = _split((xn - g0n) / d)
        if m < 0:
            m, frac = 0, 0.0
        if m > nn - 1:
            m, frac = nn - 1, 0.0
        c = MODEL_COST(k, F, 0, U[j], w, P, T) + _lerp(Jn, m, frac)
        if c < best:
            best = c
            arg = j
    return best, arg


@njit(cache=True)
def _feasible_at(k, x, S, U, W, P, T, nf, bl, bh):
    """True when some control leads from x (stage k) into [bl, bh] feasibly."""
    F = np.empty((nf, 1))
    col = np.empty(nf)
    MODEL_FEATURES(x, P, T, col)
    for q in range(nf):
        F[q, 0] = col[q]
    w = W[k]
    for j in range(U.shape[0]):
        xn = x + S[k, j]
        if xn < bl or xn > bh:
            continue
        if MODEL_COST(k, F, 0, U[j], w, P, T) < INF:
            return True
    return False


@njit(cache=True, parallel=True)
def _stage(k, S, U, W, P, T, F, g0k, d, n, Jn, g0n, bl, bh, Jk, ja, jb):
    """One backward stage over all n nodes and controls ja..jb; returns the number of
    evaluated transitions."""
    nblocks = (n + BLOCK - 1) // BLOCK
    counts = np.zeros(nblocks, dtype=np.int64)
    w = W[k]
    for b in prange(nblocks):
        i0 = b * BLOCK
        i1 = min(n, i0 + BLOCK)
        best = np.full(i1 - i0, INF)
        cnt = 0
        for j in range(ja, jb + 1):
            s = S[k, j]
            mf, frac = _split((g0k + s - g0n) / d)
            # states i whose next state lies in [bl, bh]
            lo = (bl - g0k - s) / d - EPS_INDEX
            hi = (bh - g0k - s) / d + EPS_INDEX
            ia = max(i0, int(np.ceil(lo)), -mf)
            ib = min(i1 - 1, int(np.floor(hi)), n - 1 - mf)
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
def _boundary(k, x_out, x_in, S, U, W, P, T, nf, bl, bh, iters):
    """Bisection between an infeasible state x_out and a feasible state x_in.

    Returns the feasible end of the final bracket, so the boundary state is feasible."""
    a = x_out
    b = x_in
    for _ in range(iters):
        mid = 0.5 * (a + b)
        if _feasible_at(k, mid, S, U, W, P, T, nf, bl, bh):
            b = mid
        else:
            a = mid
    return b


@njit(cache=True)
def _subcell(k, g0k, d, n, S, U, W, P, T, nf, bl, bh, samples, iters):
    """Feasible interval of a stage whose grid nodes are all infeasible (it then lies inside
    one cell, e.g. next to a final-state band narrower than the grid spacing). Scans
    ``samples`` points per cell, then bisects both ends. Returns (found, lo, hi)."""
    h = d / samples
    total = (n - 1) * samples
    for q in range(1, total):
        x = g0k + q * h
        if _feasible_at(k, x, S, U, W, P, T, nf, bl, bh):
            lo = _boundary(k, x - h, x, S, U, W, P, T, nf, bl, bh, iters)
            r = q
            while r + 1 < total and _feasible_at(k, g0k + (r + 1) * h, S, U, W, P, T, nf, bl, bh):
                r += 1
            hi = _boundary(k, g0k + (r + 1) * h, g0k + r * h, S, U, W, P, T, nf, bl, bh, iters)
            return True, lo, hi
    return False, 0.0, 0.0


@njit(cache=True)
def _extend_subcell(g0k, d, n, blo, Jblo, bhi, Jbhi, Jext):
    """Cost-to-go of a feasible interval inside one cell: the line through its two boundary
    values, written on the cell's two nodes (every other node unreachable)."""
    for i in range(n + 1):
        Jext[i] = INF
    m = min(max(int(np.floor((blo - g0k) / d)), 0), n - 2)
    slope = (Jbhi - Jblo) / (bhi - blo) if bhi - blo > 1e-15 else 0.0
    xm = g0k + m * d
    Jext[m] = Jblo + slope * (xm - blo)
    Jext[m + 1] = Jblo + slope * (xm + d - blo)


@njit(cache=True)
def _extend(Jk, g0k, d, n, ilo, ihi, blo, Jblo, bhi, Jbhi, Jext):
    """Cost-to-go array with virtual nodes that make plain linear interpolation exact
    between the outermost feasible nodes and the boundary states."""
    for i in range(n):
        Jext[i] = Jk[i]
    Jext[n] = INF
    xlo = g0k + ilo * d
    xhi = g0k + ihi * d
    # Beyond a boundary that coincides with its node, the flat copy is only ever read with
    # weight ~0 (the next-state range test excludes the rest); it avoids 0 * inf = NaN.
    if ilo > 0:
        if xlo - blo > 1e-12 * d:
            Jext[ilo - 1] = Jk[ilo] + (Jblo - Jk[ilo]) * d / (xlo - blo)
        else:
            Jext[ilo - 1] = Jk[ilo]
    if ihi < n - 1:
        if bhi - xhi > 1e-12 * d:
            Jext[ihi + 1] = Jk[ihi] + (Jbhi - Jk[ihi]) * d / (bhi - xhi)
        else:
            Jext[ihi + 1] = Jk[ihi]
    else:
        Jext[n] = Jk[n - 1]  # padding read with weight 0 at the last node


@njit(cache=True)
def backward(S, U, W, P, T, nf, G0, d, n, Jext, BL, BH, bisect_iters, JR, k_lo, k_hi):
    """Backward recursion over the stages k_hi - 1 down to k_lo (0 <= k_lo < k_hi <= N: the
    Python driver calls it block by block so that an interrupt is seen between blocks);
    JR[k] = (first, last) control index that can be admissible at stage k (a superset the
    model guarantees; (0, nu - 1) when unknown).

    G0[k]: first grid node of stage k (uniform spacing d, n nodes); Jext[k_hi], BL[k_hi],
    BH[k_hi] hold the cost-to-go and band of stage k_hi on entry (the terminal ones for
    k_hi = N). Fills Jext[k], BL[k], BH[k] for k_lo <= k < k_hi.
    Returns (number of evaluated transitions, first infeasible stage or -1)."""
    F = np.empty((nf, n))
    Jk = np.empty(n)
    total = 0
    for k in range(k_hi - 1, k_lo - 1, -1):
        g0k = G0[k]
        _features_grid(g0k, d, n, nf, P, T, F)
        total += _stage(k, S, U, W, P, T, F, g0k, d, n, Jext[k + 1], G0[k + 1], BL[k + 1], BH[k + 1], Jk,
                        JR[k, 0], JR[k, 1])
        ilo = -1
        ihi = -1
        for i in range(n):
            if Jk[i] < INF:
                if ilo < 0:
                    ilo = i
                ihi = i
        if ilo < 0:
            found, blo, bhi = _subcell(k, g0k, d, n, S, U, W, P, T, nf, BL[k + 1], BH[k + 1], SUBCELL_SAMPLES, bisect_iters)
            if not found:
                return total, k
            Jblo, _ = _best_at(k, blo, S, U, W, P, T, nf, Jext[k + 1], G0[k + 1], d, n, BL[k + 1], BH[k + 1])
            Jbhi, _ = _best_at(k, bhi, S, U, W, P, T, nf, Jext[k + 1], G0[k + 1], d, n, BL[k + 1], BH[k + 1])
            if not (Jblo < INF and Jbhi < INF):
                return total, k
            BL[k] = blo
            BH[k] = bhi
            _extend_subcell(g0k, d, n, blo, Jblo, bhi, Jbhi, Jext[k])
            continue
        xlo = g0k + ilo * d
        xhi = g0k + ihi * d
        blo = xlo
        Jblo = Jk[ilo]
        if ilo > 0:
            blo = _boundary(k, xlo - d, xlo, S, U, W, P, T, nf, BL[k + 1], BH[k + 1], bisect_iters)
            Jblo, _ = _best_at(k, blo, S, U, W, P, T, nf, Jext[k + 1], G0[k + 1], d, n, BL[k + 1], BH[k + 1])
        bhi = xhi
        Jbhi = Jk[ihi]
        if ihi < n - 1:
            bhi = _boundary(k, xhi + d, xhi, S, U, W, P, T, nf, BL[k + 1], BH[k + 1], bisect_iters)
            Jbhi, _ = _best_at(k, bhi, S, U, W, P, T, nf, Jext[k + 1], G0[k + 1], d, n, BL[k + 1], BH[k + 1])
        if not (Jblo < INF):  # numerical corner: keep the node itself as the boundary
            blo = xlo
            Jblo = Jk[ilo]
        if not (Jbhi < INF):
            bhi = xhi
            Jbhi = Jk[ihi]
        BL[k] = blo
        BH[k] = bhi
        _extend(Jk, g0k, d, n, ilo, ihi, blo, Jblo, bhi, Jbhi, Jext[k])
    return total, -1


@njit(cache=True)
def forward(x0, S, U, W, P, T, nf, G0, d, n, Jext, BL, BH):
    """Optimal trajectory from x0 by re-minimising stage cost + interpolated cost-to-go.

    Returns (X[N+1], J index per stage[N], stage costs[N], first failing stage or -1)."""
    N = W.shape[0]
    X = np.empty(N + 1)
    Jidx = np.full(N, -1, dtype=np.int64)
    L = np.zeros(N)
    X[0] = x0
    F = np.empty((nf, 1))
    col = np.empty(nf)
    for k in range(N):
        c, j = _best_at(k, X[k], S, U, W, P, T, nf, Jext[k + 1], G0[k + 1], d, n, BL[k + 1], BH[k + 1])
        if j < 0 or not (c < INF):
            return X, Jidx, L, k
        Jidx[k] = j
        MODEL_FEATURES(X[k], P, T, col)
        for q in range(nf):
            F[q, 0] = col[q]
        L[k] = MODEL_COST(k, F, 0, U[j], W[k], P, T)
        X[k + 1] = X[k] + S[k, j]
    return X, Jidx, L, -1


@njit(cache=True)
def reach_forward(x0, S, U, W, P, T, nf, xmin, xmax):
    """Interval of states reachable from x0 (extreme controls from the interval ends,
    assumes the reachable set is an interval). Returns (LO[N+1], HI[N+1], first empty stage or -1)."""
    N = W.shape[0]
    LO = np.empty(N + 1)
    HI = np.empty(N + 1)
    LO[0] = x0
    HI[0] = x0
    F = np.empty((nf, 1))
    col = np.empty(nf)
    for k in range(N):
        lo = INF
        hi = -INF
        for e in range(2):
            x = LO[k] if e == 0 else HI[k]
            MODEL_FEATURES(x, P, T, col)
            for q in range(nf):
                F[q, 0] = col[q]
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
