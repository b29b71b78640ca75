"""Operating strategies with the battery temperature (thesis 6.5): DP over SOC x battery
temperature with battery current and cooling power as controls, for the two resistance models
of Fig. 6.25 and several coefficients of performance; Table 6.15 and Fig. 6.27."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from ..config.loader import LoadedScenario
from ..errors import ConfigError
from ..models import battery_thermal as bt
from ..runner.cases import Case
from ..runner.sweep import CaseOrder, run_sweep, trajectory_paths
from ..vehicles import case_setup
from ..vehicles.series.multistate import build_thermal_problem, solve_two_state
from ..vehicles.series.powertrain import balance_residual, evaluate
from ..vehicles.soc import controls_for
from . import thesis_values as thesis
from .tail import finish

# Table 6.15 of the thesis (fuel in litres; the other cycles' values are withheld)
THESIS_TABLE_6_15 = {(r["cycle"], r["resistance_model"], r["cop"]): r["fuel_L"] for r in thesis.rows("6.15")}


def activation_energy(case: Case) -> float:
    """E_a of the case's resistance model (J/mol; 0 for a constant resistance). The kernels of
    a thermal case depend on it (E_a = 0: the cost shared by every temperature layer), so it is
    also the key of the sweep's order (``CaseOrder``)."""
    th = case.scenario.study.thermal
    return th.activation_energy_J_per_mol if th.resistance_model == "temperature" else 0.0


def thermal_case(case: Case, base_dir: Path):
    """One (cycle, resistance model, COP) run (in a worker)."""
    sc = case.scenario
    th = sc.study.thermal
    _battery_only(sc.vehicle.storage, "")
    bus, cc = case_setup(sc, base_dir)
    b = bus.battery
    ea = activation_energy(case)
    tf = th.temperature_final_C
    prob = build_thermal_problem(
        bus, cc.demand, controls_for(sc, bus), np.asarray(th.cooling_powers_kW) * 1e3, th.cop, ea,
        sc.study.soc0, sc.study.soc_final, sc.solver.soc_final_tolerance,
        (th.temperature_min_C, th.temperature_max_C), th.temperature_step_K, th.temperature0_C,
        None if tf is None else (tf - th.temperature_final_tol_K, tf + th.temperature_final_tol_K),
        cc.cycle.dt_s, soc_bounds=(sc.study.soc_min, sc.study.soc_max))
    res = solve_two_state(sc, prob)
    fin = res.final
    temp = fin.y
    r = bt.resistance_ohm(b.resistance_ohm, temp[:-1], ea)
    cool = fin.control2
    sig = evaluate(bus, cc.demand, fin.x, fin.control, resistance_ohm=r,
                   extra_aux_W=bt.cooling_electrical_power_W(cool, th.cop))
    dt = cc.cycle.dt_s
    fuel = float(np.sum(sig.fuel_rate_L_per_s) * dt)
    row = {
        "cycle": cc.name, "resistance_model": th.resistance_model, "cop": th.cop, "fuel_L": fuel,
        "temperature_max_C": float(temp.max()), "temperature_min_C": float(temp.min()),
        "temperature_final_C": float(temp[-1]), "temperature_mean_C": float(temp.mean()),
        "soc_final": float(fin.x[-1]), "cooling_heat_kWh": float(cool.sum() * dt / 3.6e6),
        "cooling_electric_kWh": float(cool.sum() * dt / th.cop / 3.6e6),
        "battery_loss_kWh": float(sig.battery_loss_W.sum() * dt / 3.6e6),
        "cost_objective": fin.cost, "runtime_s": res.runtime_s, "iterations": len(res.iterations),
        "n_states": fin.grids.n, "n_layers": prob.layers.n, "n_controls": prob.controls.size * prob.controls2.size,
        "transitions": res.transitions, "bounds": int(sum(s.bounds for s in res.iterations)),
        "balance_residual_max": float(np.max(balance_residual(sig))),
        "feasible": True,
    }
    n = fin.control.size
    traj = pd.DataFrame({
        "time_s": cc.cycle.time_s[:n], "speed_kmh": cc.cycle.speed_mps[:n] * 3.6,
        "soc": fin.x[:-1], "temperature_C": temp[:-1], "battery_current_A": fin.control,
        "cooling_power_kW": cool / 1e3, "battery_resistance_ohm": r,
        "battery_loss_kW": sig.battery_loss_W / 1e3, "egu_power_kW": sig.egu_power_W / 1e3,
        "fuel_rate_L_per_h": sig.fuel_rate_L_per_s * 3600,
        "demand_power_kW": (bus.aux_power_W + cc.demand.dc_power_lo_W) / 1e3,
        "wheel_power_kW": cc.demand.wheel_power_W / 1e3,
    })
    return row, traj


def table_6_15(summary: pd.DataFrame) -> str:
    lines = ["# Table 6.15: fuel with the battery temperature as a state (20-30 degC)", "",
             "| cycle | internal resistance | COP | fuel ours (l) | fuel thesis (l) | T max (degC) | "
             "cooling heat (kWh) | battery loss (kWh) |", "|---|---|---|---|---|---|---|---|"]
    for _, r in summary.sort_values(["cycle", "resistance_model", "cop"]).iterrows():
        th = THESIS_TABLE_6_15.get((r["cycle"], r["resistance_model"], float(r["cop"])))
        lines.append(f"| {r['cycle']} | {'const.' if r['resistance_model'] == 'constant' else 'f(theta)'} | "
                     f"{r['cop']:g} | {r['fuel_L']:.3f} | {'%.3f' % th if th else '[withheld]'} | "
                     f"{r['temperature_max_C']:.2f} | {r['cooling_heat_kWh']:.3f} | {r['battery_loss_kWh']:.3f} |")
    return "\n".join(lines) + "\n"


def _battery_only(storage: str, where: str) -> None:
    if storage != "battery":
        raise ConfigError(f"{where}vehicle.storage: the thermal study models a battery, got {storage}")


def run_thermal(ls: LoadedScenario, out: Path, only, progress, warn=print, jobs: int | None = None) -> pd.DataFrame:
    sc = ls.scenario
    _battery_only(sc.vehicle.storage, f"{ls.path}: ")
    # the two resistance models' kernels compile side by side on a cold kernel cache
    cases, summary, failures = run_sweep(ls, thermal_case, out, only, jobs, progress, warn,
                                         CaseOrder(kernel=activation_energy))

    def files() -> dict[str, str]:
        text = table_6_15(summary)
        return {"tables/table_6_15.md": text, "answer.md": text}

    def plots() -> None:
        from ..plots import thermal as tplots   # matplotlib: only where figures are drawn
        tplots.figure_6_27(summary, trajectory_paths(out, cases), out / "plots")

    return finish(ls, out, cases, summary, failures, files=files, plots=plots)
