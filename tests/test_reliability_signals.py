"""Fault tests of signals (docs/reliability.md, "Interrupts"): SIGTERM and SIGHUP handled like
Ctrl-C with their own exit codes, a second Ctrl-C that must not leave a stale summary, and
`hevdp reproduce` that stops on a signal instead of logging it as a failed study. The runs
are started by a harness that restores default signal handling (a test run in the
background has SIGINT ignored)."""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest

from test_reliability_process import _alive, _children, _sweep_yaml, _wait_for

ROOT = Path(__file__).resolve().parents[1]


def _default_signals() -> None:
    for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):
        signal.signal(sig, signal.SIG_DFL)


def _start(args) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "hevdp.cli", *args], cwd=ROOT, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, start_new_session=True, preexec_fn=_default_signals)


def _rows(out: Path) -> set[str]:
    return {p.name[len("case="):-len(".parquet")] for p in (out / "rows").glob("case=*.parquet")}


def _signal_sweep(tmp_path: Path, sigs: list[tuple[int, float]], group: bool = True):
    """A 6-case sweep (cases of a second or two); once a case is done, send ``sigs`` ((signal,
    delay before it), ...); returns (exit code, stderr, output folder, worker pids)."""
    cfg = _sweep_yaml(tmp_path, [40, 41, 42, 43, 44, 45], {"soc_step": 0.0005, "current_step_A": 0.5})
    out = tmp_path / "out"
    proc = _start(["run", str(cfg), "--out", str(out), "--quiet", "-j", "2"])
    workers: list[int] = []
    try:
        def one_case_done() -> bool:
            workers[:] = _children(proc.pid)
            return len(_rows(out)) >= 1
        assert _wait_for(one_case_done, 240), "the run did not get going"
        for sig, delay in sigs:
            time.sleep(delay)
            (os.killpg if group else os.kill)(proc.pid, sig)
        _, err = proc.communicate(timeout=60)
        return proc.returncode, err, out, workers
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)


def _consistent(out: Path, err: str, total: int = 6) -> int:
    m = re.search(rf"(\d+) of {total} cases kept", err)
    assert m and "Traceback" not in err, err
    kept = int(m.group(1))
    summary = pd.read_parquet(out / "summary.parquet")
    assert len(summary) == kept and set(summary["case_id"]) == _rows(out), (kept, len(summary), err)
    assert not list(out.rglob(".*.tmp*")), list(out.rglob(".*.tmp*"))   # no half-written temporary file
    return kept


@pytest.mark.parametrize("sig, code", [(signal.SIGTERM, 143), (signal.SIGHUP, 129)])
def test_sigterm_sighup_like_ctrl_c(tmp_path, sig, code):
    """scancel (SIGTERM) and a closed terminal (SIGHUP) killed the run with no message and a
    1-row summary while 11 rows were on disk: now handled as Ctrl-C, exit 128 + signal."""
    rc, err, out, workers = _signal_sweep(tmp_path, [(sig, 0.0)], group=True)
    assert rc == code, err
    assert f"terminated by {signal.Signals(sig).name}; " in err
    _consistent(out, err)
    assert "leaked" not in err, err
    assert _wait_for(lambda: not any(_alive(w) for w in workers), 5)


def test_second_ctrl_c_leaves_a_consistent_summary(tmp_path):
    """Two Ctrl-C 50 ms apart: the second one cut the summary rebuild of the first (1-2 rows
    for "4 of 12 cases kept"); now it is dropped until the summary is whole."""
    rc, err, out, _ = _signal_sweep(tmp_path, [(signal.SIGINT, 0.0), (signal.SIGINT, 0.05)], group=False)
    assert rc == 130, err
    assert "interrupted; " in err
    _consistent(out, err)


def test_reproduce_stops_on_a_signal(tmp_path, monkeypatch):
    """An interrupt in one study of `hevdp reproduce` was logged as that study's failure, the
    next study ran and the report was written: now it stops, says which studies are kept and
    writes no report."""
    import hevdp.api
    from hevdp.errors import Interrupted
    from hevdp.report import build

    calls = []

    def fake_run(ls, out, **kw):
        calls.append(Path(out).name)
        if len(calls) == 2:
            raise Interrupted(3, 7, signal.SIGTERM)
        Path(out).mkdir(parents=True, exist_ok=True)

    monkeypatch.setattr(hevdp.api, "run", fake_run)
    with pytest.raises(Interrupted) as exc:
        build.reproduce(tmp_path, quick=True, only=["reference", "cost_optimal", "start_stop"], log=lambda m: None)
    msg = str(exc.value)
    assert exc.value.exit_code == 143 and calls == ["reference", "cost_optimal"]
    assert "terminated by SIGTERM; 3 of 7 cases kept; in study cost_optimal; studies done and kept: reference" in msg
    assert not (tmp_path / "quick" / "report").exists()


def _cli_with_run(stop: str, argv: list[str]) -> subprocess.CompletedProcess:
    """``hevdp ARGV`` in a new process whose ``hevdp.api.run`` is the function ``stop`` (its
    source: ``def stop(*a, **k): ...``; ``signal`` and ``Interrupted`` imported)."""
    code = ("import signal, sys, hevdp.api, hevdp.cli\n"
            "from hevdp.errors import Interrupted\n"
            f"{stop}\n"
            "hevdp.api.run = stop\n"
            f"sys.argv = {['hevdp', *argv]!r}\n"
            "hevdp.cli.main()\n")
    return subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=120,
                          preexec_fn=_default_signals)


def test_reproduce_interrupted_exit_code(tmp_path):
    """The command line: exit 130 with the message, no traceback, no report."""
    r = _cli_with_run("def stop(*a, **k): raise KeyboardInterrupt",
                      ["reproduce", "--quick", "--only", "reference", "--out", str(tmp_path)])
    assert r.returncode == 130, r.stderr
    assert "interrupted" in r.stderr and "in study reference" in r.stderr and "Traceback" not in r.stderr
    assert not (tmp_path / "quick" / "report").exists()


def test_a_second_signal_while_the_first_unwinds_keeps_its_report(tmp_path):
    """A second Ctrl-C that lands while the first one's ``Interrupted`` unwinds (a finally
    block, the output folder's clean-up) replaced it with a bare interrupt: "interrupted;
    finished outputs are kept", without the cases kept (seen once in five warm suites in
    ``test_second_ctrl_c_leaves_a_consistent_summary``). The command line keeps the first
    report (``signals.stopped``)."""
    stop = ("def stop(*a, **k):\n"
            "    try:\n"
            "        raise Interrupted(2, 6, signal.SIGINT)\n"
            "    finally:\n"
            "        raise KeyboardInterrupt   # the second signal")
    r = _cli_with_run(stop, ["run", "configs/reference.yaml", "--out", str(tmp_path / "out"), "--quiet"])
    assert r.returncode == 130, r.stderr
    assert "interrupted; 2 of 6 cases kept" in r.stderr and "Traceback" not in r.stderr, r.stderr
