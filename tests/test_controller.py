"""The controller interface of the causal simulator (docs/causal.md): user controllers on the
series, fuel-cell and parallel buses, on the DP's own problem (coarse current grid)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

import hevdp
from hevdp.causal import controller as ctl
from hevdp.causal import strategies as cs
from hevdp.causal.case import make_case
from hevdp.causal.simulator import simulate

from conftest import cycle_file
from cli_harness import hevdp as hevdp_cli

ROOT = Path(__file__).resolve().parents[1]
CONFIGS = {"series": "configs/causal.yaml", "fuelcell": "configs/causal_fuelcell.yaml",
           "parallel": "configs/causal_parallel.yaml"}
COARSE = {"solver.current_step_A": 10.0, "solver.soc_step": 1e-3, "solver.iterations": 1}


def bus_cycles() -> list[str]:
    """The three bus cycles where they are (Orange County only through HEVDP_CYCLE_PATH)."""
    out = []
    for name in ("braunschweig", "manhattan", "orange_county"):
        try:
            out.append(str(cycle_file(name)))
        except hevdp.CycleError:
            pass
    return out


_cases: dict = {}


def case(arch: str, cycle: str = "braunschweig", **sets):
    key = (arch, cycle, tuple(sorted(sets.items())))
    if key not in _cases:
        ls = hevdp.load_scenario(ROOT / CONFIGS[arch], COARSE | {"cycle.name": cycle} | sets)
        _cases[key] = make_case(ls.scenario, ls.base_dir)
    return _cases[key]


class MyECMS:
    """ECMS (eq. 3.34) written against the public interface only."""

    def __init__(self, s):
        self.s = s

    def reset(self, context):
        self.rho, self.dt = context.fuel_power_W_per_L, context.dt_s

    def act(self, obs):
        p_eqv = obs.stage_fuel_L / self.dt * self.rho + self.s * obs.ocv_V * obs.currents_A
        return obs.currents_A[np.argmin(p_eqv)]


@pytest.mark.parametrize("cycle", bus_cycles())
def test_user_ecms_equals_builtin_ecms_const(cycle):
    """A user's ECMS with the s of the built-in ecms_const (bisected on the cycle) gives the
    same fuel and final SOC; on the series bus on every bus cycle (the built-in in the numba
    kernel, the user's through act)."""
    c = case("series", cycle)
    e = c.scenario.study.causal.ecms
    built = cs.ecms_const(None, None, 0.85, e.s_min, e.s_max, e.soc_tolerance, e.max_iterations,
                          run=lambda k: simulate(k, c))
    mine = simulate(MyECMS(built.info["s"]), c)
    assert abs(c.fuel_L(c.evaluate(mine.x, mine.control)) - c.fuel_L(c.evaluate(built.x, built.control))) <= 1e-9
    assert abs(mine.soc_final - built.soc_final) <= 1e-9
    np.testing.assert_array_equal(mine.control_index, built.control_index)


@pytest.mark.parametrize("arch", ["fuelcell", "parallel"])
def test_user_ecms_equals_builtin_on_other_architectures(arch):
    c = case(arch)
    a, b = simulate(MyECMS(3.0), c), simulate(ctl.ECMS(3.0), c)
    np.testing.assert_array_equal(a.x, b.x)
    np.testing.assert_array_equal(a.stage_cost, b.stage_cost)


@pytest.mark.parametrize("arch", ["series", "fuelcell"])
def test_builtin_strategies_same_through_act_and_kernel(arch):
    """The built-in strategies as controllers (act) decide as the numba kernel, bit for bit."""
    c = case(arch)
    for k in (ctl.Thermostat(0.83, 0.87, 80e3), ctl.PowerFollower(0.85, 5e5, 1e4), ctl.ECMS(2.9),
              ctl.ECMSDisCh(3.2, 2.6), ctl.AECMS(3.0, 0.85, 0.75, 1, 0.01)):
        a, b = simulate(k, c, fast=False), simulate(k, c, fast=True)
        np.testing.assert_array_equal(a.x, b.x)
        np.testing.assert_array_equal(a.control_index, b.control_index)
        np.testing.assert_array_equal(a.stage_cost, b.stage_cost)


@pytest.mark.parametrize("arch", ["series", "fuelcell", "parallel"])
def test_replay_of_the_dp_reproduces_its_fuel(arch):
    """A controller replaying the DP's currents reproduces the DP's SOC and fuel through act."""
    from hevdp.causal.optimum import Optimum

    c = case(arch)
    opt = Optimum(c, price=False)

    class Replayer:
        def reset(self, context):
            pass

        def act(self, obs):
            return float(opt.control[obs.step])

    sim = simulate(Replayer(), c)
    np.testing.assert_array_equal(sim.x, opt.x)
    assert c.fuel_L(c.evaluate(sim.x, sim.control)) == pytest.approx(opt.fuel_L, rel=1e-12)


def test_request_is_clipped_to_the_nearest_admissible_current():
    """A current beyond the limits is applied as the admissible current nearest to it; a
    source power as the current whose source power is nearest."""
    c = case("series")

    class Ask:
        def __init__(self, value):
            self.value, self.seen = value, []

        def reset(self, context):
            pass

        def act(self, obs):
            self.seen.append(obs)
            return self.value if obs.step < 200 else 0.0

    big = Ask(1e6)
    sim = simulate(big, c)
    for k in (0, 50, 150):
        assert sim.control[k] == big.seen[k].currents_A.max() < 1e6
    zero = Ask(ctl.SourcePower(0.0))
    sim = simulate(zero, c)
    for k in (0, 50, 150):
        o = zero.seen[k]
        assert sim.control[k] in o.currents_A
        assert o.source_power_W[o.currents_A == sim.control[k]][0] == pytest.approx(np.min(o.source_power_W))


def test_observation_holds_present_and_past_only():
    c = case("series")
    seen = []

    class Look:
        def reset(self, context):
            seen.append(context)

        def act(self, obs):
            seen.append(obs)
            return 0.0

    simulate(Look(), c)
    ctx, first, o = seen[0], seen[1], seen[101]
    assert ctx.n_steps == c.n_steps and ctx.dt_s == 1.0 and (ctx.soc_min, ctx.soc_max) == c.problem.x_bounds
    assert math.isnan(first.last_current_A) and first.step == 0 and first.soc == 0.85
    assert o.step == 100 and o.time_s == 100.0 and o.last_current_A == seen[100 + 0].currents_A[
        np.argmin(abs(seen[100].currents_A))]
    assert o.speed_mps == c.speed_mps[100] and o.demand_power_W == c.demand_W[100]
    assert not any(isinstance(getattr(o, f), np.ndarray) and getattr(o, f).size == c.n_steps
                   for f in o.__dataclass_fields__)   # no per-step array of the whole cycle


@pytest.mark.parametrize("value, text", [
    (float("nan"), "returned a battery current of nan"),
    (float("inf"), "returned a battery current of inf"),
    (ctl.SourcePower(float("-inf")), "returned a source power of -inf"),
    ("10", "returned str ('10')"),
    (None, "returned NoneType (None)"),
    (True, "returned bool (True)"),
])
def test_bad_request_names_the_time_step(value, text):
    c = case("series")

    class Bad:
        def reset(self, context):
            pass

        def act(self, obs):
            return value if obs.step == 37 else 0.0

    with pytest.raises(ctl.ControllerError) as exc:
        simulate(Bad(), c)
    assert "time step 37" in str(exc.value) and text in str(exc.value)
    assert exc.value.step == 37 and exc.value.exit_code == 2


def test_controller_that_raises_names_the_time_step():
    c = case("parallel")

    class Crash:
        def reset(self, context):
            pass

        def act(self, obs):
            if obs.step == 12:
                return {}["missing"]
            return 0.0

    with pytest.raises(ctl.ControllerError) as exc:
        simulate(Crash(), c)
    assert "act() raised KeyError at time step 12 (t = 12 s)" in str(exc.value)
    assert isinstance(exc.value.__cause__, KeyError)   # the user's traceback stays reachable


def test_no_admissible_current_stops_with_step_and_cause():
    """A controller that drains the battery stops where the SOC window leaves no current."""
    c = case("series", str(cycle_file("manhattan")))
    for fast in (True, False):
        with pytest.raises(hevdp.InfeasibleError) as exc:
            simulate(ctl.ECMS(0.3), c, fast=fast)
        assert f"time step {exc.value.stage}" in str(exc.value) and exc.value.stage > 0
        assert "exceeds what EGU" in str(exc.value) and exc.value.exit_code == 3


def test_thermostat_on_parallel_bus_exits_2(tmp_path):
    r = hevdp_cli("run", "configs/causal_parallel.yaml", "--out",
                  str(tmp_path / "o"), "--set", "study.causal.strategies=[thermostat]",
                  cwd=ROOT, timeout=300)
    assert r.returncode == 2, r.stderr
    assert "thermostat does not apply to a parallel vehicle" in r.stderr and "Traceback" not in r.stderr
    assert not (tmp_path / "o" / "summary.parquet").exists()


@pytest.mark.parametrize("arch", ["parallel", "fuelcell"])
def test_study_on_other_architectures(arch, tmp_path):
    """The causal study end to end on the parallel and fuel-cell buses (a 120 s cut, coarse
    grids): the architecture column, the source's power per strategy in the trajectory."""
    import pandas as pd

    from conftest import braunschweig_head

    p = braunschweig_head(120, tmp_path)
    out = tmp_path / "out"
    sets = [f"cycle.name={p}", "solver.current_step_A=10", "solver.iterations=1",
            "study.causal.strategies=[power_follower,ecms_const]", "study.causal.aecms.train_cycles=null",
            "output.figure_formats=[png]"]   # the causal figures' PDFs: test_causal.py
    r = hevdp_cli("run", CONFIGS[arch], "--out", str(out), "--quiet",
                  *[a for s in sets for a in ("--set", s)], cwd=ROOT, timeout=600)
    assert r.returncode == 0, r.stderr
    s = pd.read_parquet(out / "summary.parquet")
    assert list(s["architecture"]) == [arch] * 3 and list(s["strategy"]) == ["dp_optimum", "power_follower", "ecms_const"]
    assert (s["gap_to_optimum_pct"].iloc[1:] > -0.5).all()
    traj = pd.read_parquet(next((out / "cases").glob("case=*/part.parquet")))
    source = "engine_power_kW" if arch == "parallel" else "egu_power_kW"
    assert {"soc", "battery_current_A", source, f"{source}_ecms_const", "soc_power_follower"} <= set(traj.columns)
    assert f"| {arch} | bs120 | ecms_const |" in (out / "tables" / "causal.md").read_text()
