"""Cost-optimal operating strategies (thesis 6.4): DP runs over (cycle, battery capacity,
beta) with the objective of eq. 6.4, then battery aging (rainflow + two cyclic models,
calendric aging), brake wear and life-cycle costs (eq. 6.5, 6.6).

The DP runs depend only on (cycle, capacity, beta); prices, operating hours and life spans
only re-evaluate the stored rows (``life_cycle``), so a price study costs nothing once the
sweep is done. The betas of one (cycle, capacity) run together in a worker: beta changes the
stage cost but not what is feasible, so their IDPs' full-grid passes share one backward
recursion (``cost_cases``); the results are those of each case alone.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from ..config.loader import LoadedScenario
from ..config.schema import CostStudyConfig
from ..errors import InfeasibleError
from ..io.parquet import write_parquet
from ..io.text import write_text_atomic
from ..models import aging
from ..models.costs import battery_energy_kWh, life_cycle_costs
from ..runner.cases import Case
from ..runner.sweep import CaseGroups, run_sweep
from ..vehicles import case_setup, solve_case, solve_family_cases
from ..vehicles.case import cycle_power_characteristics
from .tail import finish


def cyclic_models(c: CostStudyConfig):
    return (aging.WoehlerAging(cycles_at_full_dod=c.cycle_life_full_dod, exponent=c.woehler_exponent),
            aging.ConstantThroughputAging(full_cycles=c.cycle_life_full_dod))


def cost_case(case: Case, base_dir: Path):
    """One (cycle, capacity, beta) DP run and its aging figures (runs in a worker)."""
    sc = case.scenario
    bus, cc = case_setup(sc, base_dir)
    try:
        res = solve_case(sc, bus, cc)
    except InfeasibleError as exc:
        res = exc
    return _case_result(sc, bus, cc, res)


def cost_cases(cases: list[Case], base_dir: Path) -> list:
    """The cases of one (cycle, capacity) with their betas (``cost_group``): the full-grid
    passes of their IDPs in one backward recursion (``fuel_optimal.solve_family_cases``: beta
    changes the stage cost, not what is feasible), bit for bit what ``cost_case`` gives each."""
    setups = [(c.scenario, *case_setup(c.scenario, base_dir)) for c in cases]
    results = solve_family_cases(setups)
    return [_case_result(sc, bus, cc, res) for (sc, bus, cc), res in zip(setups, results)]


def cost_group(case: Case) -> str:
    """The cases that share their first DP pass: the same assignments but for beta."""
    return repr(sorted((k, str(v)) for k, v in case.assignments.items() if k != "objective.beta"))


def _case_result(sc, bus, cc, res):
    """A case's summary row and trajectory from its DP result (or its InfeasibleError)."""
    duration = float(cc.cycle.time_s[-1] - cc.cycle.time_s[0])
    row = {
        "cycle": cc.name, "capacity_Ah": sc.vehicle.battery.capacity_Ah, "beta": sc.objective.beta,
        "duration_s": duration,
        "brake_energy_no_recup_kWh": cycle_power_characteristics(bus, cc.cycle)["brake_energy_kWh"],
        "battery_energy_kWh": battery_energy_kWh(sc.vehicle.battery.capacity_Ah, sc.vehicle.battery.voltage_nominal_V),
    }
    if isinstance(res, InfeasibleError):
        nan = float("nan")
        return row | {"feasible": False, "fuel_L": nan, "aging_cyclic_nonlinear": nan,
                      "aging_cyclic_constant": nan, "brake_energy_kWh": nan, "i_rms_A": nan,
                      "soc_final": nan, "runtime_s": nan, "reason": str(res)}, None
    nonlin, const = cyclic_models(sc.study.costs)
    soc = res.signals.soc
    s = res.summary()
    return row | {
        "feasible": True, "fuel_L": res.fuel_L,
        "aging_cyclic_nonlinear": aging.aging_per_trajectory(soc, nonlin),
        "aging_cyclic_constant": aging.aging_per_trajectory(soc, const),
        "brake_energy_kWh": s["brake_energy_kWh"],
        "i_rms_A": float(np.sqrt(np.mean(res.signals.battery_current_A ** 2))),
        "soc_final": s["soc_final"], "runtime_s": s["runtime_s"], "reason": "",
    }, res.trajectory()


COST_CASES = CaseGroups(one=cost_case, group=cost_group, run=cost_cases)


def life_cycle(summary: pd.DataFrame, c: CostStudyConfig) -> pd.DataFrame:
    """Optimum over beta of the life-cycle costs per (cycle, capacity, hours, prices)."""
    rows = []
    ok = summary[summary["feasible"].astype(bool)]
    for (cyc, cap), grp in ok.groupby(["cycle", "capacity_Ah"], sort=False):
        dur = float(grp["duration_s"].iloc[0])
        e_bat = float(grp["battery_energy_kWh"].iloc[0])
        # brake wear depends on the run only, not on hours or prices: once per run
        runs = [(r, 0.0 if not r["brake_energy_no_recup_kWh"] > 0 else aging.brake_wear_per_cycle(
                    r["brake_energy_kWh"], r["brake_energy_no_recup_kWh"], dur,
                    c.brake_life_years, c.brake_life_hours_per_year))  # a cycle that never brakes wears no brake
                for _, r in grp.iterrows()]
        for h in c.hours_per_year:
            n_cyc = aging.n_driving_cycles(h, c.life_years, dur)
            cal = aging.calendric_aging_per_cycle(dur, h, c.calendric_life_years)
            for pf in c.fuel_prices_EUR_per_L:
                for pb in c.battery_prices_EUR_per_kWh:
                    best = None
                    for r, bw in runs:
                        lcc = life_cycle_costs(r["fuel_L"], r["aging_cyclic_nonlinear"], bw, n_cyc, pf, pb, e_bat,
                                               calendric_aging=cal, brake_set_EUR=c.brake_set_EUR)
                        if best is None or lcc.total_kEUR < best[1].total_kEUR:
                            best = (r, lcc)
                    r, lcc = best
                    rows.append({
                        "cycle": cyc, "capacity_Ah": cap, "hours_per_year": h, "fuel_price_EUR_per_L": pf,
                        "battery_price_EUR_per_kWh": pb, "beta_opt": r["beta"], "n_cycles": n_cyc,
                        "aging_cyclic": r["aging_cyclic_nonlinear"], "aging_calendric": cal,
                        "battery_wear_total": lcc.battery_wear_total, "n_batteries": lcc.n_batteries,
                        "n_brakes": lcc.n_brakes, "fuel_L": r["fuel_L"], "fuel_kEUR": lcc.fuel_kEUR,
                        "battery_kEUR": lcc.battery_kEUR, "brake_kEUR": lcc.brake_kEUR, "total_kEUR": lcc.total_kEUR,
                    })
    return pd.DataFrame(rows)


def run_cost_optimal(ls: LoadedScenario, out: Path, only, progress, warn=print, jobs: int | None = None) -> pd.DataFrame:
    sc = ls.scenario
    cases, summary, failures = run_sweep(ls, COST_CASES, out, only, jobs, progress, warn)

    lc = None   # the life-cycle costs: files() computes them, plots() draws them (the tail's order)

    def files() -> dict[str, str]:   # the life-cycle costs and every table of 6.4 (the optimum over the sizes)
        nonlocal lc
        from . import cost_tables
        lc = life_cycle(summary, sc.study.costs)
        write_parquet(lc, out / "life_cycle.parquet", ls.to_yaml())
        cost_tables.write_all(summary, lc, sc.study.costs, out)
        write_answer(lc, sc.study.costs, out / "answer.md")
        return {}

    def plots() -> None:   # Figs. 6.20-6.23, one set per cycle
        from ..plots import costs as cplots
        for cyc in summary["cycle"].unique():
            cplots.figures(summary, lc, sc.study.costs, cyc, out / "plots")

    return finish(ls, out, cases, summary, failures, files=files, plots=plots, needs_every_case=True)


def write_answer(lc: pd.DataFrame, c: CostStudyConfig, path: Path) -> Path:
    """The study's answer: the life-cycle-optimal battery and beta per cycle and scenario."""
    lines = [f"# Life-cycle-optimal battery capacity and current weight ({c.life_years:g} years)", "",
             "| cycle | hours/year | fuel (EUR/l) | battery (EUR/kWh) | capacity (Ah) | beta | batteries | total (kEUR) |",
             "|---|---|---|---|---|---|---|---|"]
    keys = ["cycle", "hours_per_year", "fuel_price_EUR_per_L", "battery_price_EUR_per_kWh"]
    for _, g in lc.groupby(keys, sort=False):
        r = g.loc[g["total_kEUR"].idxmin()]
        lines.append(f"| {r['cycle']} | {r['hours_per_year']:g} | {r['fuel_price_EUR_per_L']:g} | "
                     f"{r['battery_price_EUR_per_kWh']:g} | {r['capacity_Ah']:g} | {r['beta_opt']:g} | "
                     f"{r['n_batteries']} | {r['total_kEUR']:.1f} |")
    return write_text_atomic(path, "\n".join(lines) + "\n")
