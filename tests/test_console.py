"""What the console shows after a run: the columns that tell cases apart, tables unwrapped,
a fuel cell's fuel named a diesel equivalent."""

from __future__ import annotations

import pandas as pd

from hevdp.cli import print_results

from conftest import braunschweig_head
from cli_harness import hevdp

COARSE = ["--set", "solver.soc_step=0.01", "--set", "solver.current_step_A=10", "--set", "solver.iterations=1"]


def test_causal_console_tells_strategies_apart_and_keeps_tables_whole(tmp_path):
    csv = braunschweig_head(60, tmp_path)
    r = hevdp("run", "causal", "--set", f"cycle.name={csv}", *COARSE,
              "--set", "sweep={}", "--out", str(tmp_path / "out"), "--no-plots", cwd=tmp_path,
              timeout=900)
    assert r.returncode == 0, r.stderr[-2000:]
    table = [line for line in r.stdout.splitlines() if line.startswith("|")]
    assert table and all(line.rstrip().endswith("|") for line in table), table   # no row broken at 80 columns
    header = next(line for line in r.stdout.splitlines() if line.lstrip().startswith("cycle"))
    assert "strategy" in header.split()


def test_fuel_cell_fuel_is_a_diesel_equivalent(capsys):
    print_results(pd.DataFrame({"cycle": ["manhattan", "manhattan"], "architecture": ["series", "fuelcell"],
                                "fuel_L": [2.6, 3.56], "soc_final": [0.85, 0.85]}))
    text = capsys.readouterr().out
    assert "diesel equivalent" in text and "architecture" in text


def test_a_strategy_below_the_optimum_is_called_the_grid_error():
    from hevdp.studies.causal import causal_tables

    rows = pd.DataFrame({"architecture": ["series"] * 2, "cycle": ["m"] * 2, "strategy": ["dp_optimum", "ecms_const"], "feasible": [True, True],
                         "causal": [False, True], "fuel_L": [2.0, 1.99], "soc_final": [0.85, 0.85],
                         "fuel_corrected_L": [2.0, 1.998], "gap_to_optimum_pct": [0.0, -0.1], "gap_linear_pct": [0.0, -0.1],
                         "n_engine_starts": [3, 4], "s_tuned": [float("nan")] * 2, "real_time_factor": [1e3, 1e5],
                         "train_cycle": ["", ""]})
    text = causal_tables(rows)
    assert "| -0.10* |" in text and "grid error of the DP" in text
