"""The study across the cycle library: joins the ``architectures`` study (series, parallel and
fuel-cell bus on every bus cycle; configs/cycle_library.yaml) and the ``causal`` study (the
series bus's causal strategies on the same cycles; configs/cycle_library_causal.yaml) into one
table per cycle and one figure that compares the cycles at a glance. No DP runs here: it reads
the two studies' ``summary.parquet`` (``make cycle-library`` runs them first)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from ..cycles import kinematics, load_cycle
from ..errors import InputError
from ..io.text import write_text_atomic
from .tail import cell

ARCH_DIR, CAUSAL_DIR = "architectures", "causal"


def _read(path: Path) -> pd.DataFrame:
    if not path.is_file():
        raise InputError(f"{path}: no such study result; run `make cycle-library` (or the study's "
                         f"scenario with --out {path.parent}) first")
    return pd.read_parquet(path)


def best_causal(causal: pd.DataFrame) -> pd.DataFrame:
    """Per cycle the causal strategy with the smallest gap to the DP optimum (%)."""
    ok = causal[causal["causal"].astype(bool) & np.isfinite(causal["gap_to_optimum_pct"])]
    idx = ok.groupby("cycle")["gap_to_optimum_pct"].idxmin()
    return ok.loc[idx, ["cycle", "strategy", "gap_to_optimum_pct"]].rename(
        columns={"strategy": "best_causal", "gap_to_optimum_pct": "best_causal_gap_pct"})


def library_table(arch: pd.DataFrame, causal: pd.DataFrame | None) -> pd.DataFrame:
    """One row per cycle and architecture, cycles ordered by mean speed, with the cycle's
    kinematics and (series rows) the best causal strategy's gap."""
    cycles = list(dict.fromkeys(arch["cycle"]))
    kin = pd.DataFrame([{"cycle": c} | kinematics(load_cycle(c)) for c in cycles])
    df = arch.merge(kin[["cycle", "mean_speed_kmh", "idle_time_s", "duration_s"]], on="cycle", how="left")
    if causal is not None and len(causal):
        best = best_causal(causal)
        none = sorted(set(causal["cycle"]) - set(best["cycle"]))   # every causal strategy failed
        best = pd.concat([best, pd.DataFrame({"cycle": none, "best_causal": "none feasible"})],
                         ignore_index=True).assign(architecture="series")
        df = df.merge(best, on=["cycle", "architecture"], how="left")
    order = kin.sort_values("mean_speed_kmh")["cycle"].tolist()
    archs = list(dict.fromkeys(arch["architecture"]))
    df["_c"] = df["cycle"].map({c: i for i, c in enumerate(order)})
    df["_a"] = df["architecture"].map({a: i for i, a in enumerate(archs)})
    return df.sort_values(["_c", "_a"], kind="stable").drop(columns=["_c", "_a"]).reset_index(drop=True)


def markdown(df: pd.DataFrame) -> str:
    lines = ["# The bus cycles of the library: fuel-optimal DP of three architectures at equal battery", "",
             "Fuel: diesel litres per 100 km (fuel cell: diesel equivalent of its hydrogen, equal LHV energy). "
             "Source: the EGU (series), engine (parallel) or fuel cell: share of the time it delivers power, "
             "its mean power then, delivered energy / LHV energy of its fuel. Best causal: the series bus's "
             "causal strategy closest to its DP optimum (configs/cycle_library_causal.yaml).", "",
             "| cycle | mean speed (km/h) | architecture | fuel (l/100 km) | energy (kWh/100 km) | "
             "battery throughput (Ah/km) | source on (%) | source power on (kW) | source efficiency (%) | "
             "best causal | gap (%) |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]
    for _, r in df.iterrows():
        head = f"| {r['cycle']} | {r['mean_speed_kmh']:.1f} | {r['architecture']} |"
        if not r["feasible"]:
            reason = str(r.get("reason", "")).split(":")[0]
            lines.append(f"{head} infeasible ({reason}) | | | | | | | |")
            continue
        lines.append(f"{head} {r['fuel_L_per_100km']:.2f} | {r['energy_kWh_per_100km']:.1f} | "
                     f"{r['battery_throughput_Ah'] / r['length_km']:.2f} | {100 * r['source_on_share']:.0f} | "
                     f"{r['source_mean_power_on_kW']:.1f} | {100 * r['source_efficiency']:.1f} | "
                     f"{r.get('best_causal', '') if isinstance(r.get('best_causal'), str) else ''} | "
                     f"{cell(r.get('best_causal_gap_pct', np.nan), '.2f')} |")
    return "\n".join(lines) + "\n"


def figure(df: pd.DataFrame, path: Path) -> Path:
    """Four panels over the cycles ordered by mean speed: fuel energy per 100 km and battery
    throughput per km per architecture, source efficiency, best causal gap."""
    import matplotlib.pyplot as plt

    from ..plots import style
    from ..plots.common import save

    cycles = list(dict.fromkeys(df["cycle"]))
    archs = list(dict.fromkeys(df["architecture"]))
    ok = df[df["feasible"].astype(bool)]
    fig, axes = plt.subplots(2, 2, figsize=style.size("page", 0.7), layout="constrained", sharex=True)
    x = np.arange(len(cycles))
    w = 0.8 / max(len(archs), 1)
    panels = [("energy_kWh_per_100km", 1.0, "fuel energy, LHV (kWh/100 km)"),
              ("throughput_Ah_per_km", 1.0, "battery throughput (Ah/km)"),
              ("source_efficiency", 100.0, "EGU / engine / fuel-cell efficiency (%)")]
    ok = ok.assign(throughput_Ah_per_km=ok["battery_throughput_Ah"] / ok["length_km"])
    for ax, (col, scale, label) in zip(axes.flat, panels):
        for a, arch in enumerate(archs):
            sub = ok[ok["architecture"] == arch].set_index("cycle")[col] * scale
            ax.bar(x + (a - (len(archs) - 1) / 2) * w, [sub.get(c, np.nan) for c in cycles], w, label=arch)
        ax.set_ylabel(label)
    ax = axes.flat[3]
    gaps = (df[df["architecture"] == "series"].set_index("cycle")["best_causal_gap_pct"]
            if "best_causal_gap_pct" in df else pd.Series(dtype=float))
    ax.bar(x, [gaps.get(c, np.nan) for c in cycles], 0.6, color="0.4")
    ax.set_ylabel("best causal strategy: gap to DP (%)")
    for i, c in enumerate(cycles):   # say why a cycle has no bar
        if c not in set(ok["cycle"]):
            for a in axes.flat:
                a.text(i, 0, " infeasible", rotation=90, ha="center", va="bottom", fontsize="small", color="0.4")
        elif not np.isfinite(gaps.get(c, np.nan)):
            ax.text(i, 0, " no causal strategy feasible", rotation=90, ha="center", va="bottom",
                    fontsize="small", color="0.4")
    for a in axes.flat:
        a.set_xlim(-0.6, len(cycles) - 0.4)
    for ax in axes[1]:
        ax.set_xticks(x, [style.cycle_name(c) for c in cycles], rotation=45, ha="right")
    axes.flat[0].legend()
    fig.suptitle("Bus cycles of the library, ordered by mean speed (fuel-optimal DP, equal battery)")
    return save(fig, path)


def summarise(out: Path, plots: bool = True) -> tuple[pd.DataFrame, Path]:
    """Read ``out/architectures`` and ``out/causal`` (if present), write
    ``out/tables/cycle_library.md`` and ``out/plots/cycle_library.png``; return the table."""
    out = Path(out)
    arch = _read(out / ARCH_DIR / "summary.parquet")
    causal_path = out / CAUSAL_DIR / "summary.parquet"
    causal = _read(causal_path) if causal_path.is_file() else None
    df = library_table(arch, causal)
    table = out / "tables" / "cycle_library.md"
    write_text_atomic(table, markdown(df))
    if plots and df["feasible"].any():
        figure(df, out / "plots" / "cycle_library.png")
    return df, table
