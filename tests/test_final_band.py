"""A final SOC band finer than the SOC grid can hit: recognised, solved with half a grid cell
and recorded, never blamed on the battery; a band the grid can hit is left as it is."""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from cli_harness import hevdp as hevdp_cli

ROOT = Path(__file__).resolve().parents[1]
COARSE_DP = ["--set", "solver.method=dp", "--set", "solver.soc_step=0.01", "--set", "solver.current_step_A=4"]


def test_coarse_parallel_manhattan_runs_with_the_band_recorded(tmp_path):
    r = hevdp_cli("run", "configs/parallel_reference.yaml", "--cycle", "manhattan",
                  *COARSE_DP, "--out", str(tmp_path / "out"), "--quiet", cwd=ROOT, timeout=600)
    assert r.returncode == 0, r.stderr[-2000:]
    row = pd.read_parquet(tmp_path / "out" / "summary.parquet").iloc[0]
    assert row["soc_final_tolerance"] == 0.005 * (1 + 1e-9)
    assert abs(row["soc_final"] - 0.85) <= row["soc_final_tolerance"]
    assert "narrower than one cell of the SOC grid (solver.soc_step 0.01)" in row["note"]
    assert "battery can give" not in row["note"]


def test_band_the_grid_can_hit_is_kept():
    import hevdp

    sc = hevdp.load_scenario("fuelcell_reference", {"cycle.name": "manhattan", "solver.method": "dp",
                                                    "solver.soc_step": 0.01, "solver.current_step_A": 4})
    sol = hevdp.solve(sc)
    assert "soc_final_tolerance" not in sol.summary and abs(sol.summary["soc_final"] - 0.85) <= 2e-5
