"""Operating strategies for the engine-generator unit (thesis 6.6): the engine state x_ice of
Table 6.16 (off, on, idling for 1..t_idle,min seconds) as a discrete second state next to the
SOC; sweep of the minimum idle time; the two limits of 6.6.1 (engine off whenever not needed,
engine always idling) from the one-state DP; Figs. 6.29 and 6.30 and a table."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from ..config.loader import LoadedScenario
from ..config.schema import Scenario
from ..io.parquet import write_parquet
from ..runner.cases import Case
from ..runner.sweep import CaseOrder, cycle_stages, run_sweep
from ..vehicles import case_setup
from ..vehicles.series.multistate import build_startstop_problem, solve_two_state
from ..vehicles.series.powertrain import balance_residual, evaluate
from ..vehicles.series.problems import solve_case
from ..vehicles.soc import controls_for
from .tail import finish


def surplus_W(sc: Scenario, bus, U: np.ndarray) -> float:
    """Dissipable battery surplus: the configured value, or one current step at the maximum OCV
    (the largest mismatch a current grid leaves when the battery alone serves the demand)."""
    s = sc.study.start_stop.surplus_W
    if s is not None:
        return float(s)
    step = float(np.max(np.diff(U))) if U.size > 1 else 0.0
    return step * bus.battery.ocv_max_V


def engine_counts(y: np.ndarray, egu_power_W: np.ndarray, t_idle_stages: int) -> dict:
    """Starts, idle and off stages of an engine-state trajectory (layer values, N + 1)."""
    yk = np.rint(y).astype(int)
    starts = int(np.sum((yk[:-1] == 0) & (yk[1:] == 1)))
    idling = (yk[:-1] >= 1) & (yk[:-1] <= t_idle_stages) & (egu_power_W <= 0)
    off = (egu_power_W <= 0) & ~idling
    return {"n_starts": starts, "idle_stages": int(idling.sum()), "off_stages": int(off.sum())}


def startstop_case(case: Case, base_dir: Path):
    sc = case.scenario
    ss = sc.study.start_stop
    bus, cc = case_setup(sc, base_dir)
    U = controls_for(sc, bus)
    dt = cc.cycle.dt_s
    sur = surplus_W(sc, bus, U)
    prob = build_startstop_problem(bus, cc.demand, U, ss.t_idle_min_s, sc.study.soc0, sc.study.soc_final,
                                   sc.solver.soc_final_tolerance, dt, sur, ss.engine_final == "stopped",
                                   soc_bounds=(sc.study.soc_min, sc.study.soc_max))
    res = solve_two_state(sc, prob)
    fin = res.final
    n_idle = int(round(ss.t_idle_min_s / dt))
    yk = np.rint(fin.y[:-1]).astype(int)
    idle_rate = bus.egu.idle_fuel_rate_L_per_s
    zero_fuel = np.where((yk >= 1) & (yk <= n_idle), idle_rate, 0.0)
    sig = evaluate(bus, cc.demand, fin.x, fin.control, zero_power_fuel_L_per_s=zero_fuel)
    counts = engine_counts(fin.y, sig.egu_power_W, n_idle)
    fuel = float(np.sum(sig.fuel_rate_L_per_s) * dt)
    row = {"cycle": cc.name, "t_idle_min_s": float(ss.t_idle_min_s), "fuel_L": fuel, **counts,
           "engine_final": ss.engine_final, "surplus_W": sur,
           "dump_energy_kWh": float(np.sum(sig.dump_power_W) * dt / 3.6e6),
           "soc_final": float(fin.x[-1]), "cost_objective": fin.cost, "runtime_s": res.runtime_s,
           "iterations": len(res.iterations), "n_states": fin.grids.n, "n_layers": prob.layers.n,
           "transitions": res.transitions, "balance_residual_max": float(np.max(balance_residual(sig))),
           "feasible": True}
    n = fin.control.size
    traj = pd.DataFrame({
        "time_s": cc.cycle.time_s[:n], "speed_kmh": cc.cycle.speed_mps[:n] * 3.6, "soc": fin.x[:-1],
        "engine_state": yk, "battery_current_A": fin.control, "egu_power_kW": sig.egu_power_W / 1e3,
        "fuel_rate_L_per_h": sig.fuel_rate_L_per_s * 3600, "dump_power_kW": sig.dump_power_W / 1e3,
    })
    return row, traj


def one_state_limits(s2: Scenario, base_dir: Path) -> list[dict]:
    """The two limits of 6.6.1 by the one-state DP for the (single-cycle) scenario of a case:
    engine off whenever no EGU power is needed (no idle fuel; most starts) and engine always
    idling (idle fuel at P_EGU = 0; one start)."""
    bus, cc = case_setup(s2, base_dir)
    sur = surplus_W(s2, bus, controls_for(s2, bus))
    rows = []
    for limit, off in (("engine_off", True), ("always_idle", False)):
        res = solve_case(s2, bus, cc, engine_off_at_zero=off, surplus_W=sur)
        on = res.signals.egu_power_W > 0
        starts = int(on[0]) + int(np.sum(~on[:-1] & on[1:])) if off else 1
        rows.append({"cycle": cc.name, "limit": limit, "fuel_L": res.fuel_L, "n_starts": starts,
                     "runtime_s": res.result.runtime_s})
    return rows


def start_stop_table(summary: pd.DataFrame, limits: pd.DataFrame) -> str:
    lines = ["# Engine start/stop with a minimum idle time (thesis 6.6, Figs. 6.29/6.30)", "",
             "| cycle | t_idle,min (s) | starts | fuel (l) | idle (s) | off (s) |", "|---|---|---|---|---|---|"]
    for cyc, g in summary.groupby("cycle"):
        lim = limits[limits["cycle"] == cyc].set_index("limit")
        if "engine_off" in lim.index:
            r = lim.loc["engine_off"]
            lines.append(f"| {cyc} | limit: engine off when not needed | {r['n_starts']} | {r['fuel_L']:.3f} | | |")
        for _, r in g.sort_values("t_idle_min_s").iterrows():
            lines.append(f"| {cyc} | {r['t_idle_min_s']:g} | {r['n_starts']} | {r['fuel_L']:.3f} | "
                         f"{r['idle_stages']} | {r['off_stages']} |")
        if "always_idle" in lim.index:
            r = lim.loc["always_idle"]
            lines.append(f"| {cyc} | limit: always idling | {r['n_starts']} | {r['fuel_L']:.3f} | | |")
    return "\n".join(lines) + "\n"


def startstop_work(case: Case) -> float:
    """Expected work of a case (``CaseOrder``): its stages x its engine layers (off, on, idling
    for 1..t_idle,min steps)."""
    cyc = case.scenario.cycle
    return cycle_stages(case) * (case.scenario.study.start_stop.t_idle_min_s / cyc.dt_s + 2)


def run_start_stop(ls: LoadedScenario, out: Path, only, progress, warn=print, jobs: int | None = None) -> pd.DataFrame:
    cases, summary, failures = run_sweep(ls, startstop_case, out, only, jobs, progress, warn,
                                         CaseOrder(work=startstop_work))
    limits = None

    def files() -> dict[str, str]:   # with the one-state limits (always idling, never idling)
        nonlocal limits
        per_cycle = {}
        for c in cases:   # one scenario per cycle (the limits do not depend on t_idle,min)
            per_cycle.setdefault(str(c.scenario.cycle.name), c.scenario)
        limits = pd.DataFrame([r for s2 in per_cycle.values() for r in one_state_limits(s2, ls.base_dir)])
        write_parquet(limits, out / "limits.parquet", ls.to_yaml())
        text = start_stop_table(summary, limits)
        return {"tables/start_stop.md": text, "answer.md": text}

    def plots() -> None:
        from ..plots import start_stop as splots   # matplotlib: only where figures are drawn
        splots.figures_6_29_6_30(summary, limits, out / "plots")

    return finish(ls, out, cases, summary, failures, files=files, plots=plots)
