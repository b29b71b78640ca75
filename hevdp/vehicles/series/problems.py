"""The series bus's one-state fuel- (or cost-) optimal DP problem of sections 6.1-6.4 (state
SOC, control battery current) from a bus and a cycle's traction demand (``build_soc_problem``),
a case of it with the scenario's grids and SOC targets (``case_problem``), its solution with
every signal (``solve_case``, ``CaseResult``) and the cases of a family solved together
(``solve_family_cases``)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Callable

import numpy as np

from ...config.schema import Scenario
from ...cycles import kinematics
from ...dp import IDPResult, OneStateProblem, first_pass_family
from ...errors import InfeasibleError
from ..final_band import band_columns
from ..case import CaseCycle, run_solver
from ..soc import (admissible_control_range, controls_for, final_soc_unreachable, limit_keys, soc_shifts,
                   window_control_ranges)
from . import dp_model as sd
from .components import SeriesBus
from .powertrain import Signals, TractionDemand, balance_residual, evaluate

if TYPE_CHECKING:   # pandas (and the pyarrow it loads) only where frames are built, as in hevdp.api
    import pandas as pd

OCV_TABLE_POINTS = 2001
FUEL_TABLE_POINTS = 4097


def series_params(bus: SeriesBus, dt_s: float, beta: float = 0.0, engine_off_at_zero: bool = False,
                  surplus_W: float = 0.0) -> tuple[sd.SeriesParams, sd.SeriesTables]:
    """Parameters and tables of ``dp_model`` (shared by the one-state, thermal
    and start/stop models; the thermal tables are dummies here). ``engine_off_at_zero``: no fuel
    at P_EGU = 0 (the engine is off) instead of the idle rate; ``surplus_W``: dissipable battery
    surplus (dp_model)."""
    b, e = bus.battery, bus.egu
    soc_grid = np.linspace(0.0, 1.0, OCV_TABLE_POINTS)
    ocv = b.ocv_V(soc_grid)
    fuel, dp = e.fuel_table(FUEL_TABLE_POINTS)
    if fuel.size > sd.TABLE_MAX_POINTS:   # dp_model._power_table's cell index is 32-bit
        raise ValueError(f"a fuel table of {fuel.size} points: at most {sd.TABLE_MAX_POINTS}")
    P = sd.SeriesParams(
        r=float(b.resistance_ohm), egu_max=float(e.max_power_W), fuel_inv_dp=1.0 / dp,
        imax_dis=float(b.max_discharge_C * b.capacity_Ah), imax_ch=float(b.max_charge_C * b.capacity_Ah),
        umin=float(b.voltage_min_V), uocmax=float(b.ocv_max_V), dt=float(dt_s), beta=float(beta),
        fuel_zero=0.0 if engine_off_at_zero else float(e.idle_fuel_rate_L_per_s), surplus=float(surplus_W))
    dummy = np.zeros(1)
    floor = sd.fuel_rate_floor_table(fuel)
    T = sd.SeriesTables(ocv=np.ascontiguousarray(ocv, dtype=float), fuel=np.ascontiguousarray(fuel, dtype=float),
                        fuel_floor=floor, fuel_chord=sd.fuel_rate_chord_table(floor, P.fuel_inv_dp, int(P.chord_cells)), resistance=dummy)
    return P, T


def stage_exo(bus: SeriesBus, demand: TractionDemand) -> np.ndarray:
    """Exogenous inputs of the dp_model models per stage: (P_aux + P_dc,lo, P_aux + P_dc,hi);
    +inf where the drivetrain cannot follow the cycle (no current can serve such a stage)."""
    W = np.column_stack([bus.aux_power_W + demand.dc_power_lo_W, bus.aux_power_W + demand.dc_power_hi_W])
    W[demand.infeasible] = np.inf
    return W


def build_soc_problem(
    bus: SeriesBus,
    demand: TractionDemand,
    controls_A: np.ndarray,
    soc0: float,
    soc_final: float,
    soc_final_tol: float,
    dt_s: float,
    soc_bounds: tuple[float, float] = (0.0, 1.0),
    beta: float = 0.0,
    terminal_weight: float | None = None,
    engine_off_at_zero: bool = False,
    surplus_W: float = 0.0,
    limit_keys: dict[str, str] | None = None,
    min_voltage_V: np.ndarray | None = None,
) -> OneStateProblem:
    """``limit_keys``: the config keys of the limits (``hevdp.vehicles.soc.limit_keys``), named by
    the infeasibility message. ``min_voltage_V``: per-stage floor of the storage's terminal
    voltage (the motors' voltage-dependent envelope, ``TractionMotor.min_voltage_ratio``);
    None: no floor."""
    P, T = series_params(bus, dt_s, beta, engine_off_at_zero, surplus_W)
    b, e = bus.battery, bus.egu
    ocv = T.ocv
    W = stage_exo(bus, demand)
    model = sd.SOC
    if min_voltage_V is not None:
        W = np.column_stack([W, np.broadcast_to(np.asarray(min_voltage_V, dtype=float), W.shape[:1])])
        model = sd.SOC_VMIN
    U = np.asarray(controls_A, dtype=float)
    S = soc_shifts(bus, U, W.shape[0], dt_s)

    JR, range_fn = window_control_ranges(ocv, lambda ulo, uhi: admissible_control_range(
        U, W, b.resistance_ohm, ulo, uhi, e.max_power_W, surplus_W))

    def explain(k: int, soc_lo: float, soc_hi: float) -> str:
        why = explain_stage(bus, demand, k, dt_s, soc_lo, soc_hi, (float(U[0]), float(U[-1])), limit_keys,
                            soc_final)
        if min_voltage_V is not None and k < W.shape[0] and W[k, 2] > 0:
            why += f"; the motors need a terminal voltage >= {W[k, 2]:.1f} V here (voltage-dependent envelope)"
        return why

    return OneStateProblem(
        model=model, controls=U, shift=S, exo=W, params=P, tables=T, x0=soc0, x_bounds=soc_bounds, x_final=soc_final,
        x_final_tol=soc_final_tol, terminal_weight=terminal_weight, control_range=JR, control_range_fn=range_fn,
        explain=explain,
    )


def explain_stage(bus: SeriesBus, demand: TractionDemand, k: int, dt_s: float,
                  soc_lo: float = 0.0, soc_hi: float = 1.0, current_range_A: tuple[float, float] | None = None,
                  keys: dict[str, str] | None = None, soc_final: float | None = None) -> str:
    """Physical reason why stage k cannot be served from a SOC in [soc_lo, soc_hi], naming the
    config keys of the limits that bind (``keys``: ``hevdp.vehicles.soc.limit_keys``; the battery's
    defaults without). ``current_range_A``: the ends of the current grid. At the end of the
    cycle (k = N): why the final SOC ``soc_final`` is out of reach."""
    keys = {"current_min": "vehicle.battery.max_charge_C", "current_max": "vehicle.battery.max_discharge_C",
            "storage_discharge": "vehicle.battery.max_discharge_C", "voltage_min": "vehicle.battery.voltage_min_V",
            } | (keys or {})
    if k >= demand.wheel_power_W.size:
        return final_soc_unreachable(demand.wheel_power_W.size * dt_s, soc_lo, soc_hi, soc_final,
                                     "the battery current limits, the EGU power and the power demand")
    if demand.infeasible[k]:
        return demand.reason[k]
    b, e = bus.battery, bus.egu
    i_lo, i_hi = current_range_A if current_range_A is not None else (-np.inf, np.inf)
    soc = np.linspace(soc_lo, soc_hi, 201)
    i_own = b.max_discharge_current_A(soc)
    p_bat = b.power_W(soc, np.minimum(i_own, i_hi))
    j = int(np.argmax(p_bat))
    p_bat_max = float(p_bat[j])
    need = bus.aux_power_W + demand.dc_power_lo_W[k]
    where = f"at t = {k * dt_s:g} s (reachable SOC {soc_lo:.3f}..{soc_hi:.3f})"
    if need > e.max_power_W + p_bat_max:
        c_dis = b.max_discharge_C * b.capacity_Ah
        if i_hi < i_own[j] - 1e-9:
            limit = f"{keys['current_max']} (current grid up to {i_hi:g} A)"
        elif c_dis <= i_own[j] + 1e-9 or not keys["voltage_min"]:
            limit = f"{keys['storage_discharge']} ({c_dis:g} A at {b.capacity_Ah:g} Ah)"
        else:
            limit = f"{keys['voltage_min']} ({b.voltage_min_V:g} V at {i_own[j]:.0f} A)"
        return (f"{where} the demanded electrical power {need / 1e3:.1f} kW (wheels "
                f"{demand.wheel_power_W[k] / 1e3:.1f} kW, auxiliaries {bus.aux_power_W / 1e3:.1f} kW, "
                f"drivetrain losses) exceeds what EGU ({e.max_power_W / 1e3:.1f} kW) and battery "
                f"(at most {p_bat_max / 1e3:.1f} kW) can give; limits that bind: vehicle.egu.max_power_kW, {limit}")
    named = dict.fromkeys(k_ for k_ in (keys["current_min"], keys["current_max"], keys["voltage_min"],
                                        "vehicle.battery.voltage_max_V" if keys["voltage_min"] else "",
                                        "study.soc_min", "study.soc_max", "vehicle.egu.max_power_kW") if k_)
    return (f"{where} the battery limits (current, voltage, state of charge) leave no admissible "
            f"battery current with an EGU power within 0..{e.max_power_W / 1e3:.1f} kW; limits that may bind: "
            f"{', '.join(named)}")



@dataclass
class CaseResult:
    cycle: CaseCycle
    result: IDPResult
    signals: Signals
    n_states: int
    n_controls: int
    bus: SeriesBus | None = None
    gear: np.ndarray | None = None   # per-stage gear index (two-speed drivetrain), None: one ratio

    @property
    def fuel_L(self) -> float:
        return float(np.sum(self.signals.fuel_rate_L_per_s) * self.cycle.cycle.dt_s)

    def summary(self) -> dict:
        c = self.cycle.cycle
        length_km = kinematics(c)["length_km"]
        fin = self.result.final
        return {
            "cycle": self.cycle.name,
            "fuel_L": self.fuel_L,
            "fuel_L_per_100km": 100.0 * self.fuel_L / length_km,
            "soc_final": float(self.signals.soc[-1]),
            "runtime_s": self.result.runtime_s,
            "compile_s": getattr(self.result, "compile_s", 0.0),
            "n_states": self.n_states,
            "n_controls": self.n_controls,
            "iterations": len(self.result.iterations),
            "transitions": self.result.transitions,
            "transitions_per_s": self.result.transitions / max(self.result.runtime_s, 1e-12),
            "soc_step_final": fin.grids.d,
            "length_km": length_km,
            "cost_objective": fin.cost,
            "balance_residual_max": float(np.max(balance_residual(self.signals))),
            "brake_energy_kWh": float(np.sum(self.signals.brake_power_W) * c.dt_s / 3.6e6),
        } | band_columns(self.result)

    def trajectory(self) -> pd.DataFrame:
        return trajectory_frame(self.cycle, self.signals)


def trajectory_frame(cc: CaseCycle, s: Signals) -> pd.DataFrame:
    """The trajectory columns of a case (a DP solution or a causal strategy's simulation)."""
    import pandas as pd   # on use: the solve path does not load it (100 MB with pyarrow)

    c = cc.cycle
    n = s.battery_current_A.size
    return pd.DataFrame({
        "time_s": c.time_s[:n],
        "speed_kmh": c.speed_mps[:n] * 3.6,
        "soc": s.soc[:n],
        "soc_next": s.soc[1:],
        "battery_current_A": s.battery_current_A,
        "battery_voltage_V": s.battery_voltage_V,
        "battery_power_kW": s.battery_power_W / 1e3,
        "battery_loss_kW": s.battery_loss_W / 1e3,
        "egu_power_kW": s.egu_power_W / 1e3,
        "egu_efficiency": s.egu_efficiency,
        "fuel_rate_L_per_h": s.fuel_rate_L_per_s * 3600,
        "traction_dc_power_kW": s.traction_dc_power_W / 1e3,
        "wheel_power_kW": s.wheel_power_W / 1e3,
        "brake_power_kW": s.brake_power_W / 1e3,
        "motor_loss_kW": s.motor_loss_W / 1e3,
        "aux_power_kW": s.aux_power_W / 1e3,
    })


def case_problem(sc: Scenario, bus: SeriesBus, cc: CaseCycle, soc0: float | None = None,
                 soc_final: float | None | str = "scenario", engine_off_at_zero: bool = False,
                 surplus_W: float = 0.0, min_voltage_V: np.ndarray | None = None) -> OneStateProblem:
    """The one-state DP problem of a case with the scenario's grids and SOC targets
    (``min_voltage_V``: per-stage terminal-voltage floor, see build_soc_problem)."""
    st, so = sc.study, sc.solver
    U = controls_for(sc, bus)
    xf = st.soc_final if soc_final == "scenario" else soc_final
    beta = sc.objective.beta if sc.objective.kind == "cost" else 0.0
    return build_soc_problem(
        bus, cc.demand, U, st.soc0 if soc0 is None else soc0, xf, so.soc_final_tolerance, cc.cycle.dt_s,
        soc_bounds=(st.soc_min, st.soc_max), beta=beta,
        terminal_weight=so.terminal_penalty if (so.terminal == "penalty" and xf is not None) else None,
        engine_off_at_zero=engine_off_at_zero, surplus_W=surplus_W, limit_keys=limit_keys(sc),
        min_voltage_V=min_voltage_V,
    )


def solve_case(
    sc: Scenario,
    bus: SeriesBus,
    cc: CaseCycle,
    soc0: float | None = None,
    soc_final: float | None | str = "scenario",
    on_iteration: Callable[[int, object], None] | None = None,
    method: str | None = None,
    engine_off_at_zero: bool = False,
    surplus_W: float = 0.0,
    min_voltage_V: np.ndarray | None = None,
    problem: OneStateProblem | None = None,
    first=None,
) -> CaseResult:
    """The one-state DP of a case with the scenario's solver settings. ``engine_off_at_zero``
    and ``surplus_W``: the "engine off when not needed" variant of 6.6 (see dp_model);
    ``min_voltage_V``: per-stage terminal-voltage floor (build_soc_problem); ``problem``: the
    case's ``case_problem`` when it is built already, ``first``: its IDP's full-grid pass when
    it is solved already (``solve_family_cases``)."""
    prob = problem or case_problem(sc, bus, cc, soc0, soc_final, engine_off_at_zero, surplus_W, min_voltage_V)
    res = run_solver(sc, prob, on_iteration, method, first)
    fin = res.final
    zero = np.zeros(fin.control.size) if engine_off_at_zero else None
    sig = evaluate(bus, cc.demand, fin.x, fin.control, zero_power_fuel_L_per_s=zero)
    return CaseResult(cc, res, sig, fin.grids.n, prob.controls.size, bus)


def solve_family_cases(cases: list[tuple[Scenario, SeriesBus, CaseCycle]]) -> list:
    """``solve_case`` for cases whose DP problems differ only in the model's family parameter
    (the cost study's current weight beta) or only in the initial SOC (the periodic study's
    SOC_0 values): their IDPs' full-grid passes in one backward recursion
    (``hevdp.dp.first_pass_family``), the later passes per case; bit for bit the
    results of ``solve_case`` one by one. Per case its CaseResult or the InfeasibleError it
    raised (cases that are no family, or whose shared pass does not succeed, are solved one
    by one)."""
    probs = [case_problem(sc, bus, cc) for sc, bus, cc in cases]
    so = cases[0][0].solver
    firsts = None
    if so.method == "idp" and all(sc.solver == so for sc, _, _ in cases):
        firsts = first_pass_family(probs, so.soc_step)
    out = []
    for i, ((sc, bus, cc), prob) in enumerate(zip(cases, probs)):
        try:
            out.append(solve_case(sc, bus, cc, problem=prob, first=None if firsts is None else firsts[i]))
        except InfeasibleError as exc:
            out.append(exc)
    return out
