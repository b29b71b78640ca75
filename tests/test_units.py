"""Units of every column (Parquet metadata and the API frames' ``attrs["units"]``), and the
output files written with one set of permissions."""

from __future__ import annotations

import stat
from pathlib import Path

import numpy as np
import pytest

import hevdp
from hevdp.io.parquet import column_unit, read_metadata
from hevdp.studies.registry import STUDIES

from conftest import braunschweig_head

ROOT = Path(__file__).resolve().parents[1]
COARSE = {"solver.soc_step": 0.01, "solver.current_step_A": 10, "solver.iterations": 1, "sweep": {}}
# a bundled scenario of every study kind (and architecture of the reference study)
SCENARIOS = ["reference", "parallel_reference", "fuelcell_reference", "periodic", "cost_optimal", "sizing_sources",
             "thermal", "start_stop", "sizing_motors", "causal", "realtime", "architectures"]
# what a scenario needs beyond the one short cycle: the realtime study trains on other cycles
EXTRA = {"realtime": {"study.realtime.split": "fixed", "study.realtime.train_cycles": ["manhattan"],
                      "study.realtime.mpc.horizons_s": [10]}}


@pytest.fixture(scope="module")
def bs60(tmp_path_factory) -> Path:
    return braunschweig_head(60, tmp_path_factory.mktemp("cyc"))


def test_named_columns_have_their_units():
    f = np.dtype(float)
    assert column_unit("fuel_L_iteration_1", f) == "L" and column_unit("runtime_s_iteration_3", f) == "s"
    assert column_unit("hydrogen_kg_per_100km", f) == "kg/(100 km)"
    assert column_unit("energy_kWh_per_100km", f) == "kWh/(100 km)"
    assert column_unit("gap_to_optimum_pct", f) == "%" and column_unit("total_kEUR", f) == "kEUR"
    assert column_unit("winding_max_C", f) == "degC" and column_unit("max_discharge_C", f) == "1/h"
    assert column_unit("cycle", np.dtype(object)) == "text"
    assert column_unit("mystery", f, strict=True) is None


@pytest.mark.slow
def test_every_column_of_every_study_has_a_unit(bs60, tmp_path):
    from hevdp.config.loader import load_scenario

    kinds = {load_scenario(name).scenario.study.kind for name in SCENARIOS}
    assert kinds == set(STUDIES), set(STUDIES) - kinds
    missing = {}
    for name in SCENARIOS:
        out = tmp_path / name
        res = hevdp.run(hevdp.load_scenario(name, {"cycle.name": str(bs60), **COARSE, **EXTRA.get(name, {}),
                                                   "output.plots": False}), out, jobs=1)
        for table, df in {"summary": res.summary, **res.tables}.items():
            file = out / f"{table}.parquet"
            meta = read_metadata(file)["units"]
            for c in df.columns:
                strict = column_unit(c, df[c].dtype, strict=True)
                if strict is None or meta.get(c) != strict or df.attrs["units"].get(c) != strict:
                    missing[f"{name}/{table}/{c}"] = (strict, meta.get(c), df.attrs["units"].get(c))
    assert not missing, missing


def test_api_frames_carry_units(bs60, tmp_path):
    sc = hevdp.load_scenario("reference", {"cycle.name": str(bs60), **COARSE})
    sol = hevdp.solve(sc)
    assert sol.trajectory.attrs["units"]["battery_current_A"] == "A"
    assert sol.trajectory.attrs["units"]["cycle"] == "text"
    assert sol.passes.attrs["units"]["runtime_s"] == "s"
    res = hevdp.run(sc, tmp_path / "out", jobs=1)
    assert res.summary.attrs["units"]["fuel_L_iteration_1"] == "L"
    assert res.trajectory(cycle="bs60").attrs["units"]["speed_kmh"] == "km/h"
    modes = {p.name: stat.S_IMODE(p.stat().st_mode) for p in (tmp_path / "out").iterdir() if p.is_file()}
    assert {"scenario.yaml", "sweep.json", "summary.parquet"} <= set(modes)
    assert len(set(modes.values())) == 1, modes
