"""The background warm-up of the kernel cache during `hevdp reproduce` (hevdp/report/warm.py)."""

from __future__ import annotations

import os
import time
from pathlib import Path

import pytest

from hevdp.errors import InputError
from hevdp.config.loader import load_scenario
from hevdp.report.entries import config_path, study_entries
from hevdp.report.warm import WarmUp, main, plan

ROOT = Path(__file__).resolve().parents[1]


def test_the_warm_up_runs_the_later_studies_on_coarse_grids():
    spec = study_entries()
    ids = [e["id"] for e in spec["studies"]]
    p = dict(plan(spec, ids))
    # the first study that runs scenarios compiles its own kernels; the component figures and
    # Table 6.2's rows (the reference study's kernels) run none of their own
    assert "reference" not in p and "models" not in p and "table_6_2" not in p
    by_id = {e["id"]: e for e in spec["studies"]}
    assert p["thermal"] == by_id["thermal"]["quick"]["set"]
    # studies the quick report skips are warmed by settings of their own, on one point
    assert "periodic" in p and "study.repetitions=1" in p["periodic"]
    assert "sweep.study.motors.gear2_factor=[1.4]" in p["sizing_motors_gears"]
    assert "sizing_motors_supercap_min" not in p   # neither quick nor warm settings
    assert list(p) == [i for i in ids if i in p]   # in the report's order
    # a report of one study, or of the first one alone, has nothing to warm
    assert plan(spec, ["thermal"]) == [] and plan(spec, ["models", "reference"]) == []
    assert [i for i, _ in plan(spec, ["models", "thermal", "start_stop"])] == ["start_stop"]


def test_every_warm_up_setting_is_a_valid_scenario():
    """A warm set the schema refuses would compile nothing (the warm-up skips a failing study)."""
    spec = study_entries()
    by_id = {e["id"]: e for e in spec["studies"]}
    for sid, sets in plan(spec, [e["id"] for e in spec["studies"]]):
        load_scenario(config_path(by_id[sid]), sets)   # raises on a refused setting


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    return not Path(f"/proc/{pid}/stat").read_text().split()[2] == "Z"


def test_the_warm_up_runs_at_the_lowest_priority_and_leaves_nothing(monkeypatch, tmp_path):
    monkeypatch.chdir(ROOT)
    with WarmUp(["reference", "thermal"]) as w:
        assert w.proc is not None and w.scratch.is_dir()
        pid, scratch = w.proc.pid, w.scratch
        deadline = time.monotonic() + 30
        while os.getpriority(os.PRIO_PROCESS, pid) != 19 and time.monotonic() < deadline:
            time.sleep(0.05)
        assert os.getpriority(os.PRIO_PROCESS, pid) == 19
        # its own process group (stopped with its children) in the report's session (so that
        # nice orders it below the report's workers under the scheduler's autogroups)
        assert os.getpgid(pid) == pid != os.getpgid(0) and os.getsid(pid) == os.getsid(0)
        assert oct(scratch.stat().st_mode & 0o777) == "0o700"
        t = time.monotonic()
    assert time.monotonic() - t < 10   # stopped at once (SIGTERM), not after its plan
    assert not _alive(pid) and not scratch.exists()
    # switched off, or nothing to warm: no process
    monkeypatch.setenv("HEVDP_WARM_UP", "0")
    with WarmUp(["reference", "thermal"]) as w:
        assert w.proc is None and w.scratch is None
    monkeypatch.setenv("HEVDP_WARM_UP", "no")
    with pytest.raises(InputError, match="HEVDP_WARM_UP='no': use 1"):
        WarmUp(["reference", "thermal"]).__enter__()
    monkeypatch.delenv("HEVDP_WARM_UP")
    with WarmUp(["thermal"]) as w:
        assert w.proc is None


def test_the_warm_up_runs_each_study_of_its_plan(monkeypatch, tmp_path, capsys):
    """The process's work (here in this process)."""
    monkeypatch.chdir(ROOT)
    assert main([str(tmp_path), "reference", "sizing_motors"]) == 0
    assert "sizing_motors: ok" in capsys.readouterr().out
    assert (tmp_path / "sizing_motors" / "summary.parquet").is_file()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["sizing_motors"]
