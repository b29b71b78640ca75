"""The real-time study (docs/realtime.md): leave-one-out on three short cycle cuts with coarse
grids, every strategy in the table; bad parameters exit 2 naming the key; the split never
trains on the test cycle."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from hevdp.errors import ConfigError
from hevdp.studies import realtime as rt

from cli_harness import ONE_PROCESS, hevdp

ROOT = Path(__file__).resolve().parents[1]
SECONDS = 120
CYCLES = ("braunschweig", "manhattan", "orange_county")
# coarse grids and small training problems: the study's plumbing, not its figures
TINY = ["solver.soc_step=0.005", "solver.current_step_A=10", "solver.iterations=1",
        "study.realtime.mpc.horizons_s=[5,20]", "study.realtime.mpc.preview_horizons_s=[5,200]",
        "study.realtime.sdp.soc_nodes=21",
        "study.realtime.shortest_path.soc_nodes=21", "study.realtime.mpc.soc_step=0.005"]


def _heads(folder: Path) -> list[Path]:
    """The first SECONDS of each of CYCLES as CSV files (``<cycle>_head.csv``)."""
    out = []
    for name in CYCLES:
        d = np.loadtxt(ROOT / "cycles" / f"{name}.csv", delimiter=",", skiprows=1)[: SECONDS + 1]
        p = Path(folder) / f"{name}_head.csv"
        np.savetxt(p, d, delimiter=",", header="time_s,speed_kmh", comments="", fmt="%.4f")
        out.append(p)
    return out


def _run(out: Path, sets: list[str], timeout: int = 900):
    args = [a for s in sets for a in ("--set", s)]
    return hevdp("run", "configs/realtime.yaml", "--out", str(out), "--quiet", *ONE_PROCESS, *args, cwd=ROOT,
                 timeout=timeout)


@pytest.fixture(scope="module")
def heads(tmp_path_factory) -> list[Path]:
    return _heads(tmp_path_factory.mktemp("cycles"))


@pytest.fixture(scope="module")
def study(heads, tmp_path_factory):
    """The whole study once on the three cuts: (summary, output folder)."""
    out = tmp_path_factory.mktemp("realtime") / "out"
    names = "[" + ",".join(str(p) for p in heads) + "]"
    r = _run(out, [f"cycle.name={names}", *TINY])
    assert r.returncode == 0, r.stderr
    return pd.read_parquet(out / "summary.parquet"), out


@pytest.mark.slow
def test_study_writes_the_table_with_every_strategy(study):
    s, out = study
    tests = [f"{c}_head" for c in CYCLES]
    assert list(dict.fromkeys(s["cycle"])) == tests
    for cycle, g in s.groupby("cycle"):
        labels = list(g["strategy"])
        assert labels[0] == "dp_optimum"
        assert {"sdp", "sdp_shortest_path", "rules", "aecms"} <= set(labels)
        mpc = {(r["forecast"], r["horizon_s"]): r["strategy"] for _, r in g[g["forecast"] != ""].iterrows()}
        want = {(f, h): f"mpc_{f}:{h:g}s" for f in ("constant_speed", "markov") for h in (5.0, 20.0)}
        assert mpc == want | {("preview", 5.0): "mpc_preview:5s", ("preview", 200.0): "mpc_preview:200s"}
        # a preview beyond the cycle's end solves the rest of the cycle at every step: the optimum
        # up to the horizon DP's own grid (dSOC 5e-3 here)
        full = g.set_index("strategy").loc["mpc_preview:200s"]
        assert abs(full["gap_to_optimum_pct"]) < 0.5 and abs(full["soc_final"] - 0.85) < 5e-3   # one node
        assert set(g.loc[g["forecast"] == "preview", "causal"]) == {False}
        ok = g[g["feasible"] & (g["strategy"] != "dp_optimum")]
        assert len(ok) == len(g) - 1, g[~g["feasible"]][["strategy", "reason"]]
        # SOC-corrected: no strategy beats the DP optimum by more than the grid error of these
        # coarse grids (10 A, dSOC 5e-3, one pass: about 1 % on a 120 s cut)
        assert np.isfinite(ok["gap_to_optimum_pct"]).all()
        assert (ok["gap_to_optimum_pct"] > -3.0).all(), ok[["strategy", "gap_to_optimum_pct"]]
        assert (ok["step_time_mean_s"] > 0).all() and (ok["training_s"] >= 0).all()
    sdp = s[s["strategy"].isin(["sdp", "sdp_shortest_path"])]
    assert (sdp["policy_bytes"] > 0).all() and (sdp["training_s"] > 0).all()
    table = (out / "tables" / "realtime.md").read_text()
    for name in set(s["strategy"]):
        assert f"| {name} |" in table
    from hevdp.io.parquet import read_metadata
    units = read_metadata(out / "summary.parquet")["units"]
    assert units["gap_to_optimum_pct"] == "%" and units["step_time_mean_s"] == "s" and units["policy_bytes"] == "B"
    for f in ("gap_over_horizon.png", "soc_braunschweig_head.png", "policy_sdp_braunschweig_head.png",
              "policy_sdp_shortest_path_manhattan_head.png"):
        assert (out / "plots" / f).stat().st_size > 1000, f
        assert (out / "plots" / f).with_suffix(".pdf").read_bytes()[:5] == b"%PDF-", f   # the default formats


@pytest.mark.slow
def test_leave_one_out_never_trains_on_the_test_cycle(study):
    s, out = study
    for _, r in s[s["strategy"] != "dp_optimum"].iterrows():
        train = r["train_cycles"].split(",")
        assert r["cycle"] not in train and len(train) == len(CYCLES) - 1
    for c in CYCLES:   # the stored policy records the cycles it was trained on
        from hevdp.realtime.sdp import SdpPolicy
        p = SdpPolicy.load(out / rt.POLICY_DIR / f"{c}_head" / "sdp_discounted.npz")
        assert f"{c}_head" not in p.training_cycles and len(p.training_cycles) == len(CYCLES) - 1


def test_training_set_leaves_the_test_cycle_out(heads):
    pool = [str(p) for p in heads]
    for p in heads:
        train = rt.training_set(str(p), pool, "leave_one_out")
        assert str(p) not in train and len(train) == len(pool) - 1
    # an alias or another spelling of the test cycle is the test cycle too
    assert rt.training_set("braunschweig", ["bcdc", "manhattan"], "leave_one_out") == ["manhattan"]
    assert rt.training_set(str(heads[0]), pool[1:], "fixed") == pool[1:]
    with pytest.raises(ConfigError, match="study.realtime.train_cycles: the test cycle"):
        rt.training_set(str(heads[0]), pool, "fixed")
    with pytest.raises(ConfigError, match="study.realtime.train_cycles: the training set .* is empty"):
        rt.training_set(str(heads[0]), pool[:1], "leave_one_out")


def test_a_case_trains_only_on_its_training_cycles(heads, monkeypatch, tmp_path):
    """The case function hands the strategies' training only the other cycles' cases."""
    from hevdp.config.loader import load_any

    seen = []
    real = rt.Trained.__init__

    def spy(self, sc, cases, cache):
        seen.append([c.name for c in cases])
        real(self, sc, cases, cache)
    monkeypatch.setattr(rt.Trained, "__init__", spy)
    pool = [str(p) for p in heads]
    ls = load_any("configs/realtime.yaml", [f"cycle.name={pool[1]}", *TINY, "study.realtime.strategies=[aecms]"],
                  base_dir=ROOT)
    rows, traj = rt.realtime_case(ls.scenario, ls.base_dir, pool, "leave_one_out", None)
    assert seen == [["braunschweig_head", "orange_county_head"]]
    assert [r["strategy"] for r in rows] == ["dp_optimum", "aecms"]
    assert rows[1]["train_cycles"] == "braunschweig_head,orange_county_head"
    assert "soc_aecms" in traj.columns


@pytest.mark.parametrize("sets, key", [
    (["study.realtime.sdp.gamma=0"], "study.realtime.sdp.gamma: must be > 0"),
    (["study.realtime.shortest_path.gamma=1.5"], "study.realtime.shortest_path.gamma: must be <= 1"),
    (["study.realtime.sdp.gamma=1"], "study.realtime.sdp.gamma: 1 needs variant shortest_path"),
    (["study.realtime.train_cycles=[]"], "study.realtime.train_cycles: the training set is empty"),
    (["study.realtime.strategies=[sdp,dqn]"], "study.realtime.strategies.1: input should be"),
    (["study.realtime.split=fixed", "study.realtime.train_cycles=[braunschweig,manhattan]",
      "cycle.name=[manhattan,orange_county]"],
     "study.realtime.train_cycles: the test cycle manhattan is among the training cycles"),
    (["cycle.name=[manhattan]"], "study.realtime.train_cycles: the training set of test cycle manhattan is empty"),
    (["study.realtime.mpc.horizons_s=[0]"], "study.realtime.mpc.horizons_s: needs one or more horizons > 0"),
])
def test_bad_parameters_exit_2_naming_the_key(sets, key, tmp_path):
    r = _run(tmp_path / "out", sets, timeout=120)
    assert r.returncode == 2, r.stderr
    assert key in r.stderr and "Traceback" not in r.stderr
    assert not (tmp_path / "out" / "summary.parquet").exists()
