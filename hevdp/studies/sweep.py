"""Batch sweeps: expand a scenario into cases, run them in worker processes, write each
finished case at once (atomic), resume what is already done.

A case is the scenario with a set of dotted assignments (the cartesian product of the
``sweep:`` block, plus one value per listed cycle). Its id is a hash of the assignments, so it
is stable across runs; its *fingerprint* is a hash of the whole resolved case scenario and the
hevdp version, so a rerun skips a case only when nothing that defines it has changed.

Layout under the output folder::

    rows/case=<id>.parquet         one summary row per finished case (metadata: fingerprint)
    cases/case=<id>/part.parquet   the case's trajectory (partitioned dataset)
    summary.parquet                all rows, rewritten as cases finish (every >= 2 s) and at the end
"""

from __future__ import annotations

import hashlib
import itertools
import json
import multiprocessing as mp
import os
import time
import traceback
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

import pandas as pd
import pyarrow.parquet as pq

from .. import __version__
from ..config.loader import LoadedScenario, apply_overrides, dump_yaml
from ..config.schema import Scenario
from ..errors import InfeasibleError
from ..io.parquet import read_metadata, write_parquet
from . import sweep_status
from .common import resolve_cycles
from .executors import current_executor


@dataclass(frozen=True)
class Case:
    case_id: str
    assignments: dict[str, Any]
    scenario: Scenario
    fingerprint: str

    @property
    def label(self) -> str:
        return ", ".join(f"{k}={v}" for k, v in self.assignments.items())


def _hash(obj) -> str:
    return hashlib.sha256(json.dumps(obj, sort_keys=True, default=str).encode()).hexdigest()


def _file_digest(path: Path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()[:16]


def _inputs_digest(sc: Scenario, base_dir: Path) -> dict:
    """Digests of the data files a case reads (cycle, map tables): editing one in place must
    redo the case even though the scenario text is unchanged."""
    from .. import cycles as cyc
    from ..models.tables import resolve_table

    v = sc.vehicle
    tables = [v.motor.loss_map, v.power_electronics.efficiency_table, v.battery.ocv_table, v.egu.efficiency_table]
    out = {t: _file_digest(resolve_table(t, base_dir)) for t in tables}
    out["cycle"] = _file_digest(cyc.find_cycle(sc.cycle.names[0]))
    return out


def fingerprint(sc: Scenario, base_dir: Path) -> str:
    """What defines a case's result: the resolved scenario without its cosmetic fields
    (name, description, output), the input files and the hevdp version."""
    resolved = sc.model_dump(mode="json", exclude={"name", "description", "output", "sweep"})
    return _hash([resolved, _inputs_digest(sc, base_dir), __version__])[:16]


def expand(ls: LoadedScenario, only_cycles: list[str] | None = None, cycle_names: list[str] | None = None) -> list[Case]:
    """Cases of a scenario: its cycles x the cartesian product of its sweep block. A sweep
    key that is not a valid scenario path is an error naming it."""
    sc = ls.scenario
    axes: dict[str, list] = {}
    names = cycle_names if cycle_names is not None else list(sc.sweep.get("cycle.name", sc.cycle.names))
    if only_cycles:
        names = [n for n in names if n in only_cycles]
    axes["cycle.name"] = names
    for k, v in sc.sweep.items():
        if k != "cycle.name":
            axes[k] = list(v)
    base = sc.model_copy(update={"sweep": {}})
    cases = []
    for combo in itertools.product(*axes.values()):
        assign = dict(zip(axes.keys(), combo))
        case_sc = apply_overrides(base, assign, origin=f"{ls.path}: sweep case {assign}")
        cases.append(Case(_hash(assign)[:12], assign, case_sc, fingerprint(case_sc, ls.base_dir)))
    return cases


def _done(out: Path, case: Case) -> bool:
    p = out / "rows" / f"case={case.case_id}.parquet"
    if not p.exists():
        return False
    try:
        return read_metadata(p).get("extra", {}).get("fingerprint") == case.fingerprint
    except Exception:  # a damaged file is redone
        return False


CaseFn = Callable[[Case, Path], tuple[dict, "pd.DataFrame | None"]]


def compute_case(fn: CaseFn, case: Case, base_dir: str, threads: int) -> tuple[dict, "pd.DataFrame | None"]:
    """Run one case with ``threads`` numba threads, write nothing: (the study's row, trajectory)."""
    import numba
    numba.set_num_threads(max(1, min(threads, numba.config.NUMBA_NUM_THREADS)))
    return fn(case, Path(base_dir))


def case_error(exc: Exception) -> str:
    """A failed case's reason: the message of a user error, else the exception and traceback."""
    from ..errors import InputError
    return str(exc) if isinstance(exc, InputError) else f"{type(exc).__name__}: {exc}\n{traceback.format_exc()}"


def write_case(out: Path, case: Case, row: dict, traj: "pd.DataFrame | None") -> dict:
    """Write a finished case's trajectory, then its row (atomic; the row marks it done);
    returns the row as written (case id and parameters first). Used by every executor."""
    row = {"case_id": case.case_id, **{f"param.{k}": v for k, v in case.assignments.items()}, **row}
    yaml_text = dump_yaml(case.scenario)
    extra = {"fingerprint": case.fingerprint, "case_id": case.case_id, "assignments": case.assignments}
    if traj is not None:
        write_parquet(traj, Path(out) / "cases" / f"case={case.case_id}" / "part.parquet", yaml_text, extra)
    write_parquet(pd.DataFrame([row]), Path(out) / "rows" / f"case={case.case_id}.parquet", yaml_text, extra)
    return row


def _run_one(fn: CaseFn, case: Case, base_dir: str, out: str, threads: int):
    """Worker: run one case and write its files; returns (case_id, row or None, error text)."""
    try:
        row, traj = compute_case(fn, case, base_dir, threads)
        return case.case_id, write_case(Path(out), case, row, traj), None
    except Exception as exc:  # reported with the case's parameters, the others go on
        return case.case_id, None, case_error(exc)


def collect(out: Path, cases: list[Case], ls: LoadedScenario) -> pd.DataFrame:
    """summary.parquet from the rows of the given cases that are done (in case order)."""
    frames = []
    for c in cases:
        if _done(out, c):  # rows of an older configuration of the case stay out
            frames.append(pq.read_table(out / "rows" / f"case={c.case_id}.parquet").to_pandas())
    df = pd.concat(frames, ignore_index=True) if frames else pd.DataFrame()
    if frames:
        write_parquet(df, out / "summary.parquet", ls.to_yaml())
    else:  # nothing of this configuration is done: a summary of an older one must not remain
        (out / "summary.parquet").unlink(missing_ok=True)
    return df


def run_cases(ls: LoadedScenario, cases: list[Case], fn: CaseFn, out: Path, jobs: int | None,
              progress, warn) -> tuple[pd.DataFrame, list[tuple[Case, str]]]:
    """Run the cases not yet done; returns (summary, failures)."""
    out = Path(out)
    todo = [c for c in cases if not _done(out, c)]
    skipped = len(cases) - len(todo)
    if skipped:
        warn(f"{skipped} of {len(cases)} cases already done with the same configuration: skipped")
    sweep_status.write_manifest(out, cases)  # issue 18: for `hevdp status`
    jobs = max(1, min(jobs or os.cpu_count() or 1, len(todo) or 1))
    threads = max(1, (os.cpu_count() or 1) // jobs)
    failures: list[tuple[Case, str]] = []
    by_id = {c.case_id: c for c in todo}
    done = skipped
    summary_at = [float("-inf"), 0.0]  # issue 18: when the summary was last rewritten, how long it took
    progress(f"{done}/{len(cases)} cases", done / max(len(cases), 1))

    def finished(cid: str, err: str | None) -> None:
        nonlocal done
        c = by_id[cid]
        done += 1
        sweep_status.record(out, c, err)  # issue 18: failed/case=<id>.json, removed once done
        if err:
            failures.append((c, err))
            warn(f"case {cid} ({c.label}) failed: {err.splitlines()[0]}")
        # issue 18: collect reads every row, so its cost grows with the sweep; rewriting it after
        # each case capped a cluster's throughput. Now at most a sixth of the time goes to it
        # (every >= 2 s); the rows record what is done, the summary is complete at the end.
        t = time.monotonic()
        if t - summary_at[0] >= max(2.0, 5 * summary_at[1]):
            collect(out, cases, ls)
            summary_at[:] = [time.monotonic(), time.monotonic() - t]
        progress(f"{done}/{len(cases)} cases ({c.label})", done / len(cases))

    executor = current_executor()  # issue 18: the cases on another executor (Dask)
    if executor is not None and todo:
        executor.run(fn, todo, ls.base_dir, out, finished)
        return collect(out, cases, ls), failures
    args = (str(ls.base_dir), str(out), threads)
    if jobs == 1:
        for c in todo:
            cid, _, err = _run_one(fn, c, *args)
            finished(cid, err)
    else:
        ctx = mp.get_context("spawn")  # numba's thread pools do not survive fork
        with ProcessPoolExecutor(max_workers=jobs, mp_context=ctx) as pool:
            pending = {pool.submit(_run_one, fn, c, *args) for c in todo}
            try:
                while pending:
                    ready, pending = wait(pending, return_when=FIRST_COMPLETED)
                    for f in ready:
                        cid, _, err = f.result()
                        finished(cid, err)
            except KeyboardInterrupt:
                for f in pending:
                    f.cancel()
                pool.shutdown(wait=False, cancel_futures=True)
                raise
    return collect(out, cases, ls), failures


def failures_error(failures: list[tuple[Case, str]], n_cases: int) -> InfeasibleError:
    """One error naming every failed case with the first line of its reason."""
    msg = "; ".join(f"{c.label}: {e.splitlines()[0]}" for c, e in failures)
    return InfeasibleError(f"{len(failures)} of {n_cases} cases failed: {msg}")


def trajectory_paths(out: Path, cases: list[Case]) -> dict[str, Path]:
    """Per case id, the file of its trajectory (it may not exist for a failed case)."""
    return {c.case_id: Path(out) / "cases" / f"case={c.case_id}" / "part.parquet" for c in cases}


def run_sweep(ls: LoadedScenario, fn: CaseFn, out: Path, only, jobs: int | None, progress, warn):
    """The cases of a study's scenario (its cycles found, x its sweep block), run with
    ``run_cases``: returns (cases, summary, failures)."""
    cases = expand(ls, only, resolve_cycles(ls.scenario, only, warn))
    summary, failures = run_cases(ls, cases, fn, out, jobs, progress, warn)
    return cases, summary, failures
