"""Causal strategies against the DP optimum (docs/causal.md): coarse grids, short
cycle cuts."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from hevdp import cycles as cyc
from hevdp.causal import kernel as kn, strategies as cs
from hevdp.dp import StageGrids, backward_pass, solve
from hevdp.models.vehicle import stage_kinematics
from hevdp.vehicles.series.powertrain import evaluate, traction_demand
from hevdp.vehicles.series.problems import build_soc_problem
from hevdp.vehicles.soc import control_grid

from conftest import cycle_file, slice_demand
from cli_harness import hevdp

ROOT = Path(__file__).resolve().parents[1]
DSOC = 1e-3            # DP grid of these tests
DI = 5.0               # current grid, A


@pytest.fixture(scope="module")
def demands(bus):
    out = {}
    for name in ("braunschweig", "manhattan"):
        c = cyc.load_cycle(str(cycle_file(name)), dt_s=1.0)
        out[name] = traction_demand(bus, stage_kinematics(c.speed_mps, c.grade_percent, c.dt_s))
    return out


def problem(bus, demand, soc_final=0.85, di=DI):
    return build_soc_problem(bus, demand, control_grid(-120.0, 480.0, di), 0.85, soc_final, 2e-5, 1.0)


def dp(bus, demand, soc_final=0.85, di=DI):
    prob = problem(bus, demand, soc_final, di)
    sol = solve(prob, StageGrids.full(0.0, 1.0, DSOC, prob.n_stages))
    return prob, sol


def fuel_L(bus, demand, x, u) -> float:
    return float(np.sum(evaluate(bus, demand, x, u).fuel_rate_L_per_s))


def test_replay_of_the_dp_controls_reproduces_the_dp(bus, demands):
    """The simulator applies the DP's own current sequence and finds the same SOC trajectory
    and stage costs: it runs on the same model, limits and SOC window as the DP."""
    d = slice_demand(demands["braunschweig"], 0, 150)
    prob, sol = dp(bus, d)
    sim = cs.simulate(prob, bus, "replay", kn.REPLAY, replay=sol.control_index)
    np.testing.assert_array_equal(sim.x, sol.x)
    np.testing.assert_array_equal(sim.stage_cost, sol.stage_cost)


def test_strategy_stops_with_stage_and_cause(bus, demands):
    """A controller that drains the battery before a peak it cannot serve stops there."""
    d = slice_demand(demands["manhattan"], 0, 300)
    prob = problem(bus, d)
    with pytest.raises(cs.InfeasibleError) as exc:   # s = 0.5: the battery is nearly free
        cs.simulate(prob, bus, "ecms_const", kn.ECMS, s_traj=np.full(prob.n_stages, 0.5))
    assert exc.value.stage is not None and f"time step {exc.value.stage}" in str(exc.value)
    assert "exceeds what EGU" in str(exc.value)


def _strategies(prob, bus, rng):
    N = prob.n_stages
    yield cs.simulate(prob, bus, "thermostat", kn.THERMOSTAT,
                      q=(rng.uniform(0.80, 0.85), rng.uniform(0.86, 0.9), rng.uniform(40e3, 150e3)))
    yield cs.simulate(prob, bus, "power_follower", kn.FOLLOWER, q=(0.85, rng.uniform(0, 2e6), rng.uniform(0, 30e3)))
    yield cs.simulate(prob, bus, "ecms", kn.ECMS, s_traj=np.full(N, rng.uniform(2.0, 4.0)))
    yield cs.simulate(prob, bus, "ecms_dis_ch", kn.ECMS_DIS_CH, q=(rng.uniform(3.0, 4.0), rng.uniform(2.0, 3.0)))
    yield cs.simulate(prob, bus, "aecms", kn.AECMS, q=(rng.uniform(2.5, 3.5), 0.85, 0.75, 1, 0.01))
    sol = solve(prob, StageGrids.full(*prob.x_bounds, DSOC, N))
    s = cs.dp_equivalence_factor(prob, bus, sol.grids, sol.x)
    yield cs.simulate(prob, bus, "ecms_dp", kn.ECMS, s_traj=cs.hold_nan(s["s"], s["s_initial"]))


WINDOW = (0.7, 1.0)   # SOC window of the property test (strategies and DP alike)
DI_LATTICE = 10.0     # current grid of the property test, A


def lattice_grids(bus, n_stages, x0=0.85):
    """The SOC grid on which the DP is exact for the current grid: spacing = the SOC step of
    one current step (Coulomb counting), aligned with x0, covering every lattice state in
    WINDOW. Every next state of every control is then a node: no interpolation."""
    step = DI_LATTICE * 1.0 / (3600.0 * bus.battery.capacity_Ah)
    g0 = x0 - np.floor((x0 - WINDOW[0]) / step + 1e-9) * step
    n = int(np.floor((WINDOW[1] - g0) / step + 1e-9)) + 1
    return StageGrids(np.full(n_stages + 1, g0), step, n)


def test_dp_optimum_never_above_corrected_fuel(bus, demands):
    """Property over random short cuts and random strategy parameters: the corrected fuel
    fuel + F*(SOC_0) - F*(SOC_N) (F*: the DP to the strategy's own SOC_N, same model, current
    grid and SOC window) never falls below the optimum F*(SOC_0). The DP runs on the lattice
    grid, where it is exact for the current grid; costs are the DP's objective (the stage
    costs) on both sides. On an ordinary SOC grid the DP lies above the exact optimum by its
    interpolation error, so a near-optimal strategy can come out slightly below it: the
    study's negative gaps of a few 0.01 % (docs/causal.md), bounded here by that error."""
    rng = np.random.default_rng(17)
    for trial in range(3):
        name = ("braunschweig", "manhattan")[trial % 2]
        n = int(rng.integers(40, 90))
        k0 = int(rng.integers(0, demands[name].wheel_power_W.size - n))
        d = slice_demand(demands[name], k0, k0 + n)
        prob = build_soc_problem(bus, d, control_grid(-120.0, 480.0, DI_LATTICE), 0.85, 0.85, 2e-5, 1.0, soc_bounds=WINDOW)
        grids = lattice_grids(bus, n)
        f0 = solve(prob, grids).cost
        f0_grid = solve(prob, StageGrids.full(*WINDOW, DSOC, n)).cost
        assert f0 <= f0_grid + 1e-12          # the ordinary grid is above the exact optimum
        for sim in _strategies(prob, bus, rng):
            fn = solve(dataclasses.replace(prob, x_final=sim.soc_final), grids).cost
            corrected = float(np.sum(sim.stage_cost)) + f0 - fn
            assert corrected >= f0 - 1e-12 * f0, (name, k0, n, sim.strategy, sim.soc_final, corrected - f0)


@pytest.mark.parametrize("tol", [1e-3, 2e-4])
def test_ecms_const_bisection_meets_soc_target(bus, demands, tol):
    d = slice_demand(demands["braunschweig"], 0, 300)
    prob = problem(bus, d)
    sim = cs.ecms_const(prob, bus, 0.85, 1.0, 8.0, tol, 60)
    assert sim.info["met"] and abs(sim.soc_final - 0.85) <= tol
    assert 1.0 < sim.info["s"] < 8.0
    # the premise of the bisection: SOC_N does not fall as s rises
    socs = [cs.simulate(prob, bus, "e", kn.ECMS, s_traj=np.full(prob.n_stages, s)).soc_final
            for s in (2.0, 2.8, sim.info["s"], 3.2, 4.0)]
    assert all(np.diff(socs) >= 0), socs


def test_ecms_dis_ch_bisection_meets_soc_target(bus, demands):
    d = slice_demand(demands["manhattan"], 0, 300)
    sim = cs.ecms_dis_ch(problem(bus, d), bus, 0.85, 0.9, 1.0, 8.0, 1e-3, 60)
    assert sim.info["met"] and abs(sim.soc_final - 0.85) <= 1e-3
    assert sim.info["s_dis"] / sim.info["s_ch"] == pytest.approx(1 / 0.81)


def _dp_hamiltonian(prob, sol, Jext, k, x):
    """c_j + J_{k+1}(x + S_j) per control as the engine interpolates it (inf: inadmissible)."""
    g = sol.grids
    F = np.empty((prob.model.n_features, 1))
    col = np.empty(prob.model.n_features)
    from hevdp.vehicles.series import dp_model as sd
    sd.soc_features(x, prob.params, prob.tables, col)
    F[:, 0] = col
    H = np.full(prob.controls.size, np.inf)
    c = np.full(prob.controls.size, np.inf)
    for j, u in enumerate(prob.controls):
        xn = x + prob.shift[k, j]
        c[j] = sd.soc_cost(k, F, 0, u, prob.exo[k], prob.params, prob.tables)
        if not (sol.bounds_lo[k + 1] <= xn <= sol.bounds_hi[k + 1]) or not np.isfinite(c[j]):
            continue
        pos = (xn - g.g0[k + 1]) / g.d
        m = int(np.floor(pos))
        fr = pos - m
        J = Jext[k + 1]
        H[j] = c[j] + (J[m] if fr < 1e-12 else J[m] + fr * (J[m + 1] - J[m]))
    return H, c, col[0]


def test_ecms_with_dp_s_reproduces_dp_controls(bus, demands):
    """ECMS with s(k) of eq. 3.42 against the DP, decision by decision at the DP's states:
    the ECMS Hamiltonian is the DP's c_j + J_{k+1}(x + S_j) with J_{k+1} linearised (slope
    s(k)). Where the DP's minimum is unique by more than twice the linearisation error over
    the admissible controls, ECMS must pick the DP's control: checked at every such stage.
    Elsewhere (near-ties between neighbouring currents, the idle/charge double minimum, the
    last stages before the terminal band) it may not: docs/causal.md. Closed loop over the
    cut, ECMS-DP picks the DP's current at most stages and lands near the optimum."""
    d = slice_demand(demands["braunschweig"], 0, 200)
    prob, sol = dp(bus, d, di=10.0)
    Jext = backward_pass(prob, sol.grids)[0]
    s = cs.hold_nan(cs.dp_equivalence_factor(prob, bus, sol.grids, sol.x)["s"], 3.0)
    rho_h = cs.fuel_power_per_L(bus)
    unique = 0
    for k in range(prob.n_stages - 1):
        H, c, uoc = _dp_hamiltonian(prob, sol, Jext, k, sol.x[k])
        js = sol.control_index[k]
        ok = np.flatnonzero(np.isfinite(H))
        if ok.size < 2:
            continue
        lin = c[ok] + s[k] * uoc * prob.controls[ok] / rho_h
        r = (H[ok] - lin) - (H[ok] - lin)[ok == js]
        second = np.min(H[ok[ok != js]]) - H[js]
        one = dataclasses.replace(prob, x0=float(sol.x[k]), shift=prob.shift[k:k + 1], exo=prob.exo[k:k + 1])
        sim = cs.simulate(one, bus, "ecms_dp", kn.ECMS, s_traj=s[k:k + 1])
        if second > 2 * np.max(np.abs(r)):
            unique += 1
            assert sim.control_index[0] == js, k
    assert unique >= 20   # the check is not vacuous
    closed = cs.simulate(prob, bus, "ecms_dp", kn.ECMS, s_traj=s)
    assert np.mean(closed.control_index == sol.control_index) >= 0.9
    f0 = fuel_L(bus, d, sol.x, sol.control)
    _, sol_n = dp(bus, d, soc_final=closed.soc_final, di=10.0)
    corrected = fuel_L(bus, d, closed.x, closed.control) + f0 - fuel_L(bus, d, sol_n.x, sol_n.control)
    assert abs(corrected - f0) / f0 < 0.5e-2


def _validate(*sets):
    args = [a for s in sets for a in ("--set", s)]
    return hevdp("validate", "configs/causal.yaml", *args,
                 cwd=ROOT, timeout=120)


@pytest.mark.parametrize("sets, key", [
    (["study.causal.aecms.s0=-1"], "study.causal.aecms.s0: must be > 0"),
    (["study.causal.ecms.s_min=-2"], "study.causal.ecms.s_min: must be > 0"),
    (["study.soc_min=0.5", "study.soc_max=0.9", "study.causal.aecms.soc_ref=0.95"],
     "study.causal.aecms.soc_ref = 0.95 outside the SOC window"),
    (["study.causal.power_follower.soc_ref=1.5"], "study.causal.power_follower.soc_ref: must be <= 1"),
    (["study.causal.strategies=[ecms_const,mpc]"], "study.causal.strategies.1: input should be"),
])
def test_bad_strategy_parameters_exit_2(sets, key):
    r = _validate(*sets)
    assert r.returncode == 2, r.stderr
    assert key in r.stderr and "Traceback" not in r.stderr


def test_study_writes_summary_table_and_plots(tmp_path):
    """The study end to end on a 120 s cut with coarse grids and three strategies."""
    import pandas as pd
    c = np.loadtxt(ROOT / "cycles" / "braunschweig.csv", delimiter=",", skiprows=1)[:121]
    p = tmp_path / "bs120.csv"
    np.savetxt(p, c, delimiter=",", header="time_s,speed_kmh", comments="", fmt="%.4f")
    out = tmp_path / "out"
    sets = [f"cycle.name={p}", "solver.soc_step=0.005", "solver.current_step_A=10", "solver.iterations=1",
            "study.causal.strategies=[thermostat,ecms_const,aecms]", "study.causal.aecms.train_cycles=null",
            f"output.tables_dir={tmp_path / 'shared'}"]   # as the Makefile's targets: results/tables
    r = hevdp("run", "configs/causal.yaml", "--out", str(out), "--quiet",
              *[a for s in sets for a in ("--set", s)], cwd=ROOT, timeout=600)
    assert r.returncode == 0, r.stderr
    s = pd.read_parquet(out / "summary.parquet")
    # the sweep's layout: case id and swept parameters first, then the study's columns
    assert s.columns[0] == "case_id"
    assert [c for c in s.columns if not c.startswith(("case_id", "param."))][:10] == [
        "architecture", "cycle", "strategy", "fuel_L", "fuel_corrected_L", "gap_to_optimum_pct",
        "soc_final", "n_engine_starts", "runtime_s", "real_time_factor"]
    assert list(s["strategy"]) == ["dp_optimum", "thermostat", "ecms_const", "aecms:bs120"]
    assert (s["real_time_factor"].iloc[1:] > 100).all()
    assert "| series | bs120 | thermostat |" in (out / "tables" / "causal.md").read_text()
    assert (tmp_path / "shared" / "causal.md").read_text() == (out / "tables" / "causal.md").read_text()
    for f in ("soc_bs120.png", "s_bs120.png", "fuel_gap.png"):
        assert (out / "plots" / f).stat().st_size > 1000
        assert (out / "plots" / f).with_suffix(".pdf").read_bytes()[:5] == b"%PDF-", f   # the default formats
    traj = pd.read_parquet(out / "cases" / f"case={s['case_id'].iloc[0]}" / "part.parquet")
    assert list(traj.columns[:2]) == ["cycle", "case_id"] and "soc_thermostat" in traj.columns
    # run again: the finished case is reused (an interrupted run resumes), the results unchanged
    r = hevdp("run", "configs/causal.yaml", "--out", str(out),
              *[a for s in sets for a in ("--set", s)], cwd=ROOT, timeout=600)
    assert r.returncode == 0, r.stderr
    assert "1 of 1 cases already done" in r.stderr + r.stdout
    pd.testing.assert_frame_equal(pd.read_parquet(out / "summary.parquet"), s)
