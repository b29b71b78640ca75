"""The series-hybrid balance (eq. 3.3) as numba code for the DP engine.

The models (``ModelSpec`` objects at the end, built on by ``hevdp.vehicles.series.problems`` and
``hevdp.vehicles.series.multistate``) share one parameter and table layout:

* ``SOC`` / ``SOC_VMIN``: state SOC, control I_bat (sections 6.1-6.4, one-state engine);
* ``THERMAL``: states SOC and battery temperature, controls I_bat and cooling power
                (section 6.5, eq. 6.7-6.9, layered engine);
* ``STARTSTOP``: states SOC and the engine state x_ice of Table 6.16, control I_bat
                (section 6.6, layered engine, discrete layers);
* ``GEAR``: state SOC, controls I_bat and the gear of a two-speed gearbox (6.3.2, one layer).

params p: ``SeriesParams``; tables t: ``SeriesTables`` (the OCV table, uniform in SOC on
[0, 1]; the fuel-rate table, uniform in EGU power; for the thermal model the resistance table,
uniform in temperature, and the fuel-rate floor); exogenous W[k] = (P_aux + P_dc,lo,
P_aux + P_dc,hi). Features per SOC: (U_oc, most negative admissible current, largest admissible
current) at the constant resistance p.r.

Stage cost: fuel (l) over the stage plus the optional current weight beta * I^2 / 1e5 * dt
(eq. 6.4). +inf when the EGU would have to exceed P_EGU,max or absorb power, or the current is
outside the battery's limits. At P_EGU = 0 the fuel rate is p.fuel_zero (the idle rate: engine
idling; 0: engine off). p.surplus: battery power beyond the demand that may be dissipated (a
braking resistor) so that "EGU off" is reachable on a current grid (0 in sections 6.1-6.5).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

from ...vector_width import target_has_avx512dq
from ...dp.model import ModelSpec
from ..ocv_table import ocv_at

N_FEATURES = 3
CHORD_CELLS = 512   # the reach of fuel_rate_chord_table, in cells of the fuel table's power grid
TABLE_MAX_POINTS = 2**31 - 1   # the longest power table _power_table's 32-bit cell index can address
INT32_INDEX = not target_has_avx512dq()   # _power_table's cell index: int32 or uint64


class SeriesParams(NamedTuple):
    """Scalar parameters of the series_dp models (SI units)."""

    r: float               # battery resistance R_BAT at 20 deg C, ohm
    egu_max: float         # P_EGU,max (electrical), W
    fuel_inv_dp: float     # 1 / power step of the fuel-rate table, 1/W
    imax_dis: float        # largest discharge current, A
    imax_ch: float         # largest charge current, A
    umin: float            # lowest terminal voltage, V
    uocmax: float          # highest terminal voltage (charging), V
    dt: float              # stage length, s
    beta: float = 0.0      # current weight of eq. 6.4 (cost objective), l / (A^2 s) * 1e5
    fuel_zero: float = 0.0  # fuel rate at P_EGU = 0 (idle rate; 0: engine off), l/s
    surplus: float = 0.0   # dissipable battery surplus power, W
    rt_y0: float = 0.0     # thermal: temperature of the resistance table's first entry, deg C
    rt_inv_dy: float = 1.0  # thermal: 1 / temperature step of the resistance table, 1/K
    inv_heat_cap: float = 0.0  # thermal: 1 / (battery mass * specific heat), K/J
    inv_cop: float = 0.0   # thermal: 1 / COP of the cooling
    t_idle: float = 0.0    # start/stop: t_idle,min in stages
    chord_cells: float = float(CHORD_CELLS)  # the reach of the fuel_chord slopes, in fuel table cells


class SeriesTables(NamedTuple):
    """Tables of the series_dp models (1-D float64)."""

    ocv: np.ndarray        # U_oc on a uniform SOC grid over [0, 1], V
    fuel: np.ndarray       # fuel rate on a uniform EGU power grid from 0 (step 1 / fuel_inv_dp), l/s
    fuel_floor: np.ndarray  # thermal: fuel_rate_floor_table(fuel) (one dummy entry otherwise)
    fuel_chord: np.ndarray  # fuel_rate_chord_table(fuel_floor), slopes l/s per W (as fuel_floor)
    resistance: np.ndarray  # thermal: R_BAT(theta) from rt_y0, step 1 / rt_inv_dy (one dummy entry otherwise)


@njit(cache=True)
def soc_features(x, p, t, out):
    u = ocv_at(x, t)
    r = p.r
    out[0] = u
    out[1] = -min(p.imax_ch, max((p.uocmax - u) / r, 0.0))
    out[2] = min(p.imax_dis, max((u - p.umin) / r, 0.0))


@njit(cache=True, inline="always")
def _power_table(pg, tab, p):
    """Linear interpolation at EGU power pg >= 0 in the table tab on the fuel table's power
    grid (p.fuel_inv_dp, tab's length; clamped at its top). Where numba compiles for a CPU
    without AVX-512DQ (``INT32_INDEX``) the cell index goes through a 32-bit integer: double
    <-> int32 conversions are AVX instructions (``vcvttpd2dq``, ``vcvtdq2pd``), double <->
    uint64 ones AVX-512DQ only, and with a uint64 index the node loop stayed scalar on AVX2
    CPUs (``docs/engine.md``); on AVX-512 the uint64 index measured a little faster. The same
    value to the bit either way: the index and the fraction are exact."""
    pos = min(pg * p.fuel_inv_dp, tab.shape[0] - 1.000001)
    if INT32_INDEX:   # a constant of the compile (the target's features key numba's cache)
        mi = np.int32(pos)   # 0 <= pos < the table's length <= TABLE_MAX_POINTS: in range, exact
        m = np.uint64(mi)    # unsigned indices: no wraparound test, so the gathers vectorise
        f = pos - mi
    else:
        m = np.uint64(pos)
        f = pos - m
    return tab[m] + f * (tab[m + np.uint64(1)] - tab[m])


@njit(cache=True, inline="always")
def _fuel_rate(pg, p, t):
    """Fuel rate (l/s) at EGU power pg >= 0 (table lookup; p.fuel_zero at exactly 0)."""
    fr = _power_table(pg, t.fuel, p)
    return fr if pg > 0.0 else p.fuel_zero


def fuel_rate_floor_table(fuel_table) -> np.ndarray:
    """The largest nondecreasing table below the fuel-rate table: entry m is the smallest rate
    at table powers m, m + 1, ... Its linear interpolant lies below the fuel rate's at every
    power (each is a convex combination of node values, entry by entry smaller) and does not
    decrease with power, so at the smallest EGU power of an interval it bounds the fuel rate
    over the whole interval (``cost_floor``). For a monotone fuel table (the EGU's optimal
    operating line) it is the table itself. Numerics, not physics."""
    f = np.asarray(fuel_table, dtype=float)
    return np.minimum.accumulate(f[::-1])[::-1].copy()


def fuel_rate_chord_table(floor_table, fuel_inv_dp: float, cells: int = CHORD_CELLS) -> np.ndarray:
    """Slopes (l/s per W) below the fuel-rate floor: entry m is the smallest of the slope of
    cell m and the chords from node m + 1 to the nodes m + 2 .. m + 1 + ``cells``, so the floor
    lies above the line through its value at any power p of cell m with that slope, for powers
    up to p + ``cells`` cells (piecewise linear: between nodes above the chords' line, in cell m
    its own slope). Nonnegative (the floor does not decrease). For ``cost_floor``."""
    f = np.asarray(floor_table, dtype=float)
    n = f.size
    out = np.append(np.diff(f), 0.0)
    ch = np.full(n, np.inf)
    for ell in range(1, cells + 1):
        ch[1:n - ell] = np.minimum(ch[1:n - ell], (f[1 + ell:] - f[1:n - ell]) / ell)
    out[:n - 1] = np.minimum(out[:n - 1], ch[1:])
    return np.maximum(out, 0.0) * fuel_inv_dp


@njit(cache=True, inline="always")
def _fuel_rate_floor(pg, p, t):
    """A lower bound of ``_fuel_rate`` at every power >= pg >= 0 (``fuel_rate_floor_table``,
    t.fuel_floor; the idle rate p.fuel_zero counts when pg is 0)."""
    fr = _power_table(pg, t.fuel_floor, p)
    return fr if pg > 0.0 else min(fr, p.fuel_zero)


@njit(cache=True, inline="always")
def cost_floor(ocv, r, pd, ua, ub, p, t):
    """A line below the stage cost (fuel + current weight, feasibility ignored) over every
    battery current in [ua, ub] at OCV ``ocv``, resistance ``r`` and DC demand ``pd`` (W) the
    EGU and battery serve, as its values (at ua, at ub). At ub: the battery power P_b = U_oc I -
    R I^2 is concave, largest at the current of [ua, ub] nearest its peak U_oc / 2R, where the
    EGU power pd - P_b is smallest; the fuel-rate floor does not decrease with the EGU power; the
    current weight is smallest at the current nearest 0. The line rises towards ua when the
    peak lies at or beyond ub and the EGU power is positive over [ua, ub]: the EGU power is
    convex in I, so at least its tangent at ub, pd - P_b(ub) + (ub - I) (U_oc - 2 R ub), and the
    fuel-rate floor lies above the chord from its value at the smallest power with the slope of
    ``fuel_rate_chord_table`` (valid over p.chord_cells cells). For the layered engine's branch
    and bound (``thermal_cost_lb``, ``gear_cost_lb``). Branch-free (inlined); the peak as ocv
    times 0.5 / r, so that in a node loop at one resistance the division is done once, not per
    node (a node's peak may move by an ulp, which moves P_b by far less than the bound test's
    tolerance)."""
    up = min(max(ocv * (0.5 / r), ua), ub)
    pb = ocv * up - r * up * up
    pg = max(pd - pb, 0.0)
    uz = min(max(0.0, ua), ub)
    cb = (_fuel_rate_floor(pg, p, t) + p.beta * uz * uz * 1e-5) * p.dt
    top = t.fuel_floor.shape[0] - 1.000001
    pos = min(pg * p.fuel_inv_dp, top)
    m = np.uint64(pos)
    pa = (pd - (ocv * ua - r * ua * ua)) * p.fuel_inv_dp    # the largest EGU power, in cells
    ok = (up == ub) & (pg > 0.0) & (pa <= min(pos + p.chord_cells, top))
    rise = t.fuel_chord[m] * max(ocv - 2.0 * r * ub, 0.0) * (ub - ua) * p.dt
    return cb + (rise if ok else 0.0), cb


@njit(cache=True, inline="always")
def soc_cost(k, F, i, u, w, p, t):
    """Eq. 6.4 over one stage: fuel plus the current weight (l); +inf where infeasible."""
    return soc_cost_finish(soc_cost_shared(k, F, i, u, w, p, t), u, p.beta, p)


@njit(cache=True, inline="always")
def soc_cost_shared(k, F, i, u, w, p, t):
    """The part of ``soc_cost`` the current weight p.beta does not change: the fuel rate
    (l/s); +inf where the transition is infeasible (the battery's current limits, no surplus
    battery power, P_EGU,max). Branch-free so that the engine's inner loop over states
    vectorises."""
    pb = F[0, i] * u - p.r * u * u
    pg = max(w[0] - pb, 0.0)
    ok = (u >= F[1, i]) & (u <= F[2, i]) & (pb <= w[1] + p.surplus) & (pg <= p.egu_max)
    fr = _fuel_rate(pg, p, t)
    return fr if ok else np.inf


@njit(cache=True, inline="always")
def soc_cost_finish(s, u, beta, p):
    """``soc_cost`` from its shared part s at the current weight beta: (fuel rate +
    beta I^2 / 1e5) dt, eq. 6.4 (+inf where s is). The family kernel evaluates the shared
    part once for every beta of a cost study (``ModelSpec.family_parameter``)."""
    return (s + beta * u * u * 1e-5) * p.dt


@njit(cache=True, inline="always")
def soc_cost_vmin(k, F, i, u, w, p, t):
    """``soc_cost`` with the floor w[2] on the terminal voltage U_oc - R I: the motors'
    voltage-dependent envelope (6.3.1, Table 6.3) as a constraint on state and control, so
    the DP sees what a low storage voltage costs (W[k] = (P_lo, P_hi, U_min,k))."""
    c = soc_cost(k, F, i, u, w, p, t)
    return c if F[0, i] - p.r * u >= w[2] else np.inf


@njit(cache=True, inline="always")
def soc_current_range(k, F, i, y, v, w, p, t):
    """Admissible battery currents at a SOC (for the layered engine): the battery's current
    and voltage limits at the constant resistance (features 1 and 2), a superset of the
    currents with a finite ``soc_cost``, ``gear_cost`` or ``startstop_cost``."""
    return F[1, i], F[2, i]


# --- section 6.5: battery temperature y (deg C) and cooling power v (W) -------------------

@njit(cache=True, inline="always")
def resistance_at(y, p, t):
    """R_BAT(theta) from the resistance table (uniform in temperature, built from
    ``battery_thermal.resistance_ohm``; a lookup, not exp(), so that the loops vectorise)."""
    pos = (y - p.rt_y0) * p.rt_inv_dy
    pos = min(max(pos, 0.0), t.resistance.shape[0] - 1.000001)
    m = np.uint64(pos)
    return t.resistance[m] + (pos - m) * (t.resistance[m + np.uint64(1)] - t.resistance[m])


@njit(cache=True, inline="always")
def thermal_cost(k, F, i, y, u, v, w, p, t):
    r = resistance_at(y, p, t)
    ocv = F[0, i]
    pb = ocv * u - r * u * u
    p_cool_el = v * p.inv_cop                  # eq. 6.9, added to the auxiliaries
    pg = max(w[0] + p_cool_el - pb, 0.0)
    c = (_fuel_rate(pg, p, t) + p.beta * u * u * 1e-5) * p.dt
    ut = ocv - r * u                              # terminal voltage
    ok = (u <= p.imax_dis) & (-u <= p.imax_ch) & (ut >= p.umin) & (ut <= p.uocmax) \
        & (pb <= w[1] + p_cool_el + p.surplus) & (pg <= p.egu_max)
    return c if ok else np.inf


@njit(cache=True, inline="always")
def thermal_cost_lb(k, F, i, y, ua, ub, v, w, p, t):
    """A line below ``thermal_cost`` over every current in [ua, ub], its values (at ua, at ub)
    (``cost_floor`` at R(theta), the cooling's electrical power added to the demand), for the
    layered engine's branch and bound."""
    return cost_floor(F[0, i], resistance_at(y, p, t), w[0] + v * p.inv_cop, ua, ub, p, t)


@njit(cache=True, inline="always")
def thermal_current_range(k, F, i, y, v, w, p, t):
    """Interval of battery currents that can have a finite ``thermal_cost`` at OCV F[0, i],
    temperature y and cooling power v (a superset, widened by 1e-6 A). The battery power
    P_b(I) = U_oc I - R I^2 is concave; the conditions are I within its limits, the terminal
    voltage U_oc - R I within [U_min, U_oc,max], P_b >= P_dc,lo + P_cool,el - P_EGU,max (the
    EGU's maximum: between the roots) and P_b <= P_dc,hi + P_cool,el (+ surplus) (no surplus
    battery power: below the lower root, used when the upper root lies beyond the limits).
    Branch-free: an inlined function with early returns kept the kernel's node loop from
    vectorising (docs/dev/notes.md)."""
    r = resistance_at(y, p, t)
    ocv = F[0, i]
    pc = v * p.inv_cop
    lo = max(-p.imax_ch, (ocv - p.uocmax) / r)
    hi = min(p.imax_dis, (ocv - p.umin) / r)
    disc_max = ocv * ocv - 4.0 * r * (w[0] + pc - p.egu_max)
    sq = np.sqrt(max(disc_max, 0.0))
    lo = max(lo, (ocv - sq) / (2.0 * r))
    hi = min(hi, (ocv + sq) / (2.0 * r))
    disc_dem = ocv * ocv - 4.0 * r * (w[1] + pc + p.surplus)
    sq = np.sqrt(max(disc_dem, 0.0))
    cut = (disc_dem >= 0.0) & ((ocv + sq) / (2.0 * r) > hi)
    hi = min(hi, (ocv - sq) / (2.0 * r)) if cut else hi
    m = 1e-6 + 1e-9 * (abs(lo) + abs(hi))
    empty = disc_max < 0.0        # the EGU cannot cover the demand at any current
    return (1.0 if empty else lo - m), (-1.0 if empty else hi + m)


@njit(cache=True, inline="always")
def thermal_next(k, F, i, y, u, v, w, p, t):
    """Eq. 6.8: point-mass battery, losses I^2 R(theta) minus the cooling power."""
    return y + (u * u * resistance_at(y, p, t) - v) * p.dt * p.inv_heat_cap


# --- section 6.6: engine state y = x_ice (Table 6.16) ---------------------------------------
# y = 0: off; y = 1: on (delivering power in the last stage); y = 1 + j: has idled j seconds.
# While no EGU power is needed the engine idles (idle fuel) until it has idled t_idle,min
# seconds, then it is off (no fuel); any EGU power > 0 puts it to "on" (a start from "off").

@njit(cache=True, inline="always")
def _startstop_pg(F, i, u, w, p):
    pb = F[0, i] * u - p.r * u * u
    return pb, max(w[0] - pb, 0.0)


@njit(cache=True, inline="always")
def startstop_cost(k, F, i, y, u, v, w, p, t):
    pb, pg = _startstop_pg(F, i, u, w, p)
    idling = (y > 0.5) & (y < p.t_idle + 0.5)
    fr = _fuel_rate(pg, p, t)
    fr = fr if pg > 0.0 else (p.fuel_zero if idling else 0.0)
    c = (fr + p.beta * u * u * 1e-5) * p.dt
    ok = (u >= F[1, i]) & (u <= F[2, i]) & (pb <= w[1] + p.surplus) & (pg <= p.egu_max)
    return c if ok else np.inf


@njit(cache=True, inline="always")
def startstop_next(k, F, i, y, u, v, w, p, t):
    pb, pg = _startstop_pg(F, i, u, w, p)
    idling = (y > 0.5) & (y < p.t_idle + 0.5)
    off = 0.0 if not idling else y + 1.0
    return 1.0 if pg > 0.0 else off


@njit(cache=True, inline="always")
def startstop_next_of_class(k, c, y, v, w, p, t):
    """``startstop_next`` per transition class: on (1) after EGU power (class 1); without it
    (class 2) the idle timer counts on, and an engine past its idle time (or off) is off (0)."""
    idling = (y > 0.5) & (y < p.t_idle + 0.5)
    off = 0.0 if not idling else y + 1.0
    return 1.0 if c == 1 else off


@njit(cache=True, inline="always")
def startstop_class(k, F, i, u, v, w, p, t):
    """0: infeasible from every engine state; 1: the EGU delivers power (cost and next state
    "on" do not depend on the engine state); 2: no EGU power (idle or off: depends on it)."""
    pb, pg = _startstop_pg(F, i, u, w, p)
    ok = (u >= F[1, i]) & (u <= F[2, i]) & (pb <= w[1] + p.surplus) & (pg <= p.egu_max)
    return 0 if not ok else (1 if pg > 0.0 else 2)


# --- section 6.3.2: two-speed gearbox, the gear as the second control v (0 or 1) -------------
# W[k] = (P_aux + P_dc,lo, P_aux + P_dc,hi) of gear 1 followed by those of gear 2 (+inf where
# a gear cannot serve the stage: speed above n_max, torque above the envelope).

@njit(cache=True, inline="always")
def gear_cost(k, F, i, y, u, v, w, p, t):
    g = np.uint64(2) if v > 0.5 else np.uint64(0)
    pb = F[0, i] * u - p.r * u * u
    pg = max(w[g] - pb, 0.0)
    c = (_fuel_rate(pg, p, t) + p.beta * u * u * 1e-5) * p.dt
    ok = (u >= F[1, i]) & (u <= F[2, i]) & (pb <= w[g + 1] + p.surplus) & (pg <= p.egu_max)
    return c if ok else np.inf


@njit(cache=True, inline="always")
def gear_cost_lb(k, F, i, y, ua, ub, v, w, p, t):
    """A line below ``gear_cost`` over every current in [ua, ub], its values (at ua, at ub)
    (``cost_floor`` in the demand of gear v), for the layered engine's branch and bound."""
    g = np.uint64(2) if v > 0.5 else np.uint64(0)
    return cost_floor(F[0, i], p.r, w[g], ua, ub, p, t)


# --- the models ------------------------------------------------------------------------------

SOC = ModelSpec(features=soc_features, cost=soc_cost, n_features=N_FEATURES,
                family_parameter="beta", cost_shared=soc_cost_shared, cost_finish=soc_cost_finish)
SOC_VMIN = ModelSpec(features=soc_features, cost=soc_cost_vmin, n_features=N_FEATURES)   # with a terminal-voltage floor per stage (6.3.1)
THERMAL = ModelSpec(
    features=soc_features, cost=thermal_cost, n_features=N_FEATURES, next=thermal_next,
    control_range=thermal_current_range, cost_lower_bound=thermal_cost_lb,
    y_next_independent_of_x=True,   # eq. 6.8: the heating depends on I and theta, not on the SOC
)   # cost_independent_of_y: set per problem (a constant resistance, E_a = 0)
STARTSTOP = ModelSpec(features=soc_features, cost=startstop_cost, n_features=N_FEATURES, next=startstop_next,
                      control_range=soc_current_range, reset_class=startstop_class,
                      next_of_class=startstop_next_of_class)
# no secondary state (one layer, the default next y): the gear is chosen per stage, without
# shift costs
GEAR = ModelSpec(features=soc_features, cost=gear_cost, n_features=N_FEATURES, control_range=soc_current_range,
                 cost_lower_bound=gear_cost_lb, y_next_independent_of_x=True)
