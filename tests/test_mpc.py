"""DP over a receding horizon (hevdp.realtime.mpc): with the whole cycle as its horizon and the
preview it is the DP optimum; its gap falls as the horizon grows; bad options name their key."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

import hevdp
from hevdp import dp
from hevdp.causal.case import make_case
from hevdp.causal.optimum import Optimum
from hevdp.causal.simulator import simulate
from hevdp.realtime.mpc import MpcController

from conftest import braunschweig_head

ROOT = Path(__file__).resolve().parents[1]

# a narrow SOC window and a coarse current grid keep the horizon DPs small
SMALL = {"solver.current_step_A": 10.0, "solver.soc_step": 1e-3, "solver.iterations": 1, "solver.method": "dp",
         "study.soc0": 0.85, "study.soc0_values": [0.85], "study.soc_final": 0.85, "study.soc_min": 0.78, "study.soc_max": 0.92}


def head_case(tmp_path, seconds: int, speed=None, config="causal"):
    p = braunschweig_head(seconds, tmp_path)
    if speed is not None:   # the same head with another speed trace (km/h per sample)
        d = np.loadtxt(p, delimiter=",", skiprows=1)
        d[:, 1] = speed(d[:, 1])
        p = p.with_name(f"alt{seconds}.csv")
        np.savetxt(p, d, delimiter=",", header="time_s,speed_kmh", comments="", fmt="%.4f")
    ls = hevdp.load_scenario(config, SMALL | {"cycle.name": str(p)})
    return make_case(ls.scenario, ls.base_dir)


def test_whole_cycle_horizon_with_preview_is_the_dp_optimum(tmp_path):
    case = head_case(tmp_path, 60)
    p = case.problem
    lo, hi = p.x_bounds
    sol = dp.solve(p, dp.StageGrids.full(lo, hi, 1e-3, p.n_stages))
    mpc = MpcController(1e9, "preview", equivalence_factor=2.5, soc_window=None).bind(case)
    assert mpc.H == p.n_stages and mpc.Jext.shape[0] == p.n_stages + 1   # the rest of the cycle
    sim = simulate(mpc, case)
    np.testing.assert_array_equal(sim.control_index, sol.control_index)
    assert sim.stage_cost.sum() == pytest.approx(sol.cost, rel=1e-12)
    assert mpc.fallbacks == 0 and mpc.ecms_steps == 0
    assert np.all(np.isfinite(mpc.step_times_s)) and mpc.timing()["step_max_s"] > 0


def test_whole_cycle_horizon_on_the_fuel_cell_bus_is_its_dp_optimum(tmp_path):
    """The fuel-cell bus runs the series bus's one-state model with its own tables; the parallel
    bus's model reads per-stage tables by the time step, which a horizon slice cannot: refused."""
    case = head_case(tmp_path, 40, config=str(ROOT / "configs/causal_fuelcell.yaml"))
    p = case.problem
    sol = dp.solve(p, dp.StageGrids.full(*p.x_bounds, 1e-3, p.n_stages))
    sim = simulate(MpcController(1e9, equivalence_factor=2.5, soc_window=None).bind(case), case)
    np.testing.assert_array_equal(sim.control_index, sol.control_index)
    sim = simulate(MpcController(10, "constant_speed", equivalence_factor=2.5).bind(case), case)
    assert np.isfinite(sim.stage_cost.sum())
    par = head_case(tmp_path, 40, config=str(ROOT / "configs/causal_parallel.yaml"))
    with pytest.raises(hevdp.ConfigError, match="per-stage tables"):
        MpcController(10, equivalence_factor=2.5).bind(par)


def test_gap_falls_as_the_preview_horizon_grows(tmp_path):
    case = head_case(tmp_path, 120)
    opt = Optimum(case, price=True)
    gaps = []
    for H in (5, 20, 60, 120):
        mpc = MpcController(H, "preview", equivalence_factor=opt.s_initial).bind(case)
        gaps.append(opt.row(simulate(mpc, case))[0]["gap_to_optimum_pct"])
    assert all(b <= a + 0.01 for a, b in zip(gaps, gaps[1:])), gaps   # non-increasing within 0.01 % points
    assert gaps[-1] < 0.05 and gaps[0] > gaps[-1] + 0.1, gaps


def test_constant_speed_forecast_sees_no_future(tmp_path):
    """The decisions up to a time step do not change when the cycle after it does."""
    a = head_case(tmp_path, 80)
    b = head_case(tmp_path, 80, speed=lambda v: np.where(np.arange(v.size) > 40, 0.5 * v, v))
    runs = [simulate(MpcController(30, "constant_speed", equivalence_factor=2.5).bind(c), c) for c in (a, b)]
    np.testing.assert_array_equal(runs[0].control_index[:40], runs[1].control_index[:40])
    assert not np.array_equal(runs[0].control_index, runs[1].control_index)


def test_callable_terminal_of_the_equivalence_price_decides_alike(tmp_path):
    """terminal(soc, obs) returning s (E(SOC_target) - E(soc)) / (rho H_LV) is the
    equivalence-factor terminal; twice that price decides otherwise."""
    from hevdp.causal.strategies import battery_energy_J, fuel_power_per_L

    case = head_case(tmp_path, 60)
    bus, s = case.vehicle, 2.5
    ref = float(battery_energy_J(bus, np.array([case.problem.x_final]))[0])

    def price(factor):
        return lambda soc, obs: factor * (ref - battery_energy_J(bus, soc)) / fuel_power_per_L(bus)
    runs = [simulate(MpcController(20, **kw).bind(case), case).control_index
            for kw in ({"equivalence_factor": s}, {"terminal": price(s)}, {"terminal": price(2 * s)})]
    np.testing.assert_array_equal(runs[0], runs[1])
    assert not np.array_equal(runs[0], runs[2])


def test_a_final_band_out_of_reach_falls_back_to_the_terminal_cost(tmp_path):
    """A cheap battery (s = 0.5) drains it; from the last H steps on the band is outside the
    horizon's window, every one of them counted, and the run still ends."""
    case = head_case(tmp_path, 60)
    mpc = MpcController(10, equivalence_factor=0.5).bind(case)
    sim = simulate(mpc, case)
    assert abs(sim.x[-11] - 0.85) > 0.5 * mpc.width and mpc.fallbacks == 10 and mpc.ecms_steps == 0


def test_equivalence_factor_per_time_step(tmp_path):
    """One s per time step (the DP's s(k)): the horizon's end is priced by the s of its stage,
    so a price that changes at step m changes no decision up to step m - H (whose horizon ends at stage m)."""
    case = head_case(tmp_path, 60)
    N, H, m = case.n_steps, 10, 35
    s = np.full(N, 2.5)
    runs = [simulate(MpcController(H, equivalence_factor=v).bind(case), case).control_index
            for v in (2.5, s, np.where(np.arange(N) >= m, 5.0, 2.5))]
    np.testing.assert_array_equal(runs[0], runs[1])
    np.testing.assert_array_equal(runs[0][:m - H + 1], runs[2][:m - H + 1])
    assert not np.array_equal(runs[0], runs[2])
    with pytest.raises(hevdp.ConfigError, match="equivalence_factor: 10 values"):
        MpcController(H, equivalence_factor=s[:10]).bind(case)


def test_markov_forecast_of_the_cycle_itself_is_the_preview(tmp_path):
    """The deterministic chain of the case (each step's one successor the next) forecasts the
    cycle exactly: the same decisions as the preview."""
    from hevdp.realtime.markov import MarkovChain

    case = head_case(tmp_path, 60)
    chain = MarkovChain.cyclic(case)
    runs = [simulate(MpcController(20, f, equivalence_factor=2.5, **kw).bind(case), case)
            for f, kw in (("preview", {}), ("markov", {"chain": chain, "chain_cases": [case]}))]
    np.testing.assert_array_equal(runs[0].control_index, runs[1].control_index)
    fitted = MarkovChain.fit([case])
    mpc = MpcController(20, "markov", equivalence_factor=2.5, chain=fitted, chain_cases=[case]).bind(case)
    sim = simulate(mpc, case)
    assert not np.array_equal(sim.control_index, runs[0].control_index) and len(mpc.memo) > 1


@pytest.mark.parametrize("kw, key", [
    ({"forecast": "markov"}, "chain"),
    ({"horizon_s": 0}, "horizon_s"), ({"horizon_s": -10}, "horizon_s"), ({"horizon_s": math.nan}, "horizon_s"),
    ({"horizon_s": "ten"}, "horizon_s"), ({"horizon_s": True}, "horizon_s"), ({"forecast": "crystal_ball"}, "forecast"),
    ({"soc_window": 0.0}, "soc_window"), ({"current_stride": 1.5}, "current_stride"),
    ({"equivalence_factor": None}, "equivalence_factor"), ({"terminal": 3.0, "equivalence_factor": None}, "terminal"),
])
def test_bad_options_name_their_key(kw, key):
    args = {"horizon_s": 30.0, "equivalence_factor": 2.5} | kw
    with pytest.raises(hevdp.ConfigError, match=rf"study\.realtime\.mpc\.{key}"):
        MpcController(**args, where="study.realtime.mpc.")


def test_horizon_off_the_time_step_and_unbound_run_are_errors(tmp_path):
    case = head_case(tmp_path, 20)
    with pytest.raises(hevdp.ConfigError, match="horizon_s"):
        MpcController(2.5, equivalence_factor=2.5).bind(case)
    with pytest.raises(hevdp.InputError, match=r"bind\(case\)"):   # exit 2, through the simulator
        simulate(MpcController(10, equivalence_factor=2.5), case)
