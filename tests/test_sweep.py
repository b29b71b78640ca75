"""Batch sweeps: expansion with stable ids, parallel workers, resume, failures isolated."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import yaml

from hevdp.config.loader import load_scenario
from hevdp.errors import InfeasibleError
from hevdp.runner.sweep import expand
from hevdp.studies.reference import run_reference

from conftest import braunschweig_head

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture()
def sweep_scenario(tmp_path) -> Path:
    cyc = braunschweig_head(120, tmp_path)
    sc = {
        "name": "small_sweep",
        "vehicle": {"base": str(ROOT / "configs" / "vehicles" / "series_bus.yaml")},
        "cycle": {"name": str(cyc)},
        "objective": {"kind": "cost"},
        "solver": {"method": "dp", "soc_step": 0.01, "current_step_A": 20},
        "output": {"plots": False},
        # 5 Ah cannot serve the cycle: that case must fail alone
        "sweep": {"objective.beta": [0.0, 0.5], "vehicle.battery.capacity_Ah": [40, 5]},
    }
    p = tmp_path / "sweep.yaml"
    p.write_text(yaml.safe_dump(sc))
    return p


def test_expand_stable_ids(sweep_scenario):
    a = expand(load_scenario(sweep_scenario))
    b = expand(load_scenario(sweep_scenario))
    assert len(a) == 4
    assert [c.case_id for c in a] == [c.case_id for c in b]
    assert len({c.case_id for c in a}) == 4
    assert {c.assignments["objective.beta"] for c in a} == {0.0, 0.5}
    # a change of anything that defines a case changes its id and its fingerprint
    c = expand(load_scenario(sweep_scenario, ["solver.current_step_A=10"]))
    assert all(x.case_id != y.case_id for x, y in zip(a, c))
    assert all(x.fingerprint != y.fingerprint for x, y in zip(a, c))


def test_sweep_runs_in_parallel_resumes_and_isolates_failures(sweep_scenario, tmp_path):
    ls = load_scenario(sweep_scenario)
    out = tmp_path / "out"
    warnings: list[str] = []
    with pytest.raises(InfeasibleError) as exc:
        run_reference(ls, out, None, lambda m, f: None, warnings.append, jobs=2)
    assert "2 of 4 cases failed" in str(exc.value)
    assert any("capacity_Ah=5" in w for w in warnings)
    s = pd.read_parquet(out / "summary.parquet")
    assert len(s) == 2 and set(s["param.objective.beta"]) == {0.0, 0.5}
    # a higher current weight uses the battery less
    rms = {b: float(np.sqrt(np.mean(pd.read_parquet(out / "cases" / f"case={cid}" / "part.parquet")["battery_current_A"] ** 2)))
           for b, cid in zip(s["param.objective.beta"], s["case_id"])}
    assert rms[0.5] < rms[0.0]
    stamps = {p: p.stat().st_mtime_ns for p in (out / "rows").glob("*.parquet")}
    warnings.clear()
    with pytest.raises(InfeasibleError):
        run_reference(ls, out, None, lambda m, f: None, warnings.append, jobs=1)
    assert any("2 of 4 cases already done" in w for w in warnings)
    assert stamps == {p: p.stat().st_mtime_ns for p in (out / "rows").glob("*.parquet")}
    # a changed configuration redoes the cases, and no row of the old one stays in the summary
    ls2 = load_scenario(sweep_scenario, ["solver.current_step_A=10"])
    warnings.clear()
    with pytest.raises(InfeasibleError):
        run_reference(ls2, out, None, lambda m, f: None, warnings.append, jobs=1)
    assert not any("already done" in w for w in warnings)
    s2 = pd.read_parquet(out / "summary.parquet")
    assert len(s2) == 2 and (s2["n_controls"] > s["n_controls"].max()).all()
    # editing an input file in place (the cycle) changes the fingerprint too
    from hevdp.runner.sweep import expand
    cyc = Path(ls.scenario.cycle.names[0])
    before = [c.fingerprint for c in expand(ls)]
    cyc.write_text(cyc.read_text().replace("0.0000\n", "0.0001\n", 1))
    assert [c.fingerprint for c in expand(ls)] != before


def test_the_pool_runs_the_longest_cases_first_and_each_kernel_early():
    from hevdp.runner.sweep import CaseOrder, _units, cycle_stages, ordered
    from hevdp.studies.start_stop import startstop_work
    from hevdp.studies.thermal import activation_energy

    # thermal: the cycles outermost in the scenario (Braunschweig's four cases first), the two
    # resistance models two kernel modules: the first two tasks run one of each, the longest
    # cycle (Orange County, 1 909 s) first, every case once
    cases = expand(load_scenario(ROOT / "configs" / "thermal.yaml"))
    units = ordered(_units(None, cases), CaseOrder(kernel=activation_energy))
    first = [u[0] for u in units]
    assert sorted(c.case_id for c in first) == sorted(c.case_id for c in cases)
    assert [c.scenario.cycle.name for c in cases[:4]] == ["braunschweig"] * 4
    assert {activation_energy(c) for c in first[:2]} == {0.0, 34700.0}
    assert all(c.scenario.cycle.name == "orange_county" for c in first[:4])
    stages = [cycle_stages(c) for c in first[2:]]
    assert stages == sorted(stages, reverse=True) and stages[0] > stages[-1] > 0
    # without a kernel key, longest first; ties keep the scenario's order
    plain = [u[0] for u in ordered(_units(None, cases), None)]
    assert [activation_energy(c) for c in plain[:2]] == [0.0, 0.0]
    assert [c.case_id for c in plain if c.scenario.cycle.name == "manhattan"] == \
        [c.case_id for c in cases if c.scenario.cycle.name == "manhattan"]
    # start/stop: more engine layers and longer cycles first
    ss = expand(load_scenario(ROOT / "configs" / "start_stop.yaml"))
    order = [u[0] for u in ordered(_units(None, ss), CaseOrder(work=startstop_work))]
    assert (order[0].scenario.cycle.name, order[0].scenario.study.start_stop.t_idle_min_s) == ("orange_county", 60)
    assert order[-1].scenario.study.start_stop.t_idle_min_s == 0
    work = [startstop_work(c) for c in order]
    assert work == sorted(work, reverse=True)
