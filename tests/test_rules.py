"""Rules extracted from DP optima (hevdp.realtime.rules): the table reproduces the DP's choices
where its bins are pure, fills empty bins from the nearest trained one, runs as a controller,
and round-trips through its file."""

from __future__ import annotations

import numpy as np
import pytest

import hevdp
from hevdp.causal.optimum import Optimum
from hevdp.causal.simulator import simulate
from hevdp.realtime.rules import RuleTable, fit_rules

from test_mpc import head_case


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    case = head_case(tmp_path_factory.mktemp("rules"), 120)
    opt = Optimum(case, price=False)
    return case, opt, fit_rules([case], [opt])


def test_table_reproduces_the_dp_choices_where_bins_are_pure(trained):
    case, opt, table = trained
    idx = table.index(opt.x[:-1], case.speed_mps, case.demand_W)
    flat = np.ravel_multi_index(idx, table.current_A.shape)
    pure = np.array([np.unique(opt.control[flat == f]).size == 1 for f in flat])
    assert 10 < pure.sum() < pure.size          # pure and mixed bins both occur here
    got = table.lookup(opt.x[:-1], case.speed_mps, case.demand_W)
    np.testing.assert_array_equal(got[pure], opt.control[pure])
    assert table.metadata["pure_bins"] == len(set(flat[pure]))


def test_empty_bins_take_the_nearest_trained_bin(trained):
    _, _, table = trained
    c = table.count
    assert (c == 0).any() and (c > 0).any()
    full = np.argwhere(c > 0)
    for hole in np.argwhere(c == 0)[:50]:
        d2 = ((full - hole) ** 2).sum(axis=1)
        assert table.current_A[tuple(hole)] == table.current_A[tuple(full[np.argmin(d2)])]


def test_rules_run_as_a_controller_and_round_trip(trained, tmp_path):
    case, opt, table = trained
    sim = simulate(table.controller(), case)
    assert np.isfinite(sim.stage_cost.sum()) and sim.x.size == case.n_steps + 1
    path = table.save(tmp_path / "rules.npz")
    back = RuleTable.load(path)
    for a in ("soc_edges", "speed_edges_mps", "demand_edges_W", "current_A", "count"):
        np.testing.assert_array_equal(getattr(back, a), getattr(table, a))
    assert back.training_cycles == (case.name,) and back.metadata["method"].startswith("binned means")
    assert back.metadata["soc_step"] == table.metadata["soc_step"]
    assert not list(tmp_path.glob(".*tmp"))
    (tmp_path / "bad.npz").write_bytes(b"not a zip")
    with pytest.raises(hevdp.InputError, match="damaged rule table"):
        RuleTable.load(tmp_path / "bad.npz")


@pytest.mark.parametrize("kw, key", [({"train_cases": []}, "train_cases"), ({"soc_step": 0.0}, "soc_step"),
                                     ({"demand_step_W": -1.0}, "demand_step_W"), ({"speed_step_mps": True}, "speed_step_mps"),
                                     ({"demand_step_W": 1e-3}, "demand_step_W")])
def test_bad_training_input_names_the_key(trained, kw, key):
    case, opt, _ = trained
    args = {"train_cases": [case], "optima": [opt]} | kw
    if not args["train_cases"]:
        args["optima"] = None
    with pytest.raises(hevdp.ConfigError, match=rf"study\.realtime\.rules\.{key}"):
        fit_rules(args.pop("train_cases"), **args, where="study.realtime.rules.")
