"""Tables 6.9-6.14 (and the Appendix C equivalents) of the cost study, with the thesis's printed
values beside ours (Braunschweig; the other cycles are withheld). Its Figures 6.20-6.23:
``hevdp.plots.costs``."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from ..config.schema import CostStudyConfig
from ..io.text import write_text_atomic
from ..models import aging
from . import thesis_values as thesis

# The thesis's printed values (Braunschweig; the other cycles are withheld): hevdp/studies/thesis_values.yaml
T69 = {r["beta"]: (r["fuel_L"], r["aging_nonlinear"], r["aging_constant"]) for r in thesis.rows("6.9", cycle="braunschweig")}
T610 = {(r["cycle"], r["hours_per_year"]): (r["n_cycles"], r["calendric_aging"]) for r in thesis.rows("6.10")}
T611 = {(r["capacity_Ah"], r["hours_per_year"]): (r["aging_cyclic"], r["battery_wear_total"], r["n_batteries"])
        for r in thesis.rows("6.11", cycle="braunschweig")}
T613, T614 = ({(r["capacity_Ah"], r["hours_per_year"]): (r["fuel_kEUR"], r["battery_kEUR"], r["brake_kEUR"], r["total_kEUR"])
               for r in thesis.rows(n, cycle="braunschweig")} for n in ("6.13", "6.14"))


def _fmt(v, spec=".3g"):
    return "–" if v is None or (isinstance(v, float) and not np.isfinite(v)) else format(v, spec)


def _write(path: Path, lines: list[str]) -> Path:
    return write_text_atomic(path, "\n".join(lines) + "\n")


def _ref_capacity(s: pd.DataFrame) -> float:
    caps = sorted(s["capacity_Ah"].unique())
    return 40.0 if 40.0 in caps else caps[0]


def table_6_9(s: pd.DataFrame, path: Path) -> Path:
    cap = _ref_capacity(s)
    lines = [f"# Table 6.9: fuel and cyclic aging per driving cycle over beta ({cap:g} Ah)", "",
             "Cyclic aging: fraction of the battery's cycle life used by one driving cycle.", "",
             "| cycle | beta | fuel ours (l) | fuel thesis | aging non-linear ours | thesis | aging constant ours | thesis | feasible |",
             "|---|---|---|---|---|---|---|---|---|"]
    for _, r in s[s["capacity_Ah"] == cap].sort_values(["cycle", "beta"]).iterrows():
        th = T69.get(float(r["beta"])) if r["cycle"] == "braunschweig" else None
        lines.append(f"| {r['cycle']} | {r['beta']:g} | {_fmt(r['fuel_L'], '.3f')} | {_fmt(th[0], '.2f') if th else '[withheld]' if r['cycle'] != 'braunschweig' else '–'} | "
                     f"{_fmt(r['aging_cyclic_nonlinear'])} | {_fmt(th[1]) if th else '–'} | {_fmt(r['aging_cyclic_constant'])} | {_fmt(th[2]) if th else '–'} | {bool(r['feasible'])} |")
    return _write(path, lines)


def table_6_10(s: pd.DataFrame, c: CostStudyConfig, path: Path) -> Path:
    lines = ["# Table 6.10: driving cycles over the life span and calendric aging per cycle", "",
             f"Life span {c.life_years:g} years, calendric life {c.calendric_life_years:g} years.", "",
             "| cycle | hours/year | cycles ours | cycles thesis | calendric aging ours (1/cycle) | thesis |", "|---|---|---|---|---|---|"]
    for cyc, grp in s.groupby("cycle", sort=False):
        dur = float(grp["duration_s"].iloc[0])
        for h in c.hours_per_year:
            n = aging.n_driving_cycles(h, c.life_years, dur)
            cal = aging.calendric_aging_per_cycle(dur, h, c.calendric_life_years)
            th = T610.get((cyc, int(h)))
            lines.append(f"| {cyc} | {h:g} | {n:.0f} | {th[0] if th else '–'} | {cal:.3g} | {_fmt(th[1], '.2g') if th else '–'} |")
    return _write(path, lines)


def table_6_11(lc: pd.DataFrame, cycle: str, path: Path, fuel=1.0, bat=500.0) -> Path:
    sel = lc[(lc["cycle"] == cycle) & (lc["fuel_price_EUR_per_L"] == fuel) & (lc["battery_price_EUR_per_kWh"] == bat)]
    lines = [f"# Table 6.11{'' if cycle == 'braunschweig' else ' (Appendix C)'}: battery aging at the life-cycle optimum, {cycle}",
             "", f"Fuel {fuel:g} EUR/l, battery {bat:g} EUR/kWh.", "",
             "| capacity (Ah) | hours/year | beta_opt | cyclic (1/cycle) | thesis | calendric (1/cycle) | battery aging (1/cycle) | total aging | thesis | batteries | thesis |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]
    for _, r in sel.sort_values(["capacity_Ah", "hours_per_year"]).iterrows():
        th = T611.get((int(r["capacity_Ah"]), int(r["hours_per_year"]))) if cycle == "braunschweig" else None
        lines.append(f"| {r['capacity_Ah']:g} | {r['hours_per_year']:g} | {r['beta_opt']:g} | {r['aging_cyclic']:.3g} | {_fmt(th[0]) if th else '–'} | "
                     f"{r['aging_calendric']:.3g} | {r['aging_cyclic'] + r['aging_calendric']:.3g} | {r['battery_wear_total']:.2f} | {_fmt(th[1], '.2f') if th else '–'} | "
                     f"{r['n_batteries']} | {th[2] if th else '–'} |")
    return _write(path, lines)


def table_6_13(lc: pd.DataFrame, cycle: str, path: Path, fuel: float, bat: float, number: str, thesis: dict) -> Path:
    sel = lc[(lc["cycle"] == cycle) & (lc["fuel_price_EUR_per_L"] == fuel) & (lc["battery_price_EUR_per_kWh"] == bat)]
    caps = [c for c in (40.0, 80.0) if c in set(sel["capacity_Ah"])] or sorted(set(sel["capacity_Ah"]))[:2]
    sel = sel[sel["capacity_Ah"].isin(caps)].sort_values(["capacity_Ah", "hours_per_year"])
    ap = "" if cycle == "braunschweig" else " (Appendix C)"
    lines = [f"# Table {number}{ap}: operating and life-cycle costs, {cycle}, fuel {fuel:g} EUR/l, battery {bat:g} EUR/kWh", "",
             "Operating costs per cycle (EUR) = life-cycle costs / number of cycles.", "",
             "| capacity (Ah) | hours/year | beta_opt | fuel (EUR) | battery (EUR) | brakes (EUR) | total (EUR) |", "|---|---|---|---|---|---|---|"]
    for _, r in sel.iterrows():
        n = r["n_cycles"]
        lines.append(f"| {r['capacity_Ah']:g} | {r['hours_per_year']:g} | {r['beta_opt']:g} | {1e3 * r['fuel_kEUR'] / n:.2f} | "
                     f"{1e3 * r['battery_kEUR'] / n:.2f} | {1e3 * r['brake_kEUR'] / n:.2f} | {1e3 * r['total_kEUR'] / n:.2f} |")
    lines += ["", "Life-cycle costs (kEUR), thesis in parentheses where printed:", "",
              "| capacity (Ah) | hours/year | fuel | battery | brakes | total | batteries | brake sets |", "|---|---|---|---|---|---|---|---|"]
    for _, r in sel.iterrows():
        th = thesis.get((int(r["capacity_Ah"]), int(r["hours_per_year"]))) if cycle == "braunschweig" else None
        t = [f" ({v:g})" for v in th] if th else [""] * 4
        lines.append(f"| {r['capacity_Ah']:g} | {r['hours_per_year']:g} | {r['fuel_kEUR']:.1f}{t[0]} | {r['battery_kEUR']:.1f}{t[1]} | "
                     f"{r['brake_kEUR']:.1f}{t[2]} | {r['total_kEUR']:.1f}{t[3]} | {r['n_batteries']} | {r['n_brakes']} |")
    return _write(path, lines)


def write_all(summary: pd.DataFrame, lc: pd.DataFrame, c: CostStudyConfig, out: Path) -> list[Path]:
    """Every table of 6.4 (Tables 6.9-6.11, 6.13, 6.14) under ``out/tables``."""
    tdir = Path(out) / "tables"
    paths = [table_6_9(summary, tdir / "table_6_9.md"), table_6_10(summary, c, tdir / "table_6_10.md")]
    for cyc in summary["cycle"].unique():
        suffix = "" if cyc == "braunschweig" else f"_{cyc}"
        paths.append(table_6_11(lc, cyc, tdir / f"table_6_11{suffix}.md"))
        paths.append(table_6_13(lc, cyc, tdir / f"table_6_13{suffix}.md", 1.0, 500.0, "6.13", T613))
        paths.append(table_6_13(lc, cyc, tdir / f"table_6_14{suffix}.md", 2.0, 200.0, "6.14", T614))
    return paths
