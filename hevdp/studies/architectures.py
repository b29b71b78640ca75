"""Comparison of vehicle architectures (docs/architectures.md): the fuel-optimal DP of each
vehicle file in ``study.architectures.vehicles`` on the scenario's cycles, every vehicle with
the scenario's battery (equal battery), the scenario's solver, objective and SOC targets. One
table (fuel, hydrogen, energy and diesel equivalent per 100 km, battery throughput) and one
figure (energy per 100 km, battery throughput)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from ..config.loader import LoadedScenario, load_scenario_data
from ..cycles import resolve_cycles
from ..errors import InfeasibleError, VehicleCannotFollowCycle
from ..io.parquet import write_parquet
from ..vehicles import build_bus, case_cycle, solve_case
from .tail import finish


def vehicle_scenario(ls: LoadedScenario, vehicle_file: str) -> LoadedScenario:
    """The scenario with its vehicle replaced by ``vehicle_file`` (relative to the scenario's
    folder or the bundled configs/) and the scenario's battery section."""
    raw = ls.scenario.model_dump(mode="json")
    raw["vehicle"] = {"base": vehicle_file, "battery": raw["vehicle"]["battery"]}
    raw["study"]["kind"] = "reference"
    raw["sweep"] = {}
    return load_scenario_data(raw, ls.path)


def throughput_Ah(current_A: np.ndarray, dt_s: float) -> float:
    """Charge through the battery, both directions: sum |I| dt, Ah."""
    return float(np.sum(np.abs(current_A)) * dt_s / 3600.0)


def source_operation(signals, dt_s: float, fuel_energy_kWh_: float) -> dict:
    """Operating figures of the fuel converter (EGU, engine or fuel cell): share of the time it
    delivers power, its mean power then, and its energy-weighted efficiency (delivered energy /
    LHV energy of its fuel)."""
    power = getattr(signals, "egu_power_W", None)
    if power is None:
        power = signals.engine_power_W
    on = power > 0
    delivered_kWh = float(np.sum(np.clip(power, 0.0, None)) * dt_s / 3.6e6)
    return {"source_on_share": float(np.mean(on)),
            "source_mean_power_on_kW": float(np.mean(power[on]) / 1e3) if on.any() else 0.0,
            "source_efficiency": delivered_kWh / fuel_energy_kWh_ if fuel_energy_kWh_ > 0 else float("nan")}


def fuel_energy_kWh(bus, fuel_L: float) -> float:
    """LHV energy of a case's fuel: diesel litres of the EGU or engine; for the fuel-cell bus its
    hydrogen, whose ``fuel_L`` is the diesel equivalent at its ``egu`` alias's diesel."""
    src = getattr(bus, "egu", None) or bus.engine
    return fuel_L * src.fuel_density_kg_per_L * src.fuel_lhv_J_per_kg / 3.6e6


def comparison_table(rows: pd.DataFrame) -> str:
    lines = ["# Vehicle architectures at equal battery: fuel-optimal DP (docs/architectures.md)", "",
             "Fuel: diesel litres, for the fuel cell the diesel equivalent of its hydrogen (equal LHV energy); "
             "energy: LHV of the diesel or hydrogen.", "",
             "| cycle | architecture | vehicle | fuel (l) | hydrogen (kg) | energy (kWh/100 km) | "
             "diesel equivalent (l/100 km) | battery throughput (Ah) | throughput (Ah/km) | SOC_f |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for _, r in rows.iterrows():
        if not r["feasible"]:
            lines.append(f"| {r['cycle']} | {r['architecture']} | {r['vehicle']} | infeasible | | | | | | |")
            continue
        h2 = r.get("hydrogen_kg", np.nan)
        lines.append(f"| {r['cycle']} | {r['architecture']} | {r['vehicle']} | {r['fuel_L']:.3f} | "
                     f"{'' if not np.isfinite(h2) else f'{h2:.3f}'} | {r['energy_kWh_per_100km']:.1f} | "
                     f"{r['fuel_L_per_100km']:.2f} | {r['battery_throughput_Ah']:.1f} | "
                     f"{r['battery_throughput_Ah'] / r['length_km']:.2f} | {r['soc_final']:.4f} |")
    return "\n".join(lines) + "\n"


def comparison_figure(rows: pd.DataFrame, path: Path) -> None:
    from ..plots import style
    from ..plots.common import save

    with style.context():
        ok = rows[rows["feasible"]]
        cycles = list(dict.fromkeys(ok["cycle"]))
        archs = list(dict.fromkeys(ok["architecture"]))
        fig, axes = style.subplots(1, 2, figsize=style.size("page", 0.4), layout="constrained")
        w = 0.8 / max(len(archs), 1)
        for a, arch in enumerate(archs):
            sub = ok[ok["architecture"] == arch].set_index("cycle")
            x = np.arange(len(cycles)) + (a - (len(archs) - 1) / 2) * w
            for ax, col in zip(axes, ("energy_kWh_per_100km", "battery_throughput_Ah")):
                ax.bar(x, [sub[col].get(c, np.nan) for c in cycles], w, label=arch)
        for ax, lab in zip(axes, ("fuel energy, LHV (kWh/100 km)", "battery throughput (Ah)")):
            ax.set_xticks(np.arange(len(cycles)), [style.cycle_name(c) for c in cycles])
            ax.set_ylabel(lab)
        axes[0].legend()
        fig.suptitle("Vehicle architectures at equal battery, fuel-optimal DP")
        save(fig, path)


def run_architectures(ls: LoadedScenario, out: Path, only, progress, warn=print, jobs: int | None = None) -> pd.DataFrame:
    sc = ls.scenario
    names = resolve_cycles(sc, only, warn)
    files = sc.study.architectures.vehicles
    rows, total = [], len(files) * len(names)
    for vf in files:
        vls = vehicle_scenario(ls, vf)
        vsc = vls.scenario
        bus = build_bus(vsc.vehicle, vls.base_dir)
        for name in names:
            row = {"cycle": name, "architecture": vsc.vehicle.architecture, "vehicle": vsc.vehicle.name,
                   "vehicle_file": vf, "capacity_Ah": vsc.vehicle.battery.capacity_Ah}
            try:
                cc = case_cycle(bus, name, vsc.cycle.dt_s, vsc.cycle.repetitions)
                row["cycle"] = cc.name
                res = solve_case(vsc, bus, cc)
            except (InfeasibleError, VehicleCannotFollowCycle) as exc:   # a row, not the end of the study
                warn(f"{vf}, {name}: {exc}")
                rows.append(row | {"feasible": False, "reason": str(exc)})
                continue
            s = res.summary()
            e_kWh = fuel_energy_kWh(bus, res.fuel_L)
            rows.append(row | {"feasible": True, "reason": "", "fuel_L": res.fuel_L,
                               "fuel_L_per_100km": s["fuel_L_per_100km"], "length_km": s["length_km"],
                               "hydrogen_kg": s.get("hydrogen_kg", np.nan), "energy_kWh": e_kWh,
                               "energy_kWh_per_100km": 100.0 * e_kWh / s["length_km"],
                               "soc_final": s["soc_final"], "runtime_s": s["runtime_s"],
                               "battery_throughput_Ah": throughput_Ah(res.signals.battery_current_A, cc.cycle.dt_s),
                               "brake_energy_kWh": s["brake_energy_kWh"]}
                        | source_operation(res.signals, cc.cycle.dt_s, e_kWh))
            h2 = f" ({s['hydrogen_kg']:.3f} kg hydrogen)" if "hydrogen_kg" in s else ""
            progress(f"{vsc.vehicle.name}, {cc.name}: {res.fuel_L:.3f} l{h2}", len(rows) / total)
            write_parquet(pd.DataFrame(rows), out / "summary.parquet", ls.to_yaml())   # after each run
    df = pd.DataFrame(rows)
    write_parquet(df, out / "summary.parquet", ls.to_yaml())

    def files() -> dict[str, str]:
        text = comparison_table(df)
        return {"tables/architectures.md": text, "answer.md": text}

    def plots() -> None:
        if df["feasible"].any():
            comparison_figure(df, out / "plots" / "architectures.png")

    # an infeasible vehicle is a row of the table, not a failure of the study
    return finish(ls, out, [], df, [], files=files, plots=plots)
