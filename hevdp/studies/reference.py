"""Reference study (thesis 6.1): fuel-optimal strategy per cycle, IDP iterations, EGU
efficiency histogram; and the periodic continuation of Fig. 6.2."""

from __future__ import annotations

import re
from pathlib import Path
from typing import Callable

import numpy as np
import pandas as pd

from ..config.loader import LoadedScenario
from ..errors import InfeasibleError
from ..io.parquet import write_parquet
from ..plots import reference as rplots
from .common import build_bus, case_cycle, case_setup, resolve_cycles
from .fuel_optimal import solve_case
from .sweep import Case, failures_error, run_sweep

Progress = Callable[[str, float], None]  # (message, fraction of the study done)


def reference_case(case: Case, base_dir: Path):
    """One cycle of the reference study (runs in a worker process)."""
    sc = case.scenario
    bus, cc = case_setup(sc, base_dir)
    res = solve_case(sc, bus, cc)
    return res.summary() | {"feasible": True}, trajectory_with_passes(res)


def trajectory_with_passes(res) -> pd.DataFrame:
    """A case's trajectory with the SOC of every IDP pass (``soc_iteration_<k>``, Fig. 6.3)."""
    traj = res.trajectory()
    for k, s in enumerate(res.result.iterations):
        traj[f"soc_iteration_{k + 1}"] = s.x[:-1]
    return traj


def run_reference(ls: LoadedScenario, out: Path, only: list[str] | None, progress: Progress, warn=print,
                  jobs: int | None = None) -> pd.DataFrame:
    sc = ls.scenario
    cases, summary, failures = run_sweep(ls, reference_case, out, only, jobs, progress, warn)
    if sc.output.plots and not summary.empty:
        soc_traj, eff = {}, {}
        for c in cases:
            p = out / "cases" / f"case={c.case_id}" / "part.parquet"
            if not p.exists():
                continue
            t = pd.read_parquet(p)
            label = c.label.replace("cycle.name=", "")
            soc_traj[label] = (t["time_s"].to_numpy(), t["soc"].to_numpy())
            # EGU powers below 1 kW are the residue of the current grid around P_EGU = 0
            # (0.5 A x 400 V = 200 W): counted as idling, like P_EGU = 0 itself (Fig. 6.4)
            eff[label] = np.where(t["egu_power_kW"].to_numpy() < 1.0, 0.0, t["egu_efficiency"].to_numpy())
            its = [t[col].to_numpy() for col in t.columns if col.startswith("soc_iteration_")]
            if len(its) > 1:
                slug = re.sub(r"[^A-Za-z0-9_.=-]+", "_", label)[:80]
                rplots.idp_iterations(t["time_s"].to_numpy(), its, label, out / "plots" / f"idp_iterations_{slug}.png")
        rplots.soc_over_time(soc_traj, out / "plots" / "soc.png")
        rplots.egu_efficiency_histogram(eff, out / "plots" / "egu_efficiency_histogram.png")
    if failures:
        raise failures_error(failures, len(cases))
    return summary


def run_periodic(ls: LoadedScenario, out: Path, only: list[str] | None, progress: Progress, warn=print) -> pd.DataFrame:
    """Each cycle repeated ``study.repetitions`` times from each SOC_0, final SOC free."""
    sc = ls.scenario
    yaml_text = ls.to_yaml()
    bus = build_bus(sc.vehicle, ls.base_dir)
    names = resolve_cycles(sc, only, warn)
    st = sc.study
    rows = []
    total = len(names) * len(st.soc0_values)
    done = 0
    for name in names:
        cc = case_cycle(bus, name, sc.cycle.dt_s, st.repetitions)
        name = cc.name
        per = (cc.cycle.n_samples - 1) // st.repetitions  # stages per repetition
        traj = {}
        for soc0 in st.soc0_values:
            try:
                res = solve_case(sc, bus, cc, soc0=soc0, soc_final=st.soc_final)
            except InfeasibleError as exc:  # e.g. a peak the battery cannot serve from a low SOC
                warn(f"{name}, SOC0 = {soc0:g}: {exc}")
                rows.append({"cycle": name, "soc0": soc0, "feasible": False, "reason": str(exc)})
                done += 1
                continue
            x = res.signals.soc
            ends = x[::per][: st.repetitions + 1]
            row = res.summary() | {"soc0": soc0, "feasible": True, "reason": "", "soc_end_last_repetition": float(ends[-1]),
                                   "soc_start_last_repetition": float(ends[-2])}
            row |= {f"soc_end_rep_{r}": float(v) for r, v in enumerate(ends[1:], start=1)}
            rows.append(row)
            traj[soc0] = (cc.cycle.time_s[: x.size], x)
            done += 1
            progress(f"{name}: SOC0 = {soc0:g} -> SOC after {st.repetitions} repetitions {ends[-1]:.4f}", done / total)
        if sc.output.plots:
            rplots.periodic(traj, name, out / "plots" / f"periodic_{name}.png")
        write_parquet(pd.DataFrame(rows), out / "summary.parquet", yaml_text)  # after each cycle
    return pd.DataFrame(rows)
