# Kernel template of the general engine: 1-3 continuous state dimensions on per-stage uniform
# rectilinear grids (multilinear interpolation of the cost-to-go), an optional discrete state
# (integer values 0..nz-1, transitions given by the model, no interpolation) and one or two
# control dimensions on grids.
#
# TEMPLATE: ``hevdp.dp.codegen`` binds the placeholder to a model's numba function and writes
# the result into the kernel cache; it is never imported as it stands.
#
# Model contract:
#   MODEL_TRANSITION(k, x, z, u0, u1, w, p, t, xn) -> (cost, zn)
#     x: continuous state (float64[D]); z: discrete state (int); u0, u1: control values
#     (u1 = 0.0 for one control); w: exogenous row of stage k; p, t: parameters and tables.
#     Writes the next continuous state into xn[:D], returns the stage cost (+inf when the
#     transition is infeasible) and the next discrete state zn.
#
# Next states outside the next stage's grid window are infeasible; a next state whose
# interpolation touches an unreachable (+inf) node with positive weight is infeasible
# (conservative edge treatment, see docs/engine.md).

import numpy as np
from numba import njit, prange

from __MODEL_MODULE__ import __MODEL_TRANSITION__ as MODEL_TRANSITION

INF = np.inf


@njit(cache=True, inline="always")
def _axis(xn, g0, dx, n):
    """(lower index, fraction, ok) of a coordinate on a uniform axis of n nodes."""
    if n == 1:
        return 0, 0.0, abs(xn - g0) <= 1e-9 * max(1.0, abs(g0))
    pos = (xn - g0) / dx
    if pos < -1e-9 or pos > n - 1 + 1e-9:
        return 0, 0.0, False
    pos = min(max(pos, 0.0), n - 1.0)
    m = min(int(pos), n - 2)
    f = pos - m
    # snap rounding noise onto the node, so that a state on a node never mixes in its
    # (possibly unreachable) neighbour with a weight of 1e-16
    if f < 1e-9:
        f = 0.0
    elif f > 1.0 - 1e-9:
        if m + 1 <= n - 2:
            m += 1
            f = 0.0
        else:
            f = 1.0
    return m, f, True


@njit(cache=True, inline="always")
def _corner(Jz, o, w, acc):
    """Add w * Jz[o]; +inf when a corner with positive weight is unreachable."""
    if w > 0.0:
        v = Jz[o]
        if not (v < INF):
            return INF
        return acc + w * v
    return acc


@njit(cache=True)
def _interp(Jz, D, g0, dx, nx, xn):
    """Multilinear interpolation of one discrete layer Jz (flattened C order over nx[:D])."""
    n0 = nx[0]
    n1 = nx[1] if D > 1 else 1
    n2 = nx[2] if D > 2 else 1
    m0, f0, ok0 = _axis(xn[0], g0[0], dx[0], n0)
    m1, f1, ok1 = (0, 0.0, True) if D < 2 else _axis(xn[1], g0[1], dx[1], n1)
    m2, f2, ok2 = (0, 0.0, True) if D < 3 else _axis(xn[2], g0[2], dx[2], n2)
    if not (ok0 and ok1 and ok2):
        return INF
    s1 = n2
    s0 = n1 * n2
    acc = 0.0
    for c0 in range(2 if n0 > 1 else 1):
        w0 = f0 if c0 == 1 else 1.0 - f0
        for c1 in range(2 if n1 > 1 else 1):
            w1 = f1 if c1 == 1 else 1.0 - f1
            for c2 in range(2 if n2 > 1 else 1):
                w2 = f2 if c2 == 1 else 1.0 - f2
                acc = _corner(Jz, (m0 + c0) * s0 + (m1 + c1) * s1 + (m2 + c2), w0 * w1 * w2, acc)
                if not (acc < INF):
                    return INF
    return acc


@njit(cache=True)
def _unflatten(flat, D, nx, out):
    r = flat
    for d in range(D - 1, -1, -1):
        out[d] = r % nx[d]
        r //= nx[d]


@njit(cache=True, parallel=True)
def _stage(k, D, nz, G0k, G0n, dx, nx, U0, U1, W, P, T, Jn, Jk):
    """Jk[z, node] = min over controls of cost + J_{k+1}(zn, xn). Returns transitions evaluated."""
    nnode = 1
    for d in range(D):
        nnode *= nx[d]
    total = nz * nnode
    counts = np.zeros(total, dtype=np.int64)
    w = W[k]
    for flat in prange(total):
        z = flat // nnode
        node = flat % nnode
        ii = np.zeros(3, dtype=np.int64)
        _unflatten(node, D, nx, ii)
        x = np.zeros(3)
        for d in range(D):
            x[d] = G0k[d] + ii[d] * dx[d]
        xn = np.zeros(3)
        best = INF
        cnt = 0
        for a in range(U0.shape[0]):
            for b in range(U1.shape[0]):
                c, zn = MODEL_TRANSITION(k, x, z, U0[a], U1[b], w, P, T, xn)
                cnt += 1
                if not (c < INF):
                    continue
                if zn < 0 or zn >= nz:
                    continue
                v = _interp(Jn[zn], D, G0n, dx, nx, xn)
                tot = c + v
                if tot < best:
                    best = tot
        Jk[z, node] = best
        counts[flat] = cnt
    return counts.sum()


@njit(cache=True)
def backward(D, nz, G0, dx, nx, U0, U1, W, P, T, J, k_lo, k_hi):
    """J[k_hi] holds the cost of stage k_hi on entry (the terminal cost for k_hi = N); fills
    J[k] for k_lo <= k < k_hi (the Python driver calls it block by block so that an interrupt
    is seen between blocks). Returns (transitions, first stage with no reachable node or -1)."""
    total = 0
    for k in range(k_hi - 1, k_lo - 1, -1):
        total += _stage(k, D, nz, G0[k], G0[k + 1], dx, nx, U0, U1, W, P, T, J[k + 1], J[k])
        any_ok = False
        for z in range(nz):
            for q in range(J.shape[2]):
                if J[k, z, q] < INF:
                    any_ok = True
                    break
            if any_ok:
                break
        if not any_ok:
            return total, k
    return total, -1


@njit(cache=True)
def forward(D, x0, z0, G0, dx, nx, U0, U1, W, P, T, J):
    """Optimal trajectory from (x0, z0) by re-minimising stage cost + J_{k+1}.
    Returns (X[N+1, D], Z[N+1], A[N], B[N], L[N], first failing stage or -1)."""
    N = W.shape[0]
    X = np.zeros((N + 1, 3))
    Z = np.zeros(N + 1, dtype=np.int64)
    A = np.full(N, -1, dtype=np.int64)
    B = np.full(N, -1, dtype=np.int64)
    L = np.zeros(N)
    for d in range(D):
        X[0, d] = x0[d]
    Z[0] = z0
    xn = np.zeros(3)
    xb = np.zeros(3)
    for k in range(N):
        best = INF
        for a in range(U0.shape[0]):
            for b in range(U1.shape[0]):
                c, zn = MODEL_TRANSITION(k, X[k], Z[k], U0[a], U1[b], W[k], P, T, xn)
                if not (c < INF) or zn < 0 or zn >= J.shape[1]:
                    continue
                v = _interp(J[k + 1, zn], D, G0[k + 1], dx, nx, xn)
                if c + v < best:
                    best = c + v
                    A[k] = a
                    B[k] = b
                    L[k] = c
                    Z[k + 1] = zn
                    for d in range(D):
                        xb[d] = xn[d]
        if not (best < INF):
            return X, Z, A, B, L, k
        for d in range(D):
            X[k + 1, d] = xb[d]
    return X, Z, A, B, L, -1
