"""The storage's open-circuit voltage as the buses' DP models read it: linear interpolation in
a table uniform in SOC over [0, 1] (``t.ocv``), clamped at its ends. numba code, inlined into
the kernels of every bus whose tables carry ``ocv`` (a kernel's name covers this module's
source: ``hevdp.dp.codegen.model_sources``)."""

from __future__ import annotations

from numba import njit


@njit(cache=True, inline="always")
def ocv_at(x, t):
    """U_oc (V) at SOC ``x`` from the table ``t.ocv`` (uniform in SOC on [0, 1])."""
    n = t.ocv.shape[0]
    pos = x * (n - 1)
    if pos <= 0.0:
        return t.ocv[0]
    if pos >= n - 1:
        return t.ocv[n - 1]
    m = int(pos)
    return t.ocv[m] + (pos - m) * (t.ocv[m + 1] - t.ocv[m])
