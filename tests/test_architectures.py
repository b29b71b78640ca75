"""The comparison study of vehicle architectures (docs/architectures.md) on a short cut of a
cycle and coarse grids: one row per vehicle, the table and the figure, equal battery."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from cli_harness import hevdp

ROOT = Path(__file__).resolve().parents[1]


def test_architectures_study_table_and_figure(tmp_path):
    d = np.loadtxt(ROOT / "cycles" / "braunschweig.csv", delimiter=",", skiprows=1)[:81]
    c = tmp_path / "bs80.csv"
    np.savetxt(c, d, delimiter=",", header="time_s,speed_kmh", comments="", fmt="%.4f")
    out = tmp_path / "o"
    r = hevdp("run", "configs/architectures.yaml", "--quiet", "--out", str(out),
              "--set", f"cycle.name={c}", "--set", "solver.method=dp", "--set", "solver.soc_step=0.005",
              "--set", "solver.current_step_A=5", "--set", "vehicle.battery.capacity_Ah=50",
              "--set", "output.figure_formats=[png]",
              cwd=ROOT, timeout=900)
    assert r.returncode == 0, r.stderr
    s = pd.read_parquet(out / "summary.parquet")
    assert list(s["architecture"]) == ["series", "parallel", "fuelcell"] and s["feasible"].all()
    assert (s["capacity_Ah"] == 50).all()          # the scenario's battery in every vehicle
    assert (s["fuel_L"] > 0).all() and (np.abs(s["soc_final"] - 0.85) <= 2e-5 + 1e-12).all()
    table = (out / "tables" / "architectures.md").read_text()
    assert "| series | series_bus |" in table and "| parallel | parallel_bus |" in table
    assert "| fuelcell | fuelcell_bus |" in table
    # energy per 100 km: LHV of the diesel, or of the fuel cell's hydrogen (its fuel_L is the diesel equivalent)
    fc = s[s["architecture"] == "fuelcell"].iloc[0]
    assert fc["hydrogen_kg"] > 0 and fc["energy_kWh"] == pytest.approx(fc["hydrogen_kg"] * 120.0 / 3.6, rel=1e-9)
    se = s[s["architecture"] == "series"].iloc[0]
    assert se["energy_kWh"] == pytest.approx(se["fuel_L"] * 0.832 * 42.8 / 3.6, rel=1e-9)
    assert (out / "plots" / "architectures.png").stat().st_size > 1000
