"""The shared study tail (``hevdp.studies.tail``): every study ends in it."""

from __future__ import annotations

from pathlib import Path

import pandas as pd

import hevdp

ROOT = Path(__file__).resolve().parent.parent


def test_every_study_ends_in_the_shared_tail():
    """Each function of the registry returns through ``finish`` (tables, answer.md, figures, the
    tables dir and the failures in one order)."""
    import ast
    import inspect
    from importlib import import_module

    from hevdp.studies.registry import STUDIES
    for kind, (module, name) in STUDIES.items():
        fn = getattr(import_module(f"hevdp.studies.{module}"), name)
        tree = ast.parse(inspect.getsource(fn))
        returns = [n for n in ast.walk(tree) if isinstance(n, ast.Return) and n.value is not None
                   and not any(isinstance(f, ast.FunctionDef) and f.name != name and n in ast.walk(f)
                               for f in ast.walk(tree))]
        assert returns and all(isinstance(r.value, ast.Call) and getattr(r.value.func, "id", "") == "finish"
                               for r in returns), kind


def test_periodic_study_figures_and_rows(tmp_path):
    import numpy as np
    d = np.loadtxt(ROOT / "cycles" / "braunschweig.csv", delimiter=",", skiprows=1)[:81]
    c = tmp_path / "bs80.csv"
    np.savetxt(c, d, delimiter=",", header="time_s,speed_kmh", comments="", fmt="%.4f")
    out = tmp_path / "o"
    hevdp.run(hevdp.load_scenario("periodic", {"cycle.name": str(c), "study.repetitions": 2,
                                               "study.soc0_values": [0.6, 0.8], "solver.method": "dp",
                                               "solver.soc_step": 0.005, "solver.current_step_A": 5,
                                               "output.figure_formats": ["png"]}), out)
    s = pd.read_parquet(out / "summary.parquet")
    assert list(s["soc0"]) == [0.6, 0.8] and s["feasible"].all()
    assert (s["soc_start_last_repetition"] == s["soc_end_rep_1"]).all()
    assert (out / "plots" / "periodic_bs80.png").stat().st_size > 1000
