"""Reference study (thesis 6.1): fuel-optimal strategy per cycle, IDP iterations, EGU
efficiency histogram; and the periodic continuation of Fig. 6.2."""

from __future__ import annotations

from pathlib import Path
from typing import Callable

import numpy as np
import pandas as pd

from ..config.loader import LoadedScenario
from ..cycles import resolve_cycles
from ..errors import InfeasibleError
from ..io.parquet import write_parquet
from ..runner.cases import Case
from ..runner.sweep import run_sweep
from ..vehicles import build_bus, case_cycle, case_setup, solve_case, solve_family_cases
from ..vehicles.series.powertrain import evaluate
from .tail import finish

Progress = Callable[[str, float], None]  # (message, fraction of the study done)


def reference_case(case: Case, base_dir: Path):
    """One cycle of the reference study (runs in a worker process)."""
    sc = case.scenario
    bus, cc = case_setup(sc, base_dir)
    res = solve_case(sc, bus, cc)
    return res.summary() | pass_summary(res) | {"feasible": True}, trajectory_with_passes(res)


def trajectory_with_passes(res) -> pd.DataFrame:
    """A case's trajectory with the SOC of every IDP pass (``soc_iteration_<k>``, Fig. 6.3) and
    the pass's state window, the IDP tube (``soc_tube_lo/hi_iteration_<k>``)."""
    traj = res.trajectory()
    for k, s in enumerate(res.result.iterations):
        traj[f"soc_iteration_{k + 1}"] = s.x[:-1]
        g = s.grids
        traj[f"soc_tube_lo_iteration_{k + 1}"] = g.g0[:-1]
        traj[f"soc_tube_hi_iteration_{k + 1}"] = g.g0[:-1] + g.d * (g.n - 1)
    return traj


def pass_summary(res) -> dict:
    """Fuel and time of every IDP pass (Fig. 6.3; Table 6.2 reports pass 1 of 5)."""
    if hasattr(res, "pass_summary"):     # another architecture's result evaluates its own passes
        return res.pass_summary()
    out = {}
    for k, s in enumerate(res.result.iterations):
        sig = evaluate(res.bus, res.cycle.demand, s.x, s.control)
        out[f"fuel_L_iteration_{k + 1}"] = float(np.sum(sig.fuel_rate_L_per_s) * res.cycle.cycle.dt_s)
        out[f"runtime_s_iteration_{k + 1}"] = s.runtime_s
    return out


def run_reference(ls: LoadedScenario, out: Path, only: list[str] | None, progress: Progress, warn=print,
                  jobs: int | None = None) -> pd.DataFrame:
    cases, summary, failures = run_sweep(ls, reference_case, out, only, jobs, progress, warn)
    return finish(ls, out, cases, summary, failures, plots=lambda: reference_figures(cases, summary, out))


def reference_figures(cases: list[Case], summary: pd.DataFrame, out: Path) -> None:
    """soc.png (speed beneath), idp_iterations_<cycle>.png (Fig. 6.3), egu_efficiency_histogram.png (Fig. 6.4);
    for the parallel and the fuel-cell bus powertrain_<cycle>.png (gear, engine state and power; the
    fuel cell's system power)."""
    import matplotlib as mpl   # the figures' modules on use: a run without figures does not load them

    from ..plots import powertrain, style
    from ..plots import reference as rplots

    rows = summary.set_index("case_id")
    traces, eff, colors = [], {}, {}
    per_cycle = summary["cycle"].value_counts()
    for q, c in enumerate(cases):
        p = out / "cases" / f"case={c.case_id}" / "part.parquet"
        if not p.exists() or c.case_id not in rows.index:
            continue
        t = pd.read_parquet(p)
        r = rows.loc[c.case_id]
        label = style.case_label(c.assignments)
        color = style.cycle_color(r["cycle"], q) if per_cycle[r["cycle"]] == 1 else mpl.colormaps["tab10"](q % 10)
        traces.append(rplots.Trace(label, color, t["time_s"].to_numpy(), t["soc"].to_numpy(), t["speed_kmh"].to_numpy()))
        if "egu_efficiency" in t.columns:   # series vehicles (the parallel bus has no EGU)
            eff[label], colors[label] = (t["egu_efficiency"].to_numpy(), t["egu_power_kW"].to_numpy()), color
        arch = r["architecture"] if isinstance(r.get("architecture"), str) else "series"
        name = style.slug(r["cycle"]) + ("" if per_cycle[r["cycle"]] == 1 else f"_{c.case_id}")
        if arch in powertrain.PANELS:   # gear and engine state, the fuel cell's power
            powertrain.powertrain_over_time(t, arch, r["cycle"], out / "plots" / f"powertrain_{name}.png")
        its = sorted((int(col.rsplit("_", 1)[1]), col) for col in t.columns if col.startswith("soc_iteration_"))
        if len(its) > 1:
            k = [i for i, _ in its]
            tubes = [(t[f"soc_tube_lo_iteration_{i}"].to_numpy(), t[f"soc_tube_hi_iteration_{i}"].to_numpy()) for i in k] \
                if f"soc_tube_lo_iteration_{k[0]}" in t.columns else None
            fuels = [float(r[f"fuel_L_iteration_{i}"]) for i in k] if f"fuel_L_iteration_{k[0]}" in r.index else None
            rplots.idp_iterations(t["time_s"].to_numpy(), [t[col].to_numpy() for _, col in its], r["cycle"],
                                  out / "plots" / f"idp_iterations_{name}.png", tubes, fuels)
    archs = sorted({a if isinstance(a, str) else "series" for a in summary.get("architecture", ["series"])})
    bus = ", ".join(powertrain.architecture_name(a) for a in archs)
    rplots.soc_over_time(traces, out / "plots" / "soc.png",
                         title=f"Fuel-optimal SOC trajectories of the {bus} bus (SOC_0 = SOC_f), speed traces beneath")
    if eff:
        rplots.egu_efficiency_histogram(eff, colors, out / "plots" / "egu_efficiency_histogram.png")


def solve_from_each_start(sc, bus, cc, soc0_values: list[float]) -> list:
    """``solve_case`` of the cycle ``cc`` from each SOC_0 of ``soc0_values`` (the scenario's
    final SOC; the periodic study's is free): per SOC_0 its result or the ``InfeasibleError`` it
    raised. With a free end the problems differ only in their initial state, so their IDPs'
    full-grid passes share one backward recursion (``hevdp.dp.first_pass_family``); the
    results are bit for bit those of ``solve_case`` one by one."""
    cases = [(sc.model_copy(update={"study": sc.study.model_copy(update={"soc0": s})}), bus, cc) for s in soc0_values]
    return solve_family_cases(cases)


def run_periodic(ls: LoadedScenario, out: Path, only: list[str] | None, progress: Progress, warn=print,
                 jobs: int | None = None) -> pd.DataFrame:
    """Each cycle repeated ``study.repetitions`` times from each SOC_0, final SOC free (one
    process, not through the runner: ``jobs`` is not used)."""
    sc = ls.scenario
    yaml_text = ls.to_yaml()
    bus = build_bus(sc.vehicle, ls.base_dir)
    names = resolve_cycles(sc, only, warn)
    st = sc.study
    rows = []
    total = len(names) * len(st.soc0_values)
    done = 0
    figures = []   # per cycle: its SOC trajectories, the cycle's name and its time and speed
    for name in names:
        cc = case_cycle(bus, name, sc.cycle.dt_s, st.repetitions)
        name = cc.name
        per = (cc.cycle.n_samples - 1) // st.repetitions  # stages per repetition
        traj = {}
        starts = iter(solve_from_each_start(sc, bus, cc, st.soc0_values))
        for soc0 in st.soc0_values:
            try:
                res = next(starts)
                if isinstance(res, InfeasibleError):
                    raise res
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
        t = cc.cycle.time_s
        figures.append((traj, name, (t, cc.cycle.speed_mps[: t.size] * 3.6)))
        write_parquet(pd.DataFrame(rows), out / "summary.parquet", yaml_text)  # after each cycle

    def plots() -> None:
        from ..plots import reference as rplots
        from ..plots import style
        for traj, name, speed in figures:
            rplots.periodic(traj, name, out / "plots" / f"periodic_{style.slug(name)}.png", speed)

    # a start the battery cannot serve is a row (feasible false), not a failure of the study
    return finish(ls, out, [], pd.DataFrame(rows), [], plots=plots)
