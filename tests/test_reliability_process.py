"""Fault tests of the process side (docs/reliability.md): kernel cache trust and damage,
interrupts, orphan workers, size limits before work, warnings on the terminal."""

from __future__ import annotations

import os
import re
import signal
import stat
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest
import yaml
from test_cli import short_cycle  # noqa: F401  (fixture: the first 300 s of Braunschweig)

from cli_harness import hevdp

ROOT = Path(__file__).resolve().parents[1]
COARSE = ["--set", "solver.soc_step=0.01", "--set", "solver.current_step_A=10", "--set", "solver.iterations=2"]

TINY_TEMPLATE = '''
from numba import njit
from __MODEL_MODULE__ import __MODEL_COST__ as MODEL_COST


@njit(cache=True)
def _inner(x):
    return MODEL_COST(x) + 1.0


@njit(cache=True)
def forward(x):
    s = 0.0
    for i in range(x.shape[0]):
        s += _inner(x[i])
    return s
'''

TINY_MODEL = '''
from numba import njit


@njit(cache=True, inline="always")
def cost(x):
    return 2.0 * x + 0.25
'''

TINY_DRIVER = '''
import sys
from pathlib import Path
import numpy as np
sys.path.insert(0, sys.argv[1])
from hevdp.dp import codegen
codegen._TEMPLATE_DIR = Path(sys.argv[1])
m = codegen.load_kernels("template_tiny", codegen.ModelFunctions("tiny_model_rel", (("__MODEL_COST__", "cost"),)))
print(repr(m.forward(np.linspace(0.0, 1.0, 7))))
'''


def env_with(**kw) -> dict:
    env = dict(os.environ)
    env.update({k: str(v) for k, v in kw.items()})
    return env


@pytest.fixture
def tiny(tmp_path) -> Path:
    """A folder with a small kernel template, its model and a driver script."""
    d = tmp_path / "tiny"
    d.mkdir()
    (d / "template_tiny.py").write_text(TINY_TEMPLATE)
    (d / "tiny_model_rel.py").write_text(TINY_MODEL)
    (d / "drive.py").write_text(TINY_DRIVER)
    return d


def run_tiny(tiny: Path, cache: Path):
    return subprocess.run([sys.executable, str(tiny / "drive.py"), str(tiny)], capture_output=True, text=True,
                          timeout=300, env=env_with(HEVDP_CACHE_DIR=cache), cwd=ROOT)


# --- 1. kernel cache trust ---------------------------------------------------------------

def test_cache_folders_created_private(tmp_path, tiny):
    cache = tmp_path / "cache"
    r = run_tiny(tiny, cache)
    assert r.returncode == 0, r.stderr
    for d in (cache, cache / "kernels", cache / "kernels" / "__pycache__"):
        assert stat.S_IMODE(d.stat().st_mode) == 0o700, d
    for f in (cache / "kernels").rglob("*"):
        if f.is_file() and f.suffix != ".lock":
            assert not f.stat().st_mode & 0o022, f


@pytest.mark.parametrize("which", ["root", "kernels", "pycache"])
def test_cache_folder_writable_by_others_refused(tmp_path, tiny, which):
    cache = tmp_path / "cache"
    bad = {"root": cache, "kernels": cache / "kernels", "pycache": cache / "kernels" / "__pycache__"}[which]
    bad.mkdir(parents=True)
    os.chmod(bad, 0o777)
    before = sorted(p.name for p in cache.rglob("*"))
    r = run_tiny(tiny, cache)
    assert r.returncode != 0
    assert f"kernel cache folder {bad} is writable by group or others (mode 0777)" in r.stderr
    assert "chmod go-w" in r.stderr and "HEVDP_CACHE_DIR" in r.stderr
    assert sorted(p.name for p in cache.rglob("*")) == before  # nothing written, nothing imported


def test_cache_file_writable_by_others_refused(tmp_path, tiny):
    cache = tmp_path / "cache"
    assert run_tiny(tiny, cache).returncode == 0
    nbi = next((cache / "kernels" / "__pycache__").glob("*forward*.nbi"))
    os.chmod(nbi, 0o666)
    r = run_tiny(tiny, cache)
    assert r.returncode != 0 and f"kernel cache file {nbi} is writable by group or others" in r.stderr


@pytest.mark.skipif(os.geteuid() != 0, reason="chown to another uid needs root")
def test_cache_folder_of_another_user_refused(tmp_path, tiny):
    cache = tmp_path / "cache"
    (cache / "kernels").mkdir(parents=True, mode=0o700)
    os.chown(cache / "kernels", 54321, 54321)
    r = run_tiny(tiny, cache)
    assert r.returncode != 0
    assert f"kernel cache folder {cache / 'kernels'} belongs to uid 54321, not to you" in r.stderr


def test_run_with_untrusted_cache_exit_2(tmp_path, short_cycle):
    cache = tmp_path / "cache"
    (cache / "kernels").mkdir(parents=True)
    os.chmod(cache / "kernels", 0o777)
    out = tmp_path / "out"
    r = hevdp("run", "configs/reference.yaml", "--out", str(out), "--quiet", "--set", f"cycle.name={short_cycle}",
              *COARSE, env=env_with(HEVDP_CACHE_DIR=cache), timeout=120)
    assert r.returncode == 2, r.stderr
    assert f"{cache / 'kernels'} is writable by group or others" in r.stderr and "Traceback" not in r.stderr
    assert list((cache / "kernels").iterdir()) == []
    assert not (out / "summary.parquet").exists()


# --- 2. damaged numba cache --------------------------------------------------------------

@pytest.mark.parametrize("damage", ["truncated_nbc", "empty_nbi", "both"])
def test_damaged_numba_cache_recompiles_with_one_warning(tmp_path, tiny, damage):
    cache = tmp_path / "cache"
    first = run_tiny(tiny, cache)
    assert first.returncode == 0, first.stderr
    pyc = cache / "kernels" / "__pycache__"
    if damage in ("truncated_nbc", "both"):  # both: the entry point recompiles and meets a damaged callee
        nbc = next(pyc.glob("*forward*.nbc" if damage == "truncated_nbc" else "*_inner*.nbc"))
        nbc.write_bytes(nbc.read_bytes()[:100])
    if damage in ("empty_nbi", "both"):
        next(pyc.glob("*forward*.nbi")).write_bytes(b"")
    second = run_tiny(tiny, cache)
    assert second.returncode == 0, second.stderr
    assert second.stdout == first.stdout
    warnings = [ln for ln in second.stderr.splitlines() if "damaged numba cache" in ln]
    assert len(warnings) == 1 and str(pyc) in warnings[0] and "recompiling" in warnings[0], second.stderr
    third = run_tiny(tiny, cache)  # the cache is whole again
    assert third.stdout == first.stdout and "damaged" not in third.stderr


# --- 3. interrupts and 4. orphan workers -------------------------------------------------

def _cpu_s(pid: int) -> float:
    """User + system CPU seconds of a process (all its threads)."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def _children(pid: int) -> list[int]:
    out = []
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                if int((d / "stat").read_text().rsplit(")", 1)[1].split()[1]) == pid:
                    out.append(int(d.name))
            except (OSError, ValueError):
                pass
    return out


def _alive(pid: int) -> bool:
    try:
        return (Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]) != "Z"
    except OSError:
        return False


def _wait_for(cond, timeout: float, step: float = 0.1) -> bool:
    t_end = time.monotonic() + timeout
    while time.monotonic() < t_end:
        if cond():
            return True
        time.sleep(step)
    return cond()


def _sweep_yaml(tmp_path: Path, capacities, solver: dict) -> Path:
    sc = {
        "name": "interrupt_sweep",
        "vehicle": {"base": str(ROOT / "configs" / "vehicles" / "series_bus.yaml")},
        "cycle": {"name": str(ROOT / "cycles" / "braunschweig.csv")},
        "objective": {"kind": "fuel"},
        "solver": {"method": "dp", **solver},
        "output": {"plots": False},
        "study": {"kind": "reference", "soc0": 0.85, "soc_final": 0.85},
        "sweep": {"vehicle.battery.capacity_Ah": list(capacities)},
    }
    p = tmp_path / "sweep.yaml"
    p.write_text(yaml.safe_dump(sc))
    return p


def _default_sigint() -> None:
    # as from a terminal: a test run started in the background (a non-interactive shell's `&`)
    # has SIGINT ignored, which its children would inherit, so no Ctrl-C could reach them
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def _start(args, tmp_path: Path) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "hevdp.cli", *args], cwd=ROOT, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, start_new_session=True,
                            preexec_fn=_default_sigint)


def _interrupt(proc: subprocess.Popen, ready, group: bool = True) -> tuple[str, float]:
    """Once ``ready()``, send SIGINT (to the process group, as Ctrl-C does, or to the parent
    alone); returns (stderr, seconds from the signal to the exit)."""
    try:
        assert _wait_for(ready, 240), "the run did not get going"
        (os.killpg if group else os.kill)(proc.pid, signal.SIGINT)
        t0 = time.monotonic()
        _, err = proc.communicate(timeout=60)
        return err, time.monotonic() - t0
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)


@pytest.mark.parametrize("target", ["group", "parent"])
def test_sweep_interrupted_exit_130_summary_consistent(tmp_path, target):
    # cases of a second or two each (the engine got faster: coarser ones all finished before
    # the signal arrived)
    cfg = _sweep_yaml(tmp_path, [40, 41, 42, 43, 44, 45], {"soc_step": 0.0005, "current_step_A": 0.5})
    out = tmp_path / "out"
    proc = _start(["run", str(cfg), "--out", str(out), "--quiet", "-j", "2"], tmp_path)
    workers: list[int] = []

    def one_case_done() -> bool:
        workers[:] = _children(proc.pid)
        return len(list((out / "rows").glob("*.parquet"))) >= 1

    err, elapsed = _interrupt(proc, one_case_done, group=target == "group")
    assert proc.returncode == 130, err
    assert elapsed < 2.5, elapsed
    m = re.search(r"interrupted; (\d+) of 6 cases kept", err)
    assert m and "Traceback" not in err, err
    kept = int(m.group(1))
    assert 1 <= kept < 6
    summary = pd.read_parquet(out / "summary.parquet")
    rows = {p.name[len("case="):-len(".parquet")] for p in (out / "rows").glob("case=*.parquet")}
    assert len(summary) == kept and set(summary["case_id"]) == rows
    assert _wait_for(lambda: not any(_alive(w) for w in workers), 5)


def test_single_long_case_stops_within_2_s(tmp_path):
    """One case (in-process) whose backward pass takes tens of seconds: Ctrl-C is seen between
    blocks of stages, not at the end of the pass."""
    out = tmp_path / "out"
    proc = _start(["run", "configs/reference.yaml", "--out", str(out), "--quiet", "--cycle", "braunschweig",
                   "--set", "solver.method=dp", "--set", "solver.soc_step=0.0001", "--set", "solver.current_step_A=0.125"],
                  tmp_path)
    # the case has started (its sweep manifest is written) and the kernels are loaded: solving
    # (a pass of this grid, 10 001 SOC x 4 801 currents, takes about 20 s idle at 1.2e9
    # transitions/s: several times longer than the 6 s of CPU)
    err, elapsed = _interrupt(proc, lambda: (out / "sweep.json").is_file() and _cpu_s(proc.pid) > 6)
    assert proc.returncode == 130, err
    assert "interrupted; 0 of 1 cases kept" in err and "Traceback" not in err
    assert elapsed < 2.5, elapsed
    assert not (out / "summary.parquet").exists()


def test_sigkill_of_parent_leaves_no_workers(tmp_path):
    # cases of several seconds each: the workers must pass 3 s of CPU while solving
    cfg = _sweep_yaml(tmp_path, [40, 41], {"soc_step": 0.0002, "current_step_A": 0.25})
    proc = _start(["run", str(cfg), "--out", str(tmp_path / "out"), "--quiet", "-j", "2"], tmp_path)
    try:
        def busy_workers():
            kids = _children(proc.pid)
            return kids if sum(_cpu_s(k) > 3 for k in kids if _alive(k)) >= 2 else None
        assert _wait_for(busy_workers, 240)  # both workers past their imports, solving
        kids = _children(proc.pid)           # the workers and multiprocessing's resource tracker
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=10)
        assert _wait_for(lambda: not any(_alive(k) for k in kids), 5), [k for k in kids if _alive(k)]
    finally:
        try:
            os.killpg(proc.pid, signal.SIGKILL)  # nothing of the group may stay behind a failing test
        except ProcessLookupError:
            pass
        proc.communicate()


def test_an_interrupted_pool_has_no_worker_left_when_the_summary_is_rebuilt():
    """On an interrupt the parent kills the workers and rebuilds the summary from the rows on
    disk. A kill is not instant: a worker still alive then could rename one more row into
    place after the rebuild (summary and rows apart). ``_stop_pool`` returns once every worker
    is gone (with the kill alone, both workers are still alive when it returns)."""
    import multiprocessing as mp
    from concurrent.futures import ProcessPoolExecutor

    from hevdp.runner.sweep import _stop_pool

    pool = ProcessPoolExecutor(max_workers=2, mp_context=mp.get_context("spawn"))
    for _ in range(2):
        pool.submit(time.sleep, 60)
    procs = list(pool._processes.values())
    try:   # the process table, not Process.is_alive: the pool's own thread may reap a worker first
        assert len(procs) == 2 and _wait_for(lambda: all(_alive(p.pid) for p in procs), 30)
        _stop_pool(pool)
        assert not [p.pid for p in procs if _alive(p.pid)]
    finally:
        for p in procs:   # a failing test leaves no sleeping worker behind
            p.kill()
        pool.shutdown(wait=False, cancel_futures=True)


def _write_slowly(folder: str) -> int:
    """A worker caught writing: its temporary file exists and is never renamed into place."""
    from hevdp.io.parquet import temporary_path
    temporary_path(Path(folder) / "part.parquet", os.getpid()).write_bytes(b"PAR1 half")
    time.sleep(60)
    return os.getpid()


def test_an_interrupted_pool_leaves_no_temporary_file(tmp_path):
    """A worker killed by the parent while writing a case's file left its temporary file in the
    output folder; ``_stop_pool`` removes what the workers it killed left, and only that."""
    import multiprocessing as mp
    from concurrent.futures import ProcessPoolExecutor

    from hevdp.io.parquet import temporary_path
    from hevdp.runner.sweep import _stop_pool

    case = tmp_path / "cases" / "case=abc"
    case.mkdir(parents=True)
    other = temporary_path(case / "part.parquet", 1)   # not a worker of this pool: stays
    other.write_bytes(b"")
    pool = ProcessPoolExecutor(max_workers=1, mp_context=mp.get_context("spawn"))
    pool.submit(_write_slowly, str(case))
    procs = list(pool._processes.values())
    try:
        left = lambda: [p for p in case.iterdir() if p != other]
        assert _wait_for(left, 30)
        _stop_pool(pool, [case])
        assert not left() and other.exists()
    finally:
        for p in procs:
            p.kill()
        pool.shutdown(wait=False, cancel_futures=True)


# --- 7. size limits before work ----------------------------------------------------------

def test_state_grid_too_fine_refused_before_allocation(tmp_path):
    """soc_step = 1e-7 would need ~130 GiB: exit 2 at once with the estimate, the memory
    available and the key, nothing allocated (numpy's raw 'Unable to allocate' on main)."""
    t0 = time.monotonic()
    r = hevdp("run", "configs/reference.yaml", "--out", str(tmp_path / "o"), "--quiet", "--cycle", "braunschweig",
              "--set", "solver.soc_step=1e-7", timeout=120)
    assert r.returncode == 2, r.stderr
    assert re.search(r"the DP \(1740 stages x 10,000,001 states x 1,201 controls, [0-9.e+]+ transitions per pass\) "
                     r"needs about 129\.\d GiB of memory, but [0-9.]+ [GMT]iB is available", r.stderr), r.stderr
    assert "solver.soc_step (now 1e-07" in r.stderr and "Traceback" not in r.stderr
    assert "Unable to allocate" not in r.stderr
    assert time.monotonic() - t0 < 60


def test_memory_estimate_matches_engine_arrays(bus, braunschweig):
    """The estimate is the size of what the one-state engine allocates (Jext, BL, BH)."""
    from hevdp.dp import StageGrids, backward_pass, memory
    from hevdp.vehicles.series.problems import build_soc_problem
    from hevdp.vehicles.soc import control_grid
    from conftest import slice_demand

    _, demand = braunschweig
    prob = build_soc_problem(bus, slice_demand(demand, 0, 60), control_grid(-120, 480, 20), 0.85, 0.85, 2e-5, 1.0,
                             soc_bounds=(0.4, 0.9))
    grids = StageGrids.full(0.4, 0.9, 0.01, prob.n_stages)
    Jext, BL, BH, *_ = backward_pass(prob, grids)
    assert memory.estimate(prob, grids.n)[0] == Jext.nbytes + BL.nbytes + BH.nbytes


def test_huge_sweep_refused_before_expansion(tmp_path):
    sc = yaml.safe_load(_sweep_yaml(tmp_path, [40], {"soc_step": 0.01}).read_text())
    sc["objective"] = {"kind": "cost"}
    sc["sweep"] = {"vehicle.battery.capacity_Ah": [30 + 0.01 * i for i in range(1000)],
                   "objective.beta": [0.001 * i for i in range(1000)]}
    cfg = tmp_path / "huge.yaml"
    cfg.write_text(yaml.safe_dump(sc))
    for cmd in (["run", str(cfg), "--out", str(tmp_path / "o"), "--quiet"], ["validate", str(cfg)]):
        t0 = time.monotonic()
        r = hevdp(*cmd, timeout=120)
        assert r.returncode == 2, r.stderr
        assert "sweep: 1,000,000 cases (cycle.name 1 x objective.beta 1000 x vehicle.battery.capacity_Ah 1000) " \
               "are more than the limit of 10,000" in r.stderr, r.stderr
        assert time.monotonic() - t0 < 30
    r = hevdp("validate", str(cfg), env=env_with(HEVDP_MAX_CASES="nope"))
    assert r.returncode == 2 and "HEVDP_MAX_CASES: must be a whole number" in r.stderr


def test_current_grid_too_fine_refused_before_allocation(tmp_path):
    """current_step_A = 1e-4: one array over stages and currents would take ~78 GiB (numpy's
    raw MemoryError once)."""
    r = hevdp("run", "configs/reference.yaml", "--out", str(tmp_path / "o"), "--quiet", "--cycle", "braunschweig",
              "--set", "solver.current_step_A=1e-4", timeout=120)
    assert r.returncode == 2, r.stderr
    assert re.search(r"an array over stages and battery currents \(1740 stages x 6,000,001 battery currents\) needs about 77\.8 GiB of "
                     r"memory, but [0-9.]+ [GMT]iB is available: raise solver.current_step_A", r.stderr), r.stderr
    assert "MemoryError" not in r.stderr and "Traceback" not in r.stderr


# --- 12. numpy RuntimeWarnings -------------------------------------------------------------

def test_no_runtime_warning_reaches_the_terminal(tmp_path, short_cycle):
    """numpy's RuntimeWarnings (shown once per place by default) must not reach the terminal:
    not in a valid run, and not from the hostile inputs that used to compute with inf/NaN (an
    infinite pack mass ran with NaN wheel power and exit 0; a 1e308 km/h trace overflowed the
    road load): those are refused with exit 2 before any arithmetic."""
    fast = tmp_path / "fast.csv"
    fast.write_text("time_s,speed_kmh\n0,0\n1,1e308\n2,0\n")
    runs = {
        "valid": ("run", "configs/reference.yaml", "--out", str(tmp_path / "a"), "--quiet",
                  "--set", f"cycle.name={short_cycle}", *COARSE),
        "infinite mass": ("run", "configs/reference.yaml", "--out", str(tmp_path / "b"), "--quiet",
                          "--set", f"cycle.name={short_cycle}", *COARSE, "--set", "vehicle.battery.mass_kg_ref=.inf"),
        "1e308 km/h": ("cycles", "info", str(fast)),
    }
    codes = {}
    for what, args in runs.items():
        r = hevdp(*args, timeout=300, process=True)
        assert "Warning" not in r.stderr and "Traceback" not in r.stderr, (what, r.stderr)
        codes[what] = r.returncode
    assert codes == {"valid": 0, "infinite mass": 2, "1e308 km/h": 2}
