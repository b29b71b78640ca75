"""A second, non-bus model for the shift engine: an energy buffer (water reservoir).

State x in [0, 1] is the buffer's fill level; the control u (on a grid) is the power drawn
from the buffer (negative: the buffer is filled). Dynamics x_{k+1} = x_k + S[k, j] with
S = -u * dt / capacity. The demand d_k (exogenous) that the buffer does not serve comes from
an "other source" whose cost is convex:

    L_k(x, u) = (d_k - u)^2 + a * |u| + q * (x - x_ref)^2

Constraints (cost +inf): u <= umax(x) = umax0 + umax1 * x (state dependent, through a
feature), u <= ucap_k (per stage, exogenous), and no admissible control at all while x lies
in the open "hole" interval (hole_lo, hole_hi) (a non-convex infeasible region).

Layout: params P = (a, umax0, umax1, q, x_ref, hole_lo, hole_hi); exo W[k] = (d_k, ucap_k);
features per state: (umax(x) or -inf in the hole, q * (x - x_ref)^2). No tables (a dummy
one-element array).

``toy_cost_np`` is an independent plain-numpy version of the stage cost for reference
computations in the tests.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from hevdp.dp import ModelSpec, OneStateProblem

P_A, P_UMAX0, P_UMAX1, P_Q, P_XREF, P_HOLE_LO, P_HOLE_HI = range(7)
N_PARAMS = 7
N_FEATURES = 2

@njit(cache=True)
def toy_features(x, p, t, out):
    umax = p[P_UMAX0] + p[P_UMAX1] * x
    if x > p[P_HOLE_LO] and x < p[P_HOLE_HI]:
        umax = -np.inf
    out[0] = umax
    out[1] = p[P_Q] * (x - p[P_XREF]) ** 2


@njit(cache=True, inline="always")
def toy_cost(k, F, i, u, w, p, t):
    e = w[0] - u
    c = e * e + p[P_A] * abs(u) + F[1, i]
    ok = (u <= F[0, i]) & (u <= w[1])
    return c if ok else np.inf


MODEL = ModelSpec(features=toy_features, cost=toy_cost, n_features=N_FEATURES)


def toy_params(a=0.1, umax0=1e9, umax1=0.0, q=0.0, x_ref=0.5, hole=None) -> np.ndarray:
    P = np.zeros(N_PARAMS)
    P[P_A] = a
    P[P_UMAX0] = umax0
    P[P_UMAX1] = umax1
    P[P_Q] = q
    P[P_XREF] = x_ref
    P[P_HOLE_LO], P[P_HOLE_HI] = hole if hole is not None else (2.0, 1.0)  # empty
    return P


def toy_cost_np(P: np.ndarray, w: np.ndarray, x, u) -> np.ndarray:
    """Plain-numpy stage cost (broadcasts over x and u)."""
    x = np.asarray(x, dtype=float)
    u = np.asarray(u, dtype=float)
    umax = P[P_UMAX0] + P[P_UMAX1] * x
    umax = np.where((x > P[P_HOLE_LO]) & (x < P[P_HOLE_HI]), -np.inf, umax)
    c = (w[0] - u) ** 2 + P[P_A] * np.abs(u) + P[P_Q] * (x - P[P_XREF]) ** 2
    return np.where((u <= umax) & (u <= w[1]), c, np.inf)


def build_toy_problem(
    demand,
    controls,
    x0: float,
    x_final: float | None,
    x_final_tol: float = 1e-5,
    rate: float = 1.0 / 16.0,
    ucap=None,
    x_bounds: tuple[float, float] = (0.0, 1.0),
    terminal_weight: float | None = None,
    shift: np.ndarray | None = None,
    explain=None,
    **params,
) -> OneStateProblem:
    """A OneStateProblem of the buffer; ``rate`` = dt / capacity (state change per unit u)."""
    d = np.asarray(demand, dtype=float)
    N = d.size
    U = np.asarray(controls, dtype=float)
    cap = np.full(N, np.inf) if ucap is None else np.broadcast_to(np.asarray(ucap, dtype=float), (N,))
    W = np.column_stack([d, cap])
    S = np.broadcast_to(-U * rate, (N, U.size)).copy() if shift is None else np.asarray(shift, dtype=float)
    return OneStateProblem(
        model=MODEL, controls=U, shift=S, exo=W, params=toy_params(**params),
        tables=np.zeros(1), x0=x0, x_bounds=x_bounds, x_final=x_final,
        x_final_tol=x_final_tol, terminal_weight=terminal_weight, explain=explain,
    )
