"""Figures of the real-time study (docs/realtime.md): the stochastic DP's policy as heat maps
(battery current over SOC x demand power at a few speeds), the SOC of every strategy over the
DP optimum per held-out cycle, and the gap to the optimum against the MPC horizon."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from . import style
from .causal import soc_over_optimum
from .common import save


@style.styled
def policy_heatmaps(soc: np.ndarray, demand_kW: np.ndarray, current_A: np.ndarray, speed_labels: list[str],
                    title: str, path: Path) -> Path:
    """One panel per speed: the policy's battery current (A; positive discharges) over SOC
    (y, ``soc``: n_soc nodes) and demand power (x, ``demand_kW``: the n_demand bins' centres);
    ``current_A`` is (n_speed, n_soc, n_demand), NaN where the Markov state was never visited."""
    n = current_A.shape[0]
    fig, axes = style.subplots(1, n, figsize=style.size("page", height=2.4), sharey=True, squeeze=False)
    finite = current_A[np.isfinite(current_A)]
    lim = float(np.max(np.abs(finite))) if finite.size else 1.0
    mesh = None
    for q, ax in enumerate(axes.flat):
        mesh = ax.pcolormesh(demand_kW, soc, np.ma.masked_invalid(current_A[q]), cmap="RdBu_r", vmin=-lim, vmax=lim,
                             shading="nearest")
        ax.set_title(speed_labels[q], loc="left", fontsize=7)
        ax.set_xlabel("demand power (kW, bin centre)")
        ax.grid(False)
    axes[0, 0].set_ylabel("SOC (-)")
    if mesh is not None:
        fig.colorbar(mesh, ax=axes[0, -1], label="battery current (A)")
    fig.suptitle(f"SDP policy, {title} (white: Markov state not seen in training)", x=0.01, ha="left")
    return save(fig, path)


@style.styled
def gap_over_horizon(summary: pd.DataFrame, path: Path) -> Path:
    """The MPC's gap to the optimum (%) over its horizon H (s), one line per held-out cycle
    (colour) and forecast (line style: perfect preview solid, the causal forecasts dashed and
    dotted)."""
    ok = summary[summary["feasible"] & (summary["forecast"] != "")]
    fig, ax = style.subplots(figsize=style.size("column", aspect=0.75))
    styles = {"preview": "-", "constant_speed": "--", "markov": ":"}
    for q, (cycle, g) in enumerate(ok.groupby("cycle", sort=False)):
        for kind, h in g.groupby("forecast", sort=False):
            h = h.sort_values("horizon_s")
            ax.plot(h["horizon_s"], h["gap_to_optimum_pct"], styles.get(kind, "-."), marker="o",
                    color=style.cycle_color(cycle, q), label=f"{style.cycle_name(cycle)}, {kind.replace('_', ' ')}")
    ax.axhline(0.0, color="black", lw=0.8)
    ax.set_xlabel("MPC horizon H (s)")
    ax.set_ylabel("gap to the DP optimum (%)")
    ax.set_title("DP-horizon MPC against the optimum")
    if ax.get_legend_handles_labels()[0]:
        style.legend_right(ax)
    return save(fig, path)


def realtime_figures(summary: pd.DataFrame, traces: dict[str, pd.DataFrame],
                     policies: dict[tuple[str, str], dict], pdir: Path) -> list[Path]:
    """``traces``: per held-out cycle its trajectory (``soc`` of the optimum, ``soc_<strategy>``);
    ``policies``: per (held-out cycle, SDP strategy) the arguments of ``policy_heatmaps`` but
    ``title`` and ``path``."""
    paths = []
    for name, traj in traces.items():
        paths.append(soc_over_optimum(traj, style.cycle_name(name), pdir / f"soc_{style.slug(name)}.png"))
    for (name, strategy), p in policies.items():
        paths.append(policy_heatmaps(title=f"{strategy}, trained without {style.cycle_name(name)}",
                                     path=pdir / f"policy_{strategy}_{style.slug(name)}.png", **p))
    if (summary["forecast"] != "").any():
        paths.append(gap_over_horizon(summary, pdir / "gap_over_horizon.png"))
    return paths
