"""Step functions ``step(k, x, u, w, p)`` for the tests of the step engines (the NumPy prototype
and the compiled general kernel, ``hevdp.dp.prototype`` / ``hevdp.dp.general``): top-level
functions of an importable module, as the compiled engine needs them.

The ``node_*`` models have state-dependent dynamics that map grid nodes onto grid nodes
(p = (x_lo, dx, y_lo, dy)), so the DP on the grid is exact and equals brute force; ``w`` holds
per stage (gain, cost weight, state weight, limit). ``smooth_*`` and ``slow_step`` move states
between the nodes (interpolation, boundary lines)."""

from __future__ import annotations

import numpy as np


def _parity(v, lo, d):
    """-1, 0 or 1 from the node index of v (a state-dependent shift that stays on nodes)."""
    m = np.floor((v - lo) / d + 0.5)
    return m - 3.0 * np.floor(m / 3.0) - 1.0


def node_1x1u(k, x, u, w, p):
    xn = x + p[1] * (u * w[0] + _parity(x, p[0], p[1]))
    c = w[1] * (1.0 + x) * u * u + w[2] * x + 0.1 * u * x
    return xn, np.where(u * x > w[3], np.inf, c)


def node_1x2u(k, x, u, w, p):
    a, b = u
    xn = x + p[1] * (a * w[0] + b * _parity(x, p[0], p[1]))
    c = w[1] * (1.0 + x) * a * a + w[2] * x * b + 0.2 * b * b + 0.1 * a * x
    return xn, np.where(a * x > w[3], np.inf, c)


def node_2x1u(k, x, u, w, p):
    x1, x2 = x
    xn = x1 + p[1] * (u * w[0] + _parity(x2, p[2], p[3]))
    yn = x2 + p[3] * (_parity(x1, p[0], p[1]) - u)
    c = w[1] * (1.0 + x2) * u * u + w[2] * x1 * x2 + 0.1 * u * x1
    return (xn, yn), np.where(u * x1 > w[3], np.inf, c)


def node_2x2u(k, x, u, w, p):
    x1, x2 = x
    a, b = u
    xn = x1 + p[1] * (a * w[0] + b * _parity(x2, p[2], p[3]))
    yn = x2 + p[3] * (b - _parity(x1, p[0], p[1]))
    c = w[1] * (1.0 + x2) * a * a + w[2] * x1 + 0.3 * b * b * x1 + 0.1 * a * x2
    return (xn, yn), np.where(a * x1 > w[3], np.inf, c)


def smooth_1x2u(k, x, u, w, p):
    """Next state off the nodes, depending on x: x + r (a - b x) (1 + x / 2)."""
    a, b = u
    xn = x + p[0] * (a - b * x) * (1.0 + 0.5 * x) - p[1] * w[0]
    c = (a - w[0]) ** 2 + 0.3 * x * a + 0.2 * b * (1.0 - x)
    return xn, np.where(a > 1.6 - x, np.inf, c)


def smooth_2x1u(k, x, u, w, p):
    x1, x2 = x
    xn = x1 + p[0] * u * (1.0 + 0.5 * x2) - p[1] * w[0]
    yn = x2 + 0.1 * (u * u - x2)
    c = (u - w[0]) ** 2 + 0.3 * x1 * u + 0.5 * x2
    return (xn, yn), np.where(u > 1.6 - x1, np.inf, c)


def slow_step(k, x, u, w, p):
    """A step that moves x by at most p[0] (|u| <= 1, x in [0, 1]): 0.1 of a cell of the coarse grid."""
    xn = x + p[0] * u * (1.0 - 0.5 * x)
    c = (u - w[0]) ** 2 + 0.5 * x * x
    return xn, c


def coulomb_1x2u(k, x, u, w, p):
    """A state-independent increment (Coulomb counting at current a, plus b): the shift engine's case."""
    a, b = u
    xn = x - p[0] * a + p[1] * b
    c = (a - w[0]) ** 2 + 0.3 * x * a + 0.1 * b * (1.0 + x * x)
    return xn, np.where(a > 1.5 * (1.0 - x), np.inf, c)


def uncompilable_step(k, x, u, w, p):
    """A step numba cannot compile (a Python object), for the error message."""
    return x + u, float(len(object().__class__.__name__)) * u


def slow_onoff(k, x, u, w, p):
    """x moves by at most p[0] (0.1 of a cell of the coarse grid), twice as fast with the engine
    on; y a discrete on/off state (its step returns only the node values 0 and 1) switched by
    b, with a start cost."""
    x1, on = x
    a, b = u
    xn = x1 + 0.5 * p[0] * a * (1.0 + on) * (1.0 - 0.5 * x1)
    c = (a - w[0]) ** 2 + 0.5 * x1 * x1 + 0.2 * b + 0.3 * b * (1.0 - on)
    return (xn, b), c
