"""Table 6.2: four DP configurations per cycle, fuel and calculation time beside the thesis's."""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from ..config.loader import LoadedScenario, apply_overrides
from ..cycles import resolve_cycles
from ..io.parquet import write_parquet
from ..io.text import write_text_atomic
from ..vehicles import build_bus, case_cycle, solve_case
from ..vehicles.series.powertrain import evaluate
from . import thesis_values as thesis

# (label, dSOC, passes, dI, method) as in the thesis; the IDP row is reported after pass 1 and 5
CONFIGS = [
    ("IDP 1 (5)", 1e-3, 5, 0.5, "idp"),
    ("DP", 6.25e-5, 1, 0.5, "dp"),
    ("DP fine", 3.125e-5, 1, 0.125, "dp"),
]
THESIS: dict[str, dict[str, tuple]] = {}  # Table 6.2 (the other cycles are withheld in the thesis)
for _r in thesis.rows("6.2"):
    THESIS.setdefault(_r["cycle"], {})[_r["config"]] = (_r["fuel_L"], _r["time_s"])


def run(ls: LoadedScenario, out_dir: Path, only, progress) -> Path:
    sc = ls.scenario
    bus = build_bus(sc.vehicle, ls.base_dir)
    names = resolve_cycles(sc, only)
    lines = ["# Table 6.2: DP configurations (fuel in litres, time in seconds)", "",
             "Relative deviation to the finest grid (dSOC 3.125e-5, dI 0.125 A) in parentheses, as in the thesis.",
             "Thesis times: MATLAB + C core, Intel i5-3470; ours: numba on this machine (2 cores).", "",
             "| cycle | dSOC | iteration (total) | dI (A) | fuel ours (l) | fuel thesis (l) | time ours (s) | time thesis (s) |",
             "|---|---|---|---|---|---|---|---|"]
    done, total = 0, len(names) * len(CONFIGS)
    records = []   # the rows as data too (the reproduction report reads them)
    for name in names:
        rows = []
        for label, dsoc, passes, di, method in CONFIGS:
            s2 = apply_overrides(sc, {"solver.soc_step": dsoc, "solver.iterations": passes,
                                      "solver.current_step_A": di, "solver.current_step_C": None,
                                      "solver.method": method})
            cc = case_cycle(bus, name, s2.cycle.dt_s)
            res = solve_case(s2, bus, cc)
            if method == "idp":
                first = res.result.iterations[0]
                fuel1 = float(evaluate(bus, cc.demand, first.x, first.control).fuel_rate_L_per_s.sum() * cc.cycle.dt_s)
                rows.append((f"{dsoc:.3e}", f"1 ({passes})", di, fuel1, first.runtime_s, "1 (5)"))
                rows.append((f"{res.result.final.grids.d:.3e}", f"{passes} ({passes})", di, res.fuel_L, res.result.runtime_s, "5 (5)"))
            else:
                rows.append((f"{dsoc:.3e}", "1 (1)", di, res.fuel_L, res.result.runtime_s, label))
            done += 1
            progress(f"table 6.2: {name} {label}", done / total)
        ref = rows[-1][3]
        th = THESIS.get(name, {})
        for dsoc, it, di, fuel, t, key in rows:
            records.append({"cycle": name, "config": key, "dsoc": float(dsoc), "iteration": it, "di_A": di,
                            "fuel_L": fuel, "time_s": t})
            tf, tt = th.get(key, (None, None))
            rel = "100.00 %" if fuel == ref else f"{100 * (fuel / ref - 1):+.2f} %"
            lines.append(f"| {name} | {dsoc} | {it} | {di:.3f} | {fuel:.3f} ({rel}) | "
                         f"{tf if tf is not None else '[withheld]'} | {t:.1f} | {tt if tt is not None else '[withheld]'} |")
    write_parquet(pd.DataFrame(records), out_dir / "table_6_2.parquet", ls.to_yaml())
    return write_text_atomic(out_dir / "table_6_2.md", "\n".join(lines) + "\n")


CONVERGENCE_STEPS = [1e-2, 3e-3, 1e-3, 3e-4, 1e-4, 3e-5]


def convergence(ls: LoadedScenario, out_dir: Path, only, progress) -> Path:
    """Fuel over the SOC grid spacing (single DP pass, the scenario's dI): the boundary-line
    treatment makes the fuel converge from coarse grids on (docs/engine.md)."""
    sc = ls.scenario
    bus = build_bus(sc.vehicle, ls.base_dir)
    names = resolve_cycles(sc, only or ["braunschweig"])
    lines = ["# Fuel over the SOC grid spacing (single DP pass)", "",
             f"dI = {sc.solver.current_step_A:g} A, final band SOC_f ± {sc.solver.soc_final_tolerance:g}.", "",
             "| cycle | dSOC | states | fuel (l) | change to previous | time (s) | transitions/s |", "|---|---|---|---|---|---|---|"]
    total = len(names) * len(CONVERGENCE_STEPS)
    done = 0
    for name in names:
        cc = case_cycle(bus, name, sc.cycle.dt_s)
        prev = None
        for dsoc in CONVERGENCE_STEPS:
            s2 = apply_overrides(sc, {"solver.soc_step": dsoc, "solver.method": "dp", "solver.current_step_C": None})
            res = solve_case(s2, bus, cc)
            f = res.fuel_L
            ch = "–" if prev is None else f"{100 * (f / prev - 1):+.3f} %"
            lines.append(f"| {name} | {dsoc:g} | {res.n_states} | {f:.4f} | {ch} | {res.result.runtime_s:.1f} | "
                         f"{res.result.transitions / res.result.runtime_s:.3g} |")
            prev = f
            done += 1
            progress(f"convergence: {name} dSOC {dsoc:g} fuel {f:.4f}", done / total)
    return write_text_atomic(out_dir / "convergence_dsoc.md", "\n".join(lines) + "\n")
