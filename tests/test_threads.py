"""The thread count follows the cores the process gets (hevdp.threads, hevdp.limits)."""

from __future__ import annotations

import subprocess
import sys
import time

import numba
import pytest

from hevdp import limits, threads
from hevdp.errors import InputError

TWO = numba.config.NUMBA_NUM_THREADS >= 2 and limits.available_cores() >= 2


def test_choose_gives_the_cores_left_over():
    assert threads.choose(2, 0.0, 2) == 2
    assert threads.choose(2, 0.25, 2) == 2          # a daemon's crumbs cost no thread
    assert threads.choose(2, 0.67, 2) == 1          # two threads beside one busy process: 2/3 core each
    assert threads.choose(2, 1.0, 2) == 1
    assert threads.choose(2, 3.0, 2) == 1           # never zero
    assert threads.choose(8, 2.0, 8) == 6
    assert threads.choose(8, 0.0, 3) == 3           # a sweep worker's budget caps it


def test_cpu_share_excludes_own_time():
    prev = (0.0, 10.0, 1.0, 0.0, {})
    assert threads.cpu_share(prev, (2.0, 13.0, 2.0, 0.0, {})) == pytest.approx(1.0)   # 3 CPU-s busy, 1 ours, in 2 s
    assert threads.cpu_share(prev, (1.0, 10.0, 1.5, 0.0, {})) == 0.0                  # tick rounding
    assert threads.cpu_share(prev, prev) == 0.0


def test_cpu_share_leaves_the_sessions_niced_processes_out():
    """A niced process of this session (pid 7) took 1 of the 3 busy CPU-s: 0.5 cores left for
    the others; one seen in one sample only (pid 8, new or gone) still counts."""
    prev = (0.0, 10.0, 1.0, 0.0, {7: 5.0, 9: 1.0})
    assert threads.cpu_share(prev, (2.0, 13.0, 2.0, 0.0, {7: 6.0, 8: 0.5})) == pytest.approx(0.5)


def _spin(nice: int, new_session: bool) -> subprocess.Popen:
    code = f"import os\nos.nice({nice})\nwhile True:\n    pass"
    return subprocess.Popen([sys.executable, "-c", code], start_new_session=new_session)


def test_peers_are_this_sessions_processes_at_a_higher_nice():
    """``peers()``: a process of this session at nice 19 (the report's warm-up); not one at
    this process's own nice, and not one at nice 19 in a session of its own (the scheduler
    shares the CPU between sessions before it applies nice)."""
    if not threads._sample() or threads.os.getpriority(threads.os.PRIO_PROCESS, 0) >= 19:
        pytest.skip("no /proc, or this process runs at nice 19 itself")
    procs = {"peer": _spin(19, False), "same nice": _spin(0, False), "other session": _spin(19, True)}
    try:
        time.sleep(0.3)    # each has set its nice
        found = threads.peers()
        assert procs["peer"].pid in found
        assert procs["same nice"].pid not in found and procs["other session"].pid not in found
        cpu, _ = threads._peer_load([procs["peer"].pid, procs["same nice"].pid])
        assert set(cpu) == {procs["peer"].pid, procs["same nice"].pid} and min(cpu.values()) >= 0.0
        threads.reset()
        assert procs["peer"].pid in threads._sample()[4]
    finally:
        for p in procs.values():
            p.kill()
            p.wait()
        threads.reset()


def _fake_stat(path, busy_ticks, running=1, nice_ticks=0):
    path.write_text(f"cpu  {busy_ticks} {nice_ticks} 0 1000 0 0 0 0 0 0\ncpu0 0 0 0 0 0 0 0 0 0 0\n"
                    f"procs_running {running}\nprocs_blocked 0\n")


@pytest.mark.skipif(not TWO, reason="needs two numba threads and two cores")
def test_adapt_drops_a_thread_while_others_are_busy_and_takes_it_back(tmp_path, monkeypatch):
    stat = tmp_path / "stat"
    monkeypatch.setattr(threads, "STAT", str(stat))
    clock = {"wall": 100.0, "cpu": 0.0}
    monkeypatch.setattr(threads.time, "monotonic", lambda: clock["wall"])
    monkeypatch.setattr(threads.time, "process_time", lambda: clock["cpu"])
    monkeypatch.setattr(threads, "_own_running", lambda: 1)
    monkeypatch.setattr(threads, "peers", lambda: [])    # the session's niced processes aside
    tick = threads.os.sysconf("SC_CLK_TCK")
    old = numba.get_num_threads()
    threads.reset()
    numba.set_num_threads(2)
    try:
        with threads.limit(2):
            _fake_stat(stat, 0)
            assert threads.adapt() == 2                 # no history: the whole budget
            # 1 s later: the machine was busy 2 CPU-s, we used 1: another process took a core
            clock.update(wall=101.0, cpu=1.0)
            _fake_stat(stat, 2 * tick)
            assert threads.adapt() == 1
            assert numba.get_num_threads() == 1
            # the other process stopped: only our own second
            clock.update(wall=102.0, cpu=2.0)
            _fake_stat(stat, 3 * tick)
            assert threads.adapt() == 2
            # a niced process of another session counts like any other: its slices stall our barriers
            clock.update(wall=103.0, cpu=3.0)
            _fake_stat(stat, 4 * tick, nice_ticks=tick)
            assert threads.adapt() == 1
            # one that our threads starve (little CPU share) is seen as runnable, at two calls in a row
            clock.update(wall=104.0, cpu=4.0)
            _fake_stat(stat, 5 * tick, running=2)
            assert threads.adapt() == 2         # once: perhaps an instant's kernel thread
            clock.update(wall=105.0, cpu=5.0)
            _fake_stat(stat, 6 * tick, running=2)
            assert threads.adapt() == 1
            clock.update(wall=106.0, cpu=6.0)
            _fake_stat(stat, 7 * tick, running=1)
            assert threads.adapt() == 2
            # a sample within WINDOW_S of the last keeps the last measured share
            clock.update(wall=106.0 + threads.WINDOW_S / 2, cpu=6.0)
            _fake_stat(stat, 7 * tick + 100, running=1)
            assert threads.adapt() == 2
    finally:
        threads.reset()
        numba.set_num_threads(old)


@pytest.mark.skipif(not TWO, reason="needs two numba threads and two cores")
def test_adapt_respects_a_count_set_from_outside(monkeypatch):
    monkeypatch.setattr(threads, "_sample", lambda: None)   # the machine's load aside
    old = numba.get_num_threads()
    threads.reset()
    try:
        numba.set_num_threads(1)      # as the serial-twin tests do around a solve
        assert threads.adapt() == 1
        assert threads.adapt() == 1
        numba.set_num_threads(2)
        assert threads.adapt() == 2
        with threads.limit(1):        # a sweep worker's share
            assert threads.adapt() == 1
    finally:
        threads.reset()
        numba.set_num_threads(old)


@pytest.mark.skipif(not TWO, reason="needs two numba threads and two cores")
def test_adapt_sees_a_real_cpu_bound_process():
    """Beside a process spinning on one of the two cores, /proc/stat tells adapt() so."""
    if not threads._sample():
        pytest.skip("no /proc/stat")
    old = numba.get_num_threads()
    burner = subprocess.Popen([sys.executable, "-c", "while True: pass"])
    threads.reset()
    numba.set_num_threads(2)
    try:
        time.sleep(0.3)
        threads.adapt()
        time.sleep(0.7)
        assert threads.adapt() == 1
        burner.kill()
        burner.wait()
        time.sleep(0.3)
        threads.adapt()
        time.sleep(0.5)
        others = threads.cpu_share(threads._LOCAL.sample, threads._sample())
        if others < 0.3:    # the machine is otherwise idle: the core comes back
            assert threads.adapt() == 2
    finally:
        burner.kill()
        burner.wait()
        threads.reset()
        numba.set_num_threads(old)


def test_bad_mode_is_an_input_error(monkeypatch):
    monkeypatch.setenv("HEVDP_THREADS", "turbo")
    threads.reset()
    with pytest.raises(InputError, match="HEVDP_THREADS"):
        threads.adapt()
    threads.reset()


def test_cgroup_quota_bounds_the_cores(tmp_path, monkeypatch):
    (tmp_path / "cpu.max").write_text("150000 100000\n")
    assert limits.cgroup_cpu_quota(str(tmp_path)) == pytest.approx(1.5)
    (tmp_path / "cpu.max").write_text("max 100000\n")
    assert limits.cgroup_cpu_quota(str(tmp_path)) is None
    (tmp_path / "cpu.max").unlink()
    (tmp_path / "cpu").mkdir()
    (tmp_path / "cpu" / "cpu.cfs_quota_us").write_text("50000\n")
    (tmp_path / "cpu" / "cpu.cfs_period_us").write_text("100000\n")
    assert limits.cgroup_cpu_quota(str(tmp_path)) == pytest.approx(0.5)
    monkeypatch.setattr(limits, "cgroup_cpu_quota", lambda: 0.5)
    assert limits.available_cores() == 1        # half a CPU is still one core to run on
    monkeypatch.setattr(limits, "cgroup_cpu_quota", lambda: 1.2)
    assert limits.available_cores() == min(2, len(limits.os.sched_getaffinity(0)))


@pytest.mark.skipif(not TWO, reason="needs two numba threads and two cores")
def test_thread_count_changing_between_blocks_changes_no_bit(monkeypatch):
    """The same solve with one thread throughout and with the count switching 1/2 at every
    block of stages gives bit-identical cost-to-go, trajectory and cost."""
    import numpy as np
    import toymodels as toy
    from hevdp.dp import StageGrids, blocks, solve

    rng = np.random.default_rng(7)
    N, n = 60, 700     # several parallel blocks of 256 states
    controls = np.sort(np.concatenate([[0.0], rng.uniform(-1, 1, 12)]))
    p = toy.build_toy_problem(rng.uniform(-1, 1, N), controls, x0=0.5, x_final=0.5, terminal_weight=3.0,
                              rate=0.03, a=0.2, q=1.0, x_ref=0.4)
    grids = StageGrids.full(0.0, 1.0, 1.0 / (n - 1), N)
    monkeypatch.setattr(blocks, "BLOCK_S", 1e-9)      # one stage per block: many switches
    old = numba.get_num_threads()
    try:
        with threads.limit(1):
            ref = solve(p, grids)
        chosen = []

        def alternate(cores, others, cap):
            chosen.append(1 + len(chosen) % 2)
            return chosen[-1]
        monkeypatch.setattr(threads, "choose", alternate)
        monkeypatch.setattr(threads, "_sample", lambda: (0.0, 0.0, 0.0, 0.0, {}))
        threads.reset()
        numba.set_num_threads(2)
        threads._LOCAL.sample = (-1.0, 0.0, 0.0, 0.0, {})
        alt = solve(p, grids)
    finally:
        threads.reset()
        numba.set_num_threads(old)
    assert len(chosen) > N // 2 and set(chosen) == {1, 2}   # the count did switch at every block
    np.testing.assert_array_equal(alt.x, ref.x)
    np.testing.assert_array_equal(alt.control_index, ref.control_index)
    assert alt.cost == ref.cost


def _report_budget(case, base_dir):
    return {"budget": threads.budget()}, None


def test_a_sweep_case_runs_within_its_share_of_the_cores():
    """compute_case (pool and Dask workers) caps the kernels at the worker's share."""
    from types import SimpleNamespace

    from hevdp.runner.cases import compute_case

    case = SimpleNamespace(label="test")
    row, _ = compute_case(_report_budget, case, ".", 1)
    assert row["budget"] == 1
    row, _ = compute_case(_report_budget, case, ".", 64)
    assert row["budget"] == min(limits.available_cores(), numba.config.NUMBA_NUM_THREADS)
    assert threads.budget() == min(limits.available_cores(), numba.config.NUMBA_NUM_THREADS)   # restored


@pytest.mark.skipif(not TWO, reason="needs two numba threads and two cores")
def test_a_solve_leaves_the_callers_thread_count(monkeypatch):
    """The count adapt() chose for the blocks of a pass is undone at its end."""
    import numpy as np
    import toymodels as toy
    from hevdp.dp import StageGrids, solve

    seen = []

    def busy(cores, others, cap):    # as if the machine were busy
        seen.append(numba.get_num_threads())
        return 1
    monkeypatch.setattr(threads, "choose", busy)
    rng = np.random.default_rng(1)
    p = toy.build_toy_problem(rng.uniform(-1, 1, 20), np.linspace(-1, 1, 9), x0=0.5, x_final=None,
                              terminal_weight=None, rate=0.03, a=0.2, q=1.0, x_ref=0.4)
    old = numba.get_num_threads()
    numba.set_num_threads(2)
    threads.reset()
    threads._LOCAL.sample = (-1.0, 0.0, 0.0, 0.0, {})
    try:
        solve(p, StageGrids.full(0.0, 1.0, 0.01, 20))
        assert len(seen) > 1 and seen[-1] == 1      # the blocks ran on one thread
        assert numba.get_num_threads() == 2
    finally:
        threads.reset()
        numba.set_num_threads(old)
