"""Causal operating strategies benchmarked against the DP optimum (thesis ch. 3, docs/causal.md).

Per case (a cycle, x the sweep block): the fuel-optimal DP with the scenario's solver settings,
then every configured strategy simulated forward on the same problem arrays (component
models, limits, current grid, SOC window): thermostat and power follower (3.1), ECMS with a
constant s and with s_dis / s_ch bisected so that SOC_N = SOC_0 (3.3.1, an a-causal tuning),
ECMS driven by the DP's own s(k) of eq. 3.42 (a consistency check, a-causal) and the
adaptive ECMS of eq. 3.43-3.44 with s_0 from each training cycle's constant-s optimum.

Fair comparison: a strategy that ends at SOC_N != SOC_0 is charged the fuel the optimum
needs to end at SOC_0 instead of SOC_N: fuel_corrected = fuel + F*(SOC_0) - F*(SOC_N), with
F*(x) the DP optimum to the final SOC x (one full-grid DP pass per SOC_N, both terms alike). Then
fuel_corrected >= F*(SOC_0) holds exactly when fuel >= F*(SOC_N): DP optimality on the same
model, no linearisation. The linear correction with the DP's price of SOC_0 (eq. 3.42 at
stage 0) is reported beside it (``fuel_corrected_linear_L``).
"""

from __future__ import annotations

from functools import partial
from pathlib import Path

import numpy as np
import pandas as pd

from ..causal import controller as ctl
from ..causal import strategies as cs
from ..causal.case import CausalCase, best_efficiency_power_W, case_of, check_strategy, source_power_signal_W
from ..causal.optimum import Optimum
from ..causal.simulator import simulate
from ..config.loader import LoadedScenario
from ..config.schema import Scenario
from ..cycles import resolve_cycles
from ..errors import ConfigError, InfeasibleError
from ..runner.cases import Case, NAN_MEANS_UNDEFINED
from ..runner.sweep import run_sweep
from ..vehicles import architecture_of, case_cycle, case_setup
from .tail import finish, finished_traces

SUMMARY_COLUMNS = ["architecture", "cycle", "strategy", "fuel_L", "fuel_corrected_L", "gap_to_optimum_pct",
                   "soc_final", "n_engine_starts", "runtime_s", "real_time_factor"]


def _row(opt: Optimum, sim: cs.Simulation, label: str, causal: bool, extra: dict) -> tuple[dict, object]:
    gap, sig = opt.row(sim)
    lead = {k: gap.pop(k) for k in ("cycle", "fuel_L", "fuel_corrected_L", "gap_to_optimum_pct", "soc_final",
                                    "n_engine_starts", "runtime_s", "real_time_factor")}
    row = {"architecture": opt.case.architecture.name, "cycle": lead.pop("cycle"), "strategy": label} | lead | {
           "feasible": True, "reason": "", "causal": causal} | gap | {
           "s_mean": float(np.nanmean(sim.s)) if np.isfinite(sim.s).any() else float("nan"),
           "tuning_runs": int(sim.info.get("iterations", 0)), "tuning_met": bool(sim.info.get("met", True)),
           "train_cycle": "", "s_tuned": float(sim.info.get("s", float("nan")))} | extra
    return row, sig


def _failed(case: CausalCase, label: str, exc: Exception, extra: dict) -> dict:
    nan = float("nan")
    return {"architecture": case.architecture.name, "cycle": case.name, "strategy": label, "fuel_L": nan,
            "fuel_corrected_L": nan, "gap_to_optimum_pct": nan, "soc_final": nan, "n_engine_starts": -1,
            "runtime_s": nan, "real_time_factor": nan, "feasible": False, "reason": str(exc).splitlines()[0],
            "train_cycle": ""} | extra


def _ecms_const(sc: Scenario, case: CausalCase, target: float) -> cs.Simulation:
    e = sc.study.causal.ecms
    return cs.ecms_const(None, None, target, e.s_min, e.s_max, e.soc_tolerance, e.max_iterations,
                         run=lambda c: simulate(c, case))


def causal_case(sc: Scenario, base_dir: Path, train_cycles: list[str], progress=lambda m: None):
    """One cycle: the DP optimum and every strategy. Returns (rows, trajectory frame, s traces)."""
    cfg = sc.study.causal
    bus, cc = case_setup(sc, base_dir)
    case = case_of(sc, architecture_of(sc.vehicle), bus, cc)
    for name in cfg.strategies:
        check_strategy(case.architecture.name, name)
    opt = Optimum(case)
    progress(f"{cc.name}: DP optimum {opt.fuel_L:.4f} l")
    target = opt.target
    s_initial = opt.s_initial
    duration = case.n_steps * cc.cycle.dt_s
    rows = [{"architecture": case.architecture.name, "cycle": cc.name, "strategy": "dp_optimum", "fuel_L": opt.fuel_L,
             "fuel_corrected_L": opt.fuel_L, "gap_to_optimum_pct": 0.0, "soc_final": float(opt.x[-1]),
             "n_engine_starts": opt.n_engine_starts, "runtime_s": opt.runtime_s,
             "real_time_factor": duration / opt.runtime_s, "feasible": True, "reason": "", "causal": False,
             "correction_method": "", "fuel_corrected_linear_L": opt.fuel_L, "gap_linear_pct": 0.0,
             "s_mean": float(np.nanmean(opt.s_dp)), "tuning_runs": 0, "tuning_met": True, "train_cycle": "",
             "s_tuned": float("nan")}]
    traj = case.trajectory(opt.signals)
    traj["s_dp"] = opt.s_dp
    own_const: cs.Simulation | None = None

    def add(label, causal, make, extra=None):
        extra = extra or {}
        try:
            sim = make()
        except InfeasibleError as exc:
            rows.append(_failed(case, label, exc, extra))
            return None
        row, sig = _row(opt, sim, label, causal, extra)
        rows.append(row)
        traj[f"soc_{label}"] = sim.x[:-1]
        traj[f"s_{label}"] = sim.s
        traj[f"{case.source_column}_{label}"] = source_power_signal_W(sig) / 1e3
        progress(f"{cc.name}: {label} {row['fuel_L']:.4f} l (corrected {row['fuel_corrected_L']:.4f} l)")
        return sim

    def run(controller, label):
        controller.name = label
        return simulate(controller, case)

    for name in cfg.strategies:
        if name == "thermostat":
            t = cfg.thermostat
            p_on = t.power_kW * 1e3 if t.power_kW else best_efficiency_power_W(bus)
            add(name, True, lambda: run(ctl.Thermostat(t.soc_on, t.soc_off, p_on), name))
        elif name == "power_follower":
            f = cfg.power_follower
            add(name, True, lambda: run(ctl.PowerFollower(f.soc_ref, f.gain_kW_per_percent * 1e3 * 100.0,
                                                          f.min_power_kW * 1e3), name))
        elif name == "ecms_const":
            own_const = add(name, False, lambda: _ecms_const(sc, case, target))
        elif name == "ecms_dis_ch":
            e = cfg.ecms
            add(name, False, lambda: cs.ecms_dis_ch(None, None, target, e.eta_el, e.s_min, e.s_max, e.soc_tolerance,
                                                    e.max_iterations, run=lambda c: simulate(c, case)))
        elif name == "ecms_dp":
            s = cs.hold_nan(opt.s_dp, s_initial)
            add(name, False, lambda: run(ctl.ECMS(s_per_step=s), name))
        elif name == "aecms":
            a = cfg.aecms
            for train in (train_cycles or [None]):   # None: the case's own cycle
                if a.s0 is not None:
                    s0, src = a.s0, "s0"
                else:
                    try:
                        src, s0 = _train_s0(sc, bus, train, case, target, own_const)
                    except InfeasibleError as exc:
                        src = cc.name if train is None else str(train)
                        rows.append(_failed(case, f"aecms:{src}", exc, {"train_cycle": src}))
                        continue
                add(f"aecms:{src}", src != cc.name,
                    lambda: run(ctl.AECMS(s0, a.soc_ref, a.soc_min, a.n_soc, a.soc_tol), "aecms"),
                    {"train_cycle": src, "s_tuned": s0})
                if a.s0 is not None:
                    break
    # the equivalence factor s is not defined where a strategy has none (thermostat) or the
    # DP's price of charge is undefined (an inactive stage)
    traj.attrs[NAN_MEANS_UNDEFINED] = [c for c in traj.columns if c == "s_dp" or c.startswith("s_")]
    return rows, traj


def _train_s0(sc: Scenario, bus, train: str | None, case: CausalCase, target: float,
              own: cs.Simulation | None) -> tuple[str, float]:
    """(training cycle's name, s_0 of the A-ECMS): the constant-s ECMS optimum (SOC_N = SOC_0)
    of the training cycle."""
    cc = case.cc
    tc = cc if train is None else case_cycle(bus, train, sc.cycle.dt_s, sc.cycle.repetitions)
    if tc.name == cc.name:
        sim = own if own is not None else _ecms_const(sc, case, target)
    else:
        sim = _ecms_const(sc, case_of(sc, case.architecture, bus, tc), target)
    return tc.name, float(sim.info["s"])


def _sweep_label(r) -> str:
    """The case's sweep assignments other than the cycle ('' without a sweep)."""
    parts = [f"{k[6:]}={r[k]}" for k in r.index if k.startswith("param.") and k != "param.cycle.name"]
    return f" ({', '.join(parts)})" if parts else ""


def below_optimum_note(ok: pd.DataFrame) -> list[str]:
    """The footnote of the gaps below 0: a strategy "better" than the DP optimum meets the DP's
    grid error, not a better strategy."""
    neg = ok[ok["gap_to_optimum_pct"] < 0]
    if neg.empty:
        return []
    worst = float(neg["gap_to_optimum_pct"].min())
    return ["", f"\\* below the DP optimum (down to {worst:.2f} %): the DP is optimal on its grids only "
                "(SOC nodes solver.soc_step, battery currents solver.current_step_A, the cost-to-go interpolated "
                "between nodes), while a causal strategy is simulated with a continuous SOC. A negative gap is that "
                "grid error of the DP, not a strategy better than the optimum; a finer grid lowers the optimum "
                "and the gap with it."]


def causal_tables(summary: pd.DataFrame) -> str:
    summary = summary.copy()
    summary["label"] = [r["strategy"] + _sweep_label(r) for _, r in summary.iterrows()]
    ok = summary[summary["feasible"]]
    lines = ["# Causal strategies against the DP optimum (thesis ch. 3)", "",
             "fuel_corrected = fuel + F*(SOC_0) - F*(SOC_N) (DP solves to each strategy's SOC_N); "
             "a-causal: tuned on the cycle itself or using the DP's s(k) (docs/causal.md).", "",
             "| architecture | cycle | strategy | causal | fuel (l) | SOC_N | corrected (l) | gap (%) | "
             "linear corr. gap (%) | engine starts | s | real-time factor |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for _, r in ok.iterrows():
        s = r.get("s_tuned", float("nan"))
        below = "*" if r["gap_to_optimum_pct"] < 0 else ""   # beats the grid's DP: its grid error (footnote)
        lines.append(f"| {r['architecture']} | {r['cycle']} | {r['label']} | {'yes' if r['causal'] else 'no'} | "
                     f"{r['fuel_L']:.4f} | "
                     f"{r['soc_final']:.4f} | {r['fuel_corrected_L']:.4f} | {r['gap_to_optimum_pct']:.2f}{below} | "
                     f"{r['gap_linear_pct']:.2f} | {r['n_engine_starts']} | "
                     f"{'' if not np.isfinite(s) else f'{s:.4f}'} | {r['real_time_factor']:.3g} |")
    bad = summary[~summary["feasible"]]
    for _, r in bad.iterrows():
        lines.append(f"| {r['architecture']} | {r['cycle']} | {r['label']} | | infeasible: {r['reason']} | | | | | | | |")
    lines += below_optimum_note(ok)
    ae = ok[ok["strategy"].str.startswith("aecms:") & (ok["train_cycle"] != "s0")]
    ae = ae.assign(sweep=[_sweep_label(r) for _, r in ae.iterrows()])
    for sweep, g in ae.groupby("sweep", sort=False):
        piv = g.pivot_table(index="train_cycle", columns="cycle", values="gap_to_optimum_pct", aggfunc="first")
        lines += ["", f"## A-ECMS{sweep}: s_0 from the training cycle's constant-s optimum, gap to the optimum (%)",
                  "", "| s_0 trained on \\ tested on | " + " | ".join(piv.columns) + " |",
                  "|---|" + "---|" * len(piv.columns)]
        for tr, r in piv.iterrows():
            lines.append(f"| {tr} | " + " | ".join("" if not np.isfinite(v) else f"{v:.2f}" for v in r) + " |")
    return "\n".join(lines) + "\n"


def causal_case_rows(case: Case, base_dir: Path, train: tuple[str, ...] = ()) -> tuple[list[dict], pd.DataFrame]:
    """The sweep's case function: one row per strategy of the case, and its trajectory."""
    return causal_case(case.scenario, Path(base_dir), list(train))


def run_causal(ls: LoadedScenario, out: Path, only, progress, warn=print, jobs: int | None = None) -> pd.DataFrame:
    """Every case through ``run_sweep``: the cases run in parallel workers, a finished case is
    written at once and an interrupted run resumes where it stopped (docs/reliability.md)."""
    sc = ls.scenario
    if sc.study.soc_final is None:
        raise ConfigError(f"{ls.path}: study.soc_final: the causal study needs a final SOC (the optimum's target)")
    arch = architecture_of(sc.vehicle).name
    for name in sc.study.causal.strategies:     # before any solving
        check_strategy(arch, name, f"{ls.path}: ")
    out = Path(out)
    train = sc.study.causal.aecms.train_cycles
    if train is not None and sc.study.causal.aecms.s0 is None:
        train = resolve_cycles(sc.model_copy(update={"cycle": sc.cycle.model_copy(update={"name": list(train)}),
                                                       "sweep": {}}), None, warn)
    fn = partial(causal_case_rows, train=tuple(train or ()))
    cases, summary, failures = run_sweep(ls, fn, out, only, jobs, progress, warn)
    summary = _frame(summary)

    def files() -> dict[str, str]:
        text = causal_tables(summary)
        return {"tables/causal.md": text, "answer.md": text}

    def plots() -> None:
        from ..plots import causal as cplots   # matplotlib: only where figures are drawn
        labels = [r["strategy"] + _sweep_label(r) for _, r in summary.iterrows()]
        cplots.causal_figures(summary.assign(label=labels), finished_traces(cases, summary, out), out / "plots")

    progress("done", 1.0)
    arch = sc.vehicle.architecture   # in output.tables_dir beside the other buses' tables
    return finish(ls, out, cases, summary, failures, files=files, plots=plots,
                  shared_tables={"causal.md": "causal.md" if arch == "series" else f"causal_{arch}.md"})


def _frame(df: pd.DataFrame) -> pd.DataFrame:
    """The summary with its leading columns first."""
    if df.empty:
        return df
    rest = [c for c in df.columns if c not in SUMMARY_COLUMNS]
    return df[SUMMARY_COLUMNS + rest]
