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
#   MODEL_COST_SHARED(k, F, i, u, w, p, t) -> float; and MODEL_COST_FINISH(s, u, q, p) -> float:
#                                            the cost split for families (``backward_family``):
#                                            MODEL_COST with the family parameter q equals
#                                            MODEL_COST_FINISH(MODEL_COST_SHARED(...), u, q, p).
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


@njit(cache=True, inline="always")
def _scan_controls(k, x, ctx, Jn, first, q, split):
    """Every control j of the stage's range ja..jb (the superset ``JR[k]`` of the admissible
    ones: outside it every cost is infinite) whose next state x + S[k, j] lies in the next
    stage's band [bl, bh]; value = stage cost + linear interpolation of the cost-to-go row Jn of
    stage k + 1. The stage cost: MODEL_COST, or with ``split`` (a member of a family,
    ``backward_family``) MODEL_COST_FINISH of MODEL_COST_SHARED at the parameter value q (a
    constant at each call, so the branch folds away). ``first``: return at the first control
    with a finite cost. ctx = (model, P, T, nxt, d, n, ja, jb). Returns (value, j)."""
    model, P, T, nxt, d, nn, ja, jb = ctx
    S, U, W, nf = model
    _, g0n, bl, bh = nxt
    F = _features_at(x, nf, P, T)
    best = INF
    arg = -1
    w = W[k]
    for j in range(ja, jb + 1):
        xn = x + S[k, j]
        if xn < bl or xn > bh:
            continue
        u = U[j]
        cost = MODEL_COST_FINISH(MODEL_COST_SHARED(k, F, 0, u, w, P, T), u, q, P) if split \
            else MODEL_COST(k, F, 0, u, w, P, T)
        if first:
            if cost < INF:
                return cost, j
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
    return best, arg


@njit(cache=True)
def _scan_shift(k, x, y, ctx, first):
    """The one-state ENGINE_SCAN (template_common.py): ``_scan_controls`` with the model's cost
    and the cost-to-go of ctx's next stage; y is ignored. Returns (value, j, 0)."""
    best, arg = _scan_controls(k, x, ctx, ctx[3][0], first, 0.0, False)
    return best, arg, 0


ENGINE_SCAN = _scan_shift


@njit(cache=True)
def _node_span(k, S, ja, jb, g0k, d, n, bl, bh):
    """The nodes lo..hi of stage k outside which no control ja..jb leads into the next
    stage's band [bl, bh]: the union of ``_band_nodes``' ranges (the same expressions at the
    largest and the smallest increment, widened by a node each way). (0, -1): none."""
    if jb < ja:
        return 0, -1
    smin = INF
    smax = -INF
    for j in range(ja, jb + 1):
        smin = min(smin, S[k, j])
        smax = max(smax, S[k, j])
    lo = max(np.ceil((bl - g0k - smax) / d - EPS_INDEX) - 1.0, 0.0)
    hi = min(np.floor((bh - g0k - smin) / d + EPS_INDEX) + 1.0, n - 1.0)
    if not lo <= hi:   # also NaN
        return 0, -1
    return int(lo), int(hi)


@njit(cache=True)
def _node_blocks(span, block, threads):
    """(number, size) of the parallel tasks over a span of nodes: blocks of at most ``block``
    nodes, as many as a multiple of ``threads`` (the kernel's threads: numba's static
    schedule gives each thread a run of equal tasks), of equal size. Tasks over the nodes
    that lead into the band, not over the whole grid: where the band covers part of the grid
    (the first IDP pass over all of [0, 1]), fixed blocks over the grid left one thread with
    most of a stage. (``numba.get_num_threads`` inside a kernel would keep numba from caching
    it: the caller passes the count.)"""
    if span <= 0:
        return 0, 0
    nt = max(threads, 1)
    nb = (span + block - 1) // block
    nb = ((nb + nt - 1) // nt) * nt
    return nb, (span + nb - 1) // nb


@njit(cache=True, parallel=True)
def _stage(k, model, P, T, F, stage, nxt, Jk, ja, jb, threads):
    """One backward stage over all n nodes and controls ja..jb, in tasks for ``threads``
    threads (``_node_blocks``); returns the number of evaluated transitions."""
    S, U, W, nf = model
    g0k, d, n = stage
    Jn, g0n, bl, bh = nxt
    lo, hi = _node_span(k, S, ja, jb, g0k, d, n, bl, bh)
    nblocks, size = _node_blocks(hi - lo + 1, BLOCK, threads)
    for i in range(n):   # nodes outside lo..hi: no transition
        if i < lo or i > hi:
            Jk[i] = INF
    counts = np.zeros(max(nblocks, 1), dtype=np.int64)
    w = W[k]
    for b in prange(nblocks):
        i0 = lo + b * size
        i1 = max(i0, min(hi + 1, i0 + size))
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
def backward(model, P, T, grid, store, bisect_iters, JR, k_lo, k_hi, threads):
    """Backward recursion over the stages k_hi - 1 down to k_lo (0 <= k_lo < k_hi <= N: the
    Python driver calls it block by block so that an interrupt is seen between blocks);
    JR[k] = (first, last) control index that can be admissible at stage k (a superset the
    model guarantees; (0, nu - 1) when unknown).

    grid = (G0, d, n): G0[k] first grid node of stage k (uniform spacing d, n nodes); store =
    (Jext, BL, BH): Jext[k_hi], BL[k_hi], BH[k_hi] hold the cost-to-go and band of stage k_hi
    on entry (the terminal ones for k_hi = N). Fills Jext[k], BL[k], BH[k] for k_lo <= k < k_hi.
    ``threads``: the kernel threads (numba's count; it sizes the parallel tasks). Returns
    (number of evaluated transitions, first infeasible stage or -1)."""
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
        total += _stage(k, model, P, T, F, (g0k, d, n), nxt, Jk, JR[k, 0], JR[k, 1], threads)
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


# --- families: problems that differ only in one parameter of the model, solved together -------

# Nodes per parallel task of the family kernel: its per-member buffers and cost-to-go reads
# stay in L1 for 8 members (eight betas of a Braunschweig pass: 2.0-2.4 s at 128, 2.5-2.6 s at
# 256, 2.2-2.8 s at 64; docs/dev/notes.md)
FAMILY_BLOCK = 128


@njit(cache=True)
def _scan_family(k, x, ctx, Jn, q):
    """``_scan_shift``'s value for one member of a family: the stage cost split at the member's
    parameter value q, the member's cost-to-go row Jn of stage k + 1 (ctx's own is ignored)."""
    return _scan_controls(k, x, ctx, Jn, False, q, True)[0]


@njit(cache=True, parallel=True)
def _stage_family(k, model, P, T, F, stage, nxt, Q, Jk, ja, jb, threads):
    """``_stage`` for every member of a family at once: per control and block of nodes the
    shared part of the stage cost once (vectorised, the model's table gathers), then per member
    its cost and its cost-to-go (contiguous reads). nxt = (Jn (V, n + 1), g0n, bl, bh); Jk
    (V, n); tasks as in ``_stage``. Returns the transitions of one member."""
    S, U, W, nf = model
    g0k, d, n = stage
    Jn, g0n, bl, bh = nxt
    V = Q.shape[0]
    lo, hi = _node_span(k, S, ja, jb, g0k, d, n, bl, bh)
    nblocks, size = _node_blocks(hi - lo + 1, FAMILY_BLOCK, threads)
    for i in range(n):   # nodes outside lo..hi: no transition
        if i < lo or i > hi:
            for v in range(V):
                Jk[v, i] = INF
    counts = np.zeros(max(nblocks, 1), dtype=np.int64)
    w = W[k]
    for b in prange(nblocks):
        i0 = lo + b * size
        i1 = max(i0, min(hi + 1, i0 + size))
        best = np.full((V, i1 - i0), INF)
        shared = np.empty(i1 - i0)
        cnt = 0
        for j in range(ja, jb + 1):
            mf, frac, ia, ib = _band_nodes(bl, bh, S[k, j], g0k, g0n, d, n, i0, i1, EPS_INDEX)
            if ib < ia:
                continue
            cnt += ib - ia + 1
            u = U[j]
            up = np.uint64(0) if frac == 0.0 else np.uint64(1)   # as in _stage
            for i in range(ia, ib + 1):
                shared[np.uint64(i - i0)] = MODEL_COST_SHARED(k, F, np.uint64(i), u, w, P, T)
            for v in range(V):
                q = Q[v]
                for i in range(ia, ib + 1):
                    r = np.uint64(i - i0)
                    qn = np.uint64(mf + i)
                    a = Jn[v, qn]
                    c = MODEL_COST_FINISH(shared[r], u, q, P) + (a + frac * (Jn[v, qn + up] - a))
                    b0 = best[v, r]
                    best[v, r] = c if c < b0 else b0
        for v in range(V):
            for r in range(i1 - i0):
                Jk[v, i0 + r] = best[v, r]
        counts[b] = cnt
    return counts.sum()


@njit(cache=True)
def _edges_family(k, g0k, d, n, ilo, ihi, Jk, Jext_k, ctx, Jn, Q, iters):
    """``_boundary_lines`` for every member: the boundary states bisected once (feasibility
    does not depend on the family parameter), their values and virtual nodes per member.
    Returns (lower, upper boundary state, True when the members' numerical corners differ)."""
    xlo = g0k + ilo * d
    xhi = g0k + ihi * d
    blo = _bisect(k, xlo - d, xlo, 0.0, False, ctx, iters) if ilo > 0 else xlo
    bhi = _bisect(k, xhi + d, xhi, 0.0, False, ctx, iters) if ihi < n - 1 else xhi
    lo_ok0 = True
    hi_ok0 = True
    for v in range(Q.shape[0]):
        Jblo = _scan_family(k, blo, ctx, Jn[v], Q[v]) if ilo > 0 else Jk[v, ilo]
        Jbhi = _scan_family(k, bhi, ctx, Jn[v], Q[v]) if ihi < n - 1 else Jk[v, ihi]
        lo_ok = Jblo < INF
        hi_ok = Jbhi < INF
        if v == 0:
            lo_ok0 = lo_ok
            hi_ok0 = hi_ok
        elif lo_ok != lo_ok0 or hi_ok != hi_ok0:
            return blo, bhi, True
        _virtual_nodes(n, d, ilo, ihi, xlo, xhi, blo if lo_ok else xlo, Jblo if lo_ok else Jk[v, ilo],
                       bhi if hi_ok else xhi, Jbhi if hi_ok else Jk[v, ihi], Jk[v], Jext_k[v])
    return (blo if lo_ok0 else xlo), (bhi if hi_ok0 else xhi), False


@njit(cache=True)
def backward_family(model, P, T, Q, grid, store, bisect_iters, JR, k_lo, k_hi, threads):
    """``backward`` for a family: problems that differ only in the model's family parameter,
    with values Q[v] (P: the parameters of any member). The shared part of each transition's
    stage cost is evaluated once for all members. A transition's feasibility does not depend
    on the parameter, so neither do the feasible nodes and boundary states (BL, BH): the
    members share them. store = (Jext (N + 1, V, n + 1), BL, BH); ``threads`` as in ``backward``.

    Returns (transitions of one member, 1 when the members' feasible sets came apart (a
    numerical corner; the driver then solves them one by one) else 0, first stage that
    failed or -1)."""
    S, U, W, nf = model
    G0, d, n = grid
    Jext, BL, BH = store
    V = Q.shape[0]
    F = np.empty((nf, n))
    Jk = np.empty((V, n))
    total = 0
    for k in range(k_hi - 1, k_lo - 1, -1):
        g0k = G0[k]
        _features_grid(g0k, d, n, nf, P, T, F)
        Jn = Jext[k + 1]
        nxt = (Jn, G0[k + 1], BL[k + 1], BH[k + 1])
        total += _stage_family(k, model, P, T, F, (g0k, d, n), nxt, Q, Jk, JR[k, 0], JR[k, 1], threads)
        ctx = (model, P, T, (Jn[0], G0[k + 1], BL[k + 1], BH[k + 1]), d, n, JR[k, 0], JR[k, 1])
        ilo, ihi = _feasible_nodes(Jk[0], n)
        for v in range(1, V):
            lo_v, hi_v = _feasible_nodes(Jk[v], n)
            if lo_v != ilo or hi_v != ihi:
                return total, 1, k
        if ilo < 0:
            samples = SUBCELL_SAMPLES
            found, blo, bhi = _subcell_interval(k, 0.0, g0k, d / samples, 1, (n - 1) * samples - 1,
                                                (n - 1) * samples, ctx, bisect_iters)
            if not found:
                return total, 0, k
            failed = 0
            for v in range(V):
                Jblo = _scan_family(k, blo, ctx, Jn[v], Q[v])
                Jbhi = _scan_family(k, bhi, ctx, Jn[v], Q[v])
                if not (Jblo < INF and Jbhi < INF):
                    failed += 1
                else:
                    _cell_line(g0k, d, n, blo, Jblo, bhi, Jbhi, Jext[k, v])
            if failed:
                return total, 0 if failed == V else 1, k
            BL[k] = blo
            BH[k] = bhi
            continue
        BL[k], BH[k], apart = _edges_family(k, g0k, d, n, ilo, ihi, Jk, Jext[k], ctx, Jn, Q, bisect_iters)
        if apart:
            return total, 1, k
    return total, 0, -1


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
