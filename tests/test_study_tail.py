"""The shared study tail (``hevdp.studies.tail``): the tables into ``output.tables_dir`` under
the thesis tables' names (what the Makefile's study targets ask for), only once every case has
finished; the Makefile copies nothing itself."""

from __future__ import annotations

import re
from pathlib import Path
from types import SimpleNamespace

import pandas as pd
import pytest

import hevdp
from hevdp.errors import InfeasibleError
from hevdp.studies.sizing_motors import shared_tables
from hevdp.studies.tail import finish

ROOT = Path(__file__).resolve().parent.parent


def _loaded(tables_dir, **sets):
    return hevdp.load_scenario("thermal", {"output.tables_dir": str(tables_dir), "output.plots": False, **sets})


def test_finish_writes_the_tables_into_the_tables_dir_under_their_shared_names(tmp_path):
    ls = _loaded(tmp_path / "shared")
    files = {"tables/table_6_5.md": "six five\n", "tables/other.md": "other\n", "answer.md": "answer\n"}
    finish(ls, tmp_path / "out", [], pd.DataFrame({"a": [1]}), [], files=lambda: files,
           shared_tables={"table_6_5.md": "table_6_7.md"})
    assert (tmp_path / "out" / "tables" / "table_6_5.md").read_text() == "six five\n"
    assert sorted(p.name for p in (tmp_path / "shared").iterdir()) == ["table_6_7.md"]
    assert (tmp_path / "shared" / "table_6_7.md").read_text() == "six five\n"
    # default: every table under its own name, answer.md not among them
    finish(ls, tmp_path / "out2", [], pd.DataFrame({"a": [1]}), [], files=lambda: files)
    assert sorted(p.name for p in (tmp_path / "shared").iterdir()) == ["other.md", "table_6_5.md", "table_6_7.md"]


def test_no_shared_tables_while_a_case_has_failed(tmp_path):
    ls = _loaded(tmp_path / "shared")
    case = SimpleNamespace(label="cycle=x")
    with pytest.raises(InfeasibleError, match="1 of 2 cases failed"):
        finish(ls, tmp_path / "out", [case, case], pd.DataFrame({"a": [1]}), [(case, "infeasible")],
               files=lambda: {"tables/t.md": "partial\n"})
    assert (tmp_path / "out" / "tables" / "t.md").is_file() and not (tmp_path / "shared").exists()


def test_without_a_tables_dir_nothing_is_shared(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    ls = hevdp.load_scenario("thermal", {"output.plots": False})
    finish(ls, tmp_path / "out", [], pd.DataFrame({"a": [1]}), [], files=lambda: {"tables/t.md": "x\n"})
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]


@pytest.mark.parametrize("sets, gears, name", [
    ({}, [1.0], {"table_6_5.md": "table_6_5.md"}),
    ({}, [1.0, 1.5], {"second_gear.md": "second_gear.md"}),
    ({"vehicle.storage": "supercap"}, [1.0], {"table_6_5.md": "table_6_7.md"}),
    ({"vehicle.storage": "supercap", "study.motors.min_capacitance": True}, [1.0], {"table_6_5.md": "table_6_8.md"}),
])
def test_the_motor_study_names_the_thesis_table_it_stands_for(sets, gears, name):
    sc = hevdp.load_scenario("sizing_motors", sets).scenario
    assert shared_tables(sc, pd.DataFrame({"gear2_factor": gears})) == name


def test_the_makefile_copies_no_table_and_its_study_targets_share_theirs():
    text = (ROOT / "Makefile").read_text()
    recipes = [line.strip() for line in text.splitlines() if line.startswith("\t")]
    assert not [r for r in recipes if re.search(r"(^|&&|;)\s*@?(cp|mv|install)\s", r)], "a table copied by make"
    runs = [r for r in recipes if " run configs/" in r]
    tabled = ("cost_optimal", "sizing_sources", "sizing_motors", "thermal", "start_stop", "causal")
    for r in runs:
        config = re.search(r"run configs/(\w+)\.yaml", r).group(1)
        if config.startswith(tabled):
            assert "$(TABLES)" in r, r
    assert "TABLES := --set output.tables_dir=results/tables" in text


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
