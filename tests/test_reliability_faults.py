"""Fault tests of hostile maps, API arguments, damaged and vanishing output folders, races
and environments (docs/reliability.md). In-process where possible; coarse grids and short
cycles only."""

from __future__ import annotations

import os
import subprocess
import time
import sys
from pathlib import Path

import pytest

from hevdp.config.loader import load_scenario
from hevdp.errors import ConfigError, InputError

from cli_harness import hevdp

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT / "hevdp" / "models" / "data"
REFERENCE = ROOT / "configs" / "reference.yaml"


# ------------------------------------------------------------------ impossible maps
def _edited_table(tmp_path: Path, name: str, column: str, edit, bad=lambda v: False) -> tuple[Path, int]:
    """A copy of a bundled table with ``edit`` applied to ``column``; (its path, the file line
    of the first edited value that is ``bad``)."""
    lines = (DATA / name).read_text().splitlines()
    head = next(q for q, ln in enumerate(lines) if ln.strip() and not ln.startswith("#"))
    col = lines[head].split(",").index(column)
    first = None
    for q in range(head + 1, len(lines)):
        cells = lines[q].split(",")
        new = edit(float(cells[col]))
        if bad(new) and first is None:
            first = q + 1
        cells[col] = repr(new)
        lines[q] = ",".join(cells)
    p = tmp_path / name
    p.write_text("\n".join(lines) + "\n")
    return p, first


def _build(sets):
    from hevdp.vehicles import build_bus
    ls = load_scenario(REFERENCE, sets)
    return build_bus(ls.scenario.vehicle, ls.base_dir)


ABOVE_1, NEGATIVE = (lambda v: v > 1), (lambda v: v < 0)


@pytest.mark.parametrize("name, column, key, edit, bad, bound", [
    ("egu_efficiency.csv", "efficiency", "vehicle.egu.efficiency_table", lambda v: 4 * v, ABOVE_1, r"\(0, 1\]"),
    ("pe_efficiency.csv", "efficiency", "vehicle.power_electronics.efficiency_table",
     lambda v: 1.5 if v > 0.97 else v, ABOVE_1, r"\(0, 1\]"),
    ("motor_loss_map.csv", "loss_W", "vehicle.motor.loss_map", lambda v: -v, NEGATIVE, r"\[0, inf\)"),
])
def test_impossible_map_refused_naming_file_column_cell(tmp_path, name, column, key, edit, bad, bound):
    """Efficiencies above 1 and negative losses gave exit 0 with a fuel figure a tenth of the
    reference; now the first bad cell is named."""
    path, line = _edited_table(tmp_path, name, column, edit, bad)
    assert line is not None
    with pytest.raises(InputError, match=rf"{path}: line {line}: column {column}: -?[0-9.e+]+ is outside {bound}"):
        _build([f"{key}={path}"])


def test_efficiency_scale_keeps_the_map_physical():
    """The bundled EGU table (peak 0.3745) scaled by 2 would be a 74.9 % diesel genset."""
    with pytest.raises(InputError, match=r"egu_efficiency.csv: column efficiency: vehicle.egu.efficiency_scale = 2 "
                                         r"scales its peak 0.3745\d* to 0.749, above 0.5"):
        _build(["vehicle.egu.efficiency_scale=2"])
    _build(["vehicle.egu.efficiency_scale=1.3"])  # a peak of 0.487: allowed


def test_impossible_map_exit_2(tmp_path):
    path, _ = _edited_table(tmp_path, "pe_efficiency.csv", "efficiency", lambda v: 1.5)
    r = hevdp("run", str(REFERENCE), "--out", str(tmp_path / "o"), "--quiet", "--cycle", "braunschweig",
              "--set", f"vehicle.power_electronics.efficiency_table={path}")
    assert r.returncode == 2 and "Traceback" not in r.stderr and "pe_efficiency.csv: line" in r.stderr, r.stderr
    assert not (tmp_path / "o" / "summary.parquet").exists()


# ------------------------------------------------------------------ API type holes
@pytest.mark.parametrize("source", [["reference"], None, 42, 1.5, b"reference"])
def test_load_scenario_wrong_type_is_a_config_error(source):
    import hevdp
    with pytest.raises(ConfigError, match="load_scenario: expected"):
        hevdp.load_scenario(source)


@pytest.mark.parametrize("overrides", [42, "cycle.name=manhattan", [1, 2]])
def test_load_scenario_wrong_overrides_type(overrides):
    import hevdp
    with pytest.raises(ConfigError, match="overrides"):
        hevdp.load_scenario("reference", overrides)


@pytest.mark.parametrize("soc0", [float("nan"), 2, -0.1, "a", [0.5]])
def test_solve_bad_soc0_is_bad_input(soc0):
    """nan and 2 were solved and reported infeasible, 'a' raised numba's TypingError: now a
    ConfigError (exit 2) naming soc0, before any DP."""
    import hevdp
    sc = hevdp.load_scenario("reference", {"cycle.name": "manhattan", "solver.method": "dp", "solver.soc_step": 0.01})
    with pytest.raises(ConfigError, match=r"solve\(soc0=.*study.soc0") as exc:
        hevdp.solve(sc, soc0=soc0)
    assert not isinstance(exc.value, hevdp.InfeasibleError)


# ------------------------------------------------------------------ the folder claim races
def _claim(dest: str, ls, barrier, results) -> None:
    """A run's claim of ``dest`` (prepare_output), started at the same instant as the others."""
    import time

    from hevdp.io import outdir
    capacity = int(ls.scenario.vehicle.battery.capacity_Ah)
    check = outdir.check_output

    def slow_check(*args, **kw):   # a busy machine: time passes between the check and the claim
        answer = check(*args, **kw)
        time.sleep(0.2)
        return answer

    outdir.check_output = slow_check   # this process only (forked)
    prepare_output = outdir.prepare_output
    barrier.wait()
    try:
        with prepare_output(Path(dest), ls.scenario, ls.to_yaml()) as work:
            (work / f"run-{os.getpid()}").write_text(str(capacity))
        results.put(capacity)
    except InputError as exc:
        results.put(f"refused: {exc}")


@pytest.mark.parametrize("start", ["missing", "empty"])
def test_folder_claim_is_atomic(tmp_path, start):
    """16 runs of two scenarios started together into a missing or empty folder: both scenarios'
    runs went on before (1 in 16 tries from the command line, every time here); now the
    runs of the first scenario to create scenario.yaml go on and the others are refused."""
    import multiprocessing as mp

    from hevdp.config.keys import scenario_key
    ctx = mp.get_context("fork")
    scenarios = [load_scenario(REFERENCE, [f"vehicle.battery.capacity_Ah={c}"]) for c in (40, 60)]
    for ls in scenarios:
        scenario_key(ls.scenario)   # imports done before the fork
    for attempt in range(2):
        dest = tmp_path / f"out{attempt}"
        if start == "empty":
            dest.mkdir()
        barrier, results = ctx.Barrier(16), ctx.Queue()
        procs = [ctx.Process(target=_claim, args=(str(dest), scenarios[q % 2], barrier, results)) for q in range(16)]
        for p in procs:
            p.start()
        got = [results.get(timeout=60) for _ in procs]
        for p in procs:
            p.join(timeout=30)
        won = {g for g in got if isinstance(g, int)}
        assert len(won) == 1, got
        refused = [g for g in got if not isinstance(g, int)]
        assert len(refused) == 8 and all("scenario" in r for r in refused), got
        written = {p.read_text() for p in dest.glob("run-*")}
        assert written == {str(won.pop())}


# ------------------------------------------------------------------ damaged output folders
@pytest.mark.parametrize("damage", ["summary_is_a_folder", "rows_is_a_file"])
def test_damaged_output_folder_refused_before_solving(tmp_path, damage):
    """summary.parquet being a folder gave a traceback, rows/ being a file exit 3 ("infeasible"):
    now exit 2 at once, naming the path."""
    from hevdp.io.outdir import MARKER, _marker_text
    from hevdp.config.keys import scenario_key
    ls = load_scenario(REFERENCE, ["cycle.name=manhattan"])
    out = tmp_path / "out"
    out.mkdir()
    (out / MARKER).write_text(_marker_text(scenario_key(ls.scenario), ls.to_yaml()))
    bad = out / ("summary.parquet" if damage == "summary_is_a_folder" else "rows")
    bad.mkdir() if damage == "summary_is_a_folder" else bad.write_text("x")
    r = hevdp("run", "configs/reference.yaml", "--cycle", "manhattan", "--out", str(out), "--quiet", timeout=120)
    assert r.returncode == 2 and "Traceback" not in r.stderr, r.stderr
    assert str(bad) in r.stderr and "damaged" in r.stderr


# ------------------------------------------------------------------ full and read-only disks
COARSE = ["--set", "solver.method=dp", "--set", "solver.soc_step=0.01", "--set", "solver.current_step_A=20",
          "--set", "output.plots=false"]


@pytest.fixture
def small_disk(tmp_path):
    """A 64 KiB tmpfs (as root), else the test is skipped: the fault-injecting writer tests
    below run everywhere."""
    mnt = tmp_path / "disk"
    mnt.mkdir()
    r = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=64k", "tmpfs", str(mnt)], capture_output=True)
    if r.returncode != 0:
        pytest.skip("cannot mount a tmpfs here (not root)")
    yield mnt
    subprocess.run(["umount", "-l", str(mnt)], capture_output=True)


def _fill(folder: Path) -> None:
    with open(folder / "filler", "wb", buffering=0) as f:
        try:
            while True:
                f.write(b"\0" * 4096)
        except OSError:
            pass


def _one_line_error(r, code: int, *words: str) -> None:
    assert r.returncode == code, r.stderr
    assert "Traceback" not in r.stderr and "│" not in r.stderr, r.stderr
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("error:"), r.stderr
    for w in words:
        assert w in r.stderr, r.stderr


def test_full_disk_exit_4_in_one_line(small_disk):
    """A trajectory that does not fit: exit 4 (not 3, "infeasible") with one line."""
    r = hevdp("run", "configs/reference.yaml", "--cycle", "manhattan", "--out", str(small_disk / "out"), "--quiet",
              *COARSE)
    _one_line_error(r, 4, "No space left on device", "the disk is full", str(small_disk / "out"))


def test_full_disk_scenario_file_leaves_no_folder(small_disk):
    """scenario.yaml on a full disk: a traceback and an empty folder were left behind."""
    _fill(small_disk)
    r = hevdp("run", "configs/reference.yaml", "--cycle", "manhattan", "--out", str(small_disk / "out"), "--quiet",
              *COARSE)
    _one_line_error(r, 4, "No space left on device")
    assert not (small_disk / "out").exists()


def test_plot_models_full_disk(small_disk):
    _fill(small_disk)
    r = hevdp("plot", "models", "--out", str(small_disk / "figs"))
    _one_line_error(r, 4, "No space left on device")


def test_read_only_remount_during_a_sweep(small_disk, tmp_path):
    """The file system turns read-only after the first case: exit 4, one line, a rerun resumes."""
    from test_reliability_process import _sweep_yaml
    subprocess.run(["umount", "-l", str(small_disk)], check=True)
    subprocess.run(["mount", "-t", "tmpfs", "-o", "size=64m", "tmpfs", str(small_disk)], check=True)
    cfg = _sweep_yaml(tmp_path, [40, 41, 42, 43, 44, 45], {"soc_step": 0.0005, "current_step_A": 0.5})
    out = small_disk / "out"
    proc = subprocess.Popen([sys.executable, "-m", "hevdp.cli", "run", str(cfg), "--out", str(out), "--quiet",
                             "-j", "1"], cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        t_end = time.monotonic() + 240
        while not list((out / "rows").glob("*.parquet")) and time.monotonic() < t_end:
            time.sleep(0.05)
        # the kernel refuses a read-only remount while a file is open for writing ("busy"):
        # retry until the run is between two writes
        for _ in range(400):
            if subprocess.run(["mount", "-o", "remount,ro", str(small_disk)], capture_output=True).returncode == 0:
                break
            time.sleep(0.05)
        else:
            pytest.fail("the tmpfs could not be remounted read-only")
        _, err = proc.communicate(timeout=240)
    finally:
        if proc.poll() is None:
            proc.kill()
    r = subprocess.CompletedProcess(proc.args, proc.returncode, "", err)
    _one_line_error(r, 4, "Read-only file system")


def test_fault_injecting_writer_exit_4(tmp_path):
    """Where no tmpfs can be mounted: every parquet write fails with ENOSPC."""
    code = ("import errno, sys, pyarrow.parquet as pq, hevdp.cli\n"
            "def full(*a, **k): raise OSError(errno.ENOSPC, 'No space left on device')\n"
            "pq.write_table = full\n"
            f"sys.argv = ['hevdp', 'run', 'configs/reference.yaml', '--cycle', 'manhattan', '--out', "
            f"{str(tmp_path / 'out')!r}, '--quiet', *{COARSE!r}]\n"
            "hevdp.cli.main()\n")
    r = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=300)
    _one_line_error(r, 4, "No space left on device", str(tmp_path / "out"))


def test_case_failure_of_the_machine_is_exit_4(tmp_path):
    """A case that failed on the machine (ENOSPC, MemoryError) is not "infeasible"."""
    import errno

    from hevdp.errors import EnvironmentFailure
    from hevdp.runner import cases as runner_cases, sweep
    ls = load_scenario(REFERENCE, ["cycle.name=manhattan"])
    case = sweep.expand(ls)[0]
    for exc in (OSError(errno.ENOSPC, "No space left on device", "/x/rows"), MemoryError()):
        reason = runner_cases.case_error(exc)
        assert reason.exit_code == 4 and "\n" not in reason
        err = sweep.failures_error([(case, reason), (case, runner_cases.case_error(InputError("bad")))], 2)
        assert isinstance(err, EnvironmentFailure) and err.exit_code == 4


# ------------------------------------------------------------------ hostile environments
def test_deleted_working_folder_one_line(tmp_path):
    gone = tmp_path / "gone"
    gone.mkdir()
    code = (f"import os, sys; os.chdir({str(gone)!r}); os.rmdir({str(gone)!r})\n"
            f"sys.path.insert(0, {str(ROOT)!r}); import hevdp.cli\n"
            f"sys.argv = ['hevdp', 'validate', {str(REFERENCE)!r}]; hevdp.cli.main()\n")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    _one_line_error(r, 4, "current folder no longer exists")


@pytest.mark.parametrize("value", ["0", "-1", "x"])
def test_bad_numba_num_threads_one_line(value):
    r = hevdp("validate", str(REFERENCE), env={**os.environ, "NUMBA_NUM_THREADS": value})
    _one_line_error(r, 2, "NUMBA_NUM_THREADS")


def test_cache_dir_is_a_file_one_line(tmp_path):
    f = tmp_path / "afile"
    f.write_text("x")
    r = hevdp("run", "configs/reference.yaml", "--cycle", "manhattan", "--out", str(tmp_path / "o"), "--quiet",
              *COARSE, env={**os.environ, "HEVDP_CACHE_DIR": str(f)})
    _one_line_error(r, 2, "HEVDP_CACHE_DIR", str(f), "not a folder")


def test_300_character_cycle_name_one_line(tmp_path):
    r = hevdp("run", "configs/reference.yaml", "--out", str(tmp_path / "o"), "--quiet", "--set",
              f"cycle.name={'a' * 300}")
    _one_line_error(r, 2, "cycle.name", "300 bytes")


# ------------------------------------------------------------------ the output folder vanishes
def _sweep3(extra=()):
    return load_scenario(REFERENCE, ["cycle.name=manhattan", "sweep.vehicle.battery.capacity_Ah=[40, 50, 60]",
                                     *extra])


def test_output_folder_removed_mid_sweep_is_not_success(tmp_path):
    """rm -rf of --out after a case: "3/3 cases" and a 2-row summary with exit 0 before (the
    next write made the folder again); now exit 4 saying so."""
    import shutil

    from hevdp.errors import EnvironmentFailure
    from hevdp.runner import sweep
    ls = _sweep3()
    out = tmp_path / "out"
    calls = []

    def case(c, base_dir):
        calls.append(c.case_id)
        if len(calls) == 2:
            shutil.rmtree(out)
        return {"cycle": "manhattan", "fuel_L": 1.0, "feasible": True}, None

    with pytest.raises(EnvironmentFailure, match=r"--out .*out: the output folder was removed or replaced during "
                                                 r"the run \(1 of 3 cases had finished\)"):
        sweep.run_cases(ls, sweep.expand(ls), case, out, 1, lambda m, f: None, lambda m: None)


# ------------------------------------------------------------------ bit flips
def test_resume_redoes_a_bit_flipped_row(tmp_path):
    """One flipped bit in a row's fuel value (every copy of it: the data page and the
    statistics; size and mtime kept) parsed silently and was skipped on resume with the wrong
    fuel; now the page checksum and the row digest redo the case."""
    import struct

    import pyarrow.parquet as pq

    from hevdp.runner import cases as runner_cases, sweep
    ls = load_scenario(REFERENCE, ["cycle.name=manhattan"])
    case = sweep.expand(ls)[0]
    out = tmp_path / "out"
    runner_cases.write_case(out, case, {"cycle": "manhattan", "fuel_L": 5.9318, "feasible": True}, None)
    row = out / "rows" / f"case={case.case_id}.parquet"
    runner_cases._VERIFIED.clear()
    assert runner_cases.is_done(out, case)
    data = row.read_bytes()
    good = struct.pack("<d", 5.9318)
    bad = bytes([good[0] ^ 0x01]) + good[1:]   # the lowest bit of the mantissa
    assert data.count(good) >= 1
    st = row.stat()
    row.write_bytes(data.replace(good, bad))
    os.utime(row, ns=(st.st_atime_ns, st.st_mtime_ns))
    runner_cases._VERIFIED.clear()   # as a new process that resumes
    flipped = pq.read_table(row, page_checksum_verification=False).column("fuel_L")[0].as_py()
    assert flipped != 5.9318 and abs(flipped - 5.9318) < 1e-12   # it parses: only the value changed
    assert not runner_cases.is_done(out, case)


# ------------------------------------------------------------------ load_results
def _results_folder(tmp_path: Path, name: str, rows: int) -> Path:
    import pandas as pd

    from hevdp.io.parquet import write_parquet
    ls = load_scenario(REFERENCE, [f"name={name}"])
    folder = tmp_path / name
    write_parquet(pd.DataFrame({"cycle": ["x"] * rows, "fuel_L": [1.0] * rows}), folder / "summary.parquet",
                  ls.to_yaml())
    return folder


@pytest.mark.parametrize("damage", ["truncated", "garbage", "python_tag", "not_a_scenario"])
def test_load_results_damaged_raises_hevdp_errors(tmp_path, damage):
    """pyarrow's ArrowInvalid, thrift's OSError and yaml's ConstructorError leaked before."""
    import pandas as pd

    from hevdp.io.parquet import write_parquet
    folder = _results_folder(tmp_path, "r", 3)
    s = folder / "summary.parquet"
    if damage == "truncated":
        s.write_bytes(s.read_bytes()[:-40])
    elif damage == "garbage":
        s.write_bytes(b"PAR1" + os.urandom(2000) + b"PAR1")
    else:
        text = "!!python/object/apply:os.system ['true']" if damage == "python_tag" else "name: 3\nnope: 1\n"
        write_parquet(pd.DataFrame({"fuel_L": [1.0]}), s, text)
    import hevdp
    with pytest.raises(InputError, match=str(s)):
        hevdp.load_results(folder)


def test_load_results_sees_one_file_whole(tmp_path, monkeypatch):
    """The summary replaced while it is read (a sweep rewrites it after every case): before, the
    scenario came from the old file and the rows from the new one (a thrift error once in ~500
    reads); now both come from the one file read."""
    import hevdp
    import hevdp.io.parquet as hp
    a, b = _results_folder(tmp_path, "a", 1), _results_folder(tmp_path, "b", 2)
    real = hp.read_metadata
    swapped = []

    def read_then_replace(path):
        meta = real(path)
        if not swapped:
            os.replace(b / "summary.parquet", a / "summary.parquet")   # the sweep's rewrite lands now
            swapped.append(True)
        return meta

    monkeypatch.setattr(hp, "read_metadata", read_then_replace)
    res = hevdp.load_results(a)
    assert (res.scenario.name, len(res.summary)) in {("a", 1), ("b", 2)}


def test_load_results_while_rewritten(tmp_path):
    """A reader and a writer that replaces the summary as fast as it can, for a second."""
    import threading
    import time

    import hevdp
    a, b = _results_folder(tmp_path, "a", 1), _results_folder(tmp_path, "b", 2)
    versions = [(a / "summary.parquet").read_bytes(), (b / "summary.parquet").read_bytes()]
    stop = time.monotonic() + 1.0
    errors = []

    def writer():
        k = 0
        while time.monotonic() < stop:
            tmp = a / f".w{k % 2}"
            tmp.write_bytes(versions[k % 2])
            os.replace(tmp, a / "summary.parquet")
            k += 1

    t = threading.Thread(target=writer)
    t.start()
    reads = 0
    while time.monotonic() < stop:
        try:
            res = hevdp.load_results(a)
            assert (res.scenario.name, len(res.summary)) in {("a", 1), ("b", 2)}
            reads += 1
        except Exception as exc:  # noqa: BLE001 - any error is the failure here
            errors.append(repr(exc))
    t.join()
    assert not errors and reads > 10, (errors[:3], reads)


# ------------------------------------------------------------------ orphaned --force staging
def _dead_pid() -> int:
    p = subprocess.Popen([sys.executable, "-c", "pass"])
    p.wait()
    return p.pid


def test_stale_force_staging_folders_cleaned(tmp_path):
    """After a SIGKILL of a --force run, .NAME.new-<pid> stayed forever and the next --force
    redid every case: now the stale folder of the same scenario is taken over (its cases
    resume) and stale ones of other scenarios (and .old-<pid>) are removed."""
    from hevdp.io.outdir import MARKER, _marker_text, prepare_output
    from hevdp.config.keys import scenario_key
    a, b, c = (load_scenario(REFERENCE, [f"vehicle.battery.capacity_Ah={cap}"]) for cap in (40, 50, 60))
    dest = tmp_path / "out"
    dest.mkdir()
    (dest / MARKER).write_text(_marker_text(scenario_key(a.scenario), a.to_yaml()))
    (dest / "summary.parquet").write_text("A's")
    stale = {}
    for kind, ls in (("new", b), ("new", c), ("old", a)):
        p = tmp_path / f".out.{kind}-{_dead_pid()}"
        (p / "rows").mkdir(parents=True)
        (p / MARKER).write_text(_marker_text(scenario_key(ls.scenario), ls.to_yaml()))
        (p / "rows" / "case=done.parquet").write_text("finished")
        stale[(kind, int(ls.scenario.vehicle.battery.capacity_Ah))] = p
    alive = tmp_path / f".out.new-{os.getpid()}x"   # not a pid: left alone
    alive.mkdir()
    with prepare_output(dest, b.scenario, b.to_yaml(), force=True) as work:
        assert (work / "rows" / "case=done.parquet").read_text() == "finished"   # B's cases resume
        assert not any(p.exists() for p in stale.values())
    assert alive.exists() and (dest / "summary.parquet").read_text() == "A's"


# ------------------------------------------------------------------ hevdp status on damaged records
@pytest.mark.parametrize("cases", [[1, 2], ["x"], [{"case_id": 1}], {"a": 1}, None])
def test_status_damaged_manifest_one_line(tmp_path, cases):
    import json
    (tmp_path / "sweep.json").write_text(json.dumps({"cases": cases}))
    r = hevdp("status", str(tmp_path))
    _one_line_error(r, 2, "sweep.json: damaged")


def test_status_failure_record_not_a_mapping(tmp_path):
    """A failed/*.json that is a JSON list gave a traceback: the case counts as remaining."""
    import json
    c = {"case_id": "abc", "label": "x=1", "fingerprint": "f"}
    (tmp_path / "sweep.json").write_text(json.dumps({"cases": [c]}))
    (tmp_path / "failed").mkdir()
    (tmp_path / "failed" / "case=abc.json").write_text("[1, 2]")
    r = hevdp("status", str(tmp_path))
    assert r.returncode == 0 and "Traceback" not in r.stderr, r.stderr
    assert "1 cases: 0 done, 0 failed, 1 remaining" in r.stdout


# ------------------------------------------------------------------ huge values echoed
def test_huge_sweep_value_is_cut_in_messages(tmp_path):
    """A 900 kB sweep value was printed in full in the "sweep case {...}" origin."""
    import yaml
    sc = {"name": "huge", "cycle": {"name": "manhattan"}, "sweep": {"vehicle.battery.capacity_Ah": ["x" * 900_000]}}
    p = tmp_path / "huge.yaml"
    p.write_text(yaml.safe_dump(sc))
    r = hevdp("validate", str(p))
    assert r.returncode == 2 and "Traceback" not in r.stderr, r.stderr[:500]
    assert "sweep case" in r.stderr and "capacity_Ah" in r.stderr
    assert len(r.stderr) < 2000, len(r.stderr)


# ------------------------------------------------------------------ arrays derived from the cycle
def _long_trace(tmp_path: Path) -> Path:
    p = tmp_path / "long.csv"
    p.write_text("time_s,speed_kmh\n0,0\n1e12,0\n")
    return p


@pytest.mark.parametrize("what", ["tiny_dt", "long_trace_run", "long_trace_info"])
def test_cycle_arrays_refused_before_allocation(tmp_path, what):
    """cycle.dt_s=1e-9 on a 200 s cycle, a two-sample trace spanning 1e12 s: numpy tried to
    allocate TiB (a traceback in cycles info, exit 3 in run); now exit 2 at once with the
    estimate."""
    import time
    t0 = time.monotonic()
    if what == "long_trace_info":
        r = hevdp("cycles", "info", str(_long_trace(tmp_path)), timeout=120)
    else:
        cycle = "manhattan" if what == "tiny_dt" else str(_long_trace(tmp_path))
        dt = ["--set", "cycle.dt_s=1e-9"] if what == "tiny_dt" else []
        r = hevdp("run", "configs/reference.yaml", "--out", str(tmp_path / "o"), "--quiet",
                  "--set", f"cycle.name={cycle}", *dt, *COARSE, timeout=120)
    _one_line_error(r, 2, "stages) needs about", "TiB", "raise cycle.dt_s")
    assert "Unable to allocate" not in r.stderr and time.monotonic() - t0 < 60


def test_kernel_cache_on_a_full_disk_names_the_file(small_disk, tmp_path):
    """The kernel cache on a full disk: exit 3 without a path before."""
    _fill(small_disk)
    r = hevdp("run", "configs/reference.yaml", "--cycle", "manhattan", "--out", str(tmp_path / "o"), "--quiet",
              *COARSE, env={**os.environ, "HEVDP_CACHE_DIR": str(small_disk / "cache")})
    _one_line_error(r, 4, "No space left on device", str(small_disk / "cache" / "kernels"))


# ------------------------------------------------------------------ a Dask scheduler that dies
def test_dask_scheduler_death_one_line(tmp_path):
    """The scheduler killed during a sweep: ~35 lines of distributed's traceback and exit 3
    (every remaining case "failed") before; now one line and exit 4."""
    pytest.importorskip("distributed")
    import socket
    import time

    from test_reliability_process import _sweep_yaml
    dask = Path(sys.executable).parent / "dask"
    if not dask.exists():
        pytest.skip("no dask command beside the interpreter")
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    address = f"tcp://127.0.0.1:{port}"
    sched = subprocess.Popen([str(dask), "scheduler", "--host", "127.0.0.1", "--port", str(port), "--no-dashboard"],
                             stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    worker = run = None
    try:
        worker = subprocess.Popen([str(dask), "worker", address, "--nthreads", "1", "--nworkers", "1",
                                   "--no-dashboard"], cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        cfg = _sweep_yaml(tmp_path, [40, 41, 42, 43, 44, 45], {"soc_step": 0.0005, "current_step_A": 0.5})
        out = tmp_path / "out"
        run = subprocess.Popen([sys.executable, "-m", "hevdp.cli", "run", str(cfg), "--out", str(out), "--quiet",
                                "--scheduler", address], cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                               text=True)
        t_end = time.monotonic() + 240
        while not list((out / "rows").glob("*.parquet")) and time.monotonic() < t_end and run.poll() is None:
            time.sleep(0.1)
        sched.kill()
        _, err = run.communicate(timeout=120)
    finally:
        for p in (run, worker, sched):
            if p is not None and p.poll() is None:
                p.kill()
                p.wait(timeout=30)
    _one_line_error(subprocess.CompletedProcess([], run.returncode, "", err), 4, address,
                    "connection to the Dask scheduler was lost")
    import pandas as pd
    rows = {p.name[len("case="):-len(".parquet")] for p in (out / "rows").glob("case=*.parquet")}
    assert set(pd.read_parquet(out / "summary.parquet")["case_id"]) == rows   # the summary holds what is kept
