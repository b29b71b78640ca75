"""The fuel-cell hybrid bus behind the architecture seam (docs/architectures.md): DP against
exhaustive enumeration on a short cut of a cycle, the energy balance along the optimal
trajectory from the cycle's kinematics and the component maps (independent of the expression
that defines the traction power), the hydrogen from ADVISOR's raw table, clear errors for an
infeasible vehicle and for studies that do not apply."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from hevdp.config.loader import load_scenario_data
from hevdp.dp import StageGrids, solve
from hevdp.errors import InputError
from hevdp.models.tables import read_table
from hevdp.models.vehicle import GRAVITY_M_S2
from hevdp.vehicles import architecture_of, case_setup
from hevdp.vehicles.fuelcell import FuelCellBus, VehicleCannotFollowCycle, evaluate, fuel_cell_from_config, problem
from hevdp.vehicles.series import dp_model as sd

from conftest import brute_force_onestate, check_source_sizing, run_cost_study
from cli_harness import hevdp

ROOT = Path(__file__).resolve().parents[1]
RAW = ROOT / "hevdp" / "models" / "data" / "raw" / "advisor_FC_ANL50H2.csv"


def cut(tmp_path: Path, start: int, stop: int) -> Path:
    """Seconds start..stop of Braunschweig as a CSV (time from 0)."""
    d = np.loadtxt(ROOT / "cycles" / "braunschweig.csv", delimiter=",", skiprows=1)[start: stop + 1]
    d[:, 0] -= d[0, 0]
    p = tmp_path / f"bs_{start}_{stop}.csv"
    np.savetxt(p, d, delimiter=",", header="time_s,speed_kmh", comments="", fmt="%.4f")
    return p


def scenario(cycle: Path, vehicle: dict | None = None, **solver):
    raw = {"name": "f", "vehicle": {"base": "vehicles/fuelcell_bus.yaml", **(vehicle or {})},
           "cycle": {"name": str(cycle)}, "solver": {"method": "dp", **solver}}
    return load_scenario_data(raw, ROOT / "configs" / "x.yaml")


def raw_hydrogen_kg_per_s(power_W: np.ndarray, max_power_W: float) -> np.ndarray:
    """Hydrogen rate straight from ADVISOR's FC_ANL50H2 literals (fc_pwr_map, fc_fuel_map g/s),
    scaled by fc_pwr_scale = P_max / 50 kW; none at zero power (zero_power: shutdown)."""
    t = read_table(RAW, ("net_power_W", "hydrogen_g_per_s"))
    s = max_power_W / t["net_power_W"].max()
    h = np.interp(power_W, s * t["net_power_W"], s * t["hydrogen_g_per_s"]) / 1e3
    return np.where(power_W > 0, h, 0.0)


def test_dp_equals_brute_force(tmp_path):
    """5 stages of an acceleration; currents are whole multiples of 3600 C / 2048 (C = 40 Ah), so
    with a SOC grid of 1/2048 every reachable state is a node and the DP must equal the minimum
    over all 5^5 current sequences of the model's stage costs; the hydrogen of the optimum,
    recomputed by the numpy balance, is the DP's cost in kg."""
    unit = 3600.0 * 40.0 / 2048.0
    ls = scenario(cut(tmp_path, 52, 57), soc_step=1 / 2048, current_step_A=unit, current_min_A=-unit,
                  current_max_A=3 * unit)
    sc = ls.scenario.model_copy(update={"study": ls.scenario.study.model_copy(
        update={"soc0": 1740 / 2048, "soc_final": 1740 / 2048})})
    bus, cc = case_setup(sc, ls.base_dir)
    prob = replace(problem(sc, bus, cc), x_final_tol=1e-9, control_range=None)
    U, S = prob.controls, prob.shift
    assert prob.model is sd.SOC        # the series model, no kernel of its own
    assert U.size == 5 and np.allclose(S[0] * 2048, -U / unit)
    best, count = brute_force_onestate(prob, sd.soc_features, sd.soc_cost, sd.N_FEATURES)
    assert count > 5 and np.isfinite(best)
    sol = solve(prob, StageGrids.full(0.0, 1.0, 1 / 2048, prob.n_stages))
    assert sol.cost == pytest.approx(best, rel=1e-12, abs=1e-12)
    sig = evaluate(bus, cc, sol.x, sol.control)
    assert np.all(sig.egu_power_W > 0)     # the fuel cell runs in this acceleration: not a trivial case
    h2 = raw_hydrogen_kg_per_s(sig.egu_power_W, bus.fuel_cell.max_power_W).sum() * cc.cycle.dt_s
    assert sol.cost / bus.fuel_cell.litres_per_kg_hydrogen == pytest.approx(h2, rel=2e-4)


def test_energy_balance_closes_along_optimum(tmp_path):
    """Over 200 s of Braunschweig: fuel-cell and battery energy at the DC bus = change of kinetic
    energy + rolling and air resistance (from the cycle's speed samples) + motor, power-electronics
    and gearbox losses recomputed from the maps at the trajectory's operating points + brakes +
    auxiliaries + dump; the hydrogen equals ADVISOR's raw table at the fuel cell's powers."""
    ls = scenario(cut(tmp_path, 0, 200), soc_step=0.005, current_step_A=5.0)
    bus, cc = case_setup(ls.scenario, ls.base_dir)
    assert isinstance(bus, FuelCellBus)
    res = architecture_of(bus).solve(ls.scenario, bus, cc)
    s = res.signals
    dt = cc.cycle.dt_s
    m, pe, b, d = bus.motor, bus.pe, bus.body, bus.drive
    mass = bus.mass_kg
    v = cc.cycle.speed_mps
    vm = 0.5 * (v[1:] + v[:-1])
    force = mass * np.diff(v) / dt + b.rolling_resistance * mass * GRAVITY_M_S2 * (vm > 0) \
        + 0.5 * b.air_density_kg_m3 * b.drag_coefficient * b.frontal_area_m2 * vm ** 2
    pw = force * vm
    # recuperated wheel power: what the brakes do not take
    recup = np.where(pw < 0, -pw - s.brake_power_W, 0.0)
    assert np.all(recup >= -1e-6)
    shaft = np.where(pw > 0, pw / d.gear_efficiency, -recup * d.gear_efficiency)
    gb_loss = np.where(pw > 0, shaft - pw, recup - (-shaft))
    omega = vm / d.wheel_radius_m * d.gear_ratio
    n = omega * 30 / np.pi
    with np.errstate(divide="ignore", invalid="ignore"):
        torque = np.where(omega > 0, shaft / (m.count * omega), 0.0)
    on = np.abs(torque) > 1e-9
    mloss = np.where(on, m.loss_W(n, torque), 0.0)
    p_el = np.where(on, torque * omega + mloss, 0.0)           # per motor
    dc = np.where(p_el >= 0, pe.input_for_output_W(np.maximum(p_el, 0)), -pe.output_W(np.maximum(-p_el, 0)))
    dc = np.where(on, dc, 0.0)
    pe_loss = m.count * (dc - p_el)
    sources = np.sum(s.egu_power_W + s.battery_power_W) * dt
    losses = np.sum(m.count * mloss + pe_loss + gb_loss + s.brake_power_W + s.aux_power_W + s.dump_power_W) * dt
    kin = 0.5 * mass * (v[-1] ** 2 - v[0] ** 2)
    resist = np.sum((force - mass * np.diff(v) / dt) * vm) * dt
    assert sources - losses == pytest.approx(kin + resist, rel=1e-4)
    assert sources > 1e6 and np.sum(s.egu_power_W) * dt > 1e6   # megajoules, and from the fuel cell
    h2 = raw_hydrogen_kg_per_s(s.egu_power_W, bus.fuel_cell.max_power_W).sum() * dt
    assert res.hydrogen_kg == pytest.approx(h2, rel=1e-9)
    summ = res.summary()
    assert summ["architecture"] == "fuelcell"
    assert summ["energy_kWh"] == pytest.approx(h2 * 120e6 / 3.6e6, rel=1e-9)
    # diesel equivalent at the series bus's diesel (42.8 MJ/kg, 0.832 kg/l)
    assert res.fuel_L == pytest.approx(h2 * 120.0 / (42.8 * 0.832), rel=1e-9)


def test_shutdown_needs_no_more_hydrogen_than_idling(tmp_path):
    """With ``zero_power: shutdown`` (no hydrogen at zero power, a braking resistor for a current
    step) the problem is a relaxation of ``idle``: on the same grid its optimum is no worse, and
    the system is off in part of the cycle; idling is charged the table's zero-power rate."""
    c = cut(tmp_path, 0, 120)
    out = {}
    for mode in ("shutdown", "idle"):
        ls = scenario(c, {"fuel_cell": {"zero_power": mode}}, soc_step=0.005, current_step_A=5.0)
        bus, cc = case_setup(ls.scenario, ls.base_dir)
        out[mode] = architecture_of(bus).solve(ls.scenario, bus, cc)
    sd_, idle = out["shutdown"], out["idle"]
    assert sd_.result.final.cost <= idle.result.final.cost + 1e-12
    off = sd_.signals.egu_power_W == 0
    assert off.any() and np.all(sd_.signals.fuel_rate_L_per_s[off] == 0)
    zi = idle.signals.egu_power_W == 0
    if zi.any():
        rate = raw_hydrogen_kg_per_s(np.array([1e-9]), idle.bus.fuel_cell.max_power_W)[0]
        assert idle.trajectory()["hydrogen_rate_g_per_s"][zi].to_numpy() == pytest.approx(rate * 1e3, rel=1e-6)


def test_infeasible_vehicle_exits_2_with_time_and_cause(tmp_path):
    """Fuel cell and battery far too small for the cycle: exit 2, the time step and the cause."""
    c = cut(tmp_path, 0, 120)
    r = hevdp("run", "configs/fuelcell_reference.yaml", "--quiet",
              "--out", str(tmp_path / "o"), "--set", f"cycle.name={c}",
              "--set", "vehicle.fuel_cell.max_power_kW=20", "--set", "vehicle.battery.capacity_Ah=5",
              "--set", "solver.soc_step=0.01", "--set", "solver.current_step_A=2", "--set", "solver.iterations=1",
              cwd=ROOT, timeout=600)
    assert r.returncode == 2, r.stderr
    assert "cannot follow cycle" in r.stderr and "time step" in r.stderr and "at t = " in r.stderr
    assert "vehicle.fuel_cell.max_power_kW" in r.stderr and "Traceback" not in r.stderr


def test_vehicle_error_names_the_stage(tmp_path):
    ls = scenario(cut(tmp_path, 0, 120), {"fuel_cell": {"max_power_kW": 10}, "battery": {"capacity_Ah": 4}})
    with pytest.raises(VehicleCannotFollowCycle, match=r"time step (\d+)\): at t = \1 s the demanded electrical power"):
        case_setup(ls.scenario, ls.base_dir)


def test_series_only_study_is_a_clear_error(tmp_path):
    r = hevdp("run", "configs/fuelcell_reference.yaml", "--quiet",
              "--out", str(tmp_path / "o"), "--set", "study.kind=thermal",
              cwd=ROOT, timeout=600)
    assert r.returncode == 2 and "not defined for a fuelcell vehicle" in r.stderr and "Traceback" not in r.stderr


def test_config_shares_the_series_bus_and_checks_the_table(tmp_path):
    from hevdp.config.schema import FuelCellVehicleConfig, Scenario
    from hevdp.vehicles import build_bus

    s = Scenario(name="x")
    f = Scenario(name="y", vehicle={"architecture": "fuelcell"})
    assert isinstance(f.vehicle, FuelCellVehicleConfig)
    for key in ("battery", "body", "drivetrain", "motor", "power_electronics", "auxiliaries"):
        assert getattr(f.vehicle, key) == getattr(s.vehicle, key)
    assert f.vehicle.fuel_cell.diesel_lhv_MJ_per_kg == s.vehicle.egu.fuel_lhv_MJ_per_kg
    assert f.vehicle.fuel_cell.max_power_kW == s.vehicle.egu.max_power_kW
    bus = build_bus(f.vehicle)
    assert architecture_of(bus).name == "fuelcell"
    # the best system efficiency of ADVISOR's ANL system (59.6 % at 40 % power), unchanged by the scaling
    p = np.linspace(1.0, bus.fuel_cell.max_power_W, 4001)
    assert float(np.max(bus.fuel_cell.efficiency_at(p))) == pytest.approx(0.5952, abs=5e-4)
    bad = tmp_path / "fc.csv"
    bad.write_text("power_fraction,hydrogen_power_fraction\n0,0.03\n0.5,0.9\n0.8,1.4\n")
    with pytest.raises(InputError, match="power_fraction must run from 0 to 1"):
        fuel_cell_from_config(f.vehicle.fuel_cell.model_copy(update={"system_table": str(bad)}))
    bad.write_text("power_fraction,hydrogen_power_fraction\n0,0.03\n0.5,0.4\n1,1.9\n")
    with pytest.raises(InputError, match="efficiency of at most 1"):
        fuel_cell_from_config(f.vehicle.fuel_cell.model_copy(update={"system_table": str(bad)}))


def test_cost_optimal_study_runs_on_the_fuelcell_bus(tmp_path):
    """The cost-optimal study (eq. 6.4, battery aging, life-cycle costs) on the fuel-cell bus: a
    larger current weight beta gives a smaller RMS battery current and no less hydrogen (its
    diesel equivalent is the priced fuel)."""
    s = run_cost_study(tmp_path, "fuelcell_bus.yaml", cut(tmp_path, 0, 150))
    assert s["feasible"].all() and s["i_rms_A"].iloc[1] < s["i_rms_A"].iloc[0]
    assert s["fuel_L"].iloc[1] >= s["fuel_L"].iloc[0] - 1e-12


def test_source_sizing_on_the_fuelcell_bus(tmp_path):
    """sizing_sources on the fuel-cell bus (its net system power per battery capacity): on 120 s
    of Braunschweig with a 20 Ah battery the size the bisection finds is feasible, one
    tolerance below is not, and it lies inside the bracket."""
    ls = scenario(cut(tmp_path, 0, 120), soc_step=0.01, current_step_C=0.25)
    check_source_sizing(ls, "vehicle.fuel_cell.max_power_kW")


def test_sizing_case_when_the_vehicle_files_fuel_cell_is_too_small(tmp_path):
    """With 20 Ah the vehicle file's 160 kW fuel cell cannot serve Braunschweig's first peak
    (t = 14 s): the sizing case still reports the demand (taken at the largest size of the
    bracket) and a minimum size above 160 kW, not the vehicle error."""
    from hevdp.studies.sizing_sources import sizing_case
    from hevdp.runner.sweep import expand

    raw = {"name": "fs", "vehicle": {"base": "vehicles/fuelcell_bus.yaml", "battery": {"capacity_Ah": 20}},
           "cycle": {"name": str(cut(tmp_path, 0, 30))},
           "solver": {"method": "dp", "soc_step": 0.01, "current_step_C": 0.25},
           "study": {"kind": "sizing_sources", "soc0": 0.85, "soc_final": 0.85,
                     "sizing": {"source_power_min_kW": 5, "source_power_max_kW": 300, "tolerance_kW": 2}}}
    ls = load_scenario_data(raw, ROOT / "configs" / "x.yaml")
    with pytest.raises(VehicleCannotFollowCycle, match="time step 14"):
        case_setup(ls.scenario, ls.base_dir)
    row, _ = sizing_case(expand(ls)[0], ls.base_dir)
    assert 160 < row["p_egu_min_kW"] < 300 and row["peak_demand_kW"] > 250
