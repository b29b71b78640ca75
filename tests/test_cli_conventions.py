"""Console conventions: --version, plain-YAML validate that round-trips, --json on run, the
results table with the swept columns, exit code 3 for an infeasible scenario."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

import hevdp

from conftest import braunschweig_head
from cli_harness import hevdp as hevdp_cli

ROOT = Path(__file__).resolve().parents[1]
LONG = " ".join(["a long description that a console would wrap"] * 4)
COARSE = ["--set", "solver.soc_step=0.01", "--set", "solver.current_step_A=10", "--set", "solver.iterations=2"]


def test_version():
    for args in (["--version"], ["version"]):
        r = hevdp_cli(*args)
        assert r.returncode == 0 and r.stdout == f"{hevdp.__version__}\n"


@pytest.mark.parametrize("args", [
    ["--version"],
    ["run", "--bogus"],                                                        # usage: exit 2
    ["validate", "configs/reference.yaml", "--set", "solver.soc_step=-1"],     # bad input: one line
    ["validate", "configs/sizing_sources.yaml", "--set", "study.sizing.egu_power_max_kW=500"],  # a notice
    ["cycles", "info", "manhattan", "--json"],
])
def test_a_command_in_the_test_process_answers_as_its_own_process(args):
    """Most of the suite runs the command line in the test's process (tests/cli_harness.py):
    the exit code, stdout and stderr are those of the command's own process."""
    here, apart = hevdp_cli(*args), hevdp_cli(*args, process=True)
    assert (here.returncode, here.stdout, here.stderr) == (apart.returncode, apart.stdout, apart.stderr)
    assert here.stdout or here.stderr


@pytest.mark.parametrize("config", ["reference.yaml", "cost_optimal.yaml"])
def test_validate_round_trips(tmp_path, config):
    """validate a.yaml > b.yaml && validate b.yaml: the same scenario, the same text."""
    r = hevdp_cli("validate", str(ROOT / "configs" / config), "--set", f"description={LONG}", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    b = tmp_path / "b.yaml"
    b.write_text(r.stdout)
    r2 = hevdp_cli("validate", str(b), cwd=tmp_path)
    assert r2.returncode == 0, r2.stderr
    assert r2.stdout == r.stdout
    assert hevdp.load_scenario(b).scenario == hevdp.load_scenario(ROOT / "configs" / config,
                                                                  {"description": LONG}).scenario


def test_run_json_and_table_with_swept_columns(tmp_path):
    cyc = braunschweig_head(60, tmp_path)
    args = ["run", "reference", "--out", str(tmp_path / "o"), "-j", "1", "--set", f"cycle.name={cyc}",
            "--set", "sweep.vehicle.battery.capacity_Ah=[40, 60]", *COARSE,
            "--set", "output.figure_formats=[png]"]   # the reference figures in every format: test_plots.py
    r = hevdp_cli(*args, "--json", "-q", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    data = json.loads(r.stdout)
    assert data["output"] == str(tmp_path / "o")
    assert [row["param.vehicle.battery.capacity_Ah"] for row in data["summary"]] == [40, 60]
    assert all(row["fuel_L"] > 0 and row["cycle"] == "bs60" for row in data["summary"])
    r = hevdp_cli(*args, cwd=tmp_path)   # done: both cases are skipped, the table is printed
    assert r.returncode == 0, r.stderr
    header = r.stdout.splitlines()[0].split()
    assert header[:3] == ["vehicle.battery.capacity_Ah", "cycle", "fuel_L"]
    assert "2 of 2 cases already done" in r.stderr


def test_infeasible_exit_3_names_keys(tmp_path):
    cyc = braunschweig_head(60, tmp_path)
    r = hevdp_cli("run", "reference", "--out", str(tmp_path / "x"), "-q", "--set", f"cycle.name={cyc}",
                  "--set", "vehicle.egu.max_power_kW=20", "--set", "vehicle.battery.capacity_Ah=5", *COARSE, cwd=tmp_path)
    assert r.returncode == 3, r.stderr
    assert "infeasible" in r.stderr and "vehicle.egu.max_power_kW" in r.stderr and "Traceback" not in r.stderr
    r = hevdp_cli("validate", "reference", "--set", "vehicle.battery.capacity_Ah=-5", cwd=tmp_path)
    assert r.returncode == 2 and "vehicle.battery.capacity_Ah: must be > 0, got -5" in r.stderr
