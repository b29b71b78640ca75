"""Per thesis table: our values beside the thesis's (``thesis_values.yaml``), the relative
deviation and, above 2 %, the documented reason. Each builder reads the outputs of the studies
(``Outputs``) and returns a ``TableReport``; an output that is missing becomes the report's
statement of what could not be made and why."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from ..studies import thesis_values as tv

DEVIATION_LIMIT = 0.02      # above: the row quotes the documented reason
CYCLE_NAMES = {"braunschweig": "Braunschweig", "manhattan": "Manhattan", "orange_county": "Orange County"}


class Missing(Exception):
    """An input of a table is not available (the message says which and why)."""


@dataclass
class Row:
    keys: str
    quantity: str
    thesis: object          # float, tv.WITHHELD, or None (not in the thesis)
    ours: float | None
    note: str = ""

    @property
    def deviation(self) -> float | None:
        if self.ours is None or not isinstance(self.thesis, (int, float)) or self.thesis == 0:
            return None
        if not np.isfinite(self.ours):
            return None
        return self.ours / float(self.thesis) - 1.0


@dataclass
class TableReport:
    number: str
    title: str
    section: str
    rows: list[Row] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    missing: str = ""       # why the table (or part of it) could not be made
    reasons: dict = field(default_factory=dict)

    def reason_for(self, quantity_key: str) -> dict | None:
        return self.reasons.get(quantity_key) or self.reasons.get("*")


class Outputs:
    """The studies' outputs under the results root, with the state of each study run."""

    def __init__(self, runs: dict, configs: dict | None = None):
        self.runs = runs    # study id -> entries.StudyRun
        self.configs = configs or {}   # study id -> scenario file, for studies not run

    def _run(self, study: str):
        r = self.runs.get(study)
        if r is None:
            raise Missing(f"study {study} is not part of this report")
        return r

    def frame(self, study: str, name: str = "summary.parquet") -> pd.DataFrame:
        r = self._run(study)
        p = Path(r.out) / name
        if not p.is_file():
            why = r.reason or "it wrote no results"
            raise Missing(f"{study} ({r.status}): {name} missing: {why}")
        return pd.read_parquet(p)

    def scenario(self, study: str):
        """The study's scenario (as run, or its file when it was not run: inputs only)."""
        from ..config.loader import load_scenario
        r = self.runs.get(study)
        if r is None and study in self.configs:
            return load_scenario(self.configs[study])
        r = self._run(study)
        return load_scenario(r.config, r.sets)

    def note(self, study: str) -> str:
        """The study's own caveats (skipped cycles, failures, quick mode)."""
        r = self.runs.get(study)
        return "; ".join(r.notes()) if r else ""


def cycle_label(name: str) -> str:
    return CYCLE_NAMES.get(name, name)


def _key_text(rec: dict, keys: list[str]) -> str:
    parts = []
    for k in keys:
        v = rec.get(k)
        if k == "cycle":
            parts.append(cycle_label(v))
        elif isinstance(v, float):
            parts.append(f"{k} {v:g}")
        else:
            parts.append(f"{k} {v}")
    return ", ".join(parts)


def _match(a: dict, b: dict, keys: list[str]) -> bool:
    for k in keys:
        x, y = a.get(k), b.get(k)
        if isinstance(x, (int, float)) and isinstance(y, (int, float)) and not isinstance(x, bool):
            if not np.isclose(float(x), float(y)):
                return False
        elif x != y:
            return False
    return True


def compare(number: str, ours: list[dict], keys: list[str], title: str | None = None) -> TableReport:
    """Thesis rows of table ``number`` beside ``ours`` (records with the key fields and the
    table's quantities). Withheld rows show our values of that cycle against "withheld"."""
    t = tv.table(number)
    rep = TableReport(number, title or t["title"], t["section"], reasons=t["reasons"])
    quantities = t["quantities"]
    for th in t["rows"]:
        if th.get("withheld"):
            mine = [o for o in ours if o.get("cycle") == th.get("cycle")]
            if not mine and th.get("cycle"):
                rep.notes.append(f"{cycle_label(th['cycle'])}: thesis values withheld; ours not computed in this run")
            for o in mine:
                for q, label in quantities.items():
                    if q in o:
                        rep.rows.append(Row(_key_text(o, keys), label, tv.WITHHELD, _num(o[q]), q))
            continue
        mine = [o for o in ours if _match(o, th, keys)]
        for q, label in quantities.items():
            if q not in th:
                continue
            val = _num(mine[0].get(q)) if mine else None
            rep.rows.append(Row(_key_text(th, keys), label, th[q], val, q))
        if not mine:
            rep.notes.append(f"{_key_text(th, keys)}: not computed in this run")
    return rep


def _num(v):
    if v is None:
        return None
    try:
        return float(v)
    except (TypeError, ValueError):
        return None


# ---- builders, one per thesis table -------------------------------------------------------

def _bus(out: Outputs, study: str = "reference"):
    from ..vehicles import build_bus
    ls = out.scenario(study)
    return build_bus(ls.scenario.vehicle, ls.base_dir), ls


def _per_cycle(out: Outputs, number: str) -> TableReport:
    """A table of cycle characteristics (6.1, 6.12): from the cycles and the reference bus, no DP."""
    from .. import cycles as cyc
    from ..errors import CycleError
    from ..vehicles.case import cycle_power_characteristics
    bus, _ = _bus(out)
    ours, missing = [], []
    for r in tv.table(number)["rows"]:
        try:
            c = cyc.load_cycle(r["cycle"])
        except CycleError as exc:
            missing.append(f"{cycle_label(r['cycle'])}: {str(exc).splitlines()[0]}")
            continue
        ours.append({"cycle": r["cycle"], **cyc.kinematics(c), **cycle_power_characteristics(bus, c)})
    rep = compare(number, ours, ["cycle"])
    rep.notes = missing + [n for n in rep.notes if "not computed" not in n]
    return rep


def table_6_1(out: Outputs) -> TableReport:
    return _per_cycle(out, "6.1")


def table_6_2(out: Outputs) -> TableReport:
    ours = []
    s = out.frame("reference")
    last = [c for c in s.columns if c.startswith("fuel_L_iteration_")]
    if not last:
        raise Missing("the reference study's rows carry no fuel per IDP pass (rows of an older hevdp: delete "
                      "results/reference/rows and rerun)")
    for _, r in s.iterrows():
        ours.append({"cycle": r["cycle"], "config": "1 (5)", "fuel_L": r["fuel_L_iteration_1"],
                     "time_s": r["runtime_s_iteration_1"]})
        ours.append({"cycle": r["cycle"], "config": "5 (5)", "fuel_L": r["fuel_L"], "time_s": r["runtime_s"]})
    rep_notes = []
    try:
        t = out.frame("table_6_2", "table_6_2.parquet")
        for _, r in t[t["config"].isin(["DP", "DP fine"])].iterrows():
            ours.append({"cycle": r["cycle"], "config": r["config"], "fuel_L": r["fuel_L"], "time_s": r["time_s"]})
    except Missing as exc:
        rep_notes.append(f"rows DP and DP fine: {exc}")
    rep = compare("6.2", ours, ["cycle", "config"])
    passes = sorted({int(v) for v in s["iterations"]})
    if passes != [5]:
        rep_notes.append(f"the reference study ran {'/'.join(map(str, passes))} IDP passes, listed as 1 (5) and 5 (5)")
    rep.notes = rep_notes + rep.notes
    return rep


def _motor_rows(out: Outputs, study: str, extra) -> list[dict]:
    s = out.frame(study)
    rows = []
    for _, r in s.iterrows():
        rec = {"cycle": r["cycle"], "voltage": "considered" if r["voltage_dependent"] else "neglected",
               "m_max_Nm": r["m_max_Nm"], "m_cont_Nm": r["m_cont_Nm"], "i_rms_A": r["i_rms_A"],
               "p_loss_storage_W": r["p_loss_storage_W"]}
        rows.append(rec | extra(r))
    return rows


def table_6_5(out: Outputs) -> TableReport:
    return compare("6.5", _motor_rows(out, "sizing_motors", lambda r: {}), ["cycle", "voltage"])


def table_6_6(out: Outputs) -> TableReport:
    ls = out.scenario("sizing_motors_supercap")
    sc = ls.scenario.vehicle.supercap
    ours = [{"item": "EMHSP-0051C0-340R0", "max_discharge_current_A": sc.max_current_A,
             "max_charge_current_A": sc.max_current_A, "voltage_max_V": sc.voltage_max_V,
             "resistance_mohm": 1e3 * sc.resistance_ohm_ref * sc.reference_capacitance_F / sc.capacitance_F,
             "capacitance_F": sc.capacitance_F, "mass_kg": sc.mass_kg_ref * sc.capacitance_F / sc.reference_capacitance_F}]
    return compare("6.6", ours, ["item"])


def table_6_7(out: Outputs) -> TableReport:
    return compare("6.7", _motor_rows(out, "sizing_motors_supercap", lambda r: {"soc_range": r["soc_max"] - r["soc_min"]}),
                   ["cycle", "voltage"])


def table_6_8(out: Outputs) -> TableReport:
    return compare("6.8", _motor_rows(out, "sizing_motors_supercap_min", lambda r: {
        "capacitance_F": r["capacitance_F"], "storage_mass_kg": r["storage_mass_kg"]}), ["cycle", "voltage"])


def _ref_capacity(s: pd.DataFrame) -> float:
    caps = sorted(s["capacity_Ah"].unique())
    return 40.0 if 40.0 in caps else caps[0]


def table_6_9(out: Outputs) -> TableReport:
    s = out.frame("cost_optimal")
    s = s[s["feasible"].astype(bool)]
    cap = _ref_capacity(s)
    ours = [{"cycle": r["cycle"], "beta": float(r["beta"]), "fuel_L": r["fuel_L"], "aging_nonlinear": r["aging_cyclic_nonlinear"],
             "aging_constant": r["aging_cyclic_constant"]} for _, r in s[s["capacity_Ah"] == cap].iterrows()]
    rep = compare("6.9", ours, ["cycle", "beta"])
    if cap != 40.0:
        rep.notes.insert(0, f"40 Ah not in the sweep: {cap:g} Ah shown")
    return rep


def table_6_10(out: Outputs) -> TableReport:
    from ..models import aging
    s = out.frame("cost_optimal")
    c = out.scenario("cost_optimal").scenario.study.costs
    ours = []
    for cyc, g in s.groupby("cycle", sort=False):
        dur = float(g["duration_s"].iloc[0])
        for h in c.hours_per_year:
            ours.append({"cycle": cyc, "hours_per_year": h, "life_years": c.life_years,
                         "n_cycles": aging.n_driving_cycles(h, c.life_years, dur),
                         "calendric_aging": aging.calendric_aging_per_cycle(dur, h, c.calendric_life_years)})
    return compare("6.10", ours, ["cycle", "hours_per_year"])


def _lc(out: Outputs, cycle: str, fuel: float, bat: float) -> pd.DataFrame:
    lc = out.frame("cost_optimal", "life_cycle.parquet")
    sel = lc[(lc["cycle"] == cycle) & (lc["fuel_price_EUR_per_L"] == fuel) & (lc["battery_price_EUR_per_kWh"] == bat)]
    if sel.empty:
        raise Missing(f"no cost-optimal results for {cycle_label(cycle)} ({out.note('cost_optimal') or 'not run'})")
    return sel


def table_6_11(out: Outputs, number: str = "6.11", cycle: str = "braunschweig") -> TableReport:
    ours = [{"cycle": cycle, "capacity_Ah": r["capacity_Ah"], "hours_per_year": r["hours_per_year"],
             "aging_cyclic": r["aging_cyclic"], "aging_calendric": r["aging_calendric"],
             "aging_battery": r["aging_cyclic"] + r["aging_calendric"], "battery_wear_total": r["battery_wear_total"],
             "n_batteries": r["n_batteries"]} for _, r in _lc(out, cycle, 1.0, 500.0).iterrows()]
    return compare(number, ours, ["cycle", "capacity_Ah", "hours_per_year"])


def table_6_12(out: Outputs) -> TableReport:
    return _per_cycle(out, "6.12")


def table_6_13(out: Outputs, number: str = "6.13", cycle: str = "braunschweig", fuel: float = 1.0, bat: float = 500.0) -> TableReport:
    ours = []
    for _, r in _lc(out, cycle, fuel, bat).iterrows():
        n = r["n_cycles"]
        ours.append({"cycle": cycle, "capacity_Ah": r["capacity_Ah"], "hours_per_year": r["hours_per_year"],
                     "op_fuel_EUR": 1e3 * r["fuel_kEUR"] / n, "op_battery_EUR": 1e3 * r["battery_kEUR"] / n,
                     "op_brake_EUR": 1e3 * r["brake_kEUR"] / n, "op_total_EUR": 1e3 * r["total_kEUR"] / n,
                     "fuel_kEUR": r["fuel_kEUR"], "battery_kEUR": r["battery_kEUR"], "brake_kEUR": r["brake_kEUR"],
                     "total_kEUR": r["total_kEUR"]})
    return compare(number, ours, ["cycle", "capacity_Ah", "hours_per_year"])


def table_6_15(out: Outputs) -> TableReport:
    s = out.frame("thermal")
    ours = [{"cycle": r["cycle"], "resistance_model": r["resistance_model"], "cop": float(r["cop"]), "fuel_L": r["fuel_L"]}
            for _, r in s.iterrows()]
    return compare("6.15", ours, ["cycle", "resistance_model", "cop"])


BUILDERS = {
    "6.1": table_6_1, "6.2": table_6_2, "6.5": table_6_5, "6.6": table_6_6, "6.7": table_6_7, "6.8": table_6_8,
    "6.9": table_6_9, "6.10": table_6_10, "6.11": table_6_11, "6.12": table_6_12, "6.13": table_6_13,
    "6.14": lambda o: table_6_13(o, "6.14", fuel=2.0, bat=200.0), "6.15": table_6_15,
    "C.1": lambda o: table_6_11(o, "C.1", "manhattan"), "C.2": lambda o: table_6_11(o, "C.2", "orange_county"),
    "C.3": lambda o: table_6_13(o, "C.3", "manhattan"), "C.4": lambda o: table_6_13(o, "C.4", "manhattan", 2.0, 200.0),
    "C.5": lambda o: table_6_13(o, "C.5", "orange_county"),
    "C.6": lambda o: table_6_13(o, "C.6", "orange_county", 2.0, 200.0),
}


def build(number: str, out: Outputs) -> TableReport:
    """The comparison of one thesis table; a missing input gives an empty table saying why."""
    try:
        return BUILDERS[number](out)
    except Missing as exc:
        t = tv.table(number)
        return TableReport(number, t["title"], t["section"], missing=str(exc), reasons=t["reasons"])
