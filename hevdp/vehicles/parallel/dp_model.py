"""The parallel-hybrid bus as numba code for the DP engine (``hevdp.dp``): state SOC, control
battery current I; the gear and the engine's clutch (on/off) are chosen per stage inside the
cost (static minimisation, ``powertrain.best_gear``; ``MODEL``, one-state engine) or, with a
start cost and/or a gear-shift cost, are a second, discrete state of the layered engine
(``START``: engine off/on; ``GEAR``: the gear, or the (gear, engine) pair).

Per stage k the lowest fuel rate over the gears is tabulated over the machines' DC power q on
a uniform grid of ``TABLE_POINTS`` nodes from t.q_lo[k] to t.q_hi[k] (t.fuel[k, c], c the
table of the stage: one, or engine off / on with a start cost); the cost interpolates it at
q = U_oc I - R I^2 - P_aux. A battery power up to p.surplus above the highest q the drivetrain
takes is dissipated (a braking resistor), so that "engine off" is reachable on a current grid
(as the series bus's start/stop study, 6.6); a node next to an inadmissible one makes its cell
inadmissible.

Stage cost: fuel (l) + beta I^2 / 1e5 dt (eq. 6.4); +inf outside the battery's limits or the
table. Features per SOC: (U_oc, most negative, largest admissible current).

params p: ``ParallelParams``; tables t: ``ParallelTables``; exogenous W[k] = (q_lo, q_hi) (the
range the Python side bounds the currents with; the numba functions read the named tables).
Parameters and tables are built in ONE place, ``build_parameters``.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

from ...dp.model import ModelSpec
from ..ocv_table import ocv_at

N_FEATURES = 3
OCV_TABLE_POINTS = 2001
TABLE_POINTS = 257


class ParallelParams(NamedTuple):
    """Scalar parameters of the parallel bus's DP model (SI units, fuel in litres)."""

    r: float               # battery resistance, ohm
    imax_dis: float        # largest discharge current, A
    imax_ch: float         # largest charge current, A
    umin: float            # lowest terminal voltage, V
    uocmax: float          # highest terminal voltage (charging), V
    dt: float              # stage length, s
    beta: float            # current weight of eq. 6.4 (cost objective), l / (A^2 s) * 1e5
    aux: float             # electric auxiliaries, W
    surplus: float         # dissipable battery surplus power, W
    start_cost: float      # fuel equivalent of one engine start, l (layered models)
    shift_cost: float      # fuel equivalent of one gear change, l (``GEAR``)


class ParallelTables(NamedTuple):
    """Tables of the parallel bus's DP model (float64)."""

    ocv: np.ndarray        # (OCV_TABLE_POINTS,) U_oc on a uniform SOC grid over [0, 1], V
    q_lo: np.ndarray       # (N,) machines' DC power at the first fuel-table node, W
    q_inv_dq: np.ndarray   # (N,) 1 / the table's power step, 1/W
    q_hi: np.ndarray       # (N,) machines' DC power at the last node (highest admissible), W
    fuel: np.ndarray       # (N, C, TABLE_POINTS) fuel rate per stage, table c and q node, l/s
    layer_gear: np.ndarray  # (C,) int64: gear (0-based) of table c; -1: the best gear per stage
    layer_engine: np.ndarray  # (C,) int64: engine of table c: 0 off, 1 on; -1: runs when it must


@njit(cache=True)
def features(x, p, t, out):
    u = ocv_at(x, t)
    r = p.r
    out[0] = u
    out[1] = -min(p.imax_ch, max((p.uocmax - u) / r, 0.0))
    out[2] = min(p.imax_dis, max((u - p.umin) / r, 0.0))


@njit(cache=True, inline="always")
def fuel_at(k, q, p, t, c):
    """Fuel rate (l/s) at machine DC power q in table c of stage k; +inf outside it, beyond
    the dissipable surplus, or in a cell next to an inadmissible node."""
    top = t.q_hi[k]
    if q > top + p.surplus:
        return np.inf
    n = t.fuel.shape[2]
    if q >= top:                       # the top node exactly (its own value, not a neighbour's)
        return t.fuel[k, c, n - 1]
    pos = (q - t.q_lo[k]) * t.q_inv_dq[k]
    if pos < 0.0:
        return np.inf
    m = int(pos)
    if m > n - 2:
        m = n - 2
    f = pos - m
    a = t.fuel[k, c, m]
    b = t.fuel[k, c, m + 1]
    if f <= 0.0:
        return a
    if f >= 1.0:
        return b
    if a == np.inf or b == np.inf:
        return np.inf
    return a + f * (b - a)


@njit(cache=True, inline="always")
def cost(k, F, i, u, w, p, t):
    if u < F[1, i] or u > F[2, i]:
        return np.inf
    q = F[0, i] * u - p.r * u * u - p.aux
    fr = fuel_at(k, q, p, t, 0)
    return (fr + p.beta * u * u * 1e-5) * p.dt


# --- engine start cost: layer y = engine state (0 off, 1 on), second control v = command ------
# Off: no fuel, no engine torque (table 0); on: the engine runs, delivering torque or idling
# with the clutch open at its idle rate (table 1). A start (y = 0, v = 1) costs p.start_cost
# litres. The next engine state is the command.

@njit(cache=True, inline="always")
def start_cost(k, F, i, y, u, v, w, p, t):
    if u < F[1, i] or u > F[2, i]:
        return np.inf
    q = F[0, i] * u - p.r * u * u - p.aux
    on = v > 0.5
    fr = fuel_at(k, q, p, t, 1 if on else 0)
    start = p.start_cost if (on and y < 0.5) else 0.0
    return (fr + p.beta * u * u * 1e-5) * p.dt + start


@njit(cache=True, inline="always")
def start_next(k, F, i, y, u, v, w, p, t):
    return 1.0 if v > 0.5 else 0.0


@njit(cache=True, inline="always")
def start_class(k, F, i, u, v, w, p, t):
    """1: engine off (cost and next state the same from both layers); 2: on (a start from off)."""
    return 2 if v > 0.5 else 1


@njit(cache=True, inline="always")
def start_next_of_class(k, c, y, v, w, p, t):
    """``start_next`` per transition class (it depends on the engine command v alone)."""
    return 1.0 if v > 0.5 else 0.0


@njit(cache=True, inline="always")
def start_current_range(k, F, i, y, v, w, p, t):
    return F[1, i], F[2, i]


# --- gear-shift cost: layer y = (gear, engine state) of the last stage, v = the stage's ------
# Table c = int(v) of the stage is that of gear t.layer_gear[c] with the engine
# t.layer_engine[c] (off / on as ``start_cost``, or -1: it runs when it must, one table per
# gear). A change of gear (y -> v) costs p.shift_cost litres, except in the first stage (the
# initial gear is free: the DP chooses it), a start (engine 0 -> 1) p.start_cost (the engine
# starts off, as ``start_cost``). The next layer is v. No resets: a shift's cost depends on
# the last gear.

@njit(cache=True, inline="always")
def gear_cost(k, F, i, y, u, v, w, p, t):
    if u < F[1, i] or u > F[2, i]:
        return np.inf
    q = F[0, i] * u - p.r * u * u - p.aux
    c = int(v)
    b = int(y)
    fr = fuel_at(k, q, p, t, c)
    shift = p.shift_cost if (t.layer_gear[c] != t.layer_gear[b]) and k > 0 else 0.0
    start = p.start_cost if t.layer_engine[c] > t.layer_engine[b] else 0.0
    return (fr + p.beta * u * u * 1e-5) * p.dt + shift + start


@njit(cache=True, inline="always")
def gear_next(k, F, i, y, u, v, w, p, t):
    return v


MODEL = ModelSpec(features=features, cost=cost, n_features=N_FEATURES)
# layered engine: layer y = engine off/on, second control v = engine command
START = ModelSpec(features=features, cost=start_cost, n_features=N_FEATURES, next=start_next,
                  control_range=start_current_range, reset_class=start_class, next_of_class=start_next_of_class)
# layered engine: layer y = (gear, engine) of the last stage, second control v = this stage's
GEAR = ModelSpec(features=features, cost=gear_cost, n_features=N_FEATURES, next=gear_next,
                 control_range=start_current_range, y_next_independent_of_x=True)


def build_parameters(bus, demand, dt_s: float, beta: float, surplus_W: float, start_cost_L: float | None = None,
                     shift_cost_L: float | None = None):
    """Parameters (``ParallelParams``), tables (``ParallelTables``) and exogenous W of the
    model for a parallel bus and its per-stage demand (``powertrain.parallel_demand``).
    ``shift_cost_L`` None: the best gear per stage in each table (``cost``, ``start_cost``); a
    number: one table per gear (and engine state), that shift cost (``gear_cost``).
    ``start_cost_L`` None: the engine on only when it must; a number: an off and an on table
    (per gear) and that start cost. Table c = layer c = gear * engines + engine state."""
    from .powertrain import best_gear, operating_points, power_range_W

    b = bus.battery
    P = ParallelParams(r=b.resistance_ohm, imax_dis=b.max_discharge_C * b.capacity_Ah,
                       imax_ch=b.max_charge_C * b.capacity_Ah, umin=b.voltage_min_V, uocmax=b.ocv_max_V, dt=dt_s,
                       beta=beta, aux=bus.aux_power_W, surplus=surplus_W,
                       start_cost=0.0 if start_cost_L is None else start_cost_L,
                       shift_cost=0.0 if shift_cost_L is None else shift_cost_L)
    ocv = b.ocv_V(np.linspace(0.0, 1.0, OCV_TABLE_POINTS))
    lo, hi = power_range_W(bus, demand)
    lo = np.minimum(lo, hi - 1.0)          # a one-point range (standstill): a 1 W wide table
    q = lo[:, None] + (hi - lo)[:, None] * np.linspace(0.0, 1.0, TABLE_POINTS)[None, :]
    q[:, -1] = hi                          # the top node exactly (engine off, electric drive)
    modes = (None,) if start_cost_L is None else (0, 1)
    gears = (None,) if shift_cost_L is None else tuple(range(bus.gearbox.n_gears))
    layers = [(g, m) for g in gears for m in modes]
    fuel = np.stack([best_gear(bus, demand, q, m)[0] if g is None else operating_points(bus, demand, g, q, m).fuel_L_per_s
                     for g, m in layers], axis=1)
    code = lambda a: np.array([-1 if x is None else x for x in a], dtype=np.int64)   # noqa: E731
    T = ParallelTables(ocv=ocv, q_lo=lo, q_inv_dq=(TABLE_POINTS - 1) / (hi - lo), q_hi=hi,
                       fuel=np.ascontiguousarray(fuel), layer_gear=code([g for g, _ in layers]),
                       layer_engine=code([m for _, m in layers]))
    return P, T, np.column_stack([lo, hi])
