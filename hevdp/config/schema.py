"""Scenario schema (pydantic v2). Every field carries its unit in its name or description and
a valid range; unknown keys are errors."""

from __future__ import annotations

from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, validate_default=True)


# --------------------------------------------------------------------------- vehicle
class BodyConfig(_Strict):
    mass_kg: float = Field(18900.0, gt=0, le=1e5, description="total mass at the mass-reference sizes (Table 5.1), kg")
    drag_coefficient: float = Field(0.9, gt=0, le=3, description="c_w (Table 5.1)")
    frontal_area_m2: float = Field(8.1, gt=0, le=30, description="A (Table 5.1), m^2")
    rolling_resistance: float = Field(0.007, ge=0, le=0.1, description="f_r (Table 5.2)")
    air_density_kg_m3: float = Field(1.2, gt=0, le=2, description="air density, kg/m^3 (assumption)")
    rotating_mass_factor: float = Field(1.0, ge=1, le=2, description="equivalent-mass factor for rotating inertia")
    max_speed_kmh: float = Field(80.0, gt=0, le=300, description="v_max (Table 5.1), km/h")


class DrivetrainConfig(_Strict):
    gear_ratio: float = Field(21.2, gt=0, le=100, description="i_g (Table 5.2, eq. 5.1)")
    gear_efficiency: float = Field(0.92, gt=0, le=1, description="eta_g (Table 5.2)")
    wheel_radius_m: float = Field(0.45, gt=0, le=2, description="r (Table 5.2), m")


class MotorConfig(_Strict):
    count: int = Field(2, ge=1, le=8, description="N_EM (Table 5.3)")
    loss_map: str = Field("motor_loss_map.csv", description="S1 loss-map table (speed_rpm, torque_Nm, loss_W)")
    loss_map_continuous_torque_Nm: float = Field(400.0, gt=0, description="continuous torque of the mapped machine, Nm")
    continuous_torque_Nm: float = Field(400.0, gt=0, le=5000, description="M_cont,max (Table 5.3), Nm")
    max_torque_Nm: float = Field(600.0, gt=0, le=20000, description="S2 (overload) torque M_max, Nm")
    corner_speed_rpm: float = Field(3120.0, gt=0, description="n_cor (Table 5.3), rpm")
    max_speed_rpm: float = Field(10000.0, gt=0, le=50000, description="n_max (Table 5.3), rpm")
    voltage_drop_share: float = Field(0.10, ge=0, lt=1, description="electrical share of rated losses, dU/U (6.3.1)")
    nominal_voltage_V: float = Field(360.0, gt=0, le=2000, description="U_NOM of the voltage-dependent envelope (Table 6.3), V")

    @model_validator(mode="after")
    def _check(self):
        if self.max_torque_Nm < self.continuous_torque_Nm:
            raise ValueError(f"max_torque_Nm ({self.max_torque_Nm}) must be >= continuous_torque_Nm ({self.continuous_torque_Nm})")
        if self.corner_speed_rpm >= self.max_speed_rpm:
            raise ValueError("corner_speed_rpm must be < max_speed_rpm")
        return self


class PowerElectronicsConfig(_Strict):
    efficiency_table: str = Field("pe_efficiency.csv", description="table power_fraction, efficiency (Fig. 5.5)")
    max_power_kW: float = Field(200.0, gt=0, le=5000, description="P_PE,max per motor (Table 5.5), kW")


class BatteryConfig(_Strict):
    capacity_Ah: float = Field(40.0, gt=0, le=2000, description="C_BAT (Table 5.4), Ah")
    cells_in_series: int = Field(96, ge=1, le=1000, description="N_CELLS (Table 5.4)")
    ocv_table: str = Field("battery_ocv.csv", description="cell OCV table soc, ocv_V")
    resistance_ohm_ref: float = Field(0.1344, gt=0, le=10, description="pack resistance at reference_capacity_Ah, ohm (Table 5.4)")
    reference_capacity_Ah: float = Field(40.0, gt=0, description="capacity at which resistance and mass are given, Ah")
    max_discharge_C: float = Field(10.0, gt=0, le=100, description="C_DIS (Table 5.4), 1/h")
    max_charge_C: float = Field(3.0, gt=0, le=100, description="C_CH (Table 5.4), 1/h")
    voltage_min_V: float = Field(270.3, gt=0, description="U_min terminal (Table 5.4), V")
    voltage_nominal_V: float = Field(360.0, gt=0, description="U_NOM (Table 5.4), V")
    voltage_max_V: float = Field(417.8, gt=0, description="U_max terminal = maximum OCV (Table 5.4), V")
    mass_kg_ref: float = Field(130.0, gt=0, description="pack mass at reference_capacity_Ah (Table 5.4), kg")
    specific_heat_J_per_kgK: float = Field(650.0, gt=0, description="c_p (Table 5.4), J/(kg K)")

    @model_validator(mode="after")
    def _check(self):
        if not self.voltage_min_V < self.voltage_nominal_V < self.voltage_max_V:
            raise ValueError("need voltage_min_V < voltage_nominal_V < voltage_max_V")
        return self


class SupercapConfig(_Strict):
    """Supercapacitor storage (thesis 6.3.3, Table 6.6), used when ``vehicle.storage: supercap``."""

    capacitance_F: float = Field(51.0, gt=0, le=1e5, description="C_SC, F")
    voltage_max_V: float = Field(340.0, gt=0, le=2000, description="U_max, V")
    resistance_ohm_ref: float = Field(0.0245, gt=0, le=10, description="R_SC at reference_capacitance_F, ohm")
    max_current_A: float = Field(700.0, gt=0, le=1e4, description="I_DIS = I_CH, A")
    mass_kg_ref: float = Field(384.0, gt=0, description="mass at reference_capacitance_F, kg")
    reference_capacitance_F: float = Field(51.0, gt=0, description="capacitance at which R and mass are given, F")


class EGUConfig(_Strict):
    max_power_kW: float = Field(160.0, gt=0, le=5000, description="P_EGU,max electrical, kW")
    efficiency_table: str = Field("egu_efficiency.csv", description="table power_fraction, efficiency (Fig. 5.6 b)")
    efficiency_scale: float = Field(1.0, gt=0, le=2, description="calibration factor on the efficiency curve")
    idle_fuel_fraction: float = Field(0.0095, ge=0, le=0.5, description="idle fuel rate / full-load fuel rate")
    fuel_density_kg_per_L: float = Field(0.832, gt=0.5, le=1.2, description="diesel density, kg/l")
    fuel_lhv_MJ_per_kg: float = Field(42.8, gt=10, le=60, description="diesel lower heating value, MJ/kg")
    mass_kg_ref: float = Field(440.0, gt=0, description="mass at reference_power_kW (Table 5.6), kg")
    reference_power_kW: float = Field(200.0, gt=0, description="reference size of Table 5.6, kW")


class AuxiliariesConfig(_Strict):
    power_kW: float = Field(10.0, ge=0, le=500, description="P_AUX constant (section 6.1), kW")


class MassReferenceConfig(_Strict):
    capacity_Ah: float = Field(40.0, gt=0, description="battery size at which body.mass_kg holds, Ah")
    egu_power_kW: float = Field(160.0, gt=0, description="EGU size at which body.mass_kg holds, kW")


class VehicleConfig(_Strict):
    name: str = Field("series_bus", description="vehicle name")
    description: str = ""
    body: BodyConfig = BodyConfig()
    drivetrain: DrivetrainConfig = DrivetrainConfig()
    motor: MotorConfig = MotorConfig()
    power_electronics: PowerElectronicsConfig = PowerElectronicsConfig()
    storage: Literal["battery", "supercap"] = Field("battery", description="electrical storage")
    battery: BatteryConfig = BatteryConfig()
    supercap: SupercapConfig = SupercapConfig()
    egu: EGUConfig = EGUConfig()
    auxiliaries: AuxiliariesConfig = AuxiliariesConfig()
    mass_reference: MassReferenceConfig = MassReferenceConfig()


# --------------------------------------------------------------------------- scenario
class CycleConfig(_Strict):
    name: str | list[str] = Field("braunschweig", description="bundled cycle name(s) or CSV path(s)")
    repetitions: int = Field(1, ge=1, le=1000, description="number of back-to-back repetitions of the cycle")
    dt_s: float = Field(1.0, gt=0, le=60, description="time step of the DP and resampling, s")
    missing: Literal["error", "skip"] = Field("error", description="what to do with a named cycle that is not found")

    @property
    def names(self) -> list[str]:
        return [self.name] if isinstance(self.name, str) else list(self.name)

    @field_validator("name")
    @classmethod
    def _nonempty(cls, v):
        if isinstance(v, list) and not v:
            raise ValueError("needs at least one cycle")
        return v


class ObjectiveConfig(_Strict):
    kind: Literal["fuel", "cost"] = Field("fuel", description="fuel: litres; cost: fuel + beta I^2/1e5 (eq. 6.4)")
    beta: float = Field(0.0, ge=0, le=1e3, description="weight of the battery-current term of eq. 6.4")


class SolverConfig(_Strict):
    method: Literal["idp", "dp"] = Field("idp", description="idp: iterative DP (4.1.2); dp: one pass")
    soc_step: float = Field(1e-3, gt=0, le=0.1, description="(initial) SOC grid spacing dSOC, -")
    current_step_A: float = Field(0.5, gt=0, le=100, description="battery-current grid spacing dI, A")
    current_step_C: float | None = Field(None, gt=0, le=1, description="dI as a C-rate (x capacity); overrides current_step_A")
    current_min_A: float | None = Field(None, description="lowest battery current (charge), A; null = -C_CH * C")
    current_max_A: float | None = Field(None, description="highest battery current (discharge), A; null = C_DIS * C")
    iterations: int = Field(5, ge=1, le=50, description="IDP passes (method idp)")
    reduction_factor: float = Field(0.5, gt=0, lt=1, description="IDP tube width reduction per pass")
    soc_final_tolerance: float = Field(2e-5, gt=0, le=0.1, description="hard band half-width of SOC_f")
    terminal: Literal["hard", "penalty"] = Field("hard", description="final-state constraint: band or penalty")
    terminal_penalty: float = Field(1e3, gt=0, description="litres per unit SOC^2 (terminal: penalty)")

    @model_validator(mode="after")
    def _check(self):
        lo, hi = self.current_min_A, self.current_max_A
        if lo is not None and hi is not None and not lo < hi:
            raise ValueError(f"current_min_A ({lo:g}) must be < current_max_A ({hi:g})")
        return self


class CostStudyConfig(_Strict):
    """Prices, operating hours and component lives of the cost study (thesis 6.4)."""

    hours_per_year: list[float] = Field(default_factory=lambda: [2000.0, 5000.0], description="operating hours h_op, h/year")
    life_years: float = Field(10.0, gt=0, le=50, description="vehicle life span, years")
    fuel_prices_EUR_per_L: list[float] = Field(default_factory=lambda: [1.0, 2.0, 3.0], description="c_fuel, EUR/l")
    battery_prices_EUR_per_kWh: list[float] = Field(default_factory=lambda: [200.0, 500.0, 1000.0], description="c_bat, EUR/kWh")
    calendric_life_years: float = Field(10.0, gt=0, le=50, description="calendric battery life (Table 6.10), years")
    cycle_life_full_dod: float = Field(1500.0, gt=0, description="full cycles to end of life at 100 % DoD (Fig. 6.18)")
    woehler_exponent: float = Field(1.5, gt=0, le=5, description="k of N(d) = N_100 d^-k (docs/aging.md)")
    brake_life_years: float = Field(3.0, gt=0, description="brake life without recuperation (6.4.3), years")
    brake_life_hours_per_year: float = Field(5000.0, gt=0, description="operating hours behind brake_life_years, h/year")
    brake_set_EUR: float = Field(5000.0, ge=0, description="c_comp,brake, EUR per brake set")

    @field_validator("hours_per_year", "fuel_prices_EUR_per_L", "battery_prices_EUR_per_kWh")
    @classmethod
    def _positive(cls, v):
        if not v or any(x <= 0 for x in v):
            raise ValueError("needs one or more values > 0")
        return v


class SizingConfig(_Strict):
    """Sizing of the energy sources (thesis 6.2): bisection on P_EGU,max for feasibility."""

    egu_power_min_kW: float = Field(1.0, gt=0, description="lower end of the bisection bracket, kW")
    egu_power_max_kW: float = Field(600.0, gt=0, description="upper end of the bisection bracket, kW")
    tolerance_kW: float = Field(0.5, gt=0, le=50, description="bisection tolerance on P_EGU,max, kW")
    egu_price_EUR_per_kW: float | None = Field(None, gt=0, description="component price for the cost-optimal pair")
    battery_price_EUR_per_kWh: float | None = Field(None, gt=0, description="component price for the cost-optimal pair")

    @model_validator(mode="after")
    def _check(self):
        if self.egu_power_min_kW >= self.egu_power_max_kW:
            raise ValueError("egu_power_min_kW must be < egu_power_max_kW")
        return self


class ThermalConfig(_Strict):
    """Battery thermal management (thesis 6.5, eq. 6.7-6.9)."""

    resistance_model: Literal["constant", "temperature"] = Field(
        "temperature", description="R_BAT constant at its 20 degC value, or Arrhenius in temperature (Fig. 6.25)")
    activation_energy_J_per_mol: float = Field(
        34700.0, ge=0, le=200e3, description="E_a of the Arrhenius resistance model, J/mol (docs/models.md)")
    cop: float = Field(2.0, gt=0, le=1e9, description="coefficient of performance of the cooling, eq. 6.9")
    cooling_powers_kW: list[float] = Field(default_factory=lambda: [0.0, 5.0, 10.0],
                                           description="cooling power grid P_COOL, kW (second control)")
    temperature_min_C: float = Field(20.0, ge=-40, le=80, description="lowest admissible battery temperature, degC")
    temperature_max_C: float = Field(30.0, ge=-40, le=80, description="highest admissible battery temperature, degC")
    temperature_step_K: float = Field(1.0, gt=0, le=20, description="temperature grid spacing, K")
    temperature0_C: float = Field(25.0, ge=-40, le=80, description="initial battery temperature, degC")
    temperature_final_C: float | None = Field(25.0, ge=-40, le=80, description="final battery temperature, degC (null: free)")
    temperature_final_tol_K: float = Field(1.0, ge=0, le=20, description="half-width of the final temperature band, K")

    @model_validator(mode="after")
    def _check(self):
        if not self.temperature_min_C < self.temperature_max_C:
            raise ValueError("temperature_min_C must be < temperature_max_C")
        for name in ("temperature0_C", "temperature_final_C"):
            v = getattr(self, name)
            if v is not None and not self.temperature_min_C <= v <= self.temperature_max_C:
                raise ValueError(f"{name} = {v} outside [temperature_min_C, temperature_max_C]")
        if not self.cooling_powers_kW or any(v < 0 for v in self.cooling_powers_kW):
            raise ValueError("cooling_powers_kW needs one or more values >= 0")
        return self


class StartStopConfig(_Strict):
    """Engine start/stop with a minimum idle time (thesis 6.6, Table 6.16)."""

    t_idle_min_s: float = Field(0.0, ge=0, le=3600, description="minimum idle time t_idle,min before the engine stops, s")
    engine_final: Literal["stopped", "any"] = Field("stopped", description="engine state at the end of the cycle (thesis: stopped, x_ice,f = 0)")
    surplus_W: float | None = Field(
        None, ge=0, le=20e3,
        description="battery power beyond the demand that may be dissipated so that 'EGU off' is reachable on the "
                    "current grid, W (null: one current step times the maximum OCV)")


class MotorSizingConfig(_Strict):
    """Sizing of the traction motors (thesis 6.3): S2 bisection on M_max, then S1 on M_cont."""

    min_capacitance: bool = Field(False, description="supercap: bisect the smallest capacitance first (Table 6.8)")
    capacitance_lo_F: float = Field(1.0, gt=0, description="lower end of the capacitance bisection, F")
    capacitance_hi_F: float = Field(200.0, gt=0, description="upper end of the capacitance bisection, F")
    capacitance_tolerance_F: float = Field(0.1, gt=0, description="capacitance bisection tolerance, F")
    voltage_dependent: bool = Field(False, description="envelope at the storage's terminal voltage along the trajectory")
    overload_factor: float = Field(1.5, ge=1, le=5, description="c_ov = M_max / M_cont during the S2 search")
    max_overload_factor: float = Field(3.0, ge=1, le=5, description="largest c_ov the S1 search may reach (M_cont >= M_max / this)")
    m_max_lo_Nm: float = Field(50.0, gt=0, description="lower end of the S2 bisection bracket, Nm")
    m_max_hi_Nm: float = Field(3000.0, gt=0, description="upper end of the S2 bisection bracket, Nm")
    tolerance_Nm: float = Field(0.1, gt=0, le=50, description="bisection tolerance of both torques, Nm")
    voltage_iterations: int = Field(4, ge=1, le=20, description="fixed-point iterations of the terminal-voltage envelope")
    gear2_factor: float = Field(1.0, ge=1, le=5, description="second gear ratio / first (1: single-speed drivetrain)")

    @model_validator(mode="after")
    def _check(self):
        if self.m_max_lo_Nm >= self.m_max_hi_Nm:
            raise ValueError("m_max_lo_Nm must be < m_max_hi_Nm")
        return self


class StudyConfig(_Strict):
    kind: Literal["reference", "periodic", "cost_optimal", "sizing_sources", "thermal", "start_stop",
                  "sizing_motors"] = Field(
        "reference", description="which thesis study")
    costs: CostStudyConfig = CostStudyConfig()
    sizing: SizingConfig = SizingConfig()
    thermal: ThermalConfig = ThermalConfig()
    start_stop: StartStopConfig = StartStopConfig()
    motors: MotorSizingConfig = MotorSizingConfig()
    soc0: float = Field(0.85, ge=0, le=1, description="initial SOC")
    soc_final: float | None = Field(0.85, ge=0, le=1, description="final SOC (null: free, periodic study)")
    soc_min: float = Field(0.0, ge=0, lt=1, description="lowest admissible SOC")
    soc_max: float = Field(1.0, gt=0, le=1, description="highest admissible SOC")
    soc0_values: list[float] = Field(default_factory=lambda: [0.5, 0.7, 0.9], description="periodic study: initial SOCs")
    repetitions: int = Field(15, ge=1, le=100, description="periodic study: cycle repetitions")

    @model_validator(mode="after")
    def _check(self):
        if self.soc_min >= self.soc_max:
            raise ValueError("soc_min must be < soc_max")
        for v in [self.soc0, *self.soc0_values]:
            if not self.soc_min <= v <= self.soc_max:
                raise ValueError(f"initial SOC {v} outside [soc_min, soc_max]")
        return self


class OutputConfig(_Strict):
    dir: str | None = Field(None, description="output folder; default results/<scenario name>")
    figure_formats: list[Literal["png", "pdf", "svg"]] = Field(
        ["png", "pdf"], description="formats of every figure; PNG is always written (the report embeds it)")
    plots: bool = Field(True, description="write PNG figures")
    trajectories: bool = Field(True, description="write per-case trajectories")


class Scenario(_Strict):
    name: str = Field(..., pattern=r"^[A-Za-z0-9_.-]+$", description="scenario name (output folder name)")
    description: str = ""
    vehicle: VehicleConfig = VehicleConfig()
    cycle: CycleConfig = CycleConfig()
    objective: ObjectiveConfig = ObjectiveConfig()
    solver: SolverConfig = SolverConfig()
    study: StudyConfig = StudyConfig()
    output: OutputConfig = OutputConfig()
    sweep: dict[str, list[Any]] = Field(
        default_factory=dict,
        description="dotted parameter path -> list of values; cases are the cartesian product",
    )

    @field_validator("sweep")
    @classmethod
    def _sweep_lists(cls, v):
        for key, vals in v.items():
            if not vals:
                raise ValueError(f"sweep {key}: needs at least one value")
            if key.startswith("sweep"):
                raise ValueError(f"sweep {key}: cannot sweep the sweep block")
        return v
