"""A non-bus model for the two-state shift engine: a buffer level x (shift state) and a
secondary state y, controls u (drawn from the buffer) and v.

    x_{k+1} = x_k - rate * u
    y_{k+1} = y + g * u^2 - h * v           (continuous: a "temperature"), or
    y_{k+1} = min(y + 1, ymax) if v > 0 else max(y - 1, 0)   (discrete: a gear-like counter)
    L_k = (d_k - u)^2 + a |u| + c * y + e * v,   infeasible if u > umax0 - umax1 * y

Params P = (a, c, e, g, h, umax0, umax1, discrete, ymax); exo W[k] = (d_k,); no features
(a dummy one), no tables. ``cost_np`` / ``next_np`` are plain-Python twins for brute force.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from hevdp.dp import ModelSpec

P_A, P_C, P_E, P_G, P_H, P_UMAX0, P_UMAX1, P_DISCRETE, P_YMAX = range(9)


@njit(cache=True)
def toy2_features(x, p, t, out):
    out[0] = x


@njit(cache=True, inline="always")
def toy2_cost(k, F, i, y, u, v, w, p, t):
    e = w[0] - u
    c = e * e + p[P_A] * abs(u) + p[P_C] * y + p[P_E] * v
    return c if u <= p[P_UMAX0] - p[P_UMAX1] * y else np.inf


@njit(cache=True, inline="always")
def toy2_cost_lb(k, F, i, y, ua, ub, v, w, p, t):
    """A line below toy2_cost over u in [ua, ub] (a >= 0), as its values (at ua, at ub): the
    convex (w - u)^2 by its tangent at ub, a |u| at its own minimiser."""
    e = w[0] - ub
    uz = min(max(0.0, ua), ub)
    c = e * e + p[P_A] * abs(uz) + p[P_C] * y + p[P_E] * v
    return c + 2.0 * e * (ub - ua), c


@njit(cache=True, inline="always")
def toy2_next(k, F, i, y, u, v, w, p, t):
    if p[P_DISCRETE] > 0.5:
        return min(y + 1.0, p[P_YMAX]) if v > 0.0 else max(y - 1.0, 0.0)
    return y + p[P_G] * u * u - p[P_H] * v


@njit(cache=True, inline="always")
def toy2_urange(k, F, i, y, v, w, p, t):
    return -np.inf, p[P_UMAX0] - p[P_UMAX1] * y


MODEL = ModelSpec(features=toy2_features, cost=toy2_cost, n_features=1, next=toy2_next,
                  control_range=toy2_urange, cost_lower_bound=toy2_cost_lb)


def params(a=0.1, c=0.3, e=0.05, g=0.02, h=0.5, umax0=1e9, umax1=0.0, discrete=False, ymax=2.0) -> np.ndarray:
    return np.array([a, c, e, g, h, umax0, umax1, 1.0 if discrete else 0.0, ymax])


def cost_np(P, w, y, u, v) -> float:
    if u > P[P_UMAX0] - P[P_UMAX1] * y:
        return np.inf
    return (w[0] - u) ** 2 + P[P_A] * abs(u) + P[P_C] * y + P[P_E] * v


def next_np(P, y, u, v) -> float:
    if P[P_DISCRETE] > 0.5:
        return min(y + 1.0, P[P_YMAX]) if v > 0 else max(y - 1.0, 0.0)
    return y + P[P_G] * u * u - P[P_H] * v
