"""The parallel-hybrid bus behind the architecture seam (docs/architectures.md): DP against
exhaustive enumeration on a short cut of a cycle, the energy balance along the optimal
trajectory from the cycle's kinematics and the component maps (independent of the
expressions that define the signals), clear errors for an infeasible vehicle and for studies
that do not apply, and the seam's dispatch."""

from __future__ import annotations

import itertools
from pathlib import Path

import numpy as np
import pytest

from hevdp.config.loader import load_scenario_data
from hevdp.dp import LayeredProblem, StageGrids, solve
from hevdp.models.vehicle import GRAVITY_M_S2
from hevdp.vehicles import architecture_of, case_setup
from hevdp.vehicles.parallel import ParallelBus, VehicleCannotFollowCycle, dp_model as dm, evaluate, problem

from conftest import brute_force_onestate, check_source_sizing, run_cost_study
from cli_harness import hevdp

ROOT = Path(__file__).resolve().parents[1]


def cut(tmp_path: Path, start: int, stop: int) -> Path:
    """Seconds start..stop of Braunschweig as a CSV (time from 0)."""
    d = np.loadtxt(ROOT / "cycles" / "braunschweig.csv", delimiter=",", skiprows=1)[start: stop + 1]
    d[:, 0] -= d[0, 0]
    p = tmp_path / f"bs_{start}_{stop}.csv"
    np.savetxt(p, d, delimiter=",", header="time_s,speed_kmh", comments="", fmt="%.4f")
    return p


def scenario(cycle: Path, **solver):
    raw = {"name": "p", "vehicle": {"base": "vehicles/parallel_bus.yaml"}, "cycle": {"name": str(cycle)},
           "solver": {"method": "dp", **solver}}
    return load_scenario_data(raw, ROOT / "configs" / "x.yaml")


def test_dp_equals_brute_force(tmp_path):
    """5 stages (traction, the end of an acceleration); currents are whole multiples of
    3600 C / 2048 (C = 40 Ah), so with a SOC grid of 1/2048 every reachable state is a node
    and the DP must equal the minimum over all 5^5 current sequences of the model's stage costs."""
    from dataclasses import replace

    unit = 3600.0 * 40.0 / 2048.0
    ls = scenario(cut(tmp_path, 52, 57), soc_step=1 / 2048, current_step_A=unit, current_min_A=-unit,
                  current_max_A=3 * unit)
    sc = ls.scenario.model_copy(update={"study": ls.scenario.study.model_copy(
        update={"soc0": 1740 / 2048, "soc_final": 1740 / 2048})})
    bus, cc = case_setup(sc, ls.base_dir)
    prob = replace(problem(sc, bus, cc), x_final_tol=1e-9, control_range=None)
    U, S = prob.controls, prob.shift
    assert U.size == 5 and np.allclose(S[0] * 2048, -U / unit)
    best, count = brute_force_onestate(prob, dm.features, dm.cost, dm.N_FEATURES)
    assert count > 5 and np.isfinite(best)
    sol = solve(prob, StageGrids.full(0.0, 1.0, 1 / 2048, prob.n_stages))
    assert sol.cost == pytest.approx(best, rel=1e-12, abs=1e-12)
    # the engine runs at least once in the optimum of this traction phase (not a trivial case)
    sig = evaluate(bus, cc, sol.x, sol.control)
    assert sig.fuel_rate_L_per_s.sum() > 0 and np.all(np.isfinite(sig.fuel_rate_L_per_s))


def test_energy_balance_closes_along_optimum(tmp_path):
    """Over 200 s of Braunschweig: energy from engine and battery = change of kinetic energy +
    rolling and air resistance (from the cycle's speed samples) + every loss recomputed from
    the component maps at the trajectory's operating points + brakes + auxiliaries + dump."""
    ls = scenario(cut(tmp_path, 0, 200), soc_step=0.005, current_step_A=5.0)
    bus, cc = case_setup(ls.scenario, ls.base_dir)
    assert isinstance(bus, ParallelBus)
    res = architecture_of(bus).solve(ls.scenario, bus, cc)
    s = res.signals
    dt = cc.cycle.dt_s
    m, pe, b = bus.motor, bus.pe, bus.body
    # losses from the maps, not from the signal definitions
    p_el_each = s.machine_torque_Nm * s.machine_speed_rpm * np.pi / 30 + m.loss_W(s.machine_speed_rpm, s.machine_torque_Nm)
    p_el_each = np.where(s.machine_speed_rpm > 0, p_el_each, 0.0)
    pe_in = np.where(p_el_each >= 0, pe.input_for_output_W(np.maximum(p_el_each, 0)), -p_el_each)
    pe_loss = m.count * np.where(p_el_each >= 0, pe_in - p_el_each, pe_in - pe.output_W(pe_in))
    mloss = m.count * np.where(s.machine_speed_rpm > 0, m.loss_W(s.machine_speed_rpm, s.machine_torque_Nm), 0.0)
    p_mech = m.count * s.machine_torque_Nm * s.machine_speed_rpm * np.pi / 30
    cpl = np.abs(p_mech) * np.where(p_mech > 0, 1 - bus.coupling.efficiency, 1 / bus.coupling.efficiency - 1)
    p_in = s.engine_power_W + p_mech - cpl
    gbl = np.where(p_in > 0, p_in * (1 - bus.gearbox.efficiency), 0.0)
    sources = np.sum(s.engine_torque_Nm * s.engine_speed_rpm * np.pi / 30 + s.battery_power_W) * dt
    losses = np.sum(mloss + pe_loss + cpl + gbl + s.brake_power_W + s.aux_power_W + s.dump_power_W) * dt
    # in braking the gearbox loss sits on the wheel side: it is part of what the wheels give up
    v = cc.cycle.speed_mps
    vm = 0.5 * (v[1:] + v[:-1])
    mass = bus.mass_kg
    kin = 0.5 * mass * (v[-1] ** 2 - v[0] ** 2)
    resist = np.sum((b.rolling_resistance * mass * GRAVITY_M_S2 * (vm > 0) + 0.5 * b.air_density_kg_m3
                     * b.drag_coefficient * b.frontal_area_m2 * vm ** 2) * vm) * dt
    brk = s.wheel_power_W < 0
    wheel_side_gb = np.sum(np.where(brk & (p_in < 0), -p_in * (1 / bus.gearbox.efficiency - 1), 0.0)) * dt
    assert sources - losses - wheel_side_gb == pytest.approx(kin + resist, rel=1e-4)
    assert sources > 1e6   # megajoules: a real check, not 0 = 0


def test_infeasible_vehicle_exits_2_with_time_and_cause(tmp_path):
    """A machine and engine far too small for the cycle: exit 2, the time step and the cause."""
    c = cut(tmp_path, 0, 120)
    r = hevdp("run", "configs/parallel_reference.yaml", "--quiet",
              "--out", str(tmp_path / "o"), "--set", f"cycle.name={c}",
              "--set", "vehicle.engine.max_power_kW=20", "--set", "vehicle.motor.continuous_torque_Nm=40",
              "--set", "vehicle.motor.max_torque_Nm=40", "--set", "solver.soc_step=0.01",
              "--set", "solver.current_step_A=10", "--set", "solver.iterations=1",
              cwd=ROOT, timeout=600)
    assert r.returncode == 2, r.stderr
    assert "time step" in r.stderr and "at t = " in r.stderr and "cannot follow" in r.stderr
    assert "Traceback" not in r.stderr


def test_vehicle_error_names_the_stage(tmp_path):
    ls = scenario(cut(tmp_path, 0, 120))
    raw_v = ls.scenario.vehicle.model_copy(update={"engine": ls.scenario.vehicle.engine.model_copy(update={"max_power_kW": 10.0}),
                                                   "motor": ls.scenario.vehicle.motor.model_copy(update={"continuous_torque_Nm": 30.0, "max_torque_Nm": 30.0})})
    sc = ls.scenario.model_copy(update={"vehicle": raw_v})
    with pytest.raises(VehicleCannotFollowCycle, match=r"time step \d+\): at t = \d+ s"):
        case_setup(sc, ls.base_dir)


def test_series_only_study_is_a_clear_error(tmp_path):
    r = hevdp("run", "configs/parallel_reference.yaml", "--quiet",
              "--out", str(tmp_path / "o"), "--set", "study.kind=thermal",
              cwd=ROOT, timeout=600)
    assert r.returncode == 2 and "not defined for a parallel vehicle" in r.stderr and "Traceback" not in r.stderr


def test_architecture_dispatch_and_default():
    from hevdp.config.schema import ParallelVehicleConfig, Scenario, VehicleConfig
    from hevdp.vehicles.series.components import SeriesBus
    from hevdp.vehicles import build_bus

    s = Scenario(name="x")
    assert isinstance(s.vehicle, VehicleConfig) and s.vehicle.architecture == "series"
    assert isinstance(build_bus(s.vehicle), SeriesBus)
    p = Scenario(name="y", vehicle={"architecture": "parallel"})
    assert isinstance(p.vehicle, ParallelVehicleConfig)
    # the same battery and body as the series bus by construction
    assert p.vehicle.battery == s.vehicle.battery and p.vehicle.body == s.vehicle.body
    assert architecture_of(p.vehicle).name == "parallel" and architecture_of(build_bus(p.vehicle)).name == "parallel"


def _exact_setup(tmp_path, start_cost_L: float = 0.0):
    """A 5 s traction cut whose currents are multiples of 3600 C / 2048 on a SOC grid of 1/2048
    (every reachable state a node), SOC_0 = SOC_f a node."""
    from dataclasses import replace

    from hevdp.config.loader import apply_overrides

    unit = 3600.0 * 40.0 / 2048.0
    ls = scenario(cut(tmp_path, 52, 57), soc_step=1 / 2048, current_step_A=unit, current_min_A=-unit,
                  current_max_A=3 * unit)
    sc = apply_overrides(ls.scenario, {"study.soc0": 1740 / 2048, "study.soc_final": 1740 / 2048,
                                       "vehicle.engine.start_cost_L": start_cost_L})
    bus, cc = case_setup(sc, ls.base_dir)
    return bus, cc, replace(problem(sc, bus, cc), x_final_tol=1e-9, control_range=None), unit


def test_start_cost_dp_equals_brute_force(tmp_path):
    """Engine start cost: the two-state engine (engine off/on layer, engine command) equals the
    minimum over all (current, command) sequences, starting with the engine off."""
    bus, cc, prob, unit = _exact_setup(tmp_path, start_cost_L=0.002)
    assert isinstance(prob, LayeredProblem)
    U, V, S, W, P, T = prob.controls, prob.controls2, prob.shift, prob.exo, prob.params, prob.tables
    F = np.empty((dm.N_FEATURES, 1))
    col = np.empty(dm.N_FEATURES)
    pairs = [(j, c) for j in range(U.size) for c in range(V.size)]
    best, count = np.inf, 0
    for seq in itertools.product(pairs, repeat=prob.n_stages):
        x, y, total = prob.x0, prob.y0, 0.0
        for k, (j, c) in enumerate(seq):
            dm.features(x, P, T, col)
            F[:, 0] = col
            total += dm.start_cost(k, F, 0, y, U[j], V[c], W[k], P, T)
            y = dm.start_next(k, F, 0, y, U[j], V[c], W[k], P, T)
            x += S[k, j]
        if np.isfinite(total) and abs(x - prob.x_final) <= 1e-9:
            count += 1
            best = min(best, total)
    assert count > 5 and np.isfinite(best)
    sol = solve(prob, StageGrids.full(0.0, 1.0, 1 / 2048, prob.n_stages))
    assert sol.cost == pytest.approx(best, rel=1e-12, abs=1e-12)
    assert sol.y[0] == 0.0 and sol.control2.max() == 1.0   # the engine starts in this acceleration


def test_start_cost_trades_fuel_for_fewer_starts(tmp_path):
    """Over 300 s of Braunschweig: a start cost near 0 gives the one-state fuel (idling is never
    better than off then); larger start costs give fewer starts and more fuel (idling)."""
    from hevdp.config.loader import apply_overrides

    ls = scenario(cut(tmp_path, 0, 300), soc_step=0.005, current_step_A=5.0)
    out = {}
    for c in (0.0, 1e-9, 0.002, 0.01):
        sc = apply_overrides(ls.scenario, {"vehicle.engine.start_cost_L": c})
        bus, cc = case_setup(sc, ls.base_dir)
        s = architecture_of(bus).solve(sc, bus, cc).summary()
        out[c] = (s["fuel_L"], s["engine_starts"], s["cost_objective"])
    assert out[1e-9][0] == pytest.approx(out[0.0][0], rel=2e-3)
    assert out[1e-9][1] > out[0.002][1] > out[0.01][1] >= 1
    assert out[1e-9][0] < out[0.002][0] < out[0.01][0]
    # the objective holds the starts: fuel + starts x start cost, up to the table's interpolation
    for c in (0.002, 0.01):
        assert out[c][2] == pytest.approx(out[c][0] + out[c][1] * c, rel=2e-3)


def test_config_errors_name_the_plain_key():
    """Errors in a vehicle of either architecture name the key without the union's tag, with a
    hint; an unknown architecture is named."""
    from hevdp.config.loader import load_scenario
    from hevdp.errors import ConfigError

    with pytest.raises(ConfigError, match=r"vehicle\.engine\.idle_sped_rpm: unknown key \(did you mean 'idle_speed_rpm'"):
        load_scenario(ROOT / "configs" / "parallel_reference.yaml", ["vehicle.engine.idle_sped_rpm=3"])
    with pytest.raises(ConfigError, match=r"vehicle\.architecture: unknown architecture 'foo'; known: series, parallel"):
        load_scenario(ROOT / "configs" / "parallel_reference.yaml", ["vehicle.architecture=foo"])
    with pytest.raises(ConfigError, match=r"vehicle\.gearbox\.ratios: ratios must decrease"):
        load_scenario(ROOT / "configs" / "parallel_reference.yaml", ["vehicle.gearbox.ratios=[1, 2]"])


def test_cost_optimal_study_runs_on_the_parallel_bus(tmp_path):
    """The cost-optimal study (eq. 6.4, battery aging, life-cycle costs) on a parallel vehicle:
    a larger current weight beta gives a smaller RMS battery current."""
    s = run_cost_study(tmp_path, "parallel_bus.yaml", cut(tmp_path, 0, 150))
    assert s["feasible"].all() and s["i_rms_A"].iloc[1] < s["i_rms_A"].iloc[0]


def _brute_force_layered(prob, cost, nxt):
    """Minimum over every (current, second control) sequence of the model's stage costs that
    ends in the final band (depth-first, an infeasible prefix ends its branch); (best, count)."""
    U, V, S, W, P, T = prob.controls, prob.controls2, prob.shift, prob.exo, prob.params, prob.tables
    F = np.empty((dm.N_FEATURES, 1))
    col = np.empty(dm.N_FEATURES)
    best, count = np.inf, 0

    def walk(k, x, y, total):
        nonlocal best, count
        if k == prob.n_stages:
            if abs(x - prob.x_final) <= 1e-9:
                count += 1
                best = min(best, total)
            return
        dm.features(x, P, T, col)
        F[:, 0] = col
        for j in range(U.size):
            for c in range(V.size):
                s = cost(k, F, 0, y, U[j], V[c], W[k], P, T)
                if np.isfinite(s):
                    walk(k + 1, x + S[k, j], nxt(k, F, 0, y, U[j], V[c], W[k], P, T), total + s)

    walk(0, prob.x0, prob.y0, 0.0)
    return best, count


def _exact_gear_setup(tmp_path, shift_cost_L: float, start_cost_L: float = 0.0):
    from dataclasses import replace

    from hevdp.config.loader import apply_overrides

    unit = 3600.0 * 40.0 / 2048.0
    ls = scenario(cut(tmp_path, 80, 84), soc_step=1 / 2048, current_step_A=unit, current_min_A=-unit,
                  current_max_A=3 * unit)
    sc = apply_overrides(ls.scenario, {"study.soc0": 1740 / 2048, "study.soc_final": 1740 / 2048,
                                       "vehicle.gearbox.shift_cost_L": shift_cost_L,
                                       "vehicle.engine.start_cost_L": start_cost_L})
    bus, cc = case_setup(sc, ls.base_dir)
    return bus, cc, replace(problem(sc, bus, cc, gear_state=True), x_final_tol=1e-9, control_range=None)


@pytest.mark.parametrize("shift_cost_L, start_cost_L", [(0.0005, 0.0), (0.0005, 0.002)])
def test_shift_cost_dp_equals_brute_force(tmp_path, shift_cost_L, start_cost_L):
    """Gear-shift cost: the layered DP over (gear, engine) layers equals the minimum over all
    (current, gear[, engine command]) sequences (4 stages at 30-34 km/h, initial gear free,
    engine off at the start); the optimum pays for one shift, where the static optimum
    (shift cost 0) shifts twice: the cost binds in this case."""
    bus, cc, prob = _exact_gear_setup(tmp_path, shift_cost_L, start_cost_L)
    assert isinstance(prob, LayeredProblem) and prob.model is dm.GEAR
    assert prob.layers.n == bus.gearbox.n_gears * (2 if start_cost_L else 1)
    best, count = _brute_force_layered(prob, dm.gear_cost, dm.gear_next)
    assert count > 5 and np.isfinite(best)
    sol = solve(prob, StageGrids.full(0.0, 1.0, 1 / 2048, prob.n_stages))
    assert sol.cost == pytest.approx(best, rel=1e-12, abs=1e-12)
    gear = prob.tables.layer_gear[sol.control2.astype(int)]
    if not start_cost_L:
        assert np.sum(np.diff(gear) != 0) == 1
        free = solve(_exact_gear_setup(tmp_path, 0.0)[2], StageGrids.full(0.0, 1.0, 1 / 2048, prob.n_stages))
        assert np.sum(np.diff(free.control2) != 0) == 2 and free.cost < sol.cost


def _cut_run(tmp_path, overrides, gear_state=None, stop=300):
    """The DP of the first ``stop`` s of Braunschweig on a coarse grid: (result, problem)."""
    from hevdp.config.loader import apply_overrides
    from hevdp.vehicles.case import run_solver
    from hevdp.vehicles.parallel import solve_case

    ls = scenario(cut(tmp_path, 0, stop), soc_step=0.005, current_step_A=5.0)
    sc = apply_overrides(ls.scenario, overrides)
    bus, cc = case_setup(sc, ls.base_dir)
    if gear_state is None:
        return solve_case(sc, bus, cc)
    prob = problem(sc, bus, cc, gear_state=gear_state)
    return run_solver(sc, prob), prob


def test_zero_shift_cost_on_the_layers_gives_the_static_optimum(tmp_path):
    """Shift cost 0 with the gear as a state: the static optimum (best gear per stage inside
    the cost), up to interpolating each gear's fuel table instead of the table of the lowest
    rate over the gears (never below it: the minimum of interpolants is at least the
    interpolant of the minima)."""
    static, _ = _cut_run(tmp_path, {}, gear_state=False, stop=150)
    layered, prob = _cut_run(tmp_path, {}, gear_state=True, stop=150)
    assert prob.model is dm.GEAR and prob.layers.n == 6
    assert layered.final.cost == pytest.approx(static.final.cost, rel=1e-3)
    assert layered.final.cost >= static.final.cost * (1 - 1e-9)


def test_shift_cost_trades_fuel_for_fewer_shifts(tmp_path):
    """Over 300 s of Braunschweig: the number of gear changes along the optimum does not rise
    when the shift cost rises, the fuel does not fall, and the objective is fuel + changes x
    shift cost (up to the tables' interpolation)."""
    out = {}
    for c in (1e-6, 1e-4, 1e-3, 1e-2):
        r = _cut_run(tmp_path, {"vehicle.gearbox.shift_cost_L": c})
        g = r.signals.gear
        out[c] = (r.fuel_L, int(np.sum(np.diff(g) != 0)), r.result.final.cost)
    print("shift cost L: (fuel L, gear changes, objective)", out)
    costs = sorted(out)
    assert all(out[a][1] >= out[b][1] for a, b in zip(costs, costs[1:]))
    assert all(out[a][0] <= out[b][0] * (1 + 1e-3) for a, b in zip(costs, costs[1:]))
    assert out[costs[0]][1] > 3 * out[costs[-1]][1]
    for c in costs[1:]:
        assert out[c][2] == pytest.approx(out[c][0] + out[c][1] * c, rel=2e-3)


def test_source_sizing_on_the_parallel_bus(tmp_path):
    """sizing_sources on the parallel bus (the engine's rated power, ADVISOR scaling, per
    battery capacity): on 120 s of Braunschweig with a 20 Ah battery the size the bisection
    finds is feasible, one tolerance below is not (the DP is infeasible or the drivetrain
    cannot follow the cycle), and it lies inside the bracket; series keys are not touched."""
    ls = scenario(cut(tmp_path, 0, 120), soc_step=0.01, current_step_C=0.25)
    p, fuel, runs = check_source_sizing(ls, "vehicle.engine.max_power_kW")
    print(f"parallel, 20 Ah, Braunschweig 0-120 s: P_engine,min = {p:.2f} kW, fuel {fuel:.4f} l, {runs} DP runs")
