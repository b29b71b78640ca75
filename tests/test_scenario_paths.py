"""Paths in a scenario resolve against the scenario's folder, from any current folder (the
cycle file as ``vehicle.base`` does), and ``validate`` checks that the cycles exist."""

from __future__ import annotations

from pathlib import Path

import yaml

from conftest import braunschweig_head
from cli_harness import hevdp

ROOT = Path(__file__).resolve().parents[1]


def test_relative_cycle_path_validates_and_runs_the_same_from_anywhere(tmp_path):
    sub = tmp_path / "study"
    sub.mkdir()
    braunschweig_head(60, sub)
    (sub / "sc.yaml").write_text(yaml.safe_dump({
        "name": "rel", "vehicle": {"base": "vehicles/series_bus.yaml"}, "cycle": {"name": "bs60.csv"},
        "solver": {"soc_step": 0.01, "current_step_A": 10, "iterations": 1}, "study": {"kind": "reference"}}))
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    for cwd, scen in ((sub, "sc.yaml"), (elsewhere, str(sub / "sc.yaml"))):
        v = hevdp("validate", scen, cwd=cwd)
        assert v.returncode == 0, v.stderr
        assert str((sub / "bs60.csv").resolve()) in v.stdout
    r = hevdp("run", str(sub / "sc.yaml"), "--cycle", "bs60.csv", "--out", str(tmp_path / "out"), "--no-plots", "--quiet",
              cwd=elsewhere)
    assert r.returncode == 0, r.stderr[-2000:]


def test_validate_refuses_a_cycle_that_does_not_exist(tmp_path):
    r = hevdp("validate", "reference", "--set", "cycle.name=nosuchcycle", cwd=tmp_path)
    assert r.returncode == 2, r.stdout + r.stderr
    assert "nosuchcycle" in r.stderr and "Traceback" not in r.stderr
