"""Sizing of the energy sources (thesis 6.2): for each battery capacity the minimum EGU power
for which the fuel-optimal DP is feasible (bisection on feasibility), masses of battery and
EGU scaled with size (Tables 5.4, 5.6), and the fuel at that size (Fig. 6.5, 6.6). On another
architecture the source is the one its ``source_power_key`` names (the parallel bus: the
engine, scaled as its vehicle file does); a vehicle that cannot follow the cycle at a size
counts as infeasible there."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from ..config.loader import LoadedScenario, apply_overrides
from ..config.schema import Scenario
from ..errors import InfeasibleError, VehicleCannotFollowCycle
from ..runner.cases import Case
from ..runner.sweep import run_sweep
from ..vehicles import architecture_of, case_setup, solve_case
from .search import smallest_feasible
from .tail import finish


def _source_key(sc: Scenario) -> str:
    """The config key of the sized source's power (P_EGU,max on the series bus)."""
    return architecture_of(sc.vehicle).source_power_key


def _feasible(sc: Scenario, base_dir: Path, p_kW: float):
    """(feasible, fuel_L) of the scenario with the source power (P_EGU,max) = p_kW."""
    s2 = apply_overrides(sc, {_source_key(sc): float(p_kW)}, origin="sizing bisection")
    try:
        bus, cc = case_setup(s2, base_dir)
        return True, solve_case(s2, bus, cc).fuel_L
    except (InfeasibleError, VehicleCannotFollowCycle):
        return False, float("nan")


def min_source_power(sc: Scenario, base_dir: Path) -> tuple[float, float, int]:
    """The smallest rated power of the source (P_EGU,max on the series bus; ``_source_key``)
    for which the fuel-optimal DP is feasible, by bisection (``smallest_feasible``): (power in
    kW within the tolerance, fuel there, DP runs)."""
    z = sc.study.sizing
    lo, hi = z.source_power_min_kW, z.source_power_max_kW
    ok, fuel = _feasible(sc, base_dir, hi)
    if not ok:
        raise InfeasibleError(f"infeasible even with {_source_key(sc)} = {hi:g} kW (raise study.sizing.source_power_max_kW)")
    ok_lo, fuel_lo = _feasible(sc, base_dir, lo)
    if ok_lo:
        return lo, fuel_lo, 2
    fuels = {hi: fuel}

    def feasible(p_kW: float) -> bool:
        ok, fuels[p_kW] = _feasible(sc, base_dir, p_kW)
        return ok

    p, runs = smallest_feasible(feasible, lo, hi, z.tolerance_kW)
    return p, fuels[p], runs + 2


def sizing_case(case: Case, base_dir: Path):
    sc = case.scenario
    try:
        bus, cc = case_setup(sc, base_dir)
    except VehicleCannotFollowCycle:   # the vehicle file's source is too small: the demand at the largest size
        top = apply_overrides(sc, {_source_key(sc): float(sc.study.sizing.source_power_max_kW)},
                              origin="sizing: the demand at the largest source")
        bus, cc = case_setup(top, base_dir)
    dc = architecture_of(bus).source_demand_W(bus, cc)
    row = {"cycle": cc.name, "capacity_Ah": sc.vehicle.battery.capacity_Ah,
           "peak_demand_kW": float(np.max(dc) / 1e3),                       # limit of a tiny battery (6.2.2)
           # limit of a huge battery: the mean demand with full recuperation (net of braking)
           "mean_demand_kW": float(np.mean(dc) / 1e3)}
    p, fuel, runs = min_source_power(sc, base_dir)
    return row | {"p_egu_min_kW": p, "fuel_L": fuel, "dp_runs": runs, "feasible": True}, None


def pareto_table(sc: Scenario, summary: pd.DataFrame) -> str:
    """The Pareto set of the energy sources: per cycle and capacity the minimum source power,
    its fuel and the demand bounds; with component prices the cost-optimal pair."""
    z = sc.study.sizing
    lines = ["# Pareto set of the energy sources (thesis 6.2): minimum EGU power per battery capacity", "",
             "| cycle | capacity (Ah) | P_EGU,min (kW) | fuel (l) | peak demand (kW) | mean demand (kW) |" +
             (" component costs (EUR) |" if z.source_price_EUR_per_kW and z.battery_price_EUR_per_kWh else ""),
             "|---|---|---|---|---|---|" + ("---|" if z.source_price_EUR_per_kW and z.battery_price_EUR_per_kWh else "")]
    best = {}
    for _, r in summary.sort_values(["cycle", "capacity_Ah"]).iterrows():
        line = (f"| {r['cycle']} | {r['capacity_Ah']:g} | {r['p_egu_min_kW']:.1f} | {r['fuel_L']:.3f} | "
                f"{r['peak_demand_kW']:.1f} | {r['mean_demand_kW']:.1f} |")
        if z.source_price_EUR_per_kW and z.battery_price_EUR_per_kWh:
            cost = r["p_egu_min_kW"] * z.source_price_EUR_per_kW + r["capacity_Ah"] * sc.vehicle.battery.voltage_nominal_V / 1e3 * z.battery_price_EUR_per_kWh
            line += f" {cost:.0f} |"
            if r["cycle"] not in best or cost < best[r["cycle"]][0]:
                best[r["cycle"]] = (cost, r["capacity_Ah"], r["p_egu_min_kW"])
        lines.append(line)
    for cyc, (cost, cap, p) in best.items():
        lines.append(f"\nCost-optimal pair for {cyc}: {cap:g} Ah with {p:.1f} kW ({cost:.0f} EUR).")
    return "\n".join(lines) + "\n"


def run_sizing_sources(ls: LoadedScenario, out: Path, only, progress, warn=print, jobs: int | None = None) -> pd.DataFrame:
    sc = ls.scenario
    cases, summary, failures = run_sweep(ls, sizing_case, out, only, jobs, progress, warn)

    def plots() -> None:
        from ..plots import sizing as splots   # matplotlib: only where figures are drawn
        splots.sizing_figures(summary, out / "plots")

    return finish(ls, out, cases, summary, failures, files=lambda: {"tables/pareto_sources.md": pareto_table(sc, summary)},
                  plots=plots, needs_every_case=True)
