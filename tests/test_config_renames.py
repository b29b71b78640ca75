"""Renamed scenario keys: ``study.sizing.egu_*`` are now ``source_*`` (they size the engine and
the fuel cell too). The old names are accepted with a ``HevdpWarning`` and are hashed in their
old spelling, so an output folder written with them (or before the rename) keeps its scenario
key and case ids: its sweep resumes."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import hevdp
from hevdp.config import schema
from hevdp.config.keys import COSMETIC, case_key, scenario_key, stable_hash
from hevdp.config.loader import load_scenario_data
from hevdp.errors import ConfigError, HevdpWarning
from hevdp.runner.sweep import expand

from cli_harness import hevdp as hevdp_cli

ROOT = Path(__file__).resolve().parent.parent
OLD = {"egu_power_min_kW": 5, "egu_power_max_kW": 300, "egu_price_EUR_per_kW": 90}
NEW = {"source_power_min_kW": 5, "source_power_max_kW": 300, "source_price_EUR_per_kW": 90}


@pytest.fixture(autouse=True)
def _warn_every_time(monkeypatch):
    monkeypatch.setattr(schema, "_WARNED", set())   # once per process otherwise


def _raw(cycle: str, sizing: dict) -> dict:
    return {"name": "rename", "cycle": {"name": cycle},
            "solver": {"method": "dp", "soc_step": 0.01, "current_step_C": 0.25},
            "study": {"kind": "sizing_sources", "soc0": 0.85, "soc_final": 0.85,
                      "sizing": {**sizing, "tolerance_kW": 50}},
            "output": {"plots": False},
            "sweep": {"vehicle.battery.capacity_Ah": [20, 30]}}


def _load(raw: dict):
    return load_scenario_data(raw, ROOT / "configs" / "x.yaml")


def test_old_keys_are_accepted_with_a_warning_and_set_the_new_fields():
    with pytest.warns(HevdpWarning, match=r"study\.sizing\.egu_power_max_kW is deprecated: it is now "
                                          r"study\.sizing\.source_power_max_kW"):
        old = _load(_raw("braunschweig", OLD)).scenario.study.sizing
    assert (old.source_power_min_kW, old.source_power_max_kW, old.source_price_EUR_per_kW) == (5, 300, 90)
    schema._WARNED.clear()
    with pytest.warns(HevdpWarning, match="egu_power_max_kW is deprecated"):
        ls = hevdp.load_scenario("sizing_sources", ["study.sizing.egu_power_max_kW=250"])
    assert ls.scenario.study.sizing.source_power_max_kW == 250


def test_an_old_and_a_new_name_together_are_an_error():
    with pytest.raises(ConfigError, match="egu_power_min_kW and source_power_min_kW both given"):
        _load(_raw("braunschweig", {"egu_power_min_kW": 5, "source_power_min_kW": 6}))


def test_old_and_new_spelling_hash_alike_and_as_before_the_rename():
    with pytest.warns(HevdpWarning):
        old = _load(_raw("braunschweig", OLD) | {"sweep": {"study.sizing.egu_power_max_kW": [300, 400]}})
    new = _load(_raw("braunschweig", NEW) | {"sweep": {"study.sizing.source_power_max_kW": [300, 400]}})
    assert scenario_key(old.scenario) == scenario_key(new.scenario)
    assert [c.case_id for c in expand(old)] == [c.case_id for c in expand(new)]
    assert [c.scenario.study.sizing.source_power_max_kW for c in expand(new)] == [300, 400]
    # the hashed text is the one before the rename: the keys of existing folders stay
    hashed = case_key(new.scenario)["study"]["sizing"]
    assert set(OLD) <= set(hashed) and not set(NEW) & set(hashed)
    before = new.scenario.model_dump(mode="json", exclude=COSMETIC)   # as the schema dumped it then
    was = {v: k for k, v in schema.SizingConfig.RENAMED.items()}
    before["study"]["sizing"] = {was.get(k, k): v for k, v in before["study"]["sizing"].items()}
    before["sweep"] = {"study.sizing.egu_power_max_kW": [300, 400]}
    assert stable_hash(before)[:16] == scenario_key(new.scenario)


def test_an_output_folder_written_with_the_old_keys_resumes_with_the_new(tmp_path):
    d = np.loadtxt(ROOT / "cycles" / "braunschweig.csv", delimiter=",", skiprows=1)[:31]
    c = tmp_path / "bs30.csv"
    np.savetxt(c, d, delimiter=",", header="time_s,speed_kmh", comments="", fmt="%.4f")
    out = tmp_path / "o"
    with pytest.warns(HevdpWarning):
        first = hevdp.run(_load(_raw(str(c), OLD)), out, jobs=1)
    rows = sorted((out / "rows").glob("case=*.parquet"))
    stamps = [p.stat().st_mtime_ns for p in rows]
    assert len(rows) == 2
    again = hevdp.run(_load(_raw(str(c), NEW)), out, jobs=1)   # same folder, no force: the same scenario
    assert sorted((out / "rows").glob("case=*.parquet")) == rows
    assert [p.stat().st_mtime_ns for p in rows] == stamps   # no case solved again
    assert list(again.summary["case_id"]) == list(first.summary["case_id"])
    assert list(again.summary["p_egu_min_kW"]) == list(first.summary["p_egu_min_kW"])


def test_the_cli_says_so_in_one_warning_line():
    r = hevdp_cli("validate", "configs/sizing_sources.yaml",
                  "--set", "study.sizing.egu_power_max_kW=500", cwd=ROOT, timeout=300)
    assert r.returncode == 0, r.stderr
    lines = [ln for ln in r.stderr.splitlines() if "deprecated" in ln]
    assert lines == ["warning: study.sizing.egu_power_max_kW is deprecated: it is now study.sizing.source_power_max_kW "
                     "(it sizes the engine and the fuel cell too); the old name is accepted for now"]
    assert "schema.py" not in r.stderr and "source_power_max_kW: 500.0" in r.stdout
