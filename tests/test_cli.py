"""End-to-end command-line tests (coarse grids, short cycles)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from hevdp.io.parquet import read_metadata

from conftest import braunschweig_head
from cli_harness import ONE_PROCESS, hevdp

ROOT = Path(__file__).resolve().parents[1]
KEYS = ["duration_s", "length_km", "mean_speed_kmh", "max_speed_kmh", "idle_time_s", "mean_power_kW", "max_power_kW", "brake_energy_kWh"]
COARSE = ["--set", "solver.soc_step=0.01", "--set", "solver.current_step_A=10", "--set", "solver.iterations=2"]
PNG = ["--set", "output.figure_formats=[png]"]   # the thermal figures' PDFs: the quick report (test_report.py)


@pytest.fixture(scope="module")
def short_cycle(tmp_path_factory) -> Path:
    """The first 300 s of Braunschweig."""
    return braunschweig_head(300, tmp_path_factory.mktemp("cyc"))


@pytest.mark.parametrize("name", ["braunschweig", "manhattan"])
def test_cycles_info_json_keys(name):
    r = hevdp("cycles", "info", name, "--json")
    assert r.returncode == 0, r.stderr
    info = json.loads(r.stdout)
    assert list(info) == KEYS + ["provenance"] and info["provenance"]["library name"] == name
    assert all(np.isfinite(info[k]) and info[k] >= 0 for k in KEYS)


def test_validate_bad_value_exit_2():
    r = hevdp("validate", "configs/reference.yaml", "--set", "vehicle.battery.capacity_Ah=-40")
    assert r.returncode == 2
    assert "vehicle.battery.capacity_Ah: must be > 0, got -40" in r.stderr
    assert "Traceback" not in r.stderr


def test_validate_prints_resolved_scenario():
    r = hevdp("validate", "configs/reference.yaml")
    assert r.returncode == 0, r.stderr
    assert "efficiency_scale: 0.91" in r.stdout and "soc_final_tolerance" in r.stdout


def test_run_short_cycle_writes_outputs(tmp_path, short_cycle):
    out = tmp_path / "out"
    r = hevdp("run", "configs/reference.yaml", "--out", str(out), "--quiet", "--set", f"cycle.name={short_cycle}", *COARSE)
    assert r.returncode == 0, r.stderr
    s = pd.read_parquet(out / "summary.parquet")
    for col in ["cycle", "fuel_L", "fuel_L_per_100km", "soc_final", "runtime_s", "n_states", "n_controls", "iterations"]:
        assert col in s.columns
    assert s.loc[0, "iterations"] == 2 and s.loc[0, "n_controls"] == 61
    assert abs(s.loc[0, "soc_final"] - 0.85) <= 2e-5
    assert s.loc[0, "balance_residual_max"] < 1e-9
    meta = read_metadata(out / "summary.parquet")
    assert "name: reference" in meta["scenario"] and meta["version"]
    traj = pd.read_parquet(next((out / "cases").glob("case=*/part.parquet")))
    assert len(traj) == 300 and not traj.isna().any().any()
    assert (out / "plots" / "soc.png").stat().st_size > 1000
    assert (out / "plots" / "egu_efficiency_histogram.png").exists()


def test_infeasible_scenario_clear_error(tmp_path, short_cycle):
    """A tiny EGU and battery cannot serve the cycle: exit 3, the time step and the reason."""
    r = hevdp("run", "configs/reference.yaml", "--out", str(tmp_path / "x"), "--quiet",
              "--set", f"cycle.name={short_cycle}", "--set", "vehicle.egu.max_power_kW=20",
              "--set", "vehicle.battery.capacity_Ah=5", "--set", "solver.current_min_A=null",
              "--set", "solver.current_max_A=null", *COARSE)
    assert r.returncode == 3
    assert "infeasible" in r.stderr and "time step" in r.stderr and "exceeds" in r.stderr
    assert "Traceback" not in r.stderr
    assert not (tmp_path / "x" / "summary.parquet").exists()


def test_malformed_cycle_exit_2(tmp_path):
    bad = tmp_path / "bad.csv"
    bad.write_text("time_s,speed_kmh\n0,0\n1,-3\n2,0\n")
    r = hevdp("cycles", "info", str(bad))
    assert r.returncode == 2 and "negative" in r.stderr and "Traceback" not in r.stderr


def test_thermal_study_columns_and_outputs(tmp_path, short_cycle):
    out = tmp_path / "th"
    r = hevdp("run", "configs/thermal.yaml", "--out", str(out), "--quiet", "--set", f"cycle.name={short_cycle}",
              "--set", "sweep.study.thermal.cop=[2]", *COARSE, *PNG, *ONE_PROCESS)
    assert r.returncode == 0, r.stderr
    s = pd.read_parquet(out / "summary.parquet")
    for col in ["cycle", "resistance_model", "cop", "fuel_L", "temperature_max_C"]:
        assert col in s.columns
    assert sorted(s["resistance_model"]) == ["constant", "temperature"]
    assert (s["temperature_max_C"] <= 30 + 1e-9).all() and (s["temperature_min_C"] >= 20 - 1e-9).all()
    assert (abs(s["temperature_final_C"] - 25) <= 1 + 1e-9).all()
    assert (s["balance_residual_max"] < 1e-9).all()
    assert (out / "tables" / "table_6_15.md").exists() and (out / "plots" / "fig_6_27.png").stat().st_size > 1000
    traj = pd.read_parquet(next((out / "cases").glob("case=*/part.parquet")))
    assert {"temperature_C", "cooling_power_kW"} <= set(traj.columns) and len(traj) == 300


def test_start_stop_study_columns_and_outputs(tmp_path, short_cycle):
    out = tmp_path / "ss"
    r = hevdp("run", "configs/start_stop.yaml", "--out", str(out), "--quiet", "--set", f"cycle.name={short_cycle}",
              "--set", "sweep.study.start_stop.t_idle_min_s=[0, 5, 20]", *COARSE, *ONE_PROCESS)
    assert r.returncode == 0, r.stderr
    s = pd.read_parquet(out / "summary.parquet").sort_values("t_idle_min_s")
    for col in ["cycle", "t_idle_min_s", "fuel_L", "n_starts"]:
        assert col in s.columns
    assert list(s["t_idle_min_s"]) == [0.0, 5.0, 20.0]
    assert s["fuel_L"].is_monotonic_increasing and s["n_starts"].is_monotonic_decreasing
    lim = pd.read_parquet(out / "limits.parquet").set_index("limit")
    # t_idle,min = 0 is the "engine off when not needed" limit of 6.6.1
    assert s["fuel_L"].iloc[0] == pytest.approx(lim.loc["engine_off", "fuel_L"], rel=1e-6)
    assert s["n_starts"].iloc[0] == lim.loc["engine_off", "n_starts"]
    assert lim.loc["always_idle", "fuel_L"] >= s["fuel_L"].max() - 1e-9
    for f in ("fig_6_29.png", "fig_6_30.png"):
        assert (out / "plots" / f).stat().st_size > 1000
    assert "limit: always idling" in (out / "tables" / "start_stop.md").read_text()


def test_start_stop_bad_engine_final_exit_2(tmp_path):
    r = hevdp("validate", "configs/start_stop.yaml", "--set", "study.start_stop.engine_final=maybe")
    assert r.returncode == 2 and "engine_final" in r.stderr and "Traceback" not in r.stderr
    r = hevdp("validate", "configs/thermal.yaml", "--set", "study.thermal.temperature0_C=35")
    assert r.returncode == 2 and "temperature0_C" in r.stderr
    r = hevdp("validate", "configs/thermal.yaml", "--set", "study.thermal.coolng_powers_kW=[0]")
    assert r.returncode == 2 and "coolng_powers_kW" in r.stderr
