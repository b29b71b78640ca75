"""``hevdp.benchmark``: any controller against the DP optimum on any cycles, in one call
(docs/causal.md, docs/api.md).

    import hevdp
    table = hevdp.benchmark(MyController(), "causal", cycles=["braunschweig", "manhattan"], out="results/bench")

Per cycle: the controller's run on the scenario's DP problem (``simulator.simulate``), the DP
optimum (``optimum.Optimum``, cached in ``out/optimum/`` keyed by the resolved problem) and the
gap-to-optimum row: fuel, fuel corrected to the optimum's final SOC with the causal study's
method (fuel + F*(SOC_0) - F*(SOC_N)), gap in %, final SOC, engine starts, real-time factor.
With ``out``, the table is written there at the end (``benchmark/<controller>.parquet`` and
``.md``, atomically): a controller that fails leaves no table behind.
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from pathlib import Path

from ..errors import ConfigError
from ..errors import warn_user as _warn
from .case import make_case
from .controller import controller_name
from .optimum import Optimum
from .simulator import simulate

COLUMNS = ["architecture", "cycle", "controller", "fuel_L", "fuel_corrected_L", "gap_to_optimum_pct", "soc_final",
           "n_engine_starts", "real_time_factor", "runtime_s", "optimum_fuel_L", "optimum_soc_final",
           "optimum_from_cache", "correction_method", "fuel_corrected_linear_L", "gap_linear_pct"]


def benchmark(controller, scenario="causal", cycles: Sequence[str] | None = None, *, out: str | Path | None = None,
              overrides=None, progress=None, warn=None):
    """The gap-to-optimum table (a ``pandas.DataFrame``, one row per cycle) of ``controller``
    (``hevdp.causal.Controller``) on ``cycles`` (default: the scenario's) with the scenario's
    vehicle (any architecture), SOC window and target, current grid and DP settings.
    ``scenario``: as ``hevdp.load_scenario`` takes it (default the bundled ``causal``);
    ``overrides`` likewise. ``out``: a folder for the DP optima (computed once per vehicle,
    cycle and grid, reused by every later benchmark there) and the table. Raises
    ``ControllerError`` (exit 2) naming the time step where the controller fails,
    ``InfeasibleError`` (exit 3) where no current is admissible."""
    import pandas as pd

    from ..config.loader import load_any as load_scenario
    from ..cycles import resolve_cycles

    ls = load_scenario(scenario, overrides)
    sc = ls.scenario
    if sc.study.soc_final is None:
        raise ConfigError(f"{ls.path}: study.soc_final: a benchmark needs the optimum's final SOC (charge sustaining: "
                          f"the initial SOC)")
    if sc.sweep:
        raise ConfigError(f"{ls.path}: sweep: a benchmark takes one case per cycle; remove the sweep block "
                          f"(overrides={{'sweep': {{}}}})")
    names = list(cycles) if cycles else resolve_cycles(sc, None, warn or _warn)
    if not names:
        raise ConfigError(f"{ls.path}: cycle.name: no cycle to benchmark on")
    cache = None if out is None else Path(out) / "optimum"
    name = controller_name(controller)
    say = progress or (lambda msg: None)
    rows, vehicle = [], None
    for cycle in names:
        case = make_case(sc, ls.base_dir, cycle, vehicle)
        vehicle = case.vehicle   # built once
        opt = Optimum(case, cache=cache)
        say(f"{case.name}: DP optimum {opt.fuel_L:.4f} l{' (cached)' if opt.cached else ''}")
        sim = simulate(controller, case)
        gap, _ = opt.row(sim)
        rows.append({"architecture": case.architecture.name, "controller": name, **gap,
                     "optimum_fuel_L": opt.fuel_L, "optimum_soc_final": float(opt.x[-1]),
                     "optimum_from_cache": opt.cached})
        say(f"{case.name}: {name} {gap['fuel_L']:.4f} l, gap {gap['gap_to_optimum_pct']:.2f} %")
    table = pd.DataFrame(rows)[COLUMNS]
    if out is not None:
        _write(table, Path(out), name, ls.to_yaml())
    return table


def gap_table(table) -> str:
    """A benchmark table as Markdown."""
    lines = ["| architecture | cycle | controller | fuel (l) | corrected (l) | gap (%) | SOC_N | engine starts | "
             "real-time factor |", "|---|---|---|---|---|---|---|---|---|"]
    for _, r in table.iterrows():
        lines.append(f"| {r['architecture']} | {r['cycle']} | {r['controller']} | {r['fuel_L']:.4f} | "
                     f"{r['fuel_corrected_L']:.4f} | {r['gap_to_optimum_pct']:.2f} | {r['soc_final']:.4f} | "
                     f"{int(r['n_engine_starts'])} | {r['real_time_factor']:.3g} |")
    return "\n".join(lines) + "\n"


def _write(table, out: Path, name: str, scenario_yaml: str) -> None:
    from ..io.parquet import write_parquet
    from ..io.text import write_text_atomic

    stem = re.sub(r"[^A-Za-z0-9_.-]+", "_", name).strip("._") or "controller"
    write_parquet(table, out / "benchmark" / f"{stem}.parquet", scenario_yaml)
    write_text_atomic(out / "benchmark" / f"{stem}.md", f"# {name} against the DP optimum\n\n" + gap_table(table))

