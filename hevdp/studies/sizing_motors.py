"""Sizing of the traction motors (thesis 6.3): the smallest S2
torque M_max for which the fuel-optimal DP is feasible on a cycle (bisection on feasibility;
M_cont = M_max / c_ov meanwhile), with the motors' envelope at the nominal voltage or at the
battery's terminal voltage along the trajectory; then the smallest continuous torque M_cont
(with that M_max) for which the two-mass thermal model keeps the windings below 160 degC and
the mean loss stays below the continuous cooling power (Table 6.5, Fig. 6.13).

Two-speed gearbox (``study.motors.gear2_factor`` > 1): the second ratio is the factor times the
first; the gear is the second control of the DP (two-state engine, one layer), each gear's
demand respects n_max and the envelope. Supercap storage (``vehicle.storage: supercap``,
6.3.3): the same searches with the 51 F unit (Table 6.7) or, with ``study.motors.
min_capacitance``, first the smallest capacitance feasible with the reference motors and the
study's SOC floor (Table 6.8).
"""

from __future__ import annotations

from functools import lru_cache
from pathlib import Path

import numpy as np
import pandas as pd

from ..config.loader import LoadedScenario, apply_overrides
from ..config.schema import Scenario
from ..cycles import load_cycle
from ..errors import InfeasibleError
from ..models.motor_thermal import MotorThermal, continuous_cooling_power_W
from ..models.vehicle import stage_kinematics
from ..runner.cases import Case
from ..runner.sweep import run_sweep, trajectory_paths
from ..vehicles import build_bus
from ..vehicles.case import CaseCycle
from ..vehicles.series.multistate import build_gear_problem, select_demand, solve_two_state
from ..vehicles.series.powertrain import TractionDemand, traction_demand
from ..vehicles.series.problems import CaseResult, solve_case
from ..vehicles.soc import controls_for
from .search import Verdict, fixed_point, smallest_feasible
from .tail import finish


VOLTAGE_CHECK_TOL_V = 1e-3   # terminal-voltage slack of the envelope check (the DP's OCV table)


@lru_cache(maxsize=8)
def _cycle_kinematics(name: str, dt_s: float, repetitions: int):
    """The cycle and its stage kinematics, read once per case: a sizing search solves the same
    cycle some 30 times (the result is shared; neither is modified)."""
    from ..cycles import check_cycle_size
    check_cycle_size(name, dt_s, repetitions)
    c = load_cycle(name, dt_s=dt_s, repetitions=repetitions)
    return c, stage_kinematics(c.speed_mps, c.grade_percent, c.dt_s)


def final_band(sc: Scenario, bus) -> float:
    """Half-width of the hard final SOC band of a sizing DP: ``solver.soc_final_tolerance``,
    widened where needed to half the SOC increment of one step of the current grid. A band
    narrower than one step cannot be hit from every SOC (the states that can meet it form a
    comb with gaps finer than the SOC grid), so the forward pass of the DP failed at the final
    standstill for some sizes and not for others: with the small supercap of Table 6.8 (1 A
    for 1 s is 1.6e-4 of SOC at 18.8 F, the band +-2e-5) feasibility flipped at random with
    M_max and the S2 bisection ran away (docs/studies.md, supercap). A battery's increment
    (7e-6 at 40 Ah) is below the band: unchanged there."""
    u = controls_for(sc, bus)
    step = float(np.min(np.diff(u))) if u.size > 1 else 0.0
    half_step = 0.5 * abs(float(bus.battery.soc_increment(step, sc.cycle.dt_s))) * (1.0 + 1e-6)
    return max(sc.solver.soc_final_tolerance, half_step)


def solve_sized(sc: Scenario, base_dir: Path, m_max: float, m_cont: float) -> CaseResult | None:
    """Fuel-optimal DP with motors of (M_max, M_cont); None when infeasible.

    With voltage dependence (one gear) the S2 envelope is a constraint of the DP itself: at
    each traction stage the storage's terminal voltage U_oc(SOC) - R I must be at least the
    voltage at which the motors can deliver the stage's torque (``min_voltage_ratio``), so
    the DP sees what a low voltage costs. The recuperation limit of braking stages follows
    the terminal voltage of the previous solution (nominal first) until the solution brakes
    within the envelope at its own voltages, at most ``voltage_iterations`` passes. With two
    gears the whole envelope follows the previous solution's voltage (fixed point); a
    solution counts only if the cycle's torques fit the envelope at its own voltages."""
    z = sc.study.motors
    s2 = apply_overrides(sc, {"vehicle.motor.max_torque_Nm": float(m_max),
                              "vehicle.motor.continuous_torque_Nm": float(m_cont)}, origin="motor sizing")
    bus = build_bus(s2.vehicle, base_dir)
    band = final_band(s2, bus)
    if band != s2.solver.soc_final_tolerance:
        s2 = apply_overrides(s2, {"solver.soc_final_tolerance": band}, origin="final SOC band of the current grid")
    c, kin = _cycle_kinematics(s2.cycle.names[0], s2.cycle.dt_s, s2.cycle.repetitions)
    ratios = [None] if z.gear2_factor == 1.0 else [bus.drive.gear_ratio, bus.drive.gear_ratio * z.gear2_factor]
    u_nom = s2.vehicle.motor.nominal_voltage_V
    in_dp = z.voltage_dependent and len(ratios) == 1
    trac = traction_demand(bus, kin).wheel_power_W > 0 if in_dp else None

    def solve_at(ratio: float | np.ndarray) -> CaseResult | None:
        """The DP with the envelope at the voltage ratio U / U_nom (per stage)."""
        vmin = None
        if in_dp:   # traction: the envelope at any voltage here, the voltage floor in the DP
            demands = [traction_demand(bus, kin, voltage_ratio=np.where(trac, bus.motor.unlimited_voltage_ratio, ratio))]
            r_req = bus.motor.min_voltage_ratio(demands[0].motor_speed_rpm, demands[0].motor_torque_Nm)
            vmin = np.where(trac & np.isfinite(r_req), r_req * u_nom, 0.0)
        else:
            demands = [traction_demand(bus, kin, gear_ratio=g, voltage_ratio=ratio) for g in ratios]
        if np.all([d.infeasible for d in demands], axis=0).any():
            return None
        try:
            return solve_case(s2, bus, CaseCycle(c.name, c, demands[0]), min_voltage_V=vmin) if len(demands) == 1 \
                else _solve_gears(s2, bus, c, demands)
        except InfeasibleError:
            return None

    if not z.voltage_dependent:
        return solve_at(1.0)
    # the trajectory must fit the envelope at its own voltages in the gear it uses (in the DP
    # variant it does by construction, up to 1 mV of the DP's OCV table)
    tol = VOLTAGE_CHECK_TOL_V / u_nom if in_dp else 0.0

    def verdict(res: CaseResult, ratio: np.ndarray) -> Verdict:
        check = [traction_demand(bus, kin, gear_ratio=g, voltage_ratio=ratio + tol) for g in ratios]
        fits = check[0] if len(check) == 1 else select_demand(check, res.gear)
        if fits.infeasible.any():
            return Verdict.REJECT if in_dp else Verdict.AGAIN
        return Verdict.ACCEPT if not in_dp or _brakes_within(res, fits) else Verdict.AGAIN

    # in the DP variant only the recuperation limit (optional braking energy) may not converge:
    # its last solution stands
    res, _ = fixed_point(solve_at, lambda r: r.signals.battery_voltage_V / u_nom, verdict, 1.0,
                         z.voltage_iterations, keep_last=in_dp)
    return res


def _brakes_within(res: CaseResult, own: TractionDemand) -> bool:
    """True if every braking stage recuperates no more than the envelope at the solution's
    own terminal voltage allows (DC power at or above that stage's most negative one)."""
    brk = own.wheel_power_W < 0
    return bool(np.all(res.signals.traction_dc_power_W[brk] >= own.dc_power_lo_W[brk] - 1.0))


def envelope_bound_Nm(bus, kin, ratios, overload_factor: float) -> float:
    """The smallest S2 torque M_max whose envelope (nominal voltage, M_cont = M_max /
    overload_factor) covers every traction stage's torque in the better of the gears
    (``ratios``; None: the drivetrain's one ratio), energy and power ignored: a lower bound of
    the DP's size. The envelope is linear in M_max at a fixed overload factor, so each stage
    needs M_max = torque / envelope(n) of a unit machine."""
    import dataclasses
    unit = dataclasses.replace(bus.motor, max_torque_Nm=1.0, continuous_torque_Nm=1.0 / overload_factor)
    need = []
    for g in ratios:
        d = traction_demand(bus, kin, gear_ratio=g)
        e = unit.max_torque_at_Nm(d.motor_speed_rpm)
        with np.errstate(divide="ignore", invalid="ignore"):
            need.append(np.where(d.wheel_power_W > 0, np.where(e > 0, d.motor_torque_Nm / e, np.inf), 0.0))
    return float(np.max(np.min(need, axis=0)))


def _solve_gears(sc: Scenario, bus, c, demands) -> CaseResult:
    """Fuel-optimal DP with the gear as the second control (two-state engine, one layer)."""
    from ..vehicles.series.powertrain import evaluate
    st, so = sc.study, sc.solver
    prob = build_gear_problem(bus, demands, controls_for(sc, bus), st.soc0, st.soc_final, so.soc_final_tolerance,
                              c.dt_s, soc_bounds=(st.soc_min, st.soc_max))
    res = solve_two_state(sc, prob)
    fin = res.final
    gear = fin.control2.astype(int)
    dem = select_demand(demands, gear)
    sig = evaluate(bus, dem, fin.x, fin.control)
    return CaseResult(CaseCycle(c.name, c, dem), res, sig, fin.grids.n, prob.controls.size, bus, gear)


def thermal_check(res: CaseResult, th: MotorThermal):
    """(ok, winding max degC, mean loss per motor W, cooling power W, temperatures)."""
    m = res.bus.motor
    loss = res.signals.motor_loss_W / m.count
    cool = continuous_cooling_power_W(m)
    tw, tr = th.simulate(loss, m.continuous_power_W, cool, res.cycle.cycle.dt_s)
    ok = bool(tw.max() <= th.max_temperature_C and loss.mean() <= cool)
    return ok, float(tw.max()), float(loss.mean()), cool, (tw, tr)


def min_capacitance(sc: Scenario, base_dir: Path) -> tuple[float, int]:
    """Smallest supercap capacitance (to the tolerance) for which the DP is feasible with the
    vehicle's motors and the study's SOC limits (thesis Table 6.8: SOC >= 50 %)."""
    z = sc.study.motors
    m = sc.vehicle.motor

    def ok(c_F: float) -> bool:
        s2 = apply_overrides(sc, {"vehicle.supercap.capacitance_F": float(c_F)}, origin="capacitance bisection")
        return solve_sized(s2, base_dir, m.max_torque_Nm, m.continuous_torque_Nm) is not None

    if not ok(z.capacitance_hi_F):
        raise InfeasibleError(f"infeasible even with {z.capacitance_hi_F:g} F (raise study.motors.capacitance_hi_F)")
    return smallest_feasible(ok, z.capacitance_lo_F, z.capacitance_hi_F, z.capacitance_tolerance_F)


def motors_case(case: Case, base_dir: Path):
    sc = case.scenario
    z = sc.study.motors
    th = MotorThermal()
    c_min = None
    if sc.vehicle.storage == "supercap" and z.min_capacitance:
        c_min, _ = min_capacitance(sc, base_dir)
        sc = apply_overrides(sc, {"vehicle.supercap.capacitance_F": c_min}, origin="minimum capacitance")
    lo, hi = z.m_max_lo_Nm, z.m_max_hi_Nm
    memo: dict[tuple[float, float], CaseResult | None] = {}

    def sized(m: float, mc: float) -> CaseResult | None:
        """solve_sized, once per size: the bisections end on sizes they have solved already."""
        if (m, mc) not in memo:
            memo[(m, mc)] = solve_sized(sc, base_dir, m, mc)
        return memo[(m, mc)]

    if sized(hi, hi / z.overload_factor) is None:
        # a larger motor also has larger losses: with a small storage the top of the bracket can
        # be infeasible while the vehicle's own motor is not; search below that one then
        own = sc.vehicle.motor.max_torque_Nm
        if own < hi and sized(own, own / z.overload_factor) is not None:
            hi = own
        else:
            raise InfeasibleError(f"infeasible with M_max = {hi:g} Nm and with the vehicle's {own:g} Nm "
                                  "(raise study.motors.m_max_hi_Nm)")
    m_max, _ = smallest_feasible(lambda m: sized(m, m / z.overload_factor) is not None,
                           lo, hi, z.tolerance_Nm)
    res2 = sized(m_max, m_max / z.overload_factor)

    def s1_ok(mc: float) -> bool:
        r = sized(m_max, mc)
        return r is not None and thermal_check(r, th)[0]

    mc_lo = m_max / z.max_overload_factor
    if not s1_ok(m_max):
        m_cont = float("nan")
    elif s1_ok(mc_lo):
        m_cont = mc_lo
    else:
        m_cont, _ = smallest_feasible(s1_ok, mc_lo, m_max, z.tolerance_Nm)
    fin = sized(m_max, m_cont) if m_cont == m_cont else res2
    ok, tw_max, mean_loss, cool, (tw, tr) = thermal_check(fin, th)
    sig = fin.signals
    i = sig.battery_current_A
    s2 = res2.signals   # Table 6.5: storage current and loss along the S2 optimum
    row = {
        "cycle": fin.cycle.name, "storage": sc.vehicle.storage, "voltage_dependent": z.voltage_dependent,
        "gear2_factor": z.gear2_factor,
        "capacitance_F": sc.vehicle.supercap.capacitance_F if sc.vehicle.storage == "supercap" else None,
        "storage_mass_kg": fin.bus.battery.mass_kg, "soc_min": float(s2.soc.min()), "soc_max": float(s2.soc.max()),
        "minimum_capacitance": c_min is not None, "m_max_Nm": m_max, "m_cont_Nm": m_cont,
        "i_rms_A": float(np.sqrt(np.mean(s2.battery_current_A ** 2))),
        "p_loss_storage_W": float(np.mean(s2.battery_loss_W)),
        "i_rms_A_at_s1": float(np.sqrt(np.mean(i ** 2))), "p_loss_storage_W_at_s1": float(np.mean(sig.battery_loss_W)),
        "storage_resistance_ohm": fin.bus.battery.resistance_ohm, "soc_final_tolerance": final_band(sc, fin.bus),
        "fuel_L": fin.fuel_L,
        "fuel_L_at_s2": res2.fuel_L, "winding_max_C": tw_max, "rest_max_C": float(tr.max()),
        "motor_mean_loss_W": mean_loss, "cooling_power_W": cool, "thermal_ok": ok,
        "dp_runs": len(memo), "feasible": True,   # distinct sizes solved by the searches
        "gear2_share": float(np.mean(fin.gear)) if fin.gear is not None else 0.0,
        "m_max_envelope_Nm": envelope_bound_Nm(
            fin.bus, _cycle_kinematics(sc.cycle.names[0], sc.cycle.dt_s, sc.cycle.repetitions)[1],
            [None] if z.gear2_factor == 1.0 else [fin.bus.drive.gear_ratio, fin.bus.drive.gear_ratio * z.gear2_factor],
            z.overload_factor),
    }
    n = i.size
    traj = pd.DataFrame({"time_s": fin.cycle.cycle.time_s[:n], "winding_C": tw[:-1], "rest_C": tr[:-1],
                         "motor_loss_kW": sig.motor_loss_W / 1e3 / fin.bus.motor.count,
                         "battery_current_A": i, "battery_voltage_V": sig.battery_voltage_V})
    return row, traj


NO_S1 = "none ≤ M_max"   # the S1 search found no continuous torque up to M_max (see _m_cont)


def _m_cont(v: float) -> str:
    """An S1 size for a table: NaN means that even M_cont = M_max gives no feasible operation
    within the winding-temperature limit, said in words, never 'nan'."""
    return NO_S1 if v != v else f"{v:.1f}"


def table_6_5(summary: pd.DataFrame) -> str:
    lines = ["# Tables 6.5 / 6.7 / 6.8: motor sizes per storage (S2: minimum M_max; S1: minimum M_cont)", "",
             "| cycle | storage | C (F) | storage mass (kg) | voltage dependence | gear2 factor | M_max (Nm) | M_cont (Nm) | "
             "R (ohm) | I_rms at S2 (A) | mean storage loss at S2 (W) | SOC range at S2 | winding max (degC) | fuel at S1 (l) |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for _, r in summary.sort_values(["cycle", "storage", "voltage_dependent", "gear2_factor"]).iterrows():
        cap = "" if r["capacitance_F"] is None or r["capacitance_F"] != r["capacitance_F"] else f"{r['capacitance_F']:.1f}"
        lines.append(f"| {r['cycle']} | {r['storage']} | {cap} | {r['storage_mass_kg']:.0f} | "
                     f"{'considered' if r['voltage_dependent'] else 'neglected'} | {r['gear2_factor']:g} | "
                     f"{r['m_max_Nm']:.1f} | {_m_cont(r['m_cont_Nm'])} | {r['storage_resistance_ohm']:.4f} | "
                     f"{r['i_rms_A']:.1f} | {r['p_loss_storage_W']:.0f} | {r['soc_min']:.3f}-{r['soc_max']:.3f} | "
                     f"{r['winding_max_C']:.1f} | {r['fuel_L']:.3f} |")
    if summary["m_cont_Nm"].isna().any():
        lines += ["", f"M_cont \"{NO_S1}\": even M_cont = M_max gives no feasible operation within the "
                      "winding-temperature limit on that cycle (the S1 search of thesis 6.3.2 has no solution there)."]
    lines += ["", "Thesis values of Tables 6.5, 6.7 and 6.8 are withheld."]
    return "\n".join(lines) + "\n"


def gear_table(summary: pd.DataFrame) -> str:
    """Sizes and fuel per second-gear factor, and per cycle the factor with the smallest S2
    torque (ties: the smaller factor), smallest S1 torque and least fuel."""
    lines = ["# Motor sizes over the second gear ratio (Figs. 6.14/6.15)", "",
             "M_max envelope: the S2 torque the envelope alone needs in the better gear per stage (power and",
             "energy ignored); where M_max exceeds it, the DC power budget of a peak binds (docs/studies.md).", "",
             "| cycle | gear2 factor | M_max (Nm) | M_max envelope (Nm) | M_cont (Nm) | fuel (l) | share in gear 2 |",
             "|---|---|---|---|---|---|---|"]
    best = []
    for cyc, g in summary.sort_values(["cycle", "gear2_factor"]).groupby("cycle"):
        for _, r in g.iterrows():
            lines.append(f"| {cyc} | {r['gear2_factor']:g} | {r['m_max_Nm']:.1f} | {r.get('m_max_envelope_Nm', float('nan')):.1f} | "
                         f"{_m_cont(r['m_cont_Nm'])} | {r['fuel_L']:.3f} | {r.get('gear2_share', 0.0):.2f} |")
        best.append(f"| {cyc} | {g.loc[g['m_max_Nm'].idxmin(), 'gear2_factor']:g} | "
                    f"{g.loc[g['m_cont_Nm'].idxmin(), 'gear2_factor']:g} | {g.loc[g['fuel_L'].idxmin(), 'gear2_factor']:g} |")
    lines += ["", "| cycle | factor of least M_max | of least M_cont | of least fuel |", "|---|---|---|---|", *best]
    return "\n".join(lines) + "\n"


def run_sizing_motors(ls: LoadedScenario, out: Path, only, progress, warn=print, jobs: int | None = None) -> pd.DataFrame:
    cases, summary, failures = run_sweep(ls, motors_case, out, only, jobs, progress, warn)

    def files() -> dict[str, str]:
        text = table_6_5(summary)
        if summary["gear2_factor"].nunique() <= 1:
            return {"tables/table_6_5.md": text, "answer.md": text}
        gears = gear_table(summary)
        return {"tables/table_6_5.md": text, "tables/second_gear.md": gears, "answer.md": text + "\n" + gears}

    def plots() -> None:
        from ..plots import motors as mplots   # matplotlib: only where figures are drawn
        mplots.figure_6_13(summary, trajectory_paths(out, cases), out / "plots")
        if summary["gear2_factor"].nunique() > 1:
            mplots.figures_6_14_6_15(summary, out / "plots")

    return finish(ls, out, cases, summary, failures, files=files, plots=plots,
                  shared_tables=shared_tables(ls.scenario, summary))


def shared_tables(sc: Scenario, summary: pd.DataFrame) -> dict[str, str]:
    """The thesis table a run stands for (``output.tables_dir``): Table 6.5, with the 51 F
    supercap Table 6.7, with the smallest supercap Table 6.8; a run over several second-gear
    factors gives the second-gear table (its Table 6.5 rows are not the thesis's)."""
    if not summary.empty and summary["gear2_factor"].nunique() > 1:
        return {"second_gear.md": "second_gear.md"}
    if sc.vehicle.storage == "supercap":
        return {"table_6_5.md": "table_6_8.md" if sc.study.motors.min_capacitance else "table_6_7.md"}
    return {"table_6_5.md": "table_6_5.md"}
