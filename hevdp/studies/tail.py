"""The tail every study shares: after the runner has run (or resumed) the cases, the study's
files (tables under ``tables/``, ``answer.md``, other results) from the finished cases, its
figures when ``output.plots`` is on, the tables into ``output.tables_dir`` when every case has
finished, and then the failed cases as one error."""

from __future__ import annotations

from pathlib import Path
from typing import Callable

import numpy as np
import pandas as pd

from ..config.loader import LoadedScenario
from ..io.text import write_text_atomic
from ..runner.sweep import failures_error, trajectory_paths


def finish(ls: LoadedScenario, out: Path, cases: list, summary: pd.DataFrame, failures: list,
           files: Callable[[], dict[str, str]] | None = None, plots: Callable[[], None] | None = None,
           needs_every_case: bool = False, shared_tables: dict[str, str] | None = None) -> pd.DataFrame:
    """Write what the finished cases give and raise the failures (``failures_error``).

    ``files()``: the study's text files, path under ``out`` -> text (e.g. ``tables/x.md``,
    ``answer.md``); it may write other files itself. ``plots()``: its figures. Neither runs
    without a finished case, nor, when ``needs_every_case``, while a case has failed (results
    that compare all cases, e.g. the cost study's optimum over the battery sizes).
    ``shared_tables``: which of ``out/tables/`` go into ``output.tables_dir`` and under which
    name there (name -> name); default every ``*.md`` under its own name."""
    out = Path(out)
    if not summary.empty and not (needs_every_case and failures):
        for rel, text in (files() if files else {}).items():
            write_text_atomic(out / rel, text)
        if plots is not None and ls.scenario.output.plots:
            from ..plots import style   # matplotlib only for figures: a run without them does not load it
            style.set_formats(ls.scenario.output.figure_formats)   # the study's figures, PNG + these
            plots()
    dest = ls.scenario.output.tables_dir
    if dest and not failures and not summary.empty:
        share_tables(out / "tables", Path(dest), shared_tables)
    if failures:
        raise failures_error(failures, len(cases))
    return summary


def finished_traces(cases: list, summary: pd.DataFrame, out: Path) -> dict[str, pd.DataFrame]:
    """The finished cases' trajectories (``cases/``), keyed by cycle and the sweep's other
    assignments (``braunschweig (objective.beta=1)``; the cycle alone when only it is swept)."""
    done = set(summary["case_id"]) if "case_id" in summary else set()
    traces = {}
    for case, path in zip(cases, trajectory_paths(out, cases).values()):
        if case.case_id not in done or not path.exists():
            continue
        traj = pd.read_parquet(path)
        other = ", ".join(f"{k}={v}" for k, v in case.assignments.items() if k != "cycle.name")
        traces[str(traj["cycle"].iloc[0]) + (f" ({other})" if other else "")] = traj
    return traces


def share_tables(tables: Path, dest: Path, names: dict[str, str] | None = None) -> list[Path]:
    """Copy the Markdown tables of ``tables`` into ``dest`` (``names``: which, and their names
    there; default all under their own), each written atomically; the files written."""
    pick = names if names is not None else {p.name: p.name for p in sorted(tables.glob("*.md"))}
    return [write_text_atomic(dest / there, (tables / here).read_text(encoding="utf-8"))
            for here, there in pick.items() if (tables / here).is_file()]


def cell(value, fmt: str) -> str:
    """A table cell: ``value`` formatted by ``fmt``; empty for None and non-finite numbers."""
    return "" if value is None or (isinstance(value, float) and not np.isfinite(value)) else format(value, fmt)
