"""One fuel- (or cost-) optimal DP case: scenario solver settings -> IDP/DP -> signals."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np
import pandas as pd

from ..config.schema import Scenario
from ..cycles import kinematics
from ..dp.shift import IDPResult, StageGrids, solve, solve_idp
from ..models.series import SeriesBus, Signals, balance_residual, evaluate
from .common import CaseCycle
from .soc_problem import build_soc_problem, control_grid


def controls_for(sc: Scenario, bus: SeriesBus) -> np.ndarray:
    b = bus.battery
    lo = sc.solver.current_min_A if sc.solver.current_min_A is not None else -b.max_charge_C * b.capacity_Ah
    hi = sc.solver.current_max_A if sc.solver.current_max_A is not None else b.max_discharge_C * b.capacity_Ah
    step = sc.solver.current_step_C * b.capacity_Ah if sc.solver.current_step_C else sc.solver.current_step_A
    return control_grid(lo, hi, step)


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
        }

    def trajectory(self) -> pd.DataFrame:
        s, c = self.signals, self.cycle.cycle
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


def run_solver(sc: Scenario, prob, solve_fn, solve_idp_fn, on_iteration=None, method: str | None = None) -> IDPResult:
    """IDP or one full-grid DP pass with the scenario's solver settings, for either engine
    (``solve_fn(problem, grids)``, ``solve_idp_fn(problem, dx0, iterations, reduction, cb)``)."""
    st, so = sc.study, sc.solver
    if (method or so.method) == "idp":
        return solve_idp_fn(prob, so.soc_step, so.iterations, so.reduction_factor, on_iteration)
    sol = solve_fn(prob, StageGrids.full(st.soc_min, st.soc_max, so.soc_step, prob.n_stages))
    if on_iteration:
        on_iteration(0, sol)
    return IDPResult([sol])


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
) -> CaseResult:
    """The one-state DP of a case with the scenario's solver settings. ``engine_off_at_zero``
    and ``surplus_W``: the "engine off when not needed" variant of 6.6 (see series_dp);
    ``min_voltage_V``: per-stage terminal-voltage floor (build_soc_problem)."""
    st, so = sc.study, sc.solver
    U = controls_for(sc, bus)
    xf = st.soc_final if soc_final == "scenario" else soc_final
    beta = sc.objective.beta if sc.objective.kind == "cost" else 0.0
    prob = build_soc_problem(
        bus, cc.demand, U, st.soc0 if soc0 is None else soc0, xf, so.soc_final_tolerance, cc.cycle.dt_s,
        soc_bounds=(st.soc_min, st.soc_max), beta=beta,
        terminal_weight=so.terminal_penalty if (so.terminal == "penalty" and xf is not None) else None,
        engine_off_at_zero=engine_off_at_zero, surplus_W=surplus_W, min_voltage_V=min_voltage_V,
    )
    res = run_solver(sc, prob, solve, solve_idp, on_iteration, method)
    fin = res.final
    zero = np.zeros(fin.control.size) if engine_off_at_zero else None
    sig = evaluate(bus, cc.demand, fin.x, fin.control, zero_power_fuel_L_per_s=zero)
    return CaseResult(cc, res, sig, fin.grids.n, U.size, bus)
