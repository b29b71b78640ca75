"""The report's studies (``studies.yaml``) and the run of one of them: shared by the report
(``build``) and its background warm-up (``warm``)."""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path

import yaml

from ..errors import InputError, Interrupted
from ..io.parquet import read_metadata

_STUDIES = Path(__file__).with_name("studies.yaml")
_PROJECT = Path(__file__).resolve().parents[2]


def study_entries() -> dict:
    return yaml.safe_load(_STUDIES.read_text())


@dataclass
class StudyRun:
    id: str
    config: Path
    out: Path
    sets: list[str]
    status: str = "pending"      # ok | failed | skipped
    reason: str = ""
    warnings: list[str] = field(default_factory=list)
    seconds: float = 0.0
    entry: dict = field(default_factory=dict)

    def notes(self) -> list[str]:
        return ([f"{self.status}: {self.reason}"] if self.reason else []) + self.warnings


def run_entry(run: StudyRun, quick_cycles: list[str] | None, progress, jobs: int | None) -> None:
    """Run one study of the report into ``run.out`` (only ``quick_cycles``, when given), its
    status, reason and wall time into ``run``; an interrupt stops it and propagates."""
    from ..config.loader import load_scenario
    from ..studies import table62
    e = run.entry
    t0 = time.perf_counter()
    try:
        ls = load_scenario(run.config, run.sets)
        only = None
        if quick_cycles:
            names = ls.scenario.cycle_names
            only = [n for n in names if n in quick_cycles] or None
            left = [n for n in names if n not in quick_cycles]
            if left:
                run.warnings.append(f"quick mode: cycles {', '.join(left)} not run")
        warn = run.warnings.append
        runner = e.get("runner", "run")
        if runner == "models":
            from ..plots import style
            from ..plots.models import plot_all
            from ..vehicles import build_bus
            style.set_formats(ls.scenario.output.figure_formats)
            plot_all(build_bus(ls.scenario.vehicle, ls.base_dir), run.out)
        elif runner == "table62":
            done = run.out / "table_6_2.parquet"   # resumed like a sweep: same scenario, same cycles
            if done.is_file() and read_metadata(done)["scenario"] == ls.to_yaml():
                run.warnings.append("reused: table_6_2.parquet of the same scenario")
            else:
                table62.run(ls, run.out, only, progress)
        else:  # through the API: the output-folder rule holds (the report owns its folders)
            from ..api import run as run_scenario
            run_scenario(ls, run.out, cycles=only, jobs=jobs, progress=progress, warn=warn, force=True)
        run.status = "ok"
    except Interrupted:         # a signal stops the report (run_studies says what was kept)
        raise
    except InputError as exc:   # infeasible case, missing cycle, bad config: the report says so
        run.status, run.reason = "failed", str(exc).splitlines()[0]
    except Exception as exc:    # a study that crashed must not take the report with it
        run.status, run.reason = "failed", f"{type(exc).__name__}: {exc}"
    run.seconds = time.perf_counter() - t0


def config_path(entry: dict) -> Path:
    cfg = Path(entry["config"])
    return _PROJECT / cfg if not cfg.is_file() and (_PROJECT / cfg).is_file() else cfg
