"""One case of a sweep: its scenario and fingerprint (``Case``), running it (``compute_case``,
its result checked for NaN and inf), writing it (``write_case``, atomic: the row marks it done)
and whether it is done (``is_done``); a failed case's reason with its exit code
(``case_error``). Shared by the process pool (``hevdp.runner.sweep``), the Dask executor
(``hevdp.runner.executors``) and the status of a folder (``hevdp.runner.status``)."""

from __future__ import annotations

import math
import traceback
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, Callable

import numpy as np

from ..config.loader import dump_yaml
from ..config.loader import shorten as short
from ..config.schema import Scenario
from ..errors import EnvironmentFailure, InfeasibleError, InputError

if TYPE_CHECKING:   # pandas and pyarrow on use: listing a sweep's cases (validate) needs neither
    import pandas as pd


@dataclass(frozen=True)
class Case:
    case_id: str
    assignments: dict[str, Any]
    scenario: Scenario
    fingerprint: str

    @property
    def label(self) -> str:
        """The case's assignments, each value cut to MAX_ECHO_CHARS (a message must not echo a
        huge value in full)."""
        return ", ".join(f"{k}={short(v)}" for k, v in self.assignments.items())


# (file, mtime, size, fingerprint) -> None when the file is not a whole parquet file written
# for that fingerprint, else its metadata's extra and, for a summary row, the row as a frame
_VERIFIED: dict[tuple, "tuple[dict, pd.DataFrame | None] | None"] = {}


def verified(path: Path, fp: str, keep_rows: bool = False) -> "tuple[dict, pd.DataFrame | None] | None":
    """Whether ``path`` is a whole, readable parquet file written for fingerprint ``fp``:
    (its metadata's extra, its rows as a frame when ``keep_rows``), else None. Memoised on
    the file's mtime and size: collect() runs after every finished case and reads each file
    once (the summary rows kept, they are small; a trajectory only checked)."""
    try:
        st = path.stat()
    except OSError:
        return None
    key = (str(path), st.st_mtime_ns, st.st_size, fp)
    if key not in _VERIFIED:
        from ..io.parquet import read_whole
        try:   # page checksums and, for a row, its digest verified: a flipped bit redoes the case
            table, meta = read_whole(path)
            extra = meta.get("extra", {})
            got = (extra, table.to_pandas() if keep_rows else None) if extra.get("fingerprint") == fp else None
        except Exception:  # a damaged, truncated or foreign file is redone
            got = None
        _VERIFIED[key] = got
    return _VERIFIED[key]


def row_path(out: Path, case: Case) -> Path:
    return Path(out) / "rows" / f"case={case.case_id}.parquet"


def is_done(out: Path, case: Case) -> bool:
    """A finished case: its row and (when it has one) its trajectory are readable whole and
    carry the case's fingerprint. Anything missing, damaged or stale redoes the case."""
    row = verified(row_path(out, case), case.fingerprint, keep_rows=True)
    if row is None:
        return False
    part = Path(out) / "cases" / f"case={case.case_id}" / "part.parquet"
    return not row[0].get("trajectory", True) or verified(part, case.fingerprint) is not None


# Summary columns that are physical results whenever a row is feasible (other NaNs of a row can
# mean "none", e.g. m_cont_Nm of a motor that fails S1 at any size).
PHYSICAL_ROW = ("fuel_L", "fuel_L_per_100km", "soc_final", "cost_objective")
# A trajectory's ``attrs[NAN_MEANS_UNDEFINED]`` lists columns where NaN means "not defined at
# this time step" (e.g. the causal study's equivalence factor of a strategy that has none).
NAN_MEANS_UNDEFINED = "nan_means_undefined"


def check_finite(case: Case, row: "dict | list[dict]", traj: "pd.DataFrame | None") -> None:
    """A result with NaN or inf in a physical column is an error, never a success: every
    numeric column of the trajectory, and PHYSICAL_ROW of every feasible summary row."""
    bad = []
    if traj is not None:
        num = traj.select_dtypes("number")
        undefined = set(traj.attrs.get(NAN_MEANS_UNDEFINED, ()))   # NaN allowed there, inf never
        for c in num.columns:
            a = num[c].to_numpy(dtype=float)
            if np.isinf(a).any() or (c not in undefined and np.isnan(a).any()):
                bad.append(f"{c} (trajectory)")
    for r in (row if isinstance(row, list) else [row]):
        if r.get("feasible", True) is not False:
            bad += [k for k in PHYSICAL_ROW if isinstance(r.get(k), float) and not math.isfinite(r[k]) and k not in bad]
    if bad:
        raise InputError(f"the result has NaN or infinite values in {', '.join(bad[:8])}: the inputs give no "
                         f"physical answer (check the values of this case: {case.label})")


# A study's case function: (its summary row, or one row per variant of the case such as the
# causal study's strategies; its trajectory or None).
CaseFn = Callable[[Case, Path], tuple["dict | list[dict]", "pd.DataFrame | None"]]


def compute_case(fn: CaseFn, case: Case, base_dir: str, threads: int) -> tuple[dict, "pd.DataFrame | None"]:
    """Run one case with at most ``threads`` numba threads (fewer while other processes take
    cores, ``hevdp.threads``), write nothing: (the study's row, trajectory)."""
    from ..threads import limit
    with limit(threads):
        row, traj = fn(case, Path(base_dir))
    check_finite(case, row, traj)  # NaN in a physical column is a failed case, never a success
    return row, traj


class CaseFailure(str):
    """A failed case's reason, carrying the exit code of its cause: 2 for bad input (e.g. a grid
    too large for the memory), 3 for an infeasible case or a crash, 4 for a failure of the
    machine (a full disk, no memory). Pickles with its code, so it crosses process and Dask
    boundaries."""

    exit_code = 3


def case_error(exc: Exception) -> CaseFailure:
    """A failed case's reason: the message of a user error, one line for a failure of the
    machine (``hevdp.environment.describe``), else the exception and traceback."""
    from ..environment import describe
    user = isinstance(exc, InputError)
    machine = isinstance(exc, (OSError, MemoryError, EnvironmentFailure))
    out = CaseFailure(str(exc) if user or isinstance(exc, EnvironmentFailure) else describe(exc) if machine else
                      f"{type(exc).__name__}: {exc}\n{traceback.format_exc()}")
    out.exit_code = 4 if machine else 2 if user and not isinstance(exc, InfeasibleError) else 3
    return out


def write_case(out: Path, case: Case, row: "dict | list[dict]", traj: "pd.DataFrame | None") -> "dict | list[dict]":
    """Write a finished case's trajectory, then its row or rows (atomic; the rows mark it done);
    returns them as written (case id and parameters first). Used by every executor."""
    import pandas as pd

    from ..io.parquet import with_case_columns, write_parquet
    head = {"case_id": case.case_id, **{f"param.{k}": v for k, v in case.assignments.items()}}
    rows = [{**head, **r} for r in (row if isinstance(row, list) else [row])]
    yaml_text = dump_yaml(case.scenario)
    extra = {"fingerprint": case.fingerprint, "case_id": case.case_id, "assignments": case.assignments,
             "trajectory": traj is not None}
    if traj is not None:
        cycle = str(rows[0].get("cycle", Path(case.scenario.cycle.names[0]).stem)) if rows else ""
        traj = with_case_columns(traj, case.case_id, cycle)
        write_parquet(traj, Path(out) / "cases" / f"case={case.case_id}" / "part.parquet", yaml_text, extra)
    write_parquet(pd.DataFrame(rows), Path(out) / "rows" / f"case={case.case_id}.parquet", yaml_text, extra,
                  digest=True)
    return rows if isinstance(row, list) else rows[0]
