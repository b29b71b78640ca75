# Kernel template of the general engine: a model given as one step function,
# ``step(k, x, u, w, params) -> (x_next, cost)``, with a next state that may be any function of
# state, control and inputs (``hevdp.dp.general``).
#
# This file is a TEMPLATE (``hevdp.dp.codegen``): the model-imports line becomes the import of
# the model's step function as MODEL_STEP_SOURCE and of CONTROLS_OF (``hevdp.dp.step_parts``:
# one_control, two_controls or three_controls), the template_common line the shared helpers
# (bisection, boundary lines, sub-cell intervals). MODEL_STEP is the step compiled by
# ``step_parts.jit_step``, inlined at numba's level into the functions that loop over the
# controls (numba then caches the kernels with it): the per-node functions ``_node1`` /
# ``_node2`` are functions of their own, called from the parallel loops, not inlined into them
# (parfor array analysis rejects a pair of next states mixing floats and the 0-d arrays of
# ``np.where``). Inlined, the model's code runs in the control loop without a call per
# transition (docs/dev/notes.md). A step from ``__main__`` comes as source in place of the
# import (``general.main_source``). Never imported as it stands.
#
# Model contract: MODEL_STEP(k, x, u, w, p) -> (x_next, cost). One state: x and x_next floats;
# two states: x = (x1, x2) and x_next a pair. One control: u a float; several: a tuple
# (CONTROLS_OF(U, j), row j of the control table U). w = W[k], the inputs of stage k; p the
# problem's params (any numba type). cost +inf (or NaN): the transition is inadmissible.
#
# Infeasibility marker +inf, never NaN in results; no fastmath. Cost-to-go of the next stage:
# linear interpolation in each state (bilinear for two states) on the next stage's grid with
# the padding node(s) of core.terminal_cost. The edge of the feasible region in x by boundary
# lines (template_common._boundary_lines: bisection of the exact edge state and virtual nodes),
# as the one-state engine: one state, one pair per stage; two states, one pair per stage and y
# node (layer), as the layered engine, a next state (x', y') admitted when y' lies in the next
# stage's y range and x' inside the boundary lines of every layer it is read from (the y
# direction keeps the conservative rule: a layer with no feasible node is not read). A
# discrete second state (a gear, an on/off state: a step that returns only y node values) is
# never interpolated in y, so each of its layers is a one-state problem with its own boundary
# lines. ``pen`` (finite: the penalty option) replaces every
# inadmissible transition's value and caps the cost-to-go, so that no state is infeasible and
# the cost-to-go is interpolated next to infeasible states as well (DPM's rule); +inf: off.
#
# Entry points are per stage (the Python driver loops over the stages): each compiles only
# when called, so a one-state model never compiles the two-state loops and a serial solve
# never the parallel ones. ``stage1`` / ``stage2`` (parallel over the x nodes) have serial twins
# ``stage1_serial`` / ``stage2_serial`` with the same loop body (the tests compare them).

import numpy as np
from numba import njit, prange
from numba.extending import overload

from hevdp.dp.step_parts import as_float, jit_step

#include model imports
#include template_common

MODEL_STEP = jit_step(MODEL_STEP_SOURCE, inline=True)


@njit(cache=True, inline="always")
def _clamped_split(pos, n):
    """(node, fraction) of a grid position, on the grid's nodes 0..n-1 (outside: the end node)."""
    m, frac = _split(pos)
    if m < 0:
        return 0, 0.0
    if m > n - 1:
        return n - 1, 0.0
    return m, frac


@njit(cache=True, inline="always")
def _lerp1(Jn, m, frac):
    """Linear interpolation that never reads the upper node with weight 0 (0 * inf = NaN)."""
    a = Jn[m]
    if frac == 0.0:
        return a
    return a + frac * (Jn[m + 1] - a)


@njit(cache=True, inline="always")
def _value1(k, x, u, w, P, nxt, d, n, pen):
    """(stage cost + interpolated next cost-to-go, stage cost, next state) of one transition;
    the value is ``pen`` when the transition is inadmissible (cost not finite or next state
    outside the next stage's band [bl, bh], widened by EPS_INDEX cells)."""
    Jn, g0n, bl, bh = nxt
    xs, cs = MODEL_STEP(k, x, u, w, P)
    xn = as_float(xs)
    c = as_float(cs)
    tol = EPS_INDEX * d
    if not (c < INF) or not (xn >= bl - tol) or not (xn <= bh + tol):
        return pen, c, xn
    m, frac = _clamped_split((xn - g0n) / d, n)
    q = c + _lerp1(Jn, m, frac)
    return (q if q < INF else INF), c, xn


def _value_of(k, x, y, j, ctx):
    """The value of control combination j at state x (one state, ctx of 6: y ignored) or (x, y)
    (two states, ctx of 7), inadmissible +inf: ``_value1`` or ``_value2``, chosen when numba
    types the call (``@overload``: numba code, never run by Python)."""
    raise TypeError("_value_of is numba code: call it from a compiled function")


@overload(_value_of)
def _value_of_typed(k, x, y, j, ctx):
    if len(ctx) == 6:
        def one(k, x, y, j, ctx):
            U, W, P, nxt, d, n = ctx
            return _value1(k, x, CONTROLS_OF(U, j), W[k], P, nxt, d, n, INF)[0]
        return one

    def two(k, x, y, j, ctx):
        U, W, P, nxt, yg, d, n = ctx
        return _value2(k, x, y, CONTROLS_OF(U, j), W[k], P, nxt, yg, d, n, INF)[0]
    return two


@njit(cache=True)
def _scan(k, x, y, ctx, first):
    """The ENGINE_SCAN of template_common (boundary lines, bisection): every control
    combination at state x (one state, ctx = (U, W, P, nxt, d, n)) or (x, y) (two states, ctx =
    (U, W, P, nxt, yg, d, n)). first: return at the first admitted one."""
    best = INF
    arg = -1
    for j in range(ctx[0].shape[0]):
        q = _value_of(k, x, y, j, ctx)
        if first:
            if q < INF:
                return q, j, 0
            continue
        if q < best:
            best = q
            arg = j
    return best, arg, 0


ENGINE_SCAN = _scan


@njit(cache=True)
def _row_edges(k, y, g0k, d, n, Jrow, Jext_row, ctx, iters, subcell):
    """The boundary lines of one row (the nodes of stage k at y) from its node values Jrow:
    Jext_row (n + 1, with the virtual nodes) and (feasible, lower, upper boundary state). A
    row whose nodes are all infeasible is infeasible, or with ``subcell`` scanned between the
    nodes (SUBCELL_SAMPLES per cell) for a feasible interval inside one cell."""
    ilo, ihi = _feasible_nodes(Jrow, n)
    if ilo >= 0:
        blo, bhi = _boundary_lines(k, y, g0k, d, n, ilo, ihi, Jrow, Jext_row, ctx, iters)
        return True, blo, bhi
    for i in range(n + 1):
        Jext_row[i] = INF
    if not subcell:
        return False, INF, -INF
    samples = SUBCELL_SAMPLES
    found, blo, bhi = _subcell_interval(k, y, g0k, d / samples, 1, (n - 1) * samples - 1, (n - 1) * samples, ctx,
                                        iters)
    if not found:
        return False, INF, -INF
    Jblo, _, _ = _best_at(k, blo, y, ctx)
    Jbhi, _, _ = _best_at(k, bhi, y, ctx)
    if not (Jblo < INF and Jbhi < INF):
        return False, INF, -INF
    _cell_line(g0k, d, n, blo, Jblo, bhi, Jbhi, Jext_row)
    return True, blo, bhi


@njit(cache=True)
def _node1(k, i, U, w, P, stage, nxt, pen):
    """The cost-to-go at node i of stage k: the minimum over every control combination."""
    g0k, d, n = stage
    x = g0k + i * d
    best = INF
    for j in range(U.shape[0]):
        q, _, _ = _value1(k, x, CONTROLS_OF(U, j), w, P, nxt, d, n, pen)
        best = q if q < best else best
    return best if best < pen else pen


@njit(cache=True, parallel=True)
def stage1(k, U, W, P, stage, nxt, pen, Jk):
    """One backward stage of a one-state model: Jk[i] for every node (parallel over nodes);
    stage = (g0k, d, n), nxt = (Jn, g0n, bl, bh) of stage k + 1."""
    w = W[k]
    for i in prange(stage[2]):
        Jk[i] = _node1(k, i, U, w, P, stage, nxt, pen)


@njit(cache=True)
def stage1_serial(k, U, W, P, stage, nxt, pen, Jk):
    """``stage1`` on one thread (its serial twin)."""
    w = W[k]
    for i in range(stage[2]):
        Jk[i] = _node1(k, i, U, w, P, stage, nxt, pen)


@njit(cache=True)
def edges1(k, U, W, P, stage, nxt, Jk, Jext_k, iters):
    """The boundary lines of stage k from its node values Jk: Jext_k (n + 1, with the virtual
    nodes) and the band (lower, upper boundary state); a stage whose nodes are all infeasible
    is scanned between the nodes (``_row_edges``). Returns (feasible, lower, upper)."""
    g0k, d, n = stage
    return _row_edges(k, 0.0, g0k, d, n, Jk, Jext_k, (U, W, P, nxt, d, n), iters, True)


@njit(cache=True)
def forward1(x0, U, W, P, grid, store, pen):
    """The optimal trajectory from x0: per stage the control combination of least stage cost
    plus interpolated cost-to-go (the backward pass's rule, first minimum). Returns (X (N + 1),
    control index (N), stage costs (N), first stage without an admitted control or -1).
    grid = (G0, d, n), store = (Jext, BL, BH)."""
    G0, d, n = grid
    Jext, BL, BH = store
    N = W.shape[0]
    X = np.empty(N + 1)
    J = np.full(N, -1, dtype=np.int64)
    L = np.zeros(N)
    X[0] = x0
    for k in range(N):
        best = INF
        arg = -1
        cb = INF
        xb = 0.0
        for j in range(U.shape[0]):
            q, c, xn = _value1(k, X[k], CONTROLS_OF(U, j), W[k], P, (Jext[k + 1], G0[k + 1], BL[k + 1], BH[k + 1]),
                               d, n, pen)
            if q < best:
                best = q
                arg = j
                cb = c
                xb = xn
        if arg < 0:
            return X, J, L, k
        J[k] = arg
        L[k] = cb
        X[k + 1] = xb
    return X, J, L, -1


# --- two continuous states -------------------------------------------------------------------
# x on the stage grids (G0, d, n), y on one fixed grid (Y0, dy, ny); the cost-to-go of a stage
# is (n + 1, ny + 1) with padding copies of the last node in each direction.

@njit(cache=True, inline="always")
def _value2(k, x, y, u, w, P, nxt, yg, d, n, pen):
    """``_value1`` for two states: the next y must lie in [yl, yh] and the next x inside the
    boundary lines [BLn[r], BHn[r]] of each layer r it is read from (each widened by EPS_INDEX
    cells); bilinear interpolation. nxt = (Jn, g0n, BLn, BHn, yl, yh) (BLn, BHn: ny + 1, the
    last a padding copy), yg = (Y0, dy, ny). Returns (value, stage cost, next x, next y)."""
    Jn, g0n, BLn, BHn, yl, yh = nxt
    Y0, dy, ny = yg
    xs, cs = MODEL_STEP(k, (x, y), u, w, P)
    xn = as_float(xs[0])
    yn = as_float(xs[1])
    c = as_float(cs)
    tx = EPS_INDEX * d
    ty = EPS_INDEX * dy
    if not (c < INF) or not (yn >= yl - ty) or not (yn <= yh + ty):
        return pen, c, xn, yn
    my, fy = _clamped_split((yn - Y0) / dy, ny)
    if not (xn >= BLn[my] - tx) or not (xn <= BHn[my] + tx):
        return pen, c, xn, yn
    if fy != 0.0 and (not (xn >= BLn[my + 1] - tx) or not (xn <= BHn[my + 1] + tx)):
        return pen, c, xn, yn
    mx, fx = _clamped_split((xn - g0n) / d, n)
    v0 = _lerp1(Jn[:, my], mx, fx)
    if fy != 0.0:
        v1 = _lerp1(Jn[:, my + 1], mx, fx)
        v0 = v0 + fy * (v1 - v0)
    q = c + v0
    return (q if q < INF else INF), c, xn, yn


@njit(cache=True)
def _node2(k, i, m, U, w, P, stage, nxt, yg, pen):
    """The cost-to-go at node (i, m) of stage k: the minimum over every control combination."""
    g0k, d, n = stage
    x = g0k + i * d
    y = yg[0] + m * yg[1]
    best = INF
    for j in range(U.shape[0]):
        q, _, _, _ = _value2(k, x, y, CONTROLS_OF(U, j), w, P, nxt, yg, d, n, pen)
        best = q if q < best else best
    return best if best < pen else pen


@njit(cache=True, parallel=True)
def stage2(k, U, W, P, stage, nxt, yg, pen, Jk):
    """One backward stage of a two-state model: Jk[i, m] (parallel over the x nodes)."""
    w = W[k]
    ny = yg[2]
    for i in prange(stage[2]):
        for m in range(ny):
            Jk[i, m] = _node2(k, i, m, U, w, P, stage, nxt, yg, pen)


@njit(cache=True)
def stage2_serial(k, U, W, P, stage, nxt, yg, pen, Jk):
    """``stage2`` on one thread (its serial twin)."""
    w = W[k]
    ny = yg[2]
    for i in range(stage[2]):
        for m in range(ny):
            Jk[i, m] = _node2(k, i, m, U, w, P, stage, nxt, yg, pen)


@njit(cache=True)
def edges2(k, U, W, P, stage, nxt, yg, Jk, Jext_k, BLk, BHk, iters):
    """The boundary lines of every layer (y node) m of stage k from its node values Jk[:, m]
    into Jext_k[:, m] and BLk[m], BHk[m] (+inf, -inf: an infeasible layer), with the padding
    layer ny. Only a stage whose nodes are all infeasible is scanned between the nodes
    (``_row_edges``), layer by layer. Returns whether some layer is feasible."""
    g0k, d, n = stage
    Y0, dy, ny = yg
    ctx = (U, W, P, nxt, yg, d, n)
    row = np.empty(n)
    out = np.empty(n + 1)
    some = False
    for subcell in (False, True):
        if subcell and some:
            break
        for m in range(ny):
            for i in range(n):
                row[i] = Jk[i, m]
            ok, BLk[m], BHk[m] = _row_edges(k, Y0 + m * dy, g0k, d, n, row, out, ctx, iters, subcell)
            some = some or ok
            for i in range(n + 1):
                Jext_k[i, m] = out[i]
    for i in range(n + 1):
        Jext_k[i, ny] = Jext_k[i, ny - 1]
    BLk[ny] = BLk[ny - 1]
    BHk[ny] = BHk[ny - 1]
    return some


@njit(cache=True)
def forward2(x0, y0, U, W, P, grid, store, yg, ybands, pen):
    """``forward1`` for two states; ybands = (YL, YH). Returns (X, Y, control index, stage
    costs, failing stage or -1)."""
    G0, d, n = grid
    Jext, BL, BH = store
    YL, YH = ybands
    N = W.shape[0]
    X = np.empty(N + 1)
    Y = np.empty(N + 1)
    J = np.full(N, -1, dtype=np.int64)
    L = np.zeros(N)
    X[0] = x0
    Y[0] = y0
    for k in range(N):
        best = INF
        arg = -1
        cb = INF
        xb = 0.0
        yb = 0.0
        for j in range(U.shape[0]):
            nxt = (Jext[k + 1], G0[k + 1], BL[k + 1], BH[k + 1], YL[k + 1], YH[k + 1])
            q, c, xn, yn = _value2(k, X[k], Y[k], CONTROLS_OF(U, j), W[k], P, nxt, yg, d, n, pen)
            if q < best:
                best = q
                arg = j
                cb = c
                xb = xn
                yb = yn
        if arg < 0:
            return X, Y, J, L, k
        J[k] = arg
        L[k] = cb
        X[k + 1] = xb
        Y[k + 1] = yb
    return X, Y, J, L, -1
