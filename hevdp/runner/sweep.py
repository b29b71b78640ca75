"""Batch sweeps: a scenario's cases (``hevdp.runner.expand``) run in worker processes, each
finished case written at once (atomic), what is already done resumed. Cases that share work
(a study's ``CaseGroups``) run together in one task, each still written as its own case.

A case is the scenario with a set of dotted assignments (the cartesian product of the
``sweep:`` block, plus one value per listed cycle). Its id is a hash of the resolved case
scenario without its cosmetic fields (``case_key``), so two cases that differ in anything that
defines them never share an id; its *fingerprint* adds the digests of the input files it reads,
of the package's source code and data, and the hevdp version, so a rerun skips a case only when
nothing that defines its result has changed and every file of it is readable (``cases.is_done``).

Layout under the output folder::

    scenario.yaml                  the scenario the folder belongs to (hevdp.io.outdir)
    rows/case=<id>.parquet         one summary row per finished case (metadata: fingerprint)
    cases/case=<id>/part.parquet   the case's trajectory (partitioned dataset)
    summary.parquet                the rows of every finished case of the scenario, rewritten
                                   as cases finish (at most every 2 s) and at the end
"""

from __future__ import annotations

import multiprocessing as mp
import os
import signal
import sys
import threading
import time
from contextlib import nullcontext
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

import pandas as pd

from .. import signals
from ..config.loader import LoadedScenario
from ..cycles import resolve_cycles
from ..errors import EnvironmentFailure, InfeasibleError, InputError, Interrupted
from ..io.outdir import FolderGuard
from ..io.parquet import remove_temporaries, write_parquet
from ..vehicles.case import pass_progress
from ..workers import without_main_script
from . import status as sweep_status
from .cases import Case, CaseFn, case_error, check_finite, compute_case, is_done, row_path, verified, write_case
from .executors import current_executor
from .expand import count_cases, expand


def _run_one(fn: CaseFn, case: Case, base_dir: str, out: str, threads: int):
    """Worker: run one case and write its files; returns (case_id, row or None, error text)."""
    try:
        res = compute_case(fn, case, base_dir, threads)
    except Exception as exc:  # reported with the case's parameters, the others go on
        res = exc
    return _written(out, case, res)


def _written(out: str, case: Case, res) -> tuple:
    """A computed case's files written: (case_id, its rows as written, None); for a case that
    raised (``res`` the exception) or whose result is not finite: (case_id, None, error)."""
    try:
        if isinstance(res, Exception):
            raise res
        row, traj = res
        check_finite(case, row, traj)
        return case.case_id, write_case(Path(out), case, row, traj), None
    except Exception as exc:
        return case.case_id, None, case_error(exc)


@dataclass(frozen=True)
class CaseGroups:
    """A study's case function whose cases can share work when run together (the cost study's
    current weights share the first DP pass): ``group(case)`` is the key of the cases that run
    together, ``run(cases, base_dir)`` gives per case its (row, trajectory) or the exception it
    raised; called as a ``CaseFn`` it runs one case alone (``one``). The process pool runs a
    group per task; other executors (Dask) run the cases one by one, with the same results."""

    one: CaseFn
    group: Callable[[Case], Any]
    run: Callable[[list[Case], Path], list]

    def __call__(self, case: Case, base_dir: Path):
        return self.one(case, base_dir)


def _units(fn, todo: list[Case]) -> list[list[Case]]:
    """The pool's tasks: the groups of ``CaseGroups`` (in the order of their first case), else
    one case each."""
    if not isinstance(fn, CaseGroups):
        return [[c] for c in todo]
    groups: dict[Any, list[Case]] = {}
    for c in todo:
        groups.setdefault(fn.group(c), []).append(c)
    return list(groups.values())


@dataclass(frozen=True)
class CaseOrder:
    """The order in which the pool hands out a study's tasks (results do not depend on it).

    ``kernel(case)``: a key of the compiled kernels the case runs (cases of one key share
    them; None: all one key). The first task of each key goes out first, so that with an empty
    kernel cache the workers compile different kernels at the same time instead of one
    waiting at the lock of the kernel the other compiles (the thermal study's two resistance
    models are two kernel modules). ``work(case)``: its expected work, in any unit the study
    compares its cases by; the tasks go out longest first (so no long case starts last and
    runs alone while the other workers idle). Default: the stages of the case's cycle."""

    kernel: Callable[[Case], Any] | None = None
    work: Callable[[Case], float] | None = None


def cycle_stages(case: Case) -> float:
    """The stages of the case's cycle (the default expected work of ``CaseOrder``); 0 for a
    cycle that cannot be found (the case itself then reports it)."""
    from ..cycles import check_cycle_size
    cyc = case.scenario.cycle
    try:
        return float(check_cycle_size(str(cyc.name), cyc.dt_s, cyc.repetitions))
    except (InputError, OSError, ValueError):
        return 0.0


def ordered(units: list[list[Case]], order: CaseOrder | None) -> list[list[Case]]:
    """The pool's tasks in the order it runs them (``CaseOrder``): the first task of each
    kernel key, then the rest; each part longest first (a task's work: its cases' sum), ties in
    the scenario's order."""
    order = order or CaseOrder()
    work = order.work or cycle_stages
    weight = [sum(work(c) for c in u) for u in units]
    idx = sorted(range(len(units)), key=lambda i: -weight[i])   # stable: ties keep their order
    if order.kernel is None:
        return [units[i] for i in idx]
    seen, lead, rest = set(), [], []
    for i in idx:
        key = order.kernel(units[i][0])
        (rest if key in seen else lead).append(i)
        seen.add(key)
    return [units[i] for i in lead + rest]


def _run_unit(fn, unit: list[Case], base_dir: str, out: str, threads: int) -> list[tuple]:
    """Worker: run a task's cases (``_units``) and write each one's files; per case (case_id,
    row or None, error text)."""
    if len(unit) == 1 or not isinstance(fn, CaseGroups):
        return [_run_one(fn, c, base_dir, out, threads) for c in unit]
    from ..threads import limit
    try:
        with limit(threads):
            results = fn.run(unit, Path(base_dir))
    except Exception as exc:  # the group as a whole failed: every case reports it
        results = [exc] * len(unit)
    return [_written(out, c, res) for c, res in zip(unit, results)]


_ALL_CASES: dict[int, tuple[LoadedScenario, list[Case]]] = {}


def _all_cases(ls: LoadedScenario, cases: list[Case]) -> list[Case]:
    """Every case of the scenario (all its cycles, not only a --cycle restriction), in the
    scenario's order; the given ones where the full expansion is not possible."""
    if id(ls) not in _ALL_CASES:
        try:
            full = expand(ls, None, resolve_cycles(ls.scenario, None, lambda m: None))
        except InputError:  # e.g. another cycle of the scenario missing: the given cases only
            full = []
        _ALL_CASES.clear()
        _ALL_CASES[id(ls)] = (ls, full)
    full = _ALL_CASES[id(ls)][1]
    ids = {c.case_id for c in full}
    return full + [c for c in cases if c.case_id not in ids]


def _die_with_parent(parent_pid: int) -> None:
    """Make this pool worker end when its parent dies (a SIGKILL of ``hevdp run`` must not leave
    orphan workers): on Linux the kernel sends SIGKILL (prctl PR_SET_PDEATHSIG); everywhere, a
    daemon thread polls the parent pid twice a second (it runs whenever the worker is in
    Python: between cases and between the blocks of a backward pass)."""
    if sys.platform.startswith("linux"):
        try:
            import ctypes
            ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGKILL, 0, 0, 0)  # 1: PR_SET_PDEATHSIG
        except (OSError, AttributeError):  # no libc symbol: the thread alone
            pass
    if os.getppid() != parent_pid:  # the parent died before the line above took effect
        os._exit(1)

    def watch() -> None:
        while os.getppid() == parent_pid:
            time.sleep(0.5)
        os._exit(1)

    threading.Thread(target=watch, name="hevdp-parent-watch", daemon=True).start()


def _worker_init(parent_pid: int) -> None:
    """Pool worker start: Ctrl-C, SIGTERM and SIGHUP are the parent's to handle (it stops the
    workers), and the worker dies with its parent."""
    signals.in_worker()
    _die_with_parent(parent_pid)


def _stop_pool(pool: ProcessPoolExecutor, folders: "list[Path]" = ()) -> None:
    """Kill the workers at once (a running case is lost), return once they are gone, remove
    the temporary file a worker killed while writing leaves in ``folders`` (every file a case
    writes is renamed into place whole, so nothing half-written remains) and release the pool
    without waiting for its queues. A kill is not instant: a worker in the middle of renaming
    its case's row into place finishes that rename, and if it landed after the summary was
    rebuilt from the rows on disk, the two would disagree."""
    procs = list((getattr(pool, "_processes", None) or {}).values())
    for proc in procs:
        try:
            proc.kill()
        except (OSError, ValueError):  # already gone or closed
            pass
    for proc in procs:
        try:
            proc.join(timeout=5.0)   # SIGKILL: milliseconds
        except (OSError, ValueError):  # closed
            pass
    remove_temporaries(folders, [p.pid for p in procs])
    pool.shutdown(wait=False, cancel_futures=True)


def collect(out: Path, cases: list[Case], ls: LoadedScenario) -> pd.DataFrame:
    """summary.parquet from the rows of every finished case of the scenario (in case order):
    the folder holds one scenario, so cases of its other cycles run earlier stay in."""
    frames = []
    for c in _all_cases(ls, cases):
        if is_done(out, c):  # rows of an older configuration of the case stay out
            frames.append(verified(row_path(out, c), c.fingerprint, keep_rows=True)[1])
    df = pd.concat(frames, ignore_index=True) if frames else pd.DataFrame()
    if frames:
        write_parquet(df, out / "summary.parquet", ls.to_yaml())
    else:  # nothing of this configuration is done: a summary of an older one must not remain
        (out / "summary.parquet").unlink(missing_ok=True)
    return df


def run_cases(ls: LoadedScenario, cases: list[Case], fn: CaseFn, out: Path, jobs: int | None,
              progress, warn, order: CaseOrder | None = None) -> tuple[pd.DataFrame, list[tuple[Case, str]]]:
    """Run the cases not yet done, in the order ``ordered`` gives; returns (summary, failures).
    A Ctrl-C stops the workers at once and raises ``Interrupted`` (summary.parquet then holds
    exactly the finished cases)."""
    from ..dp.codegen import checked_cache_dir
    checked_cache_dir()  # an untrusted kernel cache is refused before any work (workers check again)
    out = Path(out)
    todo = [c for c in cases if not is_done(out, c)]
    skipped = len(cases) - len(todo)
    if skipped:
        warn(f"{skipped} of {len(cases)} cases already done with the same configuration: skipped")
    sweep_status.write_manifest(out, cases)  # for `hevdp status`
    guard = FolderGuard(out)   # a folder removed during the run is an error, not a short summary
    from ..limits import available_cores
    cores = available_cores()
    units = ordered(_units(fn, todo), order)   # the pool's tasks: a case each, or a study's groups
    jobs = max(1, min(jobs or cores, len(units) or 1))
    threads = max(1, cores // jobs)
    failures: list[tuple[Case, str]] = []
    by_id = {c.case_id: c for c in todo}
    unfinished = set(by_id)   # the cases whose folders a killed worker may have written in
    done = skipped
    summary_at = [float("-inf"), 0.0]  # when the summary was last rewritten, how long it took
    progress(f"{done}/{len(cases)} cases", done / max(len(cases), 1))

    def finished(cid: str, err: str | None) -> None:
        nonlocal done
        guard.check(done, len(cases))
        c = by_id[cid]
        unfinished.discard(cid)
        done += 1
        sweep_status.record(out, c, err)  # failed/case=<id>.json, removed once done
        if err:
            failures.append((c, err))
            warn(f"case {cid} ({c.label}) failed: {err.splitlines()[0]}")
        # collect reads every row, so its cost grows with the sweep; rewriting it after
        # each case capped a cluster's throughput. Now at most a sixth of the time goes to it
        # (every >= 2 s); the rows record what is done, the summary is complete at the end.
        t = time.monotonic()
        if t - summary_at[0] >= max(2.0, 5 * summary_at[1]):
            with signals.deferred():   # a signal waits for the rewrite: never a cut summary
                collect(out, cases, ls)
            summary_at[:] = [time.monotonic(), time.monotonic() - t]
        progress(f"{done}/{len(cases)} cases ({c.label})", done / len(cases))

    executor = current_executor()  # the cases on another executor (Dask; docs/sweeps.md)
    args = (str(ls.base_dir), str(out), threads)
    try:
        if executor is not None and todo:
            executor.run(fn, [c for u in units for c in u], ls.base_dir, out, finished)
        elif jobs == 1:
            for unit in units:
                # a single case runs in this process: report its DP passes
                with pass_progress(progress, unit[0].label) if len(todo) == 1 else nullcontext():
                    results = _run_unit(fn, unit, *args)
                for cid, _, err in results:
                    finished(cid, err)
        else:
            ctx = mp.get_context("spawn")  # numba's thread pools do not survive fork
            signals.start_resource_tracker()
            pool = ProcessPoolExecutor(max_workers=jobs, mp_context=ctx, initializer=_worker_init,
                                       initargs=(os.getpid(),))
            try:
                with without_main_script():   # the workers start as submitted (hevdp.workers)
                    pending = {pool.submit(_run_unit, fn, unit, *args) for unit in units}
                while pending:
                    ready, pending = wait(pending, return_when=FIRST_COMPLETED)
                    for f in ready:
                        for cid, _, err in f.result():
                            finished(cid, err)
            except BaseException:
                left = trajectory_paths(out, [by_id[cid] for cid in unfinished]).values()
                _stop_pool(pool, [out / "rows", *(p.parent for p in left)])
                raise
            pool.shutdown(wait=True)
        guard.check(done, len(cases))
    except KeyboardInterrupt as exc:
        with signals.shielded():   # a second Ctrl-C must not cut the rebuild: it is dropped
            collect(out, cases, ls)  # the finished cases, also one whose summary write was cut
            kept = sum(is_done(out, c) for c in cases)
        raise Interrupted(kept, len(cases), getattr(exc, "signum", signal.SIGINT)) from None
    except EnvironmentFailure:
        if guard.intact():   # e.g. a lost Dask scheduler: the summary holds the cases on disk
            try:
                with signals.shielded():
                    collect(out, cases, ls)
            except OSError:   # the disk itself failed: the rows are what is kept
                pass
        raise
    finally:
        guard.close()
    with signals.deferred():
        return collect(out, cases, ls), failures


def failures_error(failures: list[tuple[Case, str]], n_cases: int) -> "InputError | EnvironmentFailure":
    """One error naming every failed case with the first line of its reason: exit code 4 when a
    case failed on the machine (a full disk: not the scenario's fault), 2 when every case failed
    on bad input (``CaseFailure.exit_code``), else 3 (infeasible)."""
    msg = f"{len(failures)} of {n_cases} cases failed: " + "; ".join(f"{c.label}: {e.splitlines()[0]}" for c, e in failures)
    if any(getattr(e, "exit_code", 3) == 4 for _, e in failures):
        return EnvironmentFailure(msg)
    if all(getattr(e, "exit_code", 3) == 2 for _, e in failures):
        return InputError(msg)
    return InfeasibleError(msg)


def trajectory_paths(out: Path, cases: list[Case]) -> dict[str, Path]:
    """Per case id, the file of its trajectory (it may not exist for a failed case)."""
    return {c.case_id: Path(out) / "cases" / f"case={c.case_id}" / "part.parquet" for c in cases}


def run_sweep(ls: LoadedScenario, fn: CaseFn, out: Path, only, jobs: int | None, progress, warn,
              order: CaseOrder | None = None):
    """The cases of a study's scenario (its cycles found, x its sweep block), run with
    ``run_cases`` (in ``order``): returns (cases, summary, failures)."""
    names = resolve_cycles(ls.scenario, only, warn)
    n = count_cases(ls, only, names)  # before any case is built: an absurd sweep is refused at once
    progress(f"{n} cases", 0.0)
    cases = expand(ls, only, names)
    summary, failures = run_cases(ls, cases, fn, out, jobs, progress, warn, order)
    return cases, summary, failures
