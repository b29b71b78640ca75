# Kernel code shared by the one-state and the layered kernel templates.
#
# ``hevdp.dp.codegen`` pastes this file into a template where the template has the line
# ``#include template_common`` (after the model imports), so these helpers are compile-time
# globals of each generated kernel module: numba inlines them and caches the module as a whole.
# Never imported as it stands.
#
# The including template binds ENGINE_SCAN to its scan of the controls at one state (the
# engines differ in their controls, admission test and model signature, so each has its own):
#   ENGINE_SCAN(k, x, y, ctx, first) -> (value, u index, v index). ``ctx``: a tuple of what the
#       engine needs, opaque here; one-state engines ignore y. first=False: the minimum over the
#       admitted controls of stage cost plus interpolated next cost-to-go, (+inf, -1, -1) when
#       none; first=True: stops at the first admitted control with a finite stage cost (u
#       index -1: none). ``_best_at`` and ``_feasible_at`` below are its two uses.
#
# Grouped arguments (tuples, unpacked at the top of each function; numba then sees the same
# scalars and arrays as with positional ones, see docs/engine.md "Fast kernels"). Two numba
# 0.68 limits shape the groups of the parallel kernels: the model's parameters P and tables T
# (NamedTuples) are arguments of their own, never inside a tuple (parfor lowering cannot
# rebuild a NamedTuple unpacked from a tuple: CompilerError), and so is every array a prange
# loop writes (its writes to an array unpacked from a tuple argument are lost).
#   grid  = (G0, d, n)        first node per stage, spacing, nodes (the x grid of every stage)
#   store = (Jext, BL, BH)    cost-to-go with virtual nodes and boundary lines of every stage

import numpy as np
from numba import njit

INF = np.inf
BLOCK = 256            # nodes per parallel task of the stage kernels
EPS_INDEX = 1e-9       # tolerance (in x cells) of the next-state range test
SNAP = 1e-12           # positions within this fraction of a cell from a node are on the node
SUBCELL_SAMPLES = 64   # scan density (per cell) for a feasible interval between nodes


@njit(cache=True)
def _features_grid(g0, d, n, nf, p, t, F):
    """The model's per-state features of the n nodes g0 + i d into the columns of F."""
    col = np.empty(nf)
    for i in range(n):
        MODEL_FEATURES(g0 + i * d, p, t, col)
        for q in range(nf):
            F[q, i] = col[q]


@njit(cache=True)
def _features_at(x, nf, p, t):
    """The model's features of one state as a one-column matrix (column 0)."""
    F = np.empty((nf, 1))
    col = np.empty(nf)
    MODEL_FEATURES(x, p, t, col)
    for q in range(nf):
        F[q, 0] = col[q]
    return F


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
def _best_at(k, x, y, ctx):
    """min over the controls of stage cost + interpolated next cost-to-go at one state (x, y):
    (cost, u index, v index); (+inf, -1, -1) when no control is admitted."""
    return ENGINE_SCAN(k, x, y, ctx, False)


@njit(cache=True, inline="always")
def _feasible_at(k, x, y, ctx):
    """True when some control leads from (x, y) feasibly into the next stage's feasible set."""
    _, j, _ = ENGINE_SCAN(k, x, y, ctx, True)
    return j >= 0


@njit(cache=True, inline="always")
def _band_nodes(xl, xh, s, g0k, g0n, d, n, i0, i1, eps):
    """For a control with increment s: the next node offset mf and fraction frac of x + s, and
    the nodes ia..ib of i0..i1-1 whose next x lies in the band [xl, xh] (widened by eps cells)
    and on the next grid (ib < ia: none). The node range of every stage kernel: the kernels'
    bounds and branch and bound hold only for the transitions it admits. eps is a constant at
    every call; eps = 0 adds nothing (x + 0.0 is not x for x = -0.0, so the compiler would keep
    the addition: the select removes it)."""
    mf, frac = _split((g0k + s - g0n) / d)
    lo = (xl - g0k - s) / d
    hi = (xh - g0k - s) / d
    lo = lo - eps if eps != 0.0 else lo
    hi = hi + eps if eps != 0.0 else hi
    ia = max(i0, int(np.ceil(lo)), -mf)
    ib = min(i1 - 1, int(np.floor(hi)), n - 1 - mf)
    return mf, frac, ia, ib


@njit(cache=True)
def _bisect(k, out, inside, other, along_y, ctx, iters):
    """Bisection between an infeasible value ``out`` and a feasible value ``inside`` of x at
    secondary value y = ``other`` (along_y False) or of y at x = ``other`` (along_y True):
    returns the feasible end of the final bracket, so the boundary state is feasible.
    ``iters``: the bracket shrinks to 2**-iters of |inside - out| (core.BISECT_ITERS)."""
    a = out
    b = inside
    for _ in range(iters):
        mid = 0.5 * (a + b)
        x = other if along_y else mid
        y = mid if along_y else other
        if _feasible_at(k, x, y, ctx):
            b = mid
        else:
            a = mid
    return b


@njit(cache=True)
def _feasible_nodes(Jrow, n):
    """First and last node with a finite cost-to-go (-1, -1: none)."""
    ilo = -1
    ihi = -1
    for i in range(n):
        if Jrow[i] < INF:
            if ilo < 0:
                ilo = i
            ihi = i
    return ilo, ihi


@njit(cache=True)
def _cell_line(g0k, d, n, blo, Jblo, bhi, Jbhi, Jext_row):
    """Cost-to-go of a feasible interval inside one cell: the line through its two boundary
    values, written on the cell's two nodes (every other node unreachable)."""
    for i in range(n + 1):
        Jext_row[i] = INF
    m = min(max(int(np.floor((blo - g0k) / d)), 0), n - 2)
    slope = (Jbhi - Jblo) / (bhi - blo) if bhi - blo > 1e-15 else 0.0
    xm = g0k + m * d
    Jext_row[m] = Jblo + slope * (xm - blo)
    Jext_row[m + 1] = Jblo + slope * (xm + d - blo)


@njit(cache=True)
def _boundary_lines(k, y, g0k, d, n, ilo, ihi, Jrow, Jext_row, ctx, iters):
    """Boundary lines of a row (one stage, one layer) with feasible nodes ilo..ihi: the exact
    lowest and highest feasible states by bisection next to the outermost feasible nodes,
    their cost-to-go, and the row with virtual nodes that make plain linear interpolation
    exact between the outermost feasible nodes and the boundary states. Returns (lower, upper
    boundary state)."""
    xlo = g0k + ilo * d
    xhi = g0k + ihi * d
    blo = xlo
    Jblo = Jrow[ilo]
    if ilo > 0:
        blo = _bisect(k, xlo - d, xlo, y, False, ctx, iters)
        Jblo, _, _ = _best_at(k, blo, y, ctx)
    bhi = xhi
    Jbhi = Jrow[ihi]
    if ihi < n - 1:
        bhi = _bisect(k, xhi + d, xhi, y, False, ctx, iters)
        Jbhi, _, _ = _best_at(k, bhi, y, ctx)
    if not (Jblo < INF):  # numerical corner: keep the node itself as the boundary
        blo = xlo
        Jblo = Jrow[ilo]
    if not (Jbhi < INF):
        bhi = xhi
        Jbhi = Jrow[ihi]
    _virtual_nodes(n, d, ilo, ihi, xlo, xhi, blo, Jblo, bhi, Jbhi, Jrow, Jext_row)
    return blo, bhi


@njit(cache=True)
def _virtual_nodes(n, d, ilo, ihi, xlo, xhi, blo, Jblo, bhi, Jbhi, Jrow, Jext_row):
    """The row Jrow (feasible nodes ilo..ihi at xlo..xhi) into Jext_row with the virtual nodes
    next to them that put the values Jblo, Jbhi at the boundary states blo, bhi
    (``_boundary_lines``)."""
    for i in range(n):
        Jext_row[i] = Jrow[i]
    Jext_row[n] = INF
    # Beyond a boundary that coincides with its node, the flat copy is only ever read with
    # weight ~0 (the next-state range test excludes the rest); it avoids 0 * inf = NaN.
    if ilo > 0:
        if xlo - blo > 1e-12 * d:
            Jext_row[ilo - 1] = Jrow[ilo] + (Jblo - Jrow[ilo]) * d / (xlo - blo)
        else:
            Jext_row[ilo - 1] = Jrow[ilo]
    if ihi < n - 1:
        if bhi - xhi > 1e-12 * d:
            Jext_row[ihi + 1] = Jrow[ihi] + (Jbhi - Jrow[ihi]) * d / (bhi - xhi)
        else:
            Jext_row[ihi + 1] = Jrow[ihi]
    else:
        Jext_row[n] = Jrow[n - 1]  # padding read with weight 0 at the last node


@njit(cache=True)
def _subcell_interval(k, y, g0k, h, qa, qb, total, ctx, iters):
    """Feasible interval of a row whose grid nodes are all infeasible (it then lies inside one
    cell, e.g. next to a final band narrower than the grid spacing): scans the points g0k + q h,
    q = qa..qb, for a feasible one, then bisects both ends of its run (up to q < total).
    Returns (found, lower, upper)."""
    for q in range(qa, qb + 1):
        x = g0k + q * h
        if _feasible_at(k, x, y, ctx):
            lo = _bisect(k, x - h, x, y, False, ctx, iters)
            r = q
            while r + 1 < total and _feasible_at(k, g0k + (r + 1) * h, y, ctx):
                r += 1
            hi = _bisect(k, g0k + (r + 1) * h, g0k + r * h, y, False, ctx, iters)
            return True, lo, hi
    return False, 0.0, 0.0
