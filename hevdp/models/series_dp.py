"""The series-hybrid balance (eq. 3.3) as numba code for the DP engines.

Three models share one parameter layout (built by ``hevdp.studies.soc_problem``):

* ``soc_*``     state SOC, control I_bat (sections 6.1-6.4, one-state shift engine);
* ``thermal_*`` states SOC and battery temperature, controls I_bat and cooling power
                (section 6.5, eq. 6.7-6.9, two-state shift engine);
* ``startstop_*`` states SOC and the engine state x_ice of Table 6.16, control I_bat
                (section 6.6, two-state shift engine, discrete layers).

Arrays: params P (the P_* indices below); tables T: the OCV table (uniform in SOC), the
fuel-rate table (uniform in EGU power) and, for the thermal model, the resistance table
(uniform in temperature); exogenous W[k] = (P_aux + P_dc,lo, P_aux + P_dc,hi).
Features per SOC: (U_oc, most negative admissible current, largest admissible current) at the
constant resistance P_R.

Stage cost: fuel (l) over the stage plus the optional current weight beta * I^2 / 1e5 * dt
(eq. 6.4). +inf when the EGU would have to exceed P_EGU,max or absorb power, or the current is
outside the battery's limits. At P_EGU = 0 the fuel rate is P_FUEL_ZERO (the idle rate: engine
idling; 0: engine off). P_SURPLUS: battery power beyond the demand that may be dissipated (a
braking resistor) so that "EGU off" is reachable on a current grid (0 in sections 6.1-6.5).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from ..dp.codegen import ModelFunctions

(P_R, P_EGU_MAX, P_FUEL_INV_DP, P_FUEL_OFF, P_FUEL_N, P_OCV_N, P_OCV_INV_DSOC, P_IMAX_DIS,
 P_IMAX_CH, P_UMIN, P_UOCMAX, P_DT, P_BETA, P_FUEL_ZERO, P_SURPLUS, P_RT_OFF, P_RT_Y0,
 P_INV_HEAT_CAP, P_INV_COP, P_T_IDLE, P_RT_INV_DY, P_RT_N, P_FLB_OFF) = range(23)
N_PARAMS = 23
N_FEATURES = 3

FUNCTIONS = ModelFunctions(
    module="hevdp.models.series_dp",
    names=(("__MODEL_FEATURES__", "soc_features"), ("__MODEL_COST__", "soc_cost")),
)
VOLTAGE_FUNCTIONS = ModelFunctions(   # soc_* with a terminal-voltage floor per stage (6.3.1)
    module="hevdp.models.series_dp",
    names=(("__MODEL_FEATURES__", "soc_features"), ("__MODEL_COST__", "soc_cost_vmin")),
)
THERMAL_FUNCTIONS = ModelFunctions(
    module="hevdp.models.series_dp",
    names=(("__MODEL_FEATURES__", "soc_features"), ("__MODEL_COST__", "thermal_cost"),
           ("__MODEL_NEXT__", "thermal_next"), ("__MODEL_CLASS__", "layer_dependent"),
           ("__MODEL_URANGE__", "thermal_current_range"), ("__MODEL_COST_LB__", "thermal_cost_lb")),
)
GEAR_FUNCTIONS = ModelFunctions(
    module="hevdp.models.series_dp",
    names=(("__MODEL_FEATURES__", "soc_features"), ("__MODEL_COST__", "gear_cost"),
           ("__MODEL_NEXT__", "gear_next"), ("__MODEL_CLASS__", "layer_dependent"),
           ("__MODEL_URANGE__", "soc_current_range"), ("__MODEL_COST_LB__", "no_cost_lower_bound")),
)
STARTSTOP_FUNCTIONS = ModelFunctions(
    module="hevdp.models.series_dp",
    names=(("__MODEL_FEATURES__", "soc_features"), ("__MODEL_COST__", "startstop_cost"),
           ("__MODEL_NEXT__", "startstop_next"), ("__MODEL_CLASS__", "startstop_class"),
           ("__MODEL_URANGE__", "soc_current_range"), ("__MODEL_COST_LB__", "no_cost_lower_bound")),
)


@njit(cache=True, inline="always")
def _ocv(x, p, t):
    n = int(p[P_OCV_N])
    pos = x * p[P_OCV_INV_DSOC]
    if pos <= 0.0:
        return t[0]
    if pos >= n - 1:
        return t[n - 1]
    m = int(pos)
    return t[m] + (pos - m) * (t[m + 1] - t[m])


@njit(cache=True)
def soc_features(x, p, t, out):
    u = _ocv(x, p, t)
    r = p[P_R]
    out[0] = u
    out[1] = -min(p[P_IMAX_CH], max((p[P_UOCMAX] - u) / r, 0.0))
    out[2] = min(p[P_IMAX_DIS], max((u - p[P_UMIN]) / r, 0.0))


@njit(cache=True, inline="always")
def _power_table(pg, off, p, t):
    """Linear interpolation at EGU power pg >= 0 in the table at offset off of t, on the fuel
    table's power grid (P_FUEL_INV_DP, P_FUEL_N; clamped at its top)."""
    pos = min(pg * p[P_FUEL_INV_DP], p[P_FUEL_N] - 1.000001)
    m = np.uint64(pos)  # unsigned indices: no wraparound test, so the gathers vectorise
    j = np.uint64(off) + m
    return t[j] + (pos - m) * (t[j + 1] - t[j])


@njit(cache=True, inline="always")
def _fuel_rate(pg, p, t):
    """Fuel rate (l/s) at EGU power pg >= 0 (table lookup; P_FUEL_ZERO at exactly 0)."""
    fr = _power_table(pg, p[P_FUEL_OFF], p, t)
    return fr if pg > 0.0 else p[P_FUEL_ZERO]


def fuel_rate_floor_table(fuel_table) -> np.ndarray:
    """The largest nondecreasing table below the fuel-rate table: entry m is the smallest rate
    at table powers m, m + 1, ... Its linear interpolant lies below the fuel rate's at every
    power (each is a convex combination of node values, entry by entry smaller) and does not
    decrease with power, so at the smallest EGU power of an interval it bounds the fuel rate
    over the whole interval (``thermal_cost_lb``). For a monotone fuel table (the EGU's optimal
    operating line) it is the table itself. Numerics, not physics."""
    f = np.asarray(fuel_table, dtype=float)
    return np.minimum.accumulate(f[::-1])[::-1].copy()


@njit(cache=True, inline="always")
def _fuel_rate_floor(pg, p, t):
    """A lower bound of ``_fuel_rate`` at every power >= pg >= 0 (``fuel_rate_floor_table``,
    at table offset P_FLB_OFF; the idle rate P_FUEL_ZERO counts when pg is 0)."""
    fr = _power_table(pg, p[P_FLB_OFF], p, t)
    return fr if pg > 0.0 else min(fr, p[P_FUEL_ZERO])


@njit(cache=True, inline="always")
def soc_cost(k, F, i, u, w, p, t):
    # branch-free so that the engine's inner loop over states vectorises
    pb = F[0, i] * u - p[P_R] * u * u
    pg = max(w[0] - pb, 0.0)
    c = (_fuel_rate(pg, p, t) + p[P_BETA] * u * u * 1e-5) * p[P_DT]
    ok = (u >= F[1, i]) & (u <= F[2, i]) & (pb <= w[1] + p[P_SURPLUS]) & (pg <= p[P_EGU_MAX])
    return c if ok else np.inf


@njit(cache=True, inline="always")
def soc_cost_vmin(k, F, i, u, w, p, t):
    """``soc_cost`` with the floor w[2] on the terminal voltage U_oc - R I: the motors'
    voltage-dependent envelope (6.3.1, Table 6.3) as a constraint on state and control, so
    the DP sees what a low storage voltage costs (W[k] = (P_lo, P_hi, U_min,k))."""
    c = soc_cost(k, F, i, u, w, p, t)
    return c if F[0, i] - p[P_R] * u >= w[2] else np.inf


@njit(cache=True, inline="always")
def soc_current_range(k, F, i, y, v, w, p, t):
    """Admissible battery currents at a SOC (for the two-state engine): the battery's current
    and voltage limits at the constant resistance (features 1 and 2), a superset of the
    currents with a finite ``soc_cost``, ``gear_cost`` or ``startstop_cost``."""
    return F[1, i], F[2, i]


# --- section 6.5: battery temperature y (deg C) and cooling power v (W) -------------------

@njit(cache=True, inline="always")
def resistance_at(y, p, t):
    """R_BAT(theta) from the resistance table (uniform in temperature, built from
    ``battery_thermal.resistance_ohm``; a lookup, not exp(), so that the loops vectorise)."""
    pos = (y - p[P_RT_Y0]) * p[P_RT_INV_DY]
    pos = min(max(pos, 0.0), p[P_RT_N] - 1.000001)
    m = np.uint64(pos)
    j = np.uint64(p[P_RT_OFF]) + m
    return t[j] + (pos - m) * (t[j + 1] - t[j])


@njit(cache=True, inline="always")
def thermal_cost(k, F, i, y, u, v, w, p, t):
    r = resistance_at(y, p, t)
    ocv = F[0, i]
    pb = ocv * u - r * u * u
    p_cool_el = v * p[P_INV_COP]                  # eq. 6.9, added to the auxiliaries
    pg = max(w[0] + p_cool_el - pb, 0.0)
    c = (_fuel_rate(pg, p, t) + p[P_BETA] * u * u * 1e-5) * p[P_DT]
    ut = ocv - r * u                              # terminal voltage
    ok = (u <= p[P_IMAX_DIS]) & (-u <= p[P_IMAX_CH]) & (ut >= p[P_UMIN]) & (ut <= p[P_UOCMAX]) \
        & (pb <= w[1] + p_cool_el + p[P_SURPLUS]) & (pg <= p[P_EGU_MAX])
    return c if ok else np.inf


@njit(cache=True, inline="always")
def thermal_cost_lb(k, F, i, y, ua, ub, v, w, p, t):
    """A lower bound of ``thermal_cost`` over every current in [ua, ub] (feasibility ignored),
    for the two-state engine's branch and bound: the battery power P_b = U_oc I - R I^2 is
    concave, largest at the current of [ua, ub] nearest its peak U_oc / 2R, where the EGU
    power is smallest; the fuel-rate floor does not decrease with the EGU power; the current
    weight is smallest at the current nearest 0. Branch-free (inlined)."""
    r = resistance_at(y, p, t)
    ocv = F[0, i]
    up = min(max(0.5 * ocv / r, ua), ub)
    pb = ocv * up - r * up * up
    pg = max(w[0] + v * p[P_INV_COP] - pb, 0.0)
    uz = min(max(0.0, ua), ub)
    return (_fuel_rate_floor(pg, p, t) + p[P_BETA] * uz * uz * 1e-5) * p[P_DT]


@njit(cache=True, inline="always")
def no_cost_lower_bound(k, F, i, y, ua, ub, v, w, p, t):
    """For the two-state models without a stage-cost bound (the engine does not prune)."""
    return -np.inf


@njit(cache=True, inline="always")
def thermal_current_range(k, F, i, y, v, w, p, t):
    """Interval of battery currents that can have a finite ``thermal_cost`` at OCV F[0, i],
    temperature y and cooling power v (a superset, widened by 1e-6 A). The battery power
    P_b(I) = U_oc I - R I^2 is concave; the conditions are I within its limits, the terminal
    voltage U_oc - R I within [U_min, U_oc,max], P_b >= P_dc,lo + P_cool,el - P_EGU,max (the
    EGU's maximum: between the roots) and P_b <= P_dc,hi + P_cool,el (+ surplus) (no surplus
    battery power: below the lower root, used when the upper root lies beyond the limits).
    Branch-free: an inlined function with early returns kept the kernel's node loop from
    vectorising (docs/dev/benchmarks-log-2026-12-13.md)."""
    r = resistance_at(y, p, t)
    ocv = F[0, i]
    pc = v * p[P_INV_COP]
    lo = max(-p[P_IMAX_CH], (ocv - p[P_UOCMAX]) / r)
    hi = min(p[P_IMAX_DIS], (ocv - p[P_UMIN]) / r)
    disc_max = ocv * ocv - 4.0 * r * (w[0] + pc - p[P_EGU_MAX])
    sq = np.sqrt(max(disc_max, 0.0))
    lo = max(lo, (ocv - sq) / (2.0 * r))
    hi = min(hi, (ocv + sq) / (2.0 * r))
    disc_dem = ocv * ocv - 4.0 * r * (w[1] + pc + p[P_SURPLUS])
    sq = np.sqrt(max(disc_dem, 0.0))
    cut = (disc_dem >= 0.0) & ((ocv + sq) / (2.0 * r) > hi)
    hi = min(hi, (ocv - sq) / (2.0 * r)) if cut else hi
    m = 1e-6 + 1e-9 * (abs(lo) + abs(hi))
    empty = disc_max < 0.0        # the EGU cannot cover the demand at any current
    return (1.0 if empty else lo - m), (-1.0 if empty else hi + m)


@njit(cache=True, inline="always")
def layer_dependent(k, F, i, u, v, w, p, t):
    """Transition class for the two-state engine: every transition depends on the layer."""
    return 2


@njit(cache=True, inline="always")
def thermal_next(k, F, i, y, u, v, w, p, t):
    """Eq. 6.8: point-mass battery, losses I^2 R(theta) minus the cooling power."""
    return y + (u * u * resistance_at(y, p, t) - v) * p[P_DT] * p[P_INV_HEAT_CAP]


# --- section 6.6: engine state y = x_ice (Table 6.16) ---------------------------------------
# y = 0: off; y = 1: on (delivering power in the last stage); y = 1 + j: has idled j seconds.
# While no EGU power is needed the engine idles (idle fuel) until it has idled t_idle,min
# seconds, then it is off (no fuel); any EGU power > 0 puts it to "on" (a start from "off").

@njit(cache=True, inline="always")
def _startstop_pg(F, i, u, w, p):
    pb = F[0, i] * u - p[P_R] * u * u
    return pb, max(w[0] - pb, 0.0)


@njit(cache=True, inline="always")
def startstop_cost(k, F, i, y, u, v, w, p, t):
    pb, pg = _startstop_pg(F, i, u, w, p)
    idling = (y > 0.5) & (y < p[P_T_IDLE] + 0.5)
    fr = _fuel_rate(pg, p, t)
    fr = fr if pg > 0.0 else (p[P_FUEL_ZERO] if idling else 0.0)
    c = (fr + p[P_BETA] * u * u * 1e-5) * p[P_DT]
    ok = (u >= F[1, i]) & (u <= F[2, i]) & (pb <= w[1] + p[P_SURPLUS]) & (pg <= p[P_EGU_MAX])
    return c if ok else np.inf


@njit(cache=True, inline="always")
def startstop_next(k, F, i, y, u, v, w, p, t):
    pb, pg = _startstop_pg(F, i, u, w, p)
    idling = (y > 0.5) & (y < p[P_T_IDLE] + 0.5)
    off = 0.0 if not idling else y + 1.0
    return 1.0 if pg > 0.0 else off


@njit(cache=True, inline="always")
def startstop_class(k, F, i, u, v, w, p, t):
    """0: infeasible from every engine state; 1: the EGU delivers power (cost and next state
    "on" do not depend on the engine state); 2: no EGU power (idle or off: depends on it)."""
    pb, pg = _startstop_pg(F, i, u, w, p)
    ok = (u >= F[1, i]) & (u <= F[2, i]) & (pb <= w[1] + p[P_SURPLUS]) & (pg <= p[P_EGU_MAX])
    return 0 if not ok else (1 if pg > 0.0 else 2)


# --- section 6.3.2: two-speed gearbox, the gear as the second control v (0 or 1) -------------
# W[k] = (P_aux + P_dc,lo, P_aux + P_dc,hi) of gear 1 followed by those of gear 2 (+inf where
# a gear cannot serve the stage: speed above n_max, torque above the envelope).

@njit(cache=True, inline="always")
def gear_cost(k, F, i, y, u, v, w, p, t):
    g = np.uint64(2) if v > 0.5 else np.uint64(0)
    pb = F[0, i] * u - p[P_R] * u * u
    pg = max(w[g] - pb, 0.0)
    c = (_fuel_rate(pg, p, t) + p[P_BETA] * u * u * 1e-5) * p[P_DT]
    ok = (u >= F[1, i]) & (u <= F[2, i]) & (pb <= w[g + 1] + p[P_SURPLUS]) & (pg <= p[P_EGU_MAX])
    return c if ok else np.inf


@njit(cache=True, inline="always")
def gear_next(k, F, i, y, u, v, w, p, t):
    """No secondary state (one layer): the gear is chosen per stage, without shift costs."""
    return y
