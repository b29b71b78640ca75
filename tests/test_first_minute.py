"""The first minute of a new user: a light start (``hevdp --help`` loads neither numba nor
pandas nor matplotlib; ``validate`` neither pandas nor, without a sweep, numba; a run without
figures no matplotlib), a cold kernel cache that says it compiles and keeps that time out of
``runtime_s``, and ``--no-plots``."""

from __future__ import annotations

import ast
import os
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest

from conftest import braunschweig_head
from cli_harness import hevdp

ROOT = Path(__file__).resolve().parents[1]
HEAVY = ("numba", "pandas", "pyarrow", "matplotlib", "pydantic")
COARSE = ["--set", "solver.soc_step=0.01", "--set", "solver.current_step_A=10", "--set", "solver.iterations=2"]


def test_the_command_line_starts_light():
    code = ("import sys, hevdp.cli, hevdp; "
            f"print(sorted(m for m in {HEAVY!r} if m in sys.modules))")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == "[]"


def _loaded_after(args, packages) -> list[str]:
    """Which of ``packages`` a command loads: ``hevdp ARGS`` in a fresh process (exit 0)."""
    code = ("import sys\nfrom hevdp.cli import app\napp(sys.argv[2:], standalone_mode=False)\n"
            "print(sorted({m.partition('.')[0] for m in sys.modules} & set(sys.argv[1].split(','))))\n")
    r = subprocess.run([sys.executable, "-c", code, ",".join(packages), *args], cwd=ROOT, capture_output=True,
                       text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    return ast.literal_eval(r.stdout.strip().splitlines()[-1])


def test_a_run_without_figures_does_not_load_matplotlib(tmp_path):
    """--no-plots (output.plots: false) keeps matplotlib out of the process, as the option's
    help says: its import is a tenth of a short run's start."""
    csv = braunschweig_head(60, tmp_path)
    assert _loaded_after(["run", "configs/reference.yaml", "--out", str(tmp_path / "out"), "--quiet", "--no-plots",
                          "--set", f"cycle.name={csv}", *COARSE], ["matplotlib"]) == []
    assert (tmp_path / "out" / "summary.parquet").is_file() and not (tmp_path / "out" / "plots").exists()


def test_no_study_loads_matplotlib_before_it_draws():
    """Every study's function (hevdp.studies.registry) loads its figures' modules only in its
    plots step: a run with output.plots false, and every pool worker of a sweep, go without
    matplotlib (0.1-0.2 s of each process's start)."""
    code = ("import sys\nfrom hevdp.studies.registry import STUDIES, study_function\n"
            "for kind in STUDIES: study_function(kind)\n"
            "print(len(STUDIES), 'matplotlib' in sys.modules)\n")
    r = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    from hevdp.studies.registry import STUDIES
    assert r.stdout.split() == [str(len(STUDIES)), "False"]


def test_a_cost_study_without_figures_draws_none(tmp_path):
    """output.plots: false holds for the cost study too, whose figures were drawn with its
    tables: no plots/ folder, no matplotlib."""
    csv = braunschweig_head(60, tmp_path)
    assert _loaded_after(["run", "configs/cost_optimal.yaml", "--out", str(tmp_path / "out"), "--quiet", "--no-plots",
                          "--set", f"cycle.name={csv}", "--set", "sweep.vehicle.battery.capacity_Ah=[40]",
                          "--set", "sweep.objective.beta=[0, 1]", "--set", "solver.method=dp",
                          "--set", "solver.soc_step=0.01"], ["matplotlib"]) == []
    assert (tmp_path / "out" / "tables" / "table_6_9.md").is_file() and not (tmp_path / "out" / "plots").exists()


def test_validate_loads_neither_the_engine_nor_pandas():
    """validate checks the cycles and lists a sweep's cases without numba (a scenario without
    a sweep), pandas or matplotlib: half its start (0.8 -> 0.5 s)."""
    assert _loaded_after(["validate", "configs/reference.yaml"], ["numba", "pandas", "matplotlib"]) == []
    # a sweep's fingerprints read the architecture's input tables: its package loads the engine
    assert _loaded_after(["validate", "configs/cost_optimal.yaml"], ["pandas", "matplotlib"]) == []


@pytest.mark.slow
def test_cold_cache_says_it_compiles_and_keeps_it_out_of_runtime(tmp_path):
    csv = braunschweig_head(60, tmp_path)
    env = dict(os.environ, HEVDP_CACHE_DIR=str(tmp_path / "kernels"))
    r = hevdp("run", "reference", "--set", f"cycle.name={csv}", *COARSE, "--out", str(tmp_path / "out"), "--no-plots",
              cwd=tmp_path, env=env, timeout=1800)   # env: a process, the cache folder read at import
    assert r.returncode == 0, r.stderr[-2000:]
    assert "compiling kernels (one-off): " in r.stderr and "cached for later runs" in r.stderr
    row = pd.read_parquet(tmp_path / "out" / "summary.parquet").iloc[0]
    assert row["compile_s"] > 5.0 and row["runtime_s"] < row["compile_s"] / 5
    assert not (tmp_path / "out" / "plots").exists()
