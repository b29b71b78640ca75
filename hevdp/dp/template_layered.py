# Kernel template of the layered engine: a continuous "shift" state x whose increment
# does not depend on the state (x_{k+1} = x_k + S[k, j]) times a secondary state y on a fixed
# uniform grid of "layers" (continuous and linearly interpolated, e.g. a temperature, or
# discrete, e.g. an engine on/off timer, when the model only returns layer values), and two
# controls: u on the grid U (the one that shifts x) and v on the grid V.
#
# This file is a TEMPLATE: ``hevdp.dp.codegen`` copies it into the kernel cache with the model
# imports bound to a model's numba functions (``hevdp.dp.model.ModelSpec``) and
# ``template_common.py`` pasted in. It is never imported as it stands.
#
# Model contract (the functions of a ``ModelSpec``, defaults in ``hevdp.dp.model``; p, t: the
# model's parameters and tables, float64 arrays or NamedTuples; the others plain numbers and
# float64 arrays):
#   MODEL_FEATURES(x, p, t, out)              -> None; per-state features of x into out[:]
#   MODEL_COST(k, F, i, y, u, v, w, p, t)     -> float; stage cost from the state whose
#                                                features are column i of F, secondary value y,
#                                                controls u, v; +inf when infeasible
#   MODEL_NEXT(k, F, i, y, u, v, w, p, t)     -> float; next secondary value y_{k+1}
#   MODEL_CLASS(k, F, i, u, v, w, p, t)       -> int; 0: infeasible from every layer, 1: a
#                                                "reset" (cost and next y are the same from
#                                                every layer, e.g. the engine is on), 2: depends
#                                                on the layer. Used only when the model has
#                                                one (``ModelSpec.reset_class``): the
#                                                kernel then evaluates resets once per state
#                                                instead of once per layer.
#   MODEL_NEXT_OF_CLASS(k, c, y, v, w, p, t)  -> float; the next y of every transition of class c
#                                                (1 or 2) from y with second control v: a model
#                                                with resets has one, and its MODEL_NEXT depends
#                                                on x and u only through the class, so the reset
#                                                kernels look the next layer up once per
#                                                (layer, v), not per transition.
#   MODEL_URANGE(k, F, i, y, v, w, p, t)      -> (u_lo, u_hi): an interval that contains every u
#                                                with a finite cost at that state and v (a
#                                                superset; (-inf, inf) says nothing). Used by
#                                                the kernel for models whose next y does not
#                                                depend on x, to skip inadmissible controls
#                                                per sub-block of SUB nodes.
#   MODEL_COST_LB(k, F, i, y, ua, ub, v, w, p, t) -> (c_a, c_b): a line in u below
#                                                MODEL_COST over every u in [ua, ub] at that
#                                                state, y and v, as its values at ua and ub
#                                                (feasibility may be ignored: below the finite
#                                                costs; c_a = c_b: a constant bound; -inf says
#                                                nothing). Used only when the model has one
#                                                (``prune``), by the branch-and-bound stage of
#                                                models whose next y does not depend on x
#                                                (``_block_flags``, ``_stage_yshared_bb``).
#   The functions are inlined into the parallel loops: keep them branch-free (selects, no early
#   returns); an early return in an inlined function stopped a node loop from vectorising.
#   w = exogenous inputs of stage k (row of W), p = scalar parameters, t = model tables.
#
# The cost-to-go of stage k is stored per layer m (y = Y0 + m dy) on the stage's x grid with the
# boundary-line virtual nodes of the one-state engine (template_common.py), one pair of boundary
# states per layer. A next state (x', y') is admitted when y' lies in [YL, YH] of the next stage
# and x' lies inside the boundary lines of every layer it is interpolated from; the value is the
# bilinear interpolation (linear in x inside each layer, then linear in y). A model whose next
# y is always a layer value (a discrete state) is never interpolated in y.
#
# Infeasibility marker: +inf; NaN never wins a comparison. No fastmath.
#
# Grouped arguments: model = (S, U, V, W, nf) (increments, the two control grids, exogenous
# inputs, number of features; the parameters P and tables T are arguments of their own, see
# template_common.py); stage = (g0k, d, n, ja, jb) (the x grid of stage k and its control
# range ja..jb of u); layers = (Y0, dy, ny); nxt = (Jn, g0n, BLn, BHn, yl, yh) (cost-to-go,
# first node, boundary lines per layer and admitted y range of stage k + 1); cur = (Jext_k,
# BLk, BHk) (the same of stage k); ctx = (model, P, T, d, n, layers, nxt, ja, jb) for the
# functions at one state (``_scan_layers``); grid and store as in template_common.py.

import numpy as np
from numba import njit, prange

#include model imports
#include template_common

SUB = 32               # nodes per sub-block of the admissible-control ranges (divides BLOCK)
CB = 32                # controls per block of the branch-and-bound pass (prune)
PROBE = 16             # prune: every PROBE-th control is evaluated first (the upper bound)
PRUNE_RTOL = 1e-12     # prune: a block is skipped only when its bound exceeds the best value
                       # by this fraction of the bound's terms (far above rounding)
EPS_Y = 1e-9           # tolerance (in y cells) of the secondary range test
SUBCELL_MAX_CELLS = 8  # widest candidate range (cells) scanned for such an interval


@njit(cache=True)
def _value_at(xn, yn, d, n, layers, nxt):
    """Interpolated cost-to-go of the next stage at (xn, yn); +inf outside its feasible set."""
    Y0, dy, ny = layers
    Jn, g0n, BLn, BHn, yl, yh = nxt
    if not (yn == yn):
        return INF
    if yn < yl - EPS_Y * dy or yn > yh + EPS_Y * dy:
        return INF
    r, fy = _split((yn - Y0) / dy)
    if r < 0:
        r, fy = 0, 0.0
    if r >= ny - 1:
        r, fy = ny - 1, 0.0
    m, frac = _split((xn - g0n) / d)
    if m < 0:
        m, frac = 0, 0.0
    if m > n - 1:
        m, frac = n - 1, 0.0
    tol = EPS_INDEX * d
    if xn < BLn[r] - tol or xn > BHn[r] + tol:
        return INF
    a = Jn[r, m]
    if frac > 0.0:
        a = a + frac * (Jn[r, m + 1] - a)
    if fy == 0.0:
        return a
    if xn < BLn[r + 1] - tol or xn > BHn[r + 1] + tol:
        return INF
    b = Jn[r + 1, m]
    if frac > 0.0:
        b = b + frac * (Jn[r + 1, m + 1] - b)
    return a + fy * (b - a)


@njit(cache=True, inline="always")
def _jrange(k, x, S, ja, jb, xlo, xhi):
    """Controls ja..jb whose next state x + S[k, j] can lie in [xlo, xhi]; S[k] is monotone in j
    (checked by the driver), so the range is found by bisection."""
    inc = S[k, jb] >= S[k, ja]
    # first j with x + S inside, then last
    a = ja
    b = jb + 1
    while a < b:
        mid = (a + b) // 2
        xn = x + S[k, mid]
        if (xn < xlo) if inc else (xn > xhi):
            a = mid + 1
        else:
            b = mid
    first = a
    a = first
    b = jb + 1
    while a < b:
        mid = (a + b) // 2
        xn = x + S[k, mid]
        if (xn <= xhi) if inc else (xn >= xlo):
            a = mid + 1
        else:
            b = mid
    return first, a - 1


@njit(cache=True, inline="always")
def _first_at_least(U, u, ja, jb):
    """First j in ja..jb with U[j] >= u (U ascending); jb + 1 when none."""
    return ja + np.searchsorted(U[ja:jb + 1], u, side="left")


@njit(cache=True, inline="always")
def _last_at_most(U, u, ja, jb):
    """Last j in ja..jb with U[j] <= u (U ascending); ja - 1 when none."""
    return ja + np.searchsorted(U[ja:jb + 1], u, side="right") - 1


@njit(cache=True, inline="always")
def _admissible_j(k, F, y, v, w, P, T, U, j0, j1):
    """The part of the control index range j0..j1 inside MODEL_URANGE at the state of column 0
    of F (U ascending)."""
    lo, hi = MODEL_URANGE(k, F, np.uint64(0), y, v, w, P, T)
    lo = lo if lo == lo else -INF
    hi = hi if hi == hi else INF
    if not (lo <= hi):
        return j0, j0 - 1
    return max(j0, _first_at_least(U, lo, j0, j1)), min(j1, _last_at_most(U, hi, j0, j1))


@njit(cache=True)
def _scan_layers(k, x, y, ctx, first):
    """The layered ENGINE_SCAN (template_common.py): every (u, v) pair with u inside the
    controls that can reach the next stage's boundary lines (``_jrange``) and the model's
    admissible range; the cheap test first (most controls near a boundary lead outside the next
    stage's set): the interpolated J_{k+1} at (x + S[k, j], MODEL_NEXT), then the stage cost.
    Returns (value, j, c)."""
    model, P, T, d, n, layers, nxt, ja, jb = ctx
    S, U, V, W, nf = model
    Jn, g0n, BLn, BHn, yl, yh = nxt
    F = _features_at(x, nf, P, T)
    best = INF
    argj = -1
    argc = -1
    w = W[k]
    j0, j1 = _jrange(k, x, S, ja, jb, BLn.min() - EPS_INDEX * d, BHn.max() + EPS_INDEX * d)
    for c in range(V.shape[0]):
        v = V[c]
        ja_, jb_ = _admissible_j(k, F, y, v, w, P, T, U, j0, j1)
        for j in range(ja_, jb_ + 1):
            yn = MODEL_NEXT(k, F, 0, y, U[j], v, w, P, T)
            jn = _value_at(x + S[k, j], yn, d, n, layers, nxt)
            if not (jn < INF):
                continue
            cost = MODEL_COST(k, F, 0, y, U[j], v, w, P, T)
            if first:
                if cost < INF:
                    return cost, j, c
                continue
            tot = cost + jn
            if tot < best:
                best = tot
                argj = j
                argc = c
    return best, argj, argc


ENGINE_SCAN = _scan_layers


@njit(cache=True, inline="always")
def _layer_pair(yn, Y0, dy, ny, ylo, yhi, BLn, BHn, tol):
    """The two layers r <= r2 around a next y (r2 = r on a layer), its fraction fy between them
    and the x band [xl, xh] admitted by both layers' boundary lines; xl > xh when yn lies
    outside [ylo, yhi] or the band is empty. Branch-free (inlined into the parallel loops)."""
    pos = (yn - Y0) / dy
    pos = pos if pos > 0.0 else 0.0          # NaN-safe clamp into the layers
    pos = pos if pos < ny - 1.0 else ny - 1.0
    r = np.uint64(pos)
    fy = pos - r
    fy = 0.0 if fy < SNAP else fy
    r2 = r + (np.uint64(0) if fy == 0.0 else np.uint64(1))
    inside = (yn >= ylo) & (yn <= yhi)
    xl = max(BLn[r], BLn[r2]) - tol
    xh = min(BHn[r], BHn[r2]) + tol
    return r, r2, fy, (xl if inside else INF), (xh if inside else -INF)


@njit(cache=True, inline="always")
def _next_value(yn, xn, frac, up, q, layers, ylo, yhi, tol, Jn, BLn, BHn):
    """Cost-to-go of the next stage at (xn, yn) for the inner loops (branch-free): node q and
    fraction frac in x, the two layers around yn (one when yn is on a layer); +inf when yn is
    outside [ylo, yhi] or xn outside the boundary lines of a layer it is read from."""
    Y0, dy, ny = layers
    r, r2, fy, xl, xh = _layer_pair(yn, Y0, dy, ny, ylo, yhi, BLn, BHn, tol)
    ok = (xn >= xl) & (xn <= xh)
    a = Jn[r, q]
    a = a + frac * (Jn[r, q + up] - a)
    b = Jn[r2, q]
    b = b + frac * (Jn[r2, q + up] - b)
    val = a + fy * (b - a)
    return val if ok else INF


@njit(cache=True, inline="always")
def _tolerances(yl, yh, dy, d):
    """The stage kernels' admitted y range [yl, yh] widened by EPS_Y cells and the x tolerance
    of the boundary-line tests (EPS_INDEX cells)."""
    return yl - EPS_Y * dy, yh + EPS_Y * dy, EPS_INDEX * d


@njit(cache=True, inline="always")
def _layer_block(task, nblocks, Y0, dy, n):
    """Task -> (layer m, block b, the layer's y, the block's nodes i0..i1-1) for the kernels that
    run in parallel over (layer, block of BLOCK nodes)."""
    mrow = task // nblocks
    b = task - mrow * nblocks
    i0 = b * BLOCK
    return mrow, b, Y0 + mrow * dy, i0, min(n, i0 + BLOCK)


@njit(cache=True, parallel=True)
def _stage_general(k, model, P, T, F, stage, layers, nxt, Jk):
    """One backward stage over all layers, nodes and controls (u index ja..jb, every v), the
    next y of every transition looked up on its own. Parallel over (layer, block of 256 nodes);
    each task owns its block of Jk. Returns the number of evaluated transitions."""
    S, U, V, W, nf = model
    g0k, d, n, ja, jb = stage
    Y0, dy, ny = layers
    Jn, g0n, BLn, BHn, yl, yh = nxt
    nblocks = (n + BLOCK - 1) // BLOCK
    ntasks = ny * nblocks
    counts = np.zeros(ntasks, dtype=np.int64)
    w = W[k]
    bl_min = BLn.min()
    bh_max = BHn.max()
    nv = V.shape[0]
    ylo, yhi, tol = _tolerances(yl, yh, dy, d)
    for task in prange(ntasks):
        mrow, b, y, i0, i1 = _layer_block(task, nblocks, Y0, dy, n)
        best = np.full(i1 - i0, INF)
        cnt = 0
        for c in range(nv):
            v = V[c]
            for j in range(ja, jb + 1):
                s = S[k, j]
                mf, frac, ia, ib = _band_nodes(bl_min, bh_max, s, g0k, g0n, d, n, i0, i1, EPS_INDEX)
                if ib < ia:
                    continue
                cnt += ib - ia + 1
                u = U[j]
                up = np.uint64(0) if frac == 0.0 else np.uint64(1)
                for i in range(ia, ib + 1):
                    ii = np.uint64(i)
                    cost = MODEL_COST(k, F, ii, y, u, v, w, P, T)
                    yn = MODEL_NEXT(k, F, ii, y, u, v, w, P, T)
                    val = cost + _next_value(yn, g0k + i * d + s, frac, up, np.uint64(mf + i), layers,
                                             ylo, yhi, tol, Jn, BLn, BHn)
                    rr = np.uint64(i - i0)
                    b0 = best[rr]
                    best[rr] = val if val < b0 else b0
        for rr in range(i1 - i0):
            Jk[mrow, i0 + rr] = best[rr]
        counts[task] = cnt
    return counts.sum()


@njit(cache=True)
def _subblock_controls(k, F, U, P, T, y, v, w, jr, blk, JL, JH):
    """Per sub-block of SUB nodes of i0..i1-1: JL/JH = the control indices (within ja..jb)
    inside the union of MODEL_URANGE over its nodes (empty: JL > JH). Returns the overall
    (first, last) control index (empty: first > last). jr = (ja, jb), blk = (i0, i1)."""
    ja, jb = jr
    i0, i1 = blk
    jmin = jb + 1
    jmax = ja - 1
    for sb in range(JL.shape[0]):
        ulo = INF
        uhi = -INF
        for i in range(i0 + sb * SUB, min(i1, i0 + (sb + 1) * SUB)):
            lo_, hi_ = MODEL_URANGE(k, F, np.uint64(i), y, v, w, P, T)
            lo_ = lo_ if lo_ == lo_ else -INF      # NaN says nothing
            hi_ = hi_ if hi_ == hi_ else INF
            if lo_ <= hi_:
                ulo = min(ulo, lo_)
                uhi = max(uhi, hi_)
        jl = ja
        jh = ja - 1
        if ulo <= uhi:
            jl = _first_at_least(U, ulo, ja, jb)
            jh = _last_at_most(U, uhi, ja, jb)
        JL[sb] = jl
        JH[sb] = jh
        if jl <= jh:
            jmin = min(jmin, jl)
            jmax = max(jmax, jh)
    return jmin, jmax


@njit(cache=True, inline="always")
def _active_nodes(JL, JH, FLc, e, j, i0, ia, ib):
    """The nodes lo..hi of ia..ib (block starting at node i0) that the sub-blocks admitting
    control j and flagged in row e of FLc (FLc[e, q] != 0) cover, as one range (their hull: one node loop);
    lo > hi when none admits it."""
    first = -1
    last = -1
    for q in range((ia - i0) // SUB, (ib - i0) // SUB + 1):
        act = (JL[q] <= j) & (j <= JH[q]) & (FLc[e, q] != 0)
        first = q if (act and first < 0) else first
        last = q if act else last
    lo = max(ia, i0 + first * SUB)
    hi = min(ib, i0 + (last + 1) * SUB - 1)
    hi = hi if first >= 0 else lo - 1
    return lo, hi


@njit(cache=True, parallel=True)
def _stage_yfix(k, model, P, T, F, stage, layers, nxt, Jk, step, FL, flags):
    """``_stage_general`` for a model whose next y does not depend on x (U ascending):
    * the next y is computed once per layer and control pair; pairs leaving [yl, yh] are skipped;
    * the node range is clipped to the boundary lines of the two layers read, so the node loop
      has no range tests;
    * per sub-block of SUB nodes, only the controls inside the union of the model's admissible
      ranges (MODEL_URANGE) are evaluated.
    Same values as ``_stage_general`` (test): only transitions with an infinite value are left out. A
    kernel of its own: with both loops in one parallel body the node loop of this one did not
    vectorise (4x slower per transition, docs/dev/notes.md).
    Branch and bound (``prune``): step = PROBE evaluates every PROBE-th control only (the probe:
    an upper bound of each node's value in Jk); flags: only the sub-blocks flagged by
    ``_block_flags`` for the control's block (FL[task, c, (j - ja) // CB]), merged with Jk."""
    S, U, V, W, nf = model
    g0k, d, n, ja, jb = stage
    Y0, dy, ny = layers
    Jn, g0n, BLn, BHn, yl, yh = nxt
    nblocks = (n + BLOCK - 1) // BLOCK
    ntasks = ny * nblocks
    counts = np.zeros(ntasks, dtype=np.int64)
    w = W[k]
    nv = V.shape[0]
    ylo, yhi, tol = _tolerances(yl, yh, dy, d)
    for task in prange(ntasks):
        mrow, b, y, i0, i1 = _layer_block(task, nblocks, Y0, dy, n)
        nsub = (i1 - i0 + SUB - 1) // SUB
        best = np.full(i1 - i0, INF)
        JL = np.empty(nsub, dtype=np.int64)
        JH = np.empty(nsub, dtype=np.int64)
        # the flags of this task (1 everywhere without flags) as a local 2-D array indexed in
        # place: a row view taken in the control loop kept the node loop from vectorising
        FLc = np.empty((FL.shape[2], nsub), dtype=np.int64)
        FLany = np.empty(FL.shape[2], dtype=np.int64)
        cnt = 0
        for c in range(nv):
            v = V[c]
            for e in range(FL.shape[2] if (flags or c == 0) else 0):   # (without flags: ones, once)
                anyf = 0
                for q in range(nsub):
                    f = FL[task, c, e, q] if flags else 1
                    FLc[e, q] = f
                    anyf |= f
                FLany[e] = anyf
            jmin, jmax = _subblock_controls(k, F, U, P, T, y, v, w, (ja, jb), (i0, i1), JL, JH)
            for j in range(jmin, jmax + 1, step):
                e = (j - ja) // CB
                if FLany[e] == 0:
                    continue      # no sub-block flagged for this control's block
                s = S[k, j]
                u = U[j]
                yn = MODEL_NEXT(k, F, np.uint64(i0), y, u, v, w, P, T)
                r, r2, fy, xl, xh = _layer_pair(yn, Y0, dy, ny, ylo, yhi, BLn, BHn, tol)
                if not (xl <= xh):
                    continue
                mf, frac, ia, ib = _band_nodes(xl, xh, s, g0k, g0n, d, n, i0, i1, 0.0)
                if ib < ia:
                    continue
                up = np.uint64(0) if frac == 0.0 else np.uint64(1)
                lo, hi = _active_nodes(JL, JH, FLc, e, j, i0, ia, ib)
                if hi < lo:
                    continue
                cnt += hi - lo + 1
                for i in range(lo, hi + 1):
                    cost = MODEL_COST(k, F, np.uint64(i), y, u, v, w, P, T)
                    q = np.uint64(mf + i)
                    a = Jn[r, q]
                    a = a + frac * (Jn[r, q + up] - a)
                    bb = Jn[r2, q]
                    bb = bb + frac * (Jn[r2, q + up] - bb)
                    val = cost + (a + fy * (bb - a))
                    rr = np.uint64(i - i0)
                    b0 = best[rr]
                    best[rr] = val if val < b0 else b0
        for rr in range(i1 - i0):   # (flags: the probe's values are in Jk)
            b0 = Jk[mrow, i0 + rr] if flags else INF
            Jk[mrow, i0 + rr] = best[rr] if best[rr] < b0 else b0
        counts[task] = cnt
    return counts.sum()


@njit(cache=True, inline="always")
def _row_points(Jn, r, qa, fa, ua, qb, fb, ub, qn, cross):
    """Row r's linear interpolant at (qa, fa) and (qb, fb) (node, fraction; up = 0 on a node)
    and at node qn when the range between them crosses it (+inf otherwise): the candidates
    for its smallest value over the x positions between them."""
    a = Jn[r, qa]
    a = a + fa * (Jn[r, qa + ua] - a)
    b = Jn[r, qb]
    b = b + fb * (Jn[r, qb + ub] - b)
    e = Jn[r, qn]
    e = e if cross else INF
    return a, b, e


@njit(cache=True, inline="always")
def _pair_floor(m, c, j1, j2, fy_lo, fy_hi):
    """min(m, c + the smallest of (1 - fy) j1 + fy j2 over fy in [fy_lo, fy_hi]) (linear in fy:
    at an end; fy = 0 is j1 itself); NaN never wins."""
    g1 = j1 + fy_lo * (j2 - j1)
    g1 = j1 if fy_lo == 0.0 else g1
    g2 = j1 + fy_hi * (j2 - j1)
    g2 = j1 if fy_hi == 0.0 else g2
    g1 = c + g1
    g2 = c + g2
    m = g1 if g1 < m else m
    return g2 if g2 < m else m


@njit(cache=True, parallel=True)
def _block_table(k, model, P, T, F, stage, layers, nxt, BTI, BTR, BTF):
    """For ``_block_flags``, per layer m, v index c and block e of CB controls (from ja, within
    ja..jb): what the block's admitted control pairs (next y inside the next stage's range,
    some node inside the boundary lines of the layers read, as in ``_stage_yfix``) have in
    common, found once per stage for all nodes. BTI[m, c, e] = (first, last admitted control,
    the union of their node ranges lo, hi); BTR[m, c, e] = (lower layer r of their next y, 0:
    all on layer r, 1: in the cell (r, r + 1), 2: in more than one cell, -1: none admitted);
    BTF[m, c, e] = their smallest and largest fraction fy in y. (Outputs of a parallel kernel
    are arguments of their own: numba 0.68 loses the writes of a prange loop to an array
    unpacked from a tuple argument, docs/engine.md.)"""
    S, U, V, W, nf = model
    g0k, d, n, ja, jb = stage
    Y0, dy, ny = layers
    Jn, g0n, BLn, BHn, yl, yh = nxt
    nv = V.shape[0]
    ne = BTI.shape[2]
    w = W[k]
    ylo, yhi, tol = _tolerances(yl, yh, dy, d)
    for task in prange(ny * nv):
        mrow = task // nv
        c = task - mrow * nv
        y = Y0 + mrow * dy
        v = V[c]
        for e in range(ne):
            j0 = ja + e * CB
            j1 = min(jb, j0 + CB - 1)
            jlo = j1 + 1
            jhi = j0 - 1
            r0 = -1
            mixed = False
            pair = False
            fy_lo = 1.0
            fy_hi = 0.0
            ulo = n
            uhi = -1
            for j in range(j0, j1 + 1):
                s = S[k, j]
                yn = MODEL_NEXT(k, F, np.uint64(0), y, U[j], v, w, P, T)
                r, r2, fy, xl, xh = _layer_pair(yn, Y0, dy, ny, ylo, yhi, BLn, BHn, tol)
                if not (xl <= xh):
                    continue
                mf, frac, ia, ib = _band_nodes(xl, xh, s, g0k, g0n, d, n, 0, n, 0.0)
                if ib < ia:
                    continue
                jlo = min(jlo, j)
                jhi = max(jhi, j)
                ulo = min(ulo, ia)
                uhi = max(uhi, ib)
                mixed = mixed or (r0 >= 0 and np.int64(r) != r0)
                r0 = np.int64(r)
                pair = pair or r2 != r
                fy_lo = min(fy_lo, fy)
                fy_hi = max(fy_hi, fy)
            BTI[mrow, c, e, 0] = jlo
            BTI[mrow, c, e, 1] = jhi
            BTI[mrow, c, e, 2] = ulo
            BTI[mrow, c, e, 3] = uhi
            BTR[mrow, c, e, 0] = r0
            BTR[mrow, c, e, 1] = -1 if jhi < jlo else (2 if mixed else (1 if pair else 0))
            BTF[mrow, c, e, 0] = fy_lo
            BTF[mrow, c, e, 1] = fy_hi


@njit(cache=True, parallel=True)
def _block_flags(k, model, P, T, F, stage, layers, nxt, Jk, FL, BT, line):
    """The bound pass of the branch and bound of ``_stage_yfix`` (models with MODEL_COST_LB):
    FL[task, c, e, q] = 1 when some node of sub-block q may improve on the probe's value in Jk
    with a control pair of block e (controls ja + e CB .. + CB - 1) and v index c, else 0.

    Per node, the lower bound of a block (its currents clipped to the sub-block's admissible
    range j0q..j1q) takes the stage cost's line (MODEL_COST_LB) and the cost-to-go it reads
    together: the block's next y share one cell of layers (r, r + 1) with fractions in
    [fy_lo, fy_hi], and the bilinear value (1 - fy) f_r(x) + fy f_r+1(x) is linear in fy, so at
    each x at least its value at fy_lo or fy_hi. With ``line`` (every row of S affine in U,
    ``layered.affine_rows``) the transitions lie on one segment in (u, next x), where the line
    plus a row's interpolant is piecewise linear with one kink at most (the node crossed), so
    smallest at an end or that node: six candidates (``_pair_floor``). Without ``line`` the
    line's value at ub alone (a constant). A block whose next y spread over two cells of
    layers, or whose x range spans more than one cell, or a node at the edge of the grid, is
    flagged without a bound. A flagged block is evaluated
    in full; the minimum over the rest cannot be below the probe's value, so the cost-to-go is
    the same bit for bit (test). Returns the number of (node, block) bounds evaluated.
    BT = (BTI, BTR, BTF) of ``_block_table``."""
    S, U, V, W, nf = model
    g0k, d, n, ja, jb = stage
    Y0, dy, ny = layers
    Jn, g0n, BLn, BHn, yl, yh = nxt
    BTI, BTR, BTF = BT
    nblocks = (n + BLOCK - 1) // BLOCK
    ntasks = ny * nblocks
    counts = np.zeros(ntasks, dtype=np.int64)
    w = W[k]
    nv = V.shape[0]
    ylo, yhi, tol = _tolerances(yl, yh, dy, d)
    for task in prange(ntasks):
        mrow, b, y, i0, i1 = _layer_block(task, nblocks, Y0, dy, n)
        nsub = (i1 - i0 + SUB - 1) // SUB
        JL = np.empty(nsub, dtype=np.int64)
        JH = np.empty(nsub, dtype=np.int64)
        cnt = 0
        for c in range(nv):
            v = V[c]
            for e in range(FL.shape[2]):
                for q in range(FL.shape[3]):
                    FL[task, c, e, q] = 0
            jmin, jmax = _subblock_controls(k, F, U, P, T, y, v, w, (ja, jb), (i0, i1), JL, JH)
            for e in range((jmin - ja) // CB, (jmax - ja) // CB + 1):
                # the block's admitted pairs (_block_table; a superset for this node block)
                code = BTR[mrow, c, e, 1]
                jlo = max(BTI[mrow, c, e, 0], jmin)
                jhi = min(BTI[mrow, c, e, 1], jmax)
                ulo = max(BTI[mrow, c, e, 2], i0)
                uhi = min(BTI[mrow, c, e, 3], i1 - 1)
                if code < 0 or jhi < jlo or uhi < ulo:
                    continue      # no admitted pair: _stage_yfix skips them all
                r0 = BTR[mrow, c, e, 0]
                mixed = code == 2
                pair = code == 1
                fy_lo = BTF[mrow, c, e, 0]
                fy_hi = BTF[mrow, c, e, 1]
                ma, fa = _split((g0k + S[k, jlo] - g0n) / d)
                mb, fb = _split((g0k + S[k, jhi] - g0n) / d)
                mlo = min(ma, mb)
                mhi = max(ma, mb)
                # nodes whose reads all lie on the grid, bounded; the others flagged
                rlo = max(ulo, -mlo)
                rhi = min(uhi, n - 1 - mhi)
                if mixed or mhi - mlo > 1:
                    rlo = uhi + 1
                    rhi = uhi
                ra = np.uint64(r0)
                rb = ra + (np.uint64(1) if pair else np.uint64(0))
                for q in range(nsub):
                    q0 = i0 + q * SUB
                    q1 = min(i1, q0 + SUB) - 1
                    j0q = max(jlo, JL[q])
                    j1q = min(jhi, JH[q])
                    if j1q < j0q or q1 < ulo or q0 > uhi:
                        continue
                    lo = max(q0, rlo)
                    hi = min(q1, rhi)
                    # nodes of the union outside the bounded range: flagged
                    edge = (max(q0, ulo) < lo) | (min(q1, uhi) > hi)
                    if edge:
                        FL[task, c, e, q] = 1
                        continue
                    ul = U[j0q]
                    uh = U[j1q]
                    # the sub-block's controls j0q..j1q: next x from (pa, fa) to (pb, fb), a node
                    # crossed at parameter tn (within the block's cell: mhi - mlo <= 1)
                    pa, fa = _split((g0k + S[k, j0q] - g0n) / d)
                    pb, fb = _split((g0k + S[k, j1q] - g0n) / d)
                    pn = max(pa, pb)
                    crs = pn > min(pa, pb)
                    tn = (pn - (pa + fa)) / ((pb + fb) - (pa + fa)) if crs else 0.0
                    tn = tn if line else 0.0
                    ua_ = np.uint64(0) if fa == 0.0 else np.uint64(1)
                    ub_ = np.uint64(0) if fb == 0.0 else np.uint64(1)
                    hit = 0
                    for i in range(lo, hi + 1):
                        ca, cb = MODEL_COST_LB(k, F, np.uint64(i), y, ul, uh, v, w, P, T)
                        ca = ca if line else cb
                        cn = ca + tn * (cb - ca)
                        qa = np.uint64(pa + i)
                        qb = np.uint64(pb + i)
                        qn = np.uint64(pn + i)
                        a1, b1, e1 = _row_points(Jn, ra, qa, fa, ua_, qb, fb, ub_, qn, crs)
                        a2, b2, e2 = _row_points(Jn, rb, qa, fa, ua_, qb, fb, ub_, qn, crs)
                        lb = INF
                        lb = _pair_floor(lb, ca, a1, a2, fy_lo, fy_hi)
                        lb = _pair_floor(lb, cb, b1, b2, fy_lo, fy_hi)
                        lb = _pair_floor(lb, cn, e1, e2, fy_lo, fy_hi)
                        thr = Jk[mrow, np.uint64(i)] + PRUNE_RTOL * (abs(cb) + abs(lb - cb))
                        hit += np.int64(1) if lb <= thr else np.int64(0)
                    cnt += hi - lo + 1
                    FL[task, c, e, q] = 1 if hit > 0 else 0
        counts[task] = cnt
    return counts.sum()


@njit(cache=True, parallel=True)
def _stage_yshared(k, model, P, T, F, stage, layers, nxt, Jk, Jv, step):
    """``_stage_yfix`` for a model whose stage cost does not depend on y either (the thermal
    model with a constant resistance): the cost of each (node, u, v) is evaluated once and
    reused for every layer, so a transition costs little more than its cost-to-go read.
    Parallel over (block of nodes, v); Jv[c] holds the minimum over u for v index c, and the
    minimum over v is taken at the end. Same values as ``_stage_general`` (test). step: every
    step-th control only (PROBE: the probe of ``_stage_yshared_bb``, else 1)."""
    S, U, V, W, nf = model
    g0k, d, n, ja, jb = stage
    Y0, dy, ny = layers
    Jn, g0n, BLn, BHn, yl, yh = nxt
    nblocks = (n + BLOCK - 1) // BLOCK
    nv = V.shape[0]
    ntasks = nblocks * nv
    counts = np.zeros(ntasks, dtype=np.int64)
    w = W[k]
    ylo, yhi, tol = _tolerances(yl, yh, dy, d)
    for task in prange(ntasks):
        b = task // nv
        c = task - b * nv
        v = V[c]
        i0 = b * BLOCK
        i1 = min(n, i0 + BLOCK)
        nsub = (i1 - i0 + SUB - 1) // SUB
        best = np.full((ny, i1 - i0), INF)
        cost = np.empty(i1 - i0)
        JL = np.empty(nsub, dtype=np.int64)
        JH = np.empty(nsub, dtype=np.int64)
        ones = np.ones((1, nsub), dtype=np.int64)
        cnt = 0
        jmin, jmax = _subblock_controls(k, F, U, P, T, Y0, v, w, (ja, jb), (i0, i1), JL, JH)
        for j in range(jmin, jmax + 1, step):
            s = S[k, j]
            u = U[j]
            mf, frac = _split((g0k + s - g0n) / d)
            ia = max(i0, -mf)
            ib = min(i1 - 1, n - 1 - mf)
            if ib < ia:
                continue
            ca, cb = _active_nodes(JL, JH, ones, 0, j, i0, ia, ib)
            if cb < ca:
                continue
            for i in range(ca, cb + 1):
                cost[np.uint64(i - i0)] = MODEL_COST(k, F, np.uint64(i), Y0, u, v, w, P, T)
            up = np.uint64(0) if frac == 0.0 else np.uint64(1)
            for mrow in range(ny):
                y = Y0 + mrow * dy
                yn = MODEL_NEXT(k, F, np.uint64(i0), y, u, v, w, P, T)
                r, r2, fy, xl, xh = _layer_pair(yn, Y0, dy, ny, ylo, yhi, BLn, BHn, tol)
                if not (xl <= xh):
                    continue
                lo = max(ca, int(np.ceil((xl - g0k - s) / d)))
                hi = min(cb, int(np.floor((xh - g0k - s) / d)))
                if hi < lo:
                    continue
                cnt += hi - lo + 1
                for i in range(lo, hi + 1):
                    q = np.uint64(mf + i)
                    a = Jn[r, q]
                    a = a + frac * (Jn[r, q + up] - a)
                    bb = Jn[r2, q]
                    bb = bb + frac * (Jn[r2, q + up] - bb)
                    rr = np.uint64(i - i0)
                    val = cost[rr] + (a + fy * (bb - a))
                    b0 = best[mrow, rr]
                    best[mrow, rr] = val if val < b0 else b0
        for mrow in range(ny):
            for rr in range(i1 - i0):
                Jv[c, mrow, i0 + rr] = best[mrow, rr]
        counts[task] = cnt
    for mrow in range(ny):
        for i in range(n):
            m = INF
            for c in range(nv):
                x = Jv[c, mrow, i]
                m = x if x < m else m
            Jk[mrow, i] = m
    return counts.sum()


@njit(cache=True, parallel=True)
def _stage_yshared_bb(k, model, P, T, F, stage, layers, nxt, Jk, Jv, BT, line):
    """The branch and bound of ``_stage_yshared`` (a shared-cost model with MODEL_COST_LB), after
    its probe (``_stage_yshared`` with step PROBE: Jk and Jv[c] hold the probe's values) and
    ``_block_table``. Per task (block of nodes, v index c) and block e of CB controls: each
    node's lower bound through the block, as in ``_block_flags`` but with the stage cost's line
    evaluated once for every layer (it does not depend on y: MODEL_COST_LB at Y0 over the
    union UQ[q] of the layers' admitted controls, a line below each layer's own, read at the
    layer's first and last current and at the node crossed); a sub-block of a layer
    where some node's bound does not exceed the probe's value in Jk is flagged, and the flagged
    ones are evaluated with the stage cost computed once per node and control for all the
    layers flagged. Jv[c] = that minimum merged with the probe's; Jk = the minimum over c. The
    same cost-to-go as ``_stage_yshared`` bit for bit (test). BT = (BTI, BTR, BTF) of
    ``_block_table``. Returns (transitions, bounds). The bound code repeats ``_block_flags``'s:
    with it moved into inlined helpers shared by both, this kernel's node loops lost their
    vectorisation (no gathers left in the assembly) and its pass-1 time went 6.8 -> 9.9 s
    (``_block_flags`` was unchanged; docs/dev/notes.md)."""
    S, U, V, W, nf = model
    g0k, d, n, ja, jb = stage
    Y0, dy, ny = layers
    Jn, g0n, BLn, BHn, yl, yh = nxt
    BTI, BTR, BTF = BT
    nblocks = (n + BLOCK - 1) // BLOCK
    nv = V.shape[0]
    ntasks = nblocks * nv
    counts = np.zeros(ntasks, dtype=np.int64)
    bcounts = np.zeros(ntasks, dtype=np.int64)
    w = W[k]
    ylo, yhi, tol = _tolerances(yl, yh, dy, d)
    for task in prange(ntasks):
        b = task // nv
        c = task - b * nv
        v = V[c]
        i0 = b * BLOCK
        i1 = min(n, i0 + BLOCK)
        nsub = (i1 - i0 + SUB - 1) // SUB
        best = np.full((ny, i1 - i0), INF)
        cost = np.empty(i1 - i0)
        cla = np.empty(i1 - i0)
        clb = np.empty(i1 - i0)
        UQ = np.empty((nsub, 2))
        JL = np.empty(nsub, dtype=np.int64)
        JH = np.empty(nsub, dtype=np.int64)
        FLc = np.zeros((ny, nsub), dtype=np.int64)   # block e's flags per layer and sub-block
        cnt = 0
        bcnt = 0
        jmin, jmax = _subblock_controls(k, F, U, P, T, Y0, v, w, (ja, jb), (i0, i1), JL, JH)
        for e in range((jmin - ja) // CB, (jmax - ja) // CB + 1):
            # the union over the layers of the block's admitted controls (_block_table)
            jlo_u = jmax + 1
            jhi_u = jmin - 1
            for mrow in range(ny):
                jl_ = max(BTI[mrow, c, e, 0], jmin)
                jh_ = min(BTI[mrow, c, e, 1], jmax)
                if BTR[mrow, c, e, 1] >= 0 and jl_ <= jh_:
                    jlo_u = min(jlo_u, jl_)
                    jhi_u = max(jhi_u, jh_)
            if jhi_u < jlo_u:
                continue      # no admitted pair in any layer: _stage_yshared skips them all
            # the stage cost's lower bound per node, over the union clipped to its sub-block
            for q in range(nsub):
                q0 = i0 + q * SUB
                q1 = min(i1, q0 + SUB) - 1
                j0q = max(jlo_u, JL[q])
                j1q = min(jhi_u, JH[q])
                if j1q < j0q:
                    continue
                ul = U[j0q]
                uh = U[j1q]
                UQ[q, 0] = ul
                UQ[q, 1] = uh
                for i in range(q0, q1 + 1):
                    ca, cb = MODEL_COST_LB(k, F, np.uint64(i), Y0, ul, uh, v, w, P, T)
                    cla[np.uint64(i - i0)] = ca if line else cb
                    clb[np.uint64(i - i0)] = cb
            anyf = 0
            for mrow in range(ny):
                for q in range(nsub):
                    FLc[mrow, q] = 0
                code = BTR[mrow, c, e, 1]
                jlo = max(BTI[mrow, c, e, 0], jmin)
                jhi = min(BTI[mrow, c, e, 1], jmax)
                ulo = max(BTI[mrow, c, e, 2], i0)
                uhi = min(BTI[mrow, c, e, 3], i1 - 1)
                if code < 0 or jhi < jlo or uhi < ulo:
                    continue
                r0 = BTR[mrow, c, e, 0]
                mixed = code == 2
                pair = code == 1
                fy_lo = BTF[mrow, c, e, 0]
                fy_hi = BTF[mrow, c, e, 1]
                ma, fa = _split((g0k + S[k, jlo] - g0n) / d)
                mb, fb = _split((g0k + S[k, jhi] - g0n) / d)
                mlo = min(ma, mb)
                mhi = max(ma, mb)
                rlo = max(ulo, -mlo)
                rhi = min(uhi, n - 1 - mhi)
                if mixed or mhi - mlo > 1:
                    rlo = uhi + 1
                    rhi = uhi
                ra = np.uint64(r0)
                rb = ra + (np.uint64(1) if pair else np.uint64(0))
                for q in range(nsub):
                    q0 = i0 + q * SUB
                    q1 = min(i1, q0 + SUB) - 1
                    j0q = max(jlo, JL[q])
                    j1q = min(jhi, JH[q])
                    if j1q < j0q or q1 < ulo or q0 > uhi:
                        continue
                    lo = max(q0, rlo)
                    hi = min(q1, rhi)
                    edge = (max(q0, ulo) < lo) | (min(q1, uhi) > hi)
                    if edge:
                        FLc[mrow, q] = 1
                        anyf = 1
                        continue
                    # this layer's controls j0q..j1q: next x from (pa, fa) to (pb, fb), a node
                    # crossed at parameter tn; the stage cost's line (over the union's
                    # UQ[q]) at their currents and at the crossing: ca + ka/kb/kn (cb - ca)
                    pa, fa = _split((g0k + S[k, j0q] - g0n) / d)
                    pb, fb = _split((g0k + S[k, j1q] - g0n) / d)
                    pn = max(pa, pb)
                    crs = pn > min(pa, pb)
                    tn = (pn - (pa + fa)) / ((pb + fb) - (pa + fa)) if crs else 0.0
                    du = UQ[q, 1] - UQ[q, 0]
                    ka = (U[j0q] - UQ[q, 0]) / du if du > 0.0 else 1.0
                    kb = (U[j1q] - UQ[q, 0]) / du if du > 0.0 else 1.0
                    kn = ka + tn * (kb - ka)
                    ua_ = np.uint64(0) if fa == 0.0 else np.uint64(1)
                    ub_ = np.uint64(0) if fb == 0.0 else np.uint64(1)
                    hit = 0
                    for i in range(lo, hi + 1):
                        ca = cla[np.uint64(i - i0)]
                        cb = clb[np.uint64(i - i0)]
                        dc = cb - ca
                        qa = np.uint64(pa + i)
                        qb = np.uint64(pb + i)
                        qn = np.uint64(pn + i)
                        a1, b1, e1 = _row_points(Jn, ra, qa, fa, ua_, qb, fb, ub_, qn, crs)
                        a2, b2, e2 = _row_points(Jn, rb, qa, fa, ua_, qb, fb, ub_, qn, crs)
                        lb = INF
                        lb = _pair_floor(lb, ca + ka * dc, a1, a2, fy_lo, fy_hi)
                        lb = _pair_floor(lb, ca + kb * dc, b1, b2, fy_lo, fy_hi)
                        lb = _pair_floor(lb, ca + kn * dc, e1, e2, fy_lo, fy_hi)
                        thr = Jk[mrow, np.uint64(i)] + PRUNE_RTOL * (abs(cb) + abs(lb - cb))
                        hit += np.int64(1) if lb <= thr else np.int64(0)
                    bcnt += hi - lo + 1
                    f = 1 if hit > 0 else 0
                    FLc[mrow, q] = f
                    anyf |= f
            if anyf == 0:
                continue
            # the flagged sub-blocks, the stage cost once per node and control
            for j in range(max(jlo_u, ja + e * CB), min(jhi_u, ja + e * CB + CB - 1) + 1):
                s = S[k, j]
                u = U[j]
                mf, frac = _split((g0k + s - g0n) / d)
                ia = max(i0, -mf)
                ib = min(i1 - 1, n - 1 - mf)
                if ib < ia:
                    continue
                ca = ib + 1
                cb = ia - 1
                for mrow in range(ny):
                    lo_m, hi_m = _active_nodes(JL, JH, FLc, mrow, j, i0, ia, ib)
                    if lo_m <= hi_m:
                        ca = min(ca, lo_m)
                        cb = max(cb, hi_m)
                if cb < ca:
                    continue
                for i in range(ca, cb + 1):
                    cost[np.uint64(i - i0)] = MODEL_COST(k, F, np.uint64(i), Y0, u, v, w, P, T)
                up = np.uint64(0) if frac == 0.0 else np.uint64(1)
                for mrow in range(ny):
                    lo_m, hi_m = _active_nodes(JL, JH, FLc, mrow, j, i0, ia, ib)
                    if hi_m < lo_m:
                        continue
                    y = Y0 + mrow * dy
                    yn = MODEL_NEXT(k, F, np.uint64(i0), y, u, v, w, P, T)
                    r, r2, fy, xl, xh = _layer_pair(yn, Y0, dy, ny, ylo, yhi, BLn, BHn, tol)
                    if not (xl <= xh):
                        continue
                    lo = max(lo_m, int(np.ceil((xl - g0k - s) / d)))
                    hi = min(hi_m, int(np.floor((xh - g0k - s) / d)))
                    if hi < lo:
                        continue
                    cnt += hi - lo + 1
                    for i in range(lo, hi + 1):
                        q = np.uint64(mf + i)
                        a = Jn[r, q]
                        a = a + frac * (Jn[r, q + up] - a)
                        bb = Jn[r2, q]
                        bb = bb + frac * (Jn[r2, q + up] - bb)
                        rr = np.uint64(i - i0)
                        val = cost[rr] + (a + fy * (bb - a))
                        b0 = best[mrow, rr]
                        best[mrow, rr] = val if val < b0 else b0
        for mrow in range(ny):
            for rr in range(i1 - i0):
                b0 = Jv[c, mrow, i0 + rr]
                Jv[c, mrow, i0 + rr] = best[mrow, rr] if best[mrow, rr] < b0 else b0
        counts[task] = cnt
        bcounts[task] = bcnt
    for mrow in range(ny):
        for i in range(n):
            m = INF
            for c in range(nv):
                x = Jv[c, mrow, i]
                m = x if x < m else m
            Jk[mrow, i] = m
    return counts.sum(), bcounts.sum()


@njit(cache=True, parallel=True)
def _reset_phase(k, model, P, T, F, stage, layers, nxt, A, JB):
    """Reset transitions (MODEL_CLASS == 1) once per state: A[i] = their best cost + J_{k+1};
    JB[b, c] = first/last u index of a layer-dependent transition (class 2) in block b for v
    index c (empty: first > last). Their next layer (MODEL_NEXT_OF_CLASS) is looked up once per
    v, so that the node loop reads its row of J_{k+1} in place. Returns the number of evaluated
    transitions."""
    S, U, V, W, nf = model
    g0k, d, n, ja, jb = stage
    Y0, dy, ny = layers
    Jn, g0n, BLn, BHn, yl, yh = nxt
    nblocks = (n + BLOCK - 1) // BLOCK
    counts = np.zeros(nblocks, dtype=np.int64)
    w = W[k]
    bl_min = BLn.min()
    bh_max = BHn.max()
    nv = V.shape[0]
    ylo, yhi, tol = _tolerances(yl, yh, dy, d)
    for b in prange(nblocks):
        i0 = b * BLOCK
        i1 = min(n, i0 + BLOCK)
        best = np.full(i1 - i0, INF)
        cnt = 0
        for c in range(nv):
            v = V[c]
            yn = MODEL_NEXT_OF_CLASS(k, 1, Y0, v, w, P, T)   # every reset's next y
            r, r2, fy, xl, xh = _layer_pair(yn, Y0, dy, ny, ylo, yhi, BLn, BHn, tol)
            jmin = jb + 1
            jmax = ja - 1
            for j in range(ja, jb + 1):
                s = S[k, j]
                mf, frac, ia, ib = _band_nodes(bl_min, bh_max, s, g0k, g0n, d, n, i0, i1, EPS_INDEX)
                if ib < ia:
                    continue
                cnt += ib - ia + 1
                u = U[j]
                up = np.uint64(0) if frac == 0.0 else np.uint64(1)
                dep = np.int64(0)
                for i in range(ia, ib + 1):
                    ii = np.uint64(i)
                    cls = MODEL_CLASS(k, F, ii, u, v, w, P, T)
                    cost = MODEL_COST(k, F, ii, Y0, u, v, w, P, T)
                    xn = g0k + i * d + s
                    q = np.uint64(mf + i)
                    a = Jn[r, q]
                    a = a + frac * (Jn[r, q + up] - a)
                    bb = Jn[r2, q]
                    bb = bb + frac * (Jn[r2, q + up] - bb)
                    ok = (xn >= xl) & (xn <= xh) & (cls == 1)
                    val = cost + (a + fy * (bb - a))
                    val = val if ok else INF
                    rr = np.uint64(i - i0)
                    b0 = best[rr]
                    best[rr] = val if val < b0 else b0
                    dep += np.int64(1) if cls == 2 else np.int64(0)
                if dep > 0:
                    jmin = min(jmin, j)
                    jmax = max(jmax, j)
            JB[b, c, 0] = jmin
            JB[b, c, 1] = jmax
        for rr in range(i1 - i0):
            A[i0 + rr] = best[rr]
        counts[b] = cnt
    return counts.sum()


@njit(cache=True, parallel=True)
def _stage_resets(k, model, P, T, F, stage, layers, nxt, Jk, A, JB):
    """The stage of a model with resets: per layer, the layer-dependent transitions (class 2,
    in the control ranges JB that ``_reset_phase`` found) merged with the resets' values A.
    Their next layer (MODEL_NEXT_OF_CLASS) is looked up once per (layer, v), so that the node
    loop reads its row of J_{k+1} in place. The same values as ``_stage_general`` evaluating
    every transition per layer, bit for bit (test)."""
    S, U, V, W, nf = model
    g0k, d, n, ja, jb = stage
    Y0, dy, ny = layers
    Jn, g0n, BLn, BHn, yl, yh = nxt
    nblocks = (n + BLOCK - 1) // BLOCK
    ntasks = ny * nblocks
    counts = np.zeros(ntasks, dtype=np.int64)
    w = W[k]
    bl_min = BLn.min()
    bh_max = BHn.max()
    nv = V.shape[0]
    ylo, yhi, tol = _tolerances(yl, yh, dy, d)
    for task in prange(ntasks):
        mrow, b, y, i0, i1 = _layer_block(task, nblocks, Y0, dy, n)
        best = np.full(i1 - i0, INF)
        cnt = 0
        for c in range(nv):
            v = V[c]
            yn = MODEL_NEXT_OF_CLASS(k, 2, y, v, w, P, T)    # every layer-dependent transition's
            r, r2, fy, xl, xh = _layer_pair(yn, Y0, dy, ny, ylo, yhi, BLn, BHn, tol)
            for j in range(JB[b, c, 0], JB[b, c, 1] + 1):
                s = S[k, j]
                mf, frac, ia, ib = _band_nodes(bl_min, bh_max, s, g0k, g0n, d, n, i0, i1, EPS_INDEX)
                if ib < ia:
                    continue
                cnt += ib - ia + 1
                u = U[j]
                up = np.uint64(0) if frac == 0.0 else np.uint64(1)
                for i in range(ia, ib + 1):
                    ii = np.uint64(i)
                    cls = MODEL_CLASS(k, F, ii, u, v, w, P, T)
                    cost = MODEL_COST(k, F, ii, y, u, v, w, P, T)
                    xn = g0k + i * d + s
                    q = np.uint64(mf + i)
                    a = Jn[r, q]
                    a = a + frac * (Jn[r, q + up] - a)
                    bb = Jn[r2, q]
                    bb = bb + frac * (Jn[r2, q + up] - bb)
                    ok = (xn >= xl) & (xn <= xh) & (cls == 2)
                    val = cost + (a + fy * (bb - a))
                    val = val if ok else INF
                    rr = np.uint64(i - i0)
                    b0 = best[rr]
                    best[rr] = val if val < b0 else b0
        for rr in range(i1 - i0):
            a0 = A[i0 + rr]
            Jk[mrow, i0 + rr] = a0 if a0 < best[rr] else best[rr]
        counts[task] = cnt
    return counts.sum()


@njit(cache=True)
def _row_boundaries(k, mrow, model, P, T, stage, layers, nxt, Jrow, Jext_row, iters, srange):
    """Boundary lines and virtual nodes of one layer (template_common._boundary_lines). Returns
    (lower boundary, upper boundary); (+inf, -inf) and an all-inf row for an empty layer.
    srange = (smallest, largest) increment of the stage's controls."""
    g0k, d, n, ja, jb = stage
    Y0, dy, ny = layers
    Jn, g0n, BLn, BHn, yl, yh = nxt
    smin, smax = srange
    ctx = (model, P, T, d, n, layers, nxt, ja, jb)
    y = Y0 + mrow * dy
    ilo, ihi = _feasible_nodes(Jrow, n)
    if ilo >= 0:
        return _boundary_lines(k, y, g0k, d, n, ilo, ihi, Jrow, Jext_row, ctx, iters)
    for i in range(n + 1):
        Jext_row[i] = INF
    # A feasible interval narrower than a cell (next to a narrow final band)? Only states
    # from which some shift lands inside the next stage's bands can be feasible; the scan
    # is limited to them and skipped when they span more than SUBCELL_MAX_CELLS cells (an
    # empty layer far from the end, e.g. a temperature that cannot reach the final band:
    # the layer is then treated as infeasible, which is conservative).
    xa = max(g0k, BLn.min() - smax)
    xb = min(g0k + (n - 1) * d, BHn.max() - smin)
    if not (xb >= xa) or xb - xa > SUBCELL_MAX_CELLS * d:
        return INF, -INF
    # sample finer than the narrowest band of the next stage (a feasible interval next to
    # it is at least that wide when the increments are exact)
    h = d / SUBCELL_SAMPLES
    for m2 in range(ny):
        wdt = BHn[m2] - BLn[m2]
        if wdt > 0.0 and 0.5 * wdt < h:
            h = 0.5 * wdt
    qa = max(1, int(np.floor((xa - g0k) / h)))
    qb = min(int((n - 1) * d / h) - 1, int(np.ceil((xb - g0k) / h)))
    found, blo, bhi = _subcell_interval(k, y, g0k, h, qa, qb, qb + 1, ctx, iters)
    if not found:
        return INF, -INF
    Jblo, _, _ = _best_at(k, blo, y, ctx)
    Jbhi, _, _ = _best_at(k, bhi, y, ctx)
    if not (Jblo < INF and Jbhi < INF):
        return INF, -INF
    _cell_line(g0k, d, n, blo, Jblo, bhi, Jbhi, Jext_row)
    return blo, bhi


@njit(cache=True, parallel=True)
def _boundaries(k, model, P, T, stage, layers, nxt, Jk, Jext_k, BLk, BHk, iters):
    """Boundary lines and virtual nodes of every layer of stage k (parallel over layers) into
    Jext_k, BLk, BHk (arguments of their own, not a tuple: see ``_block_table``)."""
    S = model[0]
    ja = stage[3]
    jb = stage[4]
    ny = layers[2]
    smin = INF
    smax = -INF
    for j in range(ja, jb + 1):
        smin = min(smin, S[k, j])
        smax = max(smax, S[k, j])
    for mrow in prange(ny):
        lo, hi = _row_boundaries(k, mrow, model, P, T, stage, layers, nxt, Jk[mrow], Jext_k[mrow], iters,
                                 (smin, smax))
        BLk[mrow] = lo
        BHk[mrow] = hi


@njit(cache=True)
def _value_of_best(k, x, y, model, P, T, stage, layers, nxt):
    """``_best_at``'s value at (x, y) of stage k, for a parallel loop (its ctx tuple holds P and
    T, which a prange body cannot capture: template_common.py)."""
    g0k, d, n, ja, jb = stage
    val, _, _ = _best_at(k, x, y, (model, P, T, d, n, layers, nxt, ja, jb))
    return val


@njit(cache=True, parallel=True)
def _values_at_y(k, xs, y, model, P, T, stage, layers, nxt, out):
    """out[i] = ``_best_at``'s value at (xs[i], y) of stage k, in parallel over i (for
    ``_y_edge``; out an argument of its own: see ``_block_table``)."""
    for i in prange(xs.shape[0]):
        out[i] = _value_of_best(k, xs[i], y, model, P, T, stage, layers, nxt)


@njit(cache=True)
def _y_edge(k, m_in, m_out, model, P, T, stage, layers, nxt, cur, iters):
    """Boundary line in y: layer m_in is feasible, its neighbour m_out is empty. Bisects the
    secondary boundary y_b between them (at the cheapest node of layer m_in), writes layer m_out
    as virtual values extending, per node, the line from J(x, y_m_in) to J(x, y_b), and
    returns y_b (the new admissible y limit of stage k). The values at y_b (a scan of every
    control per node) are found in parallel over the nodes (``_values_at_y``)."""
    g0k, d, n, ja, jb = stage
    Y0, dy, ny = layers
    Jext_k, BLk, BHk = cur
    ctx = (model, P, T, d, n, layers, nxt, ja, jb)
    y_in = Y0 + m_in * dy
    y_out = Y0 + m_out * dy
    ibest = -1
    jbest = INF
    for i in range(n):
        if Jext_k[m_in, i] < jbest and g0k + i * d >= BLk[m_in] and g0k + i * d <= BHk[m_in]:
            jbest = Jext_k[m_in, i]
            ibest = i
    if ibest < 0:
        return y_in
    yb = _bisect(k, y_out, y_in, g0k + ibest * d, True, ctx, iters)
    span = abs(yb - y_in)
    if span < 1e-9 * dy:
        return y_in
    scale = dy / span
    last = 0.0
    have = False
    # the value at (x_i, y_b) of every feasible node of layer m_in inside its boundary lines
    # (else NaN), the nodes listed first so that the threads share them evenly
    inside = np.empty(n, dtype=np.int64)
    m = 0
    for i in range(n):
        if Jext_k[m_in, i] < INF and g0k + i * d >= BLk[m_in] - EPS_INDEX * d \
                and g0k + i * d <= BHk[m_in] + EPS_INDEX * d:
            inside[m] = i
            m += 1
    xs = np.empty(m)
    for q in range(m):
        xs[q] = g0k + inside[q] * d
    vals = np.empty(m)
    _values_at_y(k, xs, yb, model, P, T, stage, layers, nxt, vals)
    at_yb = np.full(n, np.nan)
    for q in range(m):
        at_yb[inside[q]] = vals[q]
    for i in range(n + 1):
        Jext_k[m_out, i] = INF
    for i in range(n + 1):
        ji = Jext_k[m_in, i]
        if not (ji < INF):
            continue
        if i < n and at_yb[i] == at_yb[i]:   # (not NaN: inside the boundary lines)
            jb_ = at_yb[i]
            if jb_ < INF:
                last = (jb_ - ji) * scale
                have = True
                Jext_k[m_out, i] = ji + last
        elif have:  # virtual x node beyond a boundary: same y slope as its neighbour
            Jext_k[m_out, i] = ji + last
    # virtual x nodes on the lower side (before any real node was seen)
    for i in range(n):
        if Jext_k[m_in, i] < INF and not (Jext_k[m_out, i] < INF):
            for i2 in range(i + 1, n):
                if Jext_k[m_out, i2] < INF:
                    Jext_k[m_out, i] = Jext_k[m_in, i] + (Jext_k[m_out, i2] - Jext_k[m_in, i2])
                    break
    BLk[m_out] = BLk[m_in]
    BHk[m_out] = BHk[m_in]
    return yb


@njit(cache=True)
def _y_edges(k, model, P, T, stage, layers, nxt, cur, YL, YH, iters):
    """Boundary lines in y at both ends of the range of non-empty layers of stage k."""
    Y0, dy, ny = layers
    Jext_k, BLk, BHk = cur
    m_lo = -1
    m_hi = -1
    for m in range(ny):
        if BLk[m] <= BHk[m]:
            if m_lo < 0:
                m_lo = m
            m_hi = m
    if m_lo < 0:
        return
    eps = EPS_Y * dy
    if m_hi + 1 < ny and Y0 + (m_hi + 1) * dy <= YH[k] + eps:
        YH[k] = _y_edge(k, m_hi, m_hi + 1, model, P, T, stage, layers, nxt, cur, iters)
    if m_lo - 1 >= 0 and Y0 + (m_lo - 1) * dy >= YL[k] - eps:
        YL[k] = _y_edge(k, m_lo, m_lo - 1, model, P, T, stage, layers, nxt, cur, iters)


@njit(cache=True)
def backward(model, P, T, grid, layers, yrange, store, iters, JR, opts, k_lo, k_hi):
    """Backward recursion over the stages k_hi - 1 down to k_lo (the Python driver calls it
    block by block so that an interrupt is seen between blocks). store = (Jext, BL, BH):
    Jext[k_hi], BL[k_hi], BH[k_hi] (the terminal ones for k_hi = N) are filled on entry;
    yrange = (YL, YH): YL/YH[k] admissible secondary range of stage k.
    opts = (y_edges, resets, prune, line): y_edges: boundary lines in y (a continuous y);
    resets: MODEL_CLASS marks reset transitions (``_reset_phase``, ``_stage_resets``); prune:
    MODEL_COST_LB bounds the stage cost: branch and bound (probe, ``_block_flags``, the flagged
    blocks; with MODEL_YSHARED the probe of ``_stage_yshared``, then ``_stage_yshared_bb``);
    line: ``affine_rows``. The model's constants choose the stage: MODEL_YFIX, its next y does
    not depend on x (``_stage_yfix``); MODEL_YSHARED, nor does its stage cost depend on y
    (``_stage_yshared``); else ``_stage_general``. Returns (transitions evaluated, bounds
    evaluated, first empty stage or -1)."""
    S, U, V, W, nf = model
    G0, d, n = grid
    Y0, dy, ny = layers
    YL, YH = yrange
    Jext, BL, BH = store
    y_edges, resets, prune, line = opts
    F = np.empty((nf, n))
    Jk = np.empty((ny, n))
    A = np.full(n, INF)
    JB = np.zeros(((n + BLOCK - 1) // BLOCK, V.shape[0], 2), dtype=np.int64)
    Jv = np.empty((V.shape[0] if MODEL_YSHARED else 0, ny, n))
    nblk = (n + BLOCK - 1) // BLOCK
    FL = np.zeros((ny * nblk, V.shape[0], U.shape[0] // CB + 1, BLOCK // SUB), dtype=np.int8)
    nbt = ny if prune else 0
    BTI = np.empty((nbt, V.shape[0], U.shape[0] // CB + 1, 4), dtype=np.int64)
    BTR = np.empty((nbt, V.shape[0], U.shape[0] // CB + 1, 2), dtype=np.int64)
    BTF = np.empty((nbt, V.shape[0], U.shape[0] // CB + 1, 2))
    BT = (BTI, BTR, BTF)
    total = 0
    bounds = 0
    for k in range(k_hi - 1, k_lo - 1, -1):
        g0k = G0[k]
        stage = (g0k, d, n, JR[k, 0], JR[k, 1])
        nxt = (Jext[k + 1], G0[k + 1], BL[k + 1], BH[k + 1], YL[k + 1], YH[k + 1])
        _features_grid(g0k, d, n, nf, P, T, F)
        # MODEL_*: constants of the generated module (what the model is, ModelSpec.functions):
        # numba drops the branches the model cannot take before typing, so their parallel
        # stage functions are not compiled (a cold compile of the unused ones took minutes)
        if MODEL_RESETS and resets:
            total += _reset_phase(k, model, P, T, F, stage, layers, nxt, A, JB)
            total += _stage_resets(k, model, P, T, F, stage, layers, nxt, Jk, A, JB)
        elif MODEL_YSHARED and MODEL_YFIX:
            total += _stage_yshared(k, model, P, T, F, stage, layers, nxt, Jk, Jv, PROBE if prune else 1)
            if MODEL_PRUNES and prune:
                _block_table(k, model, P, T, F, stage, layers, nxt, BTI, BTR, BTF)
                tr, nb = _stage_yshared_bb(k, model, P, T, F, stage, layers, nxt, Jk, Jv, BT, line)
                total += tr
                bounds += nb
        elif MODEL_YFIX:
            total += _stage_yfix(k, model, P, T, F, stage, layers, nxt, Jk, PROBE if prune else 1, FL, False)
            if MODEL_PRUNES and prune:
                _block_table(k, model, P, T, F, stage, layers, nxt, BTI, BTR, BTF)
                bounds += _block_flags(k, model, P, T, F, stage, layers, nxt, Jk, FL, BT, line)
                total += _stage_yfix(k, model, P, T, F, stage, layers, nxt, Jk, 1, FL, True)
        else:
            total += _stage_general(k, model, P, T, F, stage, layers, nxt, Jk)
        _boundaries(k, model, P, T, stage, layers, nxt, Jk, Jext[k], BL[k], BH[k], iters)
        cur = (Jext[k], BL[k], BH[k])
        if y_edges and k > 0:
            _y_edges(k, model, P, T, stage, layers, nxt, cur, YL, YH, iters)
        anyfeas = False
        for mrow in range(ny):
            if BL[k, mrow] <= BH[k, mrow]:
                y = Y0 + mrow * dy
                if y >= YL[k] - EPS_Y * dy and y <= YH[k] + EPS_Y * dy:
                    anyfeas = True
        if not anyfeas:
            return total, bounds, k
    return total, bounds, -1


@njit(cache=True)
def forward(x0, y0, model, P, T, grid, layers, yrange, store, JR):
    """Optimal trajectory from (x0, y0): re-minimise stage cost + interpolated cost-to-go at the
    actual (off-grid) state; y follows the model's exact dynamics.
    Returns (X[N+1], Y[N+1], u index[N], v index[N], stage costs[N], first failing stage or -1)."""
    S, U, V, W, nf = model
    G0, d, n = grid
    YL, YH = yrange
    Jext, BL, BH = store
    N = W.shape[0]
    X = np.empty(N + 1)
    Yt = np.empty(N + 1)
    Ju = np.full(N, -1, dtype=np.int64)
    Jv = np.full(N, -1, dtype=np.int64)
    L = np.zeros(N)
    X[0] = x0
    Yt[0] = y0
    for k in range(N):
        nxt = (Jext[k + 1], G0[k + 1], BL[k + 1], BH[k + 1], YL[k + 1], YH[k + 1])
        c, j, cv = _best_at(k, X[k], Yt[k], (model, P, T, d, n, layers, nxt, JR[k, 0], JR[k, 1]))
        if j < 0 or not (c < INF):
            return X, Yt, Ju, Jv, L, k
        Ju[k] = j
        Jv[k] = cv
        F = _features_at(X[k], nf, P, T)
        L[k] = MODEL_COST(k, F, 0, Yt[k], U[j], V[cv], W[k], P, T)
        Yt[k + 1] = MODEL_NEXT(k, F, 0, Yt[k], U[j], V[cv], W[k], P, T)
        X[k + 1] = X[k] + S[k, j]
    return X, Yt, Ju, Jv, L, -1


@njit(cache=True)
def reach_forward(x0, y0, model, P, T, xmin, xmax, layers):
    """Superset of the x interval reachable from x0 (secondary state relaxed to any layer).
    Returns (LO[N+1], HI[N+1], first empty stage or -1)."""
    S, U, V, W, nf = model
    Y0, dy, ny = layers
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
            for mrow in range(ny):
                y = y0 if k == 0 else Y0 + mrow * dy
                for c in range(V.shape[0]):
                    for j in range(U.shape[0]):
                        if MODEL_COST(k, F, 0, y, U[j], V[c], W[k], P, T) < INF:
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
