"""Operating and life-cycle costs of the cost-optimal operating strategies (thesis 6.4,
eq. 6.5, 6.6, Fig. 6.21, Tables 6.11, 6.13, 6.14).

Inputs are the per-driving-cycle results of one operating strategy: fuel consumption (L), cyclic
battery aging and brake wear (fractions of one component's life, ``hevdp.models.aging``), plus the
calendric aging per cycle. Money is in EUR per driving cycle (operating costs) and kEUR over the
vehicle's life (life-cycle costs). Components are bought whole: the number of batteries and brake
sets is the total wear rounded up (6.4.2), the first (original) component included.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

NOMINAL_VOLTAGE_V = 360.0   # battery energy E_BAT = C_BAT * 360 V (project assumption, docs/aging.md)
BRAKE_SET_EUR = 5000.0      # c_comp,brake (6.4.3)
WHOLE_UNIT_REL_TOL = 1e-9   # wear within this of an integer counts as that integer (round-off)


def battery_energy_kWh(capacity_Ah: float, nominal_voltage_V: float = NOMINAL_VOLTAGE_V) -> float:
    """Energy content E_BAT of the battery (eq. 6.5): capacity_Ah * nominal_voltage_V / 1000."""
    if not capacity_Ah > 0 or not nominal_voltage_V > 0:
        raise ValueError("capacity_Ah and nominal_voltage_V must be positive")
    return capacity_Ah * nominal_voltage_V / 1000.0


def whole_units(total_wear: float, rel_tol: float = WHOLE_UNIT_REL_TOL) -> int:
    """Number of components needed for a total wear (6.4.2): ceil(total_wear), whole units.

    1.95 -> 2, 2.0 -> 2, 2.01 -> 3. Floating-point noise within ``rel_tol`` of an integer
    (e.g. N * (1 / N) = 1.0000000000000002) does not buy an extra unit. Zero wear -> 0.
    """
    if not total_wear >= 0 or not math.isfinite(total_wear):
        raise ValueError(f"total wear must be a finite non-negative number, got {total_wear}")
    return int(math.ceil(total_wear - rel_tol * max(1.0, total_wear)))


@dataclass(frozen=True)
class OperatingCosts:
    """Operating costs c_op of one driving cycle (EUR), split as in Tables 6.13/6.14."""

    fuel_EUR: float
    battery_EUR: float
    brake_EUR: float

    @property
    def total_EUR(self) -> float:
        return self.fuel_EUR + self.battery_EUR + self.brake_EUR


def operating_costs_per_cycle(fuel_L: float, cyclic_aging: float, fuel_EUR_per_L: float,
                              battery_EUR_per_kWh: float, battery_energy_kWh: float,
                              calendric_aging: float = 0.0, brake_wear: float = 0.0,
                              brake_set_EUR: float = BRAKE_SET_EUR) -> OperatingCosts:
    """Operating costs c_op of one driving cycle (6.4.1, Fig. 6.21; Tables 6.13/6.14).

    fuel: c_fuel * f_c; battery: (cyclic + calendric aging) * c_bat * E_BAT; brakes:
    brake wear * c_comp,brake. With the defaults (no calendric aging, no brake wear) this is the
    c_op of Fig. 6.21/6.22: fuel costs plus cyclic aging costs, scaled linearly (not whole
    batteries). Tables 6.13/6.14 include calendric aging and brake wear.
    """
    for name, v in (("fuel_L", fuel_L), ("cyclic_aging", cyclic_aging),
                    ("calendric_aging", calendric_aging), ("brake_wear", brake_wear)):
        if v < 0:
            raise ValueError(f"{name} must not be negative")
    return OperatingCosts(
        fuel_EUR=fuel_L * fuel_EUR_per_L,
        battery_EUR=(cyclic_aging + calendric_aging) * battery_EUR_per_kWh * battery_energy_kWh,
        brake_EUR=brake_wear * brake_set_EUR,
    )


@dataclass(frozen=True)
class LifeCycleCosts:
    """Life-cycle costs c_life (eq. 6.6) and the component counts behind them."""

    n_cycles: float            # N_CYC over the vehicle life
    battery_wear_total: float  # (cyclic + calendric aging per cycle) * N_CYC, in batteries
    brake_wear_total: float    # brake wear per cycle * N_CYC, in brake sets
    n_batteries: int           # N_BAT = ceil(battery_wear_total)
    n_brakes: int              # N_BRAKE = ceil(brake_wear_total)
    fuel_kEUR: float           # N_CYC * c_fuel * f_c
    battery_kEUR: float        # N_BAT * c_bat * E_BAT
    brake_kEUR: float          # N_BRAKE * c_comp,brake

    @property
    def total_kEUR(self) -> float:
        return self.fuel_kEUR + self.battery_kEUR + self.brake_kEUR


def life_cycle_costs(fuel_L: float, cyclic_aging: float, brake_wear: float, n_cycles: float,
                     fuel_EUR_per_L: float, battery_EUR_per_kWh: float, battery_energy_kWh: float,
                     calendric_aging: float = 0.0,
                     brake_set_EUR: float = BRAKE_SET_EUR) -> LifeCycleCosts:
    """Life-cycle costs (eq. 6.5 without brakes, eq. 6.6 with them), in kEUR.

    c_life = N_CYC c_fuel f_c + N_BAT c_bat E_BAT + N_BRAKE c_comp,brake, with
    N_BAT = ceil(N_CYC (cyclic + calendric aging per cycle)) and
    N_BRAKE = ceil(N_CYC * brake wear per cycle): only whole batteries and brake sets are
    bought (6.4.2), the original ones included. ``brake_wear = 0`` gives eq. 6.5.

    Parameters: per-driving-cycle fuel_L (L), cyclic_aging, calendric_aging and brake_wear
    (fractions of one component's life), n_cycles = N_CYC over the vehicle life
    (``aging.n_driving_cycles``), prices in EUR/L, EUR/kWh and EUR per brake set,
    battery_energy_kWh = E_BAT (``battery_energy_kWh(capacity_Ah)``).
    """
    if n_cycles < 0:
        raise ValueError("n_cycles must not be negative")
    for name, v in (("fuel_L", fuel_L), ("cyclic_aging", cyclic_aging),
                    ("calendric_aging", calendric_aging), ("brake_wear", brake_wear)):
        if v < 0:
            raise ValueError(f"{name} must not be negative")
    battery_wear = n_cycles * (cyclic_aging + calendric_aging)
    brake_wear_total = n_cycles * brake_wear
    n_bat = whole_units(battery_wear)
    n_brk = whole_units(brake_wear_total)
    return LifeCycleCosts(
        n_cycles=n_cycles,
        battery_wear_total=battery_wear,
        brake_wear_total=brake_wear_total,
        n_batteries=n_bat,
        n_brakes=n_brk,
        fuel_kEUR=n_cycles * fuel_EUR_per_L * fuel_L / 1000.0,
        battery_kEUR=n_bat * battery_EUR_per_kWh * battery_energy_kWh / 1000.0,
        brake_kEUR=n_brk * brake_set_EUR / 1000.0,
    )


CURRENT_WEIGHT_SCALE = 1e-5  # eq. 6.4: beta * I_BAT^2 / 10^5, with the fuel term in L/s (docs/aging.md)


def current_weight_unit_bound(rows, capacity_Ah: float, duration_s: float, current_max_A: float,
                              current_min_A: float, full_cycles: float = 1500.0) -> float:
    """Largest scale k of the fuel term of eq. 6.4 (fuel rate in units of which 1 L/s = k) that a
    table of cost-optimal results can come from. ``rows``: (beta, fuel_L, constant-model cyclic
    aging) per weight, all for one cycle and capacity, SOC_0 = SOC_f.

    Derivation (no model of the bus needed). With Q = sum(I^2 dt) / 10^5, each row minimises
    k F + beta Q over the same feasible set, so for beta_i < beta_j (optimality of row j against
    the trajectory of row i) k (F_j - F_i) <= beta_j (Q_i - Q_j). The constant-throughput
    aging gives the charge throughput Z = sum(|I| dt) = 2 * full_cycles * aging * 3600 * C_BAT.
    SOC_0 = SOC_f splits Z evenly into charge and discharge, so Q <= (I_max + |I_min|) Z / (2e5);
    Cauchy-Schwarz gives Q >= Z^2 / (T 10^5). Hence k <= beta_j (Q_i,max - Q_j,min) / (F_j - F_i)
    for every pair with F_j > F_i; the minimum over the pairs is returned (inf if none)."""
    pts = sorted((float(b), float(f), float(a)) for b, f, a in rows)
    z = [2.0 * full_cycles * a * 3600.0 * capacity_Ah for _, _, a in pts]
    q_max = [0.5 * (current_max_A + abs(current_min_A)) * zi / 1e5 for zi in z]
    q_min = [zi * zi / (duration_s * 1e5) for zi in z]
    k = math.inf
    for i in range(len(pts)):
        for j in range(i + 1, len(pts)):
            df = pts[j][1] - pts[i][1]
            if pts[j][0] > pts[i][0] and df > 0:
                k = min(k, pts[j][0] * (q_max[i] - q_min[j]) / df)
    return k
