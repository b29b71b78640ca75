"""Scenario schema (pydantic v2). Every field carries its unit in its name or description and
a valid range; unknown keys are errors."""

from __future__ import annotations

import copy
import re
from functools import lru_cache
from typing import Annotated, Any, ClassVar, Literal, TypeVar, Union

import yaml

from pydantic import AfterValidator, BaseModel, ConfigDict, Discriminator, Field, Tag, field_validator, model_validator

from ..errors import warn_user
from .studies import KINDS


def deep_merge(base: dict, over: dict) -> dict:
    """``base`` with ``over`` merged in, mapping by mapping (copies; ``over`` wins)."""
    out = copy.deepcopy(base)
    for key, val in over.items():
        if isinstance(val, dict) and isinstance(out.get(key), dict):
            out[key] = deep_merge(out[key], val)
        else:
            out[key] = copy.deepcopy(val)
    return out


class _Strict(BaseModel):
    # allow_inf_nan=False: no float field takes inf or NaN (YAML .inf / .nan); none of them needs
    # it (an open limit is written null, e.g. solver.current_max_A), docs/reliability.md
    model_config = ConfigDict(extra="forbid", frozen=True, validate_default=True, allow_inf_nan=False)


# --------------------------------------------------------------------------- vehicle
class BodyConfig(_Strict):
    mass_kg: float = Field(gt=0, le=1e5, description="total mass at the mass-reference sizes (Table 5.1), kg")
    drag_coefficient: float = Field(gt=0, le=3, description="c_w (Table 5.1)")
    frontal_area_m2: float = Field(gt=0, le=30, description="A (Table 5.1), m^2")
    rolling_resistance: float = Field(ge=0, le=0.1, description="f_r (Table 5.2)")
    air_density_kg_m3: float = Field(gt=0, le=2, description="air density, kg/m^3 (assumption)")
    rotating_mass_factor: float = Field(ge=1, le=2, description="equivalent-mass factor for rotating inertia")
    max_speed_kmh: float = Field(gt=0, le=300, description="v_max (Table 5.1), km/h")


class DrivetrainConfig(_Strict):
    gear_ratio: float = Field(gt=0, le=100, description="i_g (Table 5.2, eq. 5.1)")
    gear_efficiency: float = Field(gt=0, le=1, description="eta_g (Table 5.2)")
    wheel_radius_m: float = Field(gt=0, le=2, description="r (Table 5.2), m")


class MotorConfig(_Strict):
    count: int = Field(ge=1, le=8, description="N_EM (Table 5.3)")
    loss_map: str = Field(description="S1 loss-map table (speed_rpm, torque_Nm, loss_W)")
    loss_map_continuous_torque_Nm: float = Field(gt=0, description="continuous torque of the mapped machine, Nm")
    continuous_torque_Nm: float = Field(gt=0, le=5000, description="M_cont,max (Table 5.3), Nm")
    max_torque_Nm: float = Field(gt=0, le=20000, description="S2 (overload) torque M_max, Nm")
    corner_speed_rpm: float = Field(gt=0, description="n_cor (Table 5.3), rpm")
    max_speed_rpm: float = Field(gt=0, le=50000, description="n_max (Table 5.3), rpm")
    voltage_drop_share: float = Field(ge=0, lt=1, description="electrical share of rated losses, dU/U (6.3.1)")
    nominal_voltage_V: float = Field(gt=0, le=2000, description="U_NOM of the voltage-dependent envelope (Table 6.3), V")

    @model_validator(mode="after")
    def _check(self):
        if self.max_torque_Nm < self.continuous_torque_Nm:
            raise ValueError(f"max_torque_Nm ({self.max_torque_Nm}) must be >= continuous_torque_Nm ({self.continuous_torque_Nm})")
        if self.corner_speed_rpm >= self.max_speed_rpm:
            raise ValueError("corner_speed_rpm must be < max_speed_rpm")
        return self


class PowerElectronicsConfig(_Strict):
    efficiency_table: str = Field(description="table power_fraction, efficiency (Fig. 5.5)")
    max_power_kW: float = Field(gt=0, le=5000, description="P_PE,max per motor (Table 5.5), kW")


class BatteryConfig(_Strict):
    capacity_Ah: float = Field(gt=0, le=2000, description="C_BAT (Table 5.4), Ah")
    cells_in_series: int = Field(ge=1, le=1000, description="N_CELLS (Table 5.4)")
    ocv_table: str = Field(description="cell OCV table soc, ocv_V")
    resistance_ohm_ref: float = Field(gt=0, le=10, description="pack resistance at reference_capacity_Ah, ohm (Table 5.4)")
    reference_capacity_Ah: float = Field(gt=0, description="capacity at which resistance and mass are given, Ah")
    max_discharge_C: float = Field(gt=0, le=100, description="C_DIS (Table 5.4), 1/h")
    max_charge_C: float = Field(gt=0, le=100, description="C_CH (Table 5.4), 1/h")
    voltage_min_V: float = Field(gt=0, description="U_min terminal (Table 5.4), V")
    voltage_nominal_V: float = Field(gt=0, description="U_NOM (Table 5.4), V")
    voltage_max_V: float = Field(gt=0, description="U_max terminal = maximum OCV (Table 5.4), V")
    mass_kg_ref: float = Field(gt=0, le=1e5, description="pack mass at reference_capacity_Ah (Table 5.4), kg")
    specific_heat_J_per_kgK: float = Field(gt=0, description="c_p (Table 5.4), J/(kg K)")

    @model_validator(mode="after")
    def _check(self):
        if not self.voltage_min_V < self.voltage_nominal_V < self.voltage_max_V:
            raise ValueError("need voltage_min_V < voltage_nominal_V < voltage_max_V")
        return self


class SupercapConfig(_Strict):
    """Supercapacitor storage (thesis 6.3.3, Table 6.6), used when ``vehicle.storage: supercap``."""

    capacitance_F: float = Field(gt=0, le=1e5, description="C_SC, F")
    voltage_max_V: float = Field(gt=0, le=2000, description="U_max, V")
    resistance_ohm_ref: float = Field(gt=0, le=10, description="R_SC at reference_capacitance_F, ohm")
    max_current_A: float = Field(gt=0, le=1e4, description="I_DIS = I_CH, A")
    mass_kg_ref: float = Field(gt=0, le=1e5, description="mass at reference_capacitance_F, kg")
    reference_capacitance_F: float = Field(gt=0, description="capacitance at which R and mass are given, F")


class EGUConfig(_Strict):
    max_power_kW: float = Field(gt=0, le=5000, description="P_EGU,max electrical, kW")
    efficiency_table: str = Field(description="table power_fraction, efficiency (Fig. 5.6 b)")
    efficiency_scale: float = Field(gt=0, le=2, description="calibration factor on the efficiency curve")
    idle_fuel_fraction: float = Field(ge=0, le=0.5, description="idle fuel rate / full-load fuel rate")
    fuel_density_kg_per_L: float = Field(gt=0.5, le=1.2, description="diesel density, kg/l")
    fuel_lhv_MJ_per_kg: float = Field(gt=10, le=60, description="diesel lower heating value, MJ/kg")
    mass_kg_ref: float = Field(gt=0, le=1e5, description="mass at reference_power_kW (Table 5.6), kg")
    reference_power_kW: float = Field(gt=0, description="reference size of Table 5.6, kW")


class AuxiliariesConfig(_Strict):
    power_kW: float = Field(ge=0, le=500, description="P_AUX constant (section 6.1), kW")


class MassReferenceConfig(_Strict):
    capacity_Ah: float = Field(gt=0, description="battery size at which body.mass_kg holds, Ah")
    egu_power_kW: float = Field(gt=0, description="EGU size at which body.mass_kg holds, kW")


@lru_cache(maxsize=1)
def reference_vehicle_data() -> dict:
    """The reference bus as written in the packaged vehicle file (``configs/vehicles/
    series_bus.yaml``): the one place where its values, and their sources, are given."""
    from ..resources import reference_vehicle_path

    path = reference_vehicle_path()
    data = yaml.safe_load(path.read_text(encoding="utf-8"))
    if not isinstance(data, dict):
        raise ValueError(f"{path}: the reference vehicle file must be a mapping")
    return data


class VehicleConfig(_Strict):
    """A series-hybrid vehicle (``architecture: series``, the default). Keys it does not give
    are the reference bus's (``reference_vehicle_data``): the component sections carry no
    default values of their own."""

    architecture: Literal["series"] = Field("series", description="vehicle architecture (docs/architectures.md)")
    name: str = Field(description="vehicle name")
    description: str = ""
    body: BodyConfig
    drivetrain: DrivetrainConfig
    motor: MotorConfig
    power_electronics: PowerElectronicsConfig
    storage: Literal["battery", "supercap"] = Field(description="electrical storage: battery, or the supercap section")
    battery: BatteryConfig
    supercap: SupercapConfig
    egu: EGUConfig
    auxiliaries: AuxiliariesConfig
    mass_reference: MassReferenceConfig

    @model_validator(mode="before")
    @classmethod
    def _on_reference_bus(cls, data):
        if not isinstance(data, dict):
            return data
        return deep_merge(reference_vehicle_data(), data)


# --------------------------------------------------------------------------- parallel hybrid
class GearboxConfig(_Strict):
    ratios: list[float] = Field(description="gear ratios i_g, first gear first (docs/architectures.md)")
    final_drive_ratio: float = Field(gt=0, le=30, description="final drive (axle) ratio i_fd")
    efficiency: float = Field(gt=0, le=1, description="efficiency of gearbox and final drive, both directions")
    wheel_radius_m: float = Field(gt=0, le=2, description="r (Table 5.2), m")
    shift_cost_L: float = Field(0.0, ge=0, le=1, description="fuel equivalent of one gear change, l; > 0: the gear "
                                                               "becomes a DP state (docs/architectures.md)")

    @field_validator("ratios")
    @classmethod
    def _ratios(cls, v):
        if not 1 <= len(v) <= 16 or any(not 0 < r <= 50 for r in v):
            raise ValueError("needs 1 to 16 ratios, each in (0, 50]")
        if any(a <= b for a, b in zip(v, v[1:])):
            raise ValueError("ratios must decrease from first to last gear")
        return v


class EngineConfig(_Strict):
    fuel_map: str = Field(description="fuel-rate map (speed_rpm, torque_Nm, fuel_g_per_s) at the source size")
    max_torque_table: str = Field(description="full-load curve (speed_rpm, max_torque_Nm) at the source size")
    max_power_kW: float | None = Field(gt=0, le=5000, description="engine size, the maps scaled by fc_trq_scale "
                                                                 "(docs/maps.md, 5); null: the maps' own size, kW")
    idle_speed_rpm: float = Field(gt=0, le=5000, description="lowest engine speed with the clutch closed, rpm")
    max_speed_rpm: float = Field(gt=0, le=10000, description="highest engine speed, rpm")
    fuel_density_kg_per_L: float = Field(gt=0.5, le=1.2, description="diesel density, kg/l")
    fuel_lhv_MJ_per_kg: float = Field(gt=10, le=60, description="diesel lower heating value, MJ/kg")
    start_cost_L: float = Field(0.0, ge=0, le=1, description="fuel equivalent of one engine start, l; > 0: the engine "
                                                               "state becomes a DP state (idling vs stopping, docs/architectures.md)")

    @model_validator(mode="after")
    def _check(self):
        if self.idle_speed_rpm >= self.max_speed_rpm:
            raise ValueError("idle_speed_rpm must be < max_speed_rpm")
        return self


class MotorCouplingConfig(_Strict):
    ratio: float = Field(gt=0, le=20, description="machine speed / gearbox input speed, -")
    efficiency: float = Field(gt=0, le=1, description="efficiency of the reduction, both directions")


@lru_cache(maxsize=None)
def packaged_vehicle_data(file: str) -> dict:
    """A packaged vehicle file (``configs/vehicles/<file>``) as a mapping."""
    from ..resources import bundled

    path = bundled("configs", "vehicles", file)
    data = yaml.safe_load(path.read_text(encoding="utf-8"))
    if not isinstance(data, dict):
        raise ValueError(f"{path}: the vehicle file must be a mapping")
    return data


def on_series_bus(data, sections: tuple[str, ...], fuel_section: str, fuel_keys: dict[str, str], packaged: str):
    """A vehicle mapping of another architecture merged over its packaged file (``packaged``),
    merged in turn over the reference series bus's ``sections`` and, in ``fuel_section``, the
    series EGU's diesel (``fuel_keys``: key there -> EGU key)."""
    if not isinstance(data, dict):
        return data
    ref = reference_vehicle_data()
    shared = {k: ref[k] for k in sections if k in ref}
    egu = ref.get("egu", {})
    shared[fuel_section] = {k: egu[e] for k, e in fuel_keys.items() if e in egu}
    return deep_merge(deep_merge(shared, packaged_vehicle_data(packaged)), data)


PARALLEL_SHARED = ("body", "motor", "power_electronics", "battery", "auxiliaries")


class ParallelVehicleConfig(_Strict):
    """A parallel-hybrid bus (``architecture: parallel``, docs/architectures.md). Keys it does
    not give are the packaged parallel bus's, whose body, motor, power electronics, battery and
    auxiliaries are in turn the reference series bus's (the same battery by construction)."""

    architecture: Literal["parallel"] = Field(description="vehicle architecture (docs/architectures.md)")
    name: str = Field(description="vehicle name")
    description: str = ""
    body: BodyConfig
    gearbox: GearboxConfig
    engine: EngineConfig
    motor: MotorConfig
    motor_coupling: MotorCouplingConfig
    power_electronics: PowerElectronicsConfig
    battery: BatteryConfig
    auxiliaries: AuxiliariesConfig

    @model_validator(mode="before")
    @classmethod
    def _on_parallel_bus(cls, data):
        diesel = ("fuel_density_kg_per_L", "fuel_lhv_MJ_per_kg")   # the series bus's engine's fuel
        return on_series_bus(data, PARALLEL_SHARED, "engine", {k: k for k in diesel}, "parallel_bus.yaml")


# --------------------------------------------------------------------------- fuel-cell hybrid
class FuelCellConfig(_Strict):
    max_power_kW: float = Field(gt=0, le=5000, description="P_fc,max, net system power at the DC bus, kW")
    system_table: str = Field(description="table power_fraction, hydrogen_power_fraction (hydrogen LHV power / "
                                          "P_fc,max; docs/maps.md, 6), scaled to max_power_kW")
    hydrogen_lhv_MJ_per_kg: float = Field(gt=100, le=130, description="hydrogen lower heating value, MJ/kg")
    zero_power: Literal["shutdown", "idle"] = Field(description="at zero net power: shutdown (no hydrogen) or idle "
                                                           "(the table's zero-power rate)")
    diesel_density_kg_per_L: float = Field(gt=0.5, le=1.2, description="diesel density of the diesel equivalent, kg/l")
    diesel_lhv_MJ_per_kg: float = Field(gt=10, le=60, description="diesel lower heating value of the diesel "
                                                                  "equivalent, MJ/kg")


FUELCELL_SHARED = ("body", "drivetrain", "motor", "power_electronics", "battery", "auxiliaries")


class FuelCellVehicleConfig(_Strict):
    """A fuel-cell hybrid bus (``architecture: fuelcell``, docs/architectures.md): the series
    bus with a fuel-cell system in the EGU's place. Keys it does not give are the packaged
    fuel-cell bus's, whose body, drivetrain, motors, power electronics, battery and auxiliaries
    are the reference series bus's, and the diesel of its diesel equivalent the series EGU's."""

    architecture: Literal["fuelcell"] = Field(description="vehicle architecture (docs/architectures.md)")
    name: str = Field(description="vehicle name")
    description: str = ""
    body: BodyConfig
    drivetrain: DrivetrainConfig
    motor: MotorConfig
    power_electronics: PowerElectronicsConfig
    battery: BatteryConfig
    fuel_cell: FuelCellConfig
    auxiliaries: AuxiliariesConfig

    @model_validator(mode="before")
    @classmethod
    def _on_fuelcell_bus(cls, data):
        # the diesel equivalent is of the series bus's diesel
        return on_series_bus(data, FUELCELL_SHARED, "fuel_cell", {"diesel_density_kg_per_L": "fuel_density_kg_per_L",
                                                                  "diesel_lhv_MJ_per_kg": "fuel_lhv_MJ_per_kg"},
                             "fuelcell_bus.yaml")


def _architecture(v) -> str:
    if isinstance(v, dict):
        return str(v.get("architecture", "series"))
    return getattr(v, "architecture", "series")


ARCHITECTURES = {"series": VehicleConfig, "parallel": ParallelVehicleConfig, "fuelcell": FuelCellVehicleConfig}

AnyVehicleConfig = Annotated[Union[Annotated[VehicleConfig, Tag("series")],
                                   Annotated[ParallelVehicleConfig, Tag("parallel")],
                                   Annotated[FuelCellVehicleConfig, Tag("fuelcell")]],
                             Discriminator(_architecture)]


def vehicle_model(data) -> type[BaseModel]:
    """The config class of a vehicle mapping by its ``architecture`` key (default series)."""
    return ARCHITECTURES.get(_architecture(data), VehicleConfig)


# --------------------------------------------------------------------------- scenario
MAX_NAME_BYTES = 255   # a file name (one path component) on Linux, macOS and Windows file systems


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
        for n in [v] if isinstance(v, str) else v:   # a name no file system can hold (ENAMETOOLONG)
            long = [p for p in n.replace("\\", "/").split("/") if len(p.encode()) > MAX_NAME_BYTES]
            if long:
                raise ValueError(f"{long[0][:40]}... is {len(long[0].encode())} bytes long: a cycle name or a "
                                 f"part of its path has at most {MAX_NAME_BYTES}")
        return v


class ObjectiveConfig(_Strict):
    kind: Literal["fuel", "cost"] = Field("fuel", description="fuel: litres; cost: fuel + beta I^2/1e5 (eq. 6.4)")
    beta: float = Field(0.0, ge=0, le=1e3, description="weight of the battery-current term of eq. 6.4")


class SolverConfig(_Strict):
    method: Literal["idp", "dp"] = Field("idp", description="idp: iterative DP (4.1.2); dp: one pass")
    soc_step: float = Field(1e-3, gt=0, le=0.1, description="(initial) SOC grid spacing dSOC, -")
    current_step_A: float = Field(0.5, gt=0, le=100, description="battery-current grid spacing dI, A")
    current_step_C: float | None = Field(None, gt=0, le=1, description="dI as a C-rate (x capacity); overrides current_step_A")
    current_min_C: float | None = Field(
        None, ge=-100, le=100, description="lowest battery current of the grid as a C-rate (x capacity; negative: "
                                           "charge), 1/h; null: -vehicle.battery.max_charge_C")
    current_max_C: float | None = Field(
        None, ge=-100, le=100, description="highest battery current of the grid as a C-rate (x capacity), 1/h; "
                                           "null: vehicle.battery.max_discharge_C")
    current_min_A: float | None = Field(None, ge=-1e4, le=1e4, description="lowest battery current in amperes instead of current_min_C "
                                                          "(does not follow the capacity), A")
    current_max_A: float | None = Field(None, ge=-1e4, le=1e4, description="highest battery current in amperes instead of current_max_C "
                                                          "(does not follow the capacity), A")
    iterations: int = Field(5, ge=1, le=50, description="IDP passes (method idp)")
    reduction_factor: float = Field(0.5, gt=0, lt=1, description="IDP tube width reduction per pass")
    soc_final_tolerance: float = Field(2e-5, gt=0, le=0.1, description="hard band half-width of SOC_f")
    terminal: Literal["hard", "penalty"] = Field("hard", description="final-state constraint: band or penalty")
    terminal_penalty: float = Field(1e3, gt=0, description="litres per unit SOC^2 (terminal: penalty)")

    @model_validator(mode="after")
    def _check(self):
        for end in ("min", "max"):
            if getattr(self, f"current_{end}_A") is not None and getattr(self, f"current_{end}_C") is not None:
                raise ValueError(f"give current_{end}_A or current_{end}_C, not both")
        for unit in ("A", "C"):
            lo, hi = getattr(self, f"current_min_{unit}"), getattr(self, f"current_max_{unit}")
            if lo is not None and hi is not None and not lo < hi:
                raise ValueError(f"current_min_{unit} ({lo:g}) must be < current_max_{unit} ({hi:g})")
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


_WARNED: set[str] = set()   # old keys already warned about in this process (a sweep re-validates each case)


def _deprecated_key(old: str, new: str) -> None:
    if old not in _WARNED:
        _WARNED.add(old)
        warn_user(f"{old} is deprecated: it is now {new} (it sizes the engine and the fuel cell too); "
                  f"the old name is accepted for now")


class SizingConfig(_Strict):
    """Sizing of the energy source (thesis 6.2: the EGU of the series bus; the engine of the
    parallel bus, the fuel cell of the fuel-cell bus): bisection on its maximum power for
    feasibility."""

    # old names (they said EGU, but size every architecture's source) -> current; accepted
    # with a HevdpWarning, and hashed in their old spelling (hevdp.config.keys: the case ids
    # and scenario keys of existing output folders stay)
    RENAMED: ClassVar[dict[str, str]] = {"egu_power_min_kW": "source_power_min_kW",
                                         "egu_power_max_kW": "source_power_max_kW",
                                         "egu_price_EUR_per_kW": "source_price_EUR_per_kW"}

    source_power_min_kW: float = Field(1.0, gt=0, description="lower end of the bisection bracket of the source's power, kW")
    source_power_max_kW: float = Field(600.0, gt=0, description="upper end of the bisection bracket of the source's power, kW")
    tolerance_kW: float = Field(0.5, gt=0, le=50, description="bisection tolerance on the source's power, kW")
    source_price_EUR_per_kW: float | None = Field(None, gt=0, description="source price for the cost-optimal pair")
    battery_price_EUR_per_kWh: float | None = Field(None, gt=0, description="component price for the cost-optimal pair")

    @model_validator(mode="before")
    @classmethod
    def _old_names(cls, data):
        if not isinstance(data, dict) or not any(k in data for k in cls.RENAMED):
            return data
        data = dict(data)
        for old, new in cls.RENAMED.items():
            if old not in data:
                continue
            if new in data:
                raise ValueError(f"{old} and {new} both given ({old} is the old name of {new}; keep {new})")
            data[new] = data.pop(old)
            _deprecated_key(f"study.sizing.{old}", f"study.sizing.{new}")
        return data

    @model_validator(mode="after")
    def _check(self):
        if self.source_power_min_kW >= self.source_power_max_kW:
            raise ValueError("source_power_min_kW must be < source_power_max_kW")
        return self


RENAMED_KEYS = {f"study.sizing.{old}": f"study.sizing.{new}" for old, new in SizingConfig.RENAMED.items()}


def current_key(dotted: str) -> str:
    """A dotted key (``--set``, an override, a sweep's assignment) in its current spelling; an
    old name is accepted with a ``HevdpWarning``."""
    new = RENAMED_KEYS.get(dotted)
    if new is None:
        return dotted
    _deprecated_key(dotted, new)
    return new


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


STRATEGIES = ("thermostat", "power_follower", "ecms_const", "ecms_dis_ch", "ecms_dp", "aecms")


class ThermostatConfig(_Strict):
    """EGU on/off with SOC hysteresis at a fixed power (thesis 3.1, docs/causal.md)."""

    soc_on: float = Field(0.83, ge=0, le=1, description="the EGU starts when SOC falls below this, -")
    soc_off: float = Field(0.87, ge=0, le=1, description="the EGU stops when SOC rises above this, -")
    power_kW: float | None = Field(None, gt=0, description="EGU power while on, kW (null: its best-efficiency point)")

    @model_validator(mode="after")
    def _check(self):
        if not self.soc_on < self.soc_off:
            raise ValueError(f"soc_on ({self.soc_on:g}) must be < soc_off ({self.soc_off:g})")
        return self


class PowerFollowerConfig(_Strict):
    """EGU follows the electrical demand with a proportional SOC correction (thesis 3.1)."""

    soc_ref: float = Field(0.85, ge=0, le=1, description="SOC the correction steers to, -")
    gain_kW_per_percent: float = Field(5.0, ge=0, le=1e3, description="extra EGU power per % SOC below soc_ref, kW")
    min_power_kW: float = Field(10.0, ge=0, description="requests below this leave the EGU at zero power, kW")


class EcmsConfig(_Strict):
    """ECMS (eq. 3.32/3.34) and its bisection on s so that SOC_N = SOC_0 (a-causal tuning)."""

    s_min: float = Field(1.0, gt=0, le=100, description="lower end of the bisection bracket of s, -")
    s_max: float = Field(8.0, gt=0, le=100, description="upper end of the bisection bracket of s, -")
    soc_tolerance: float = Field(1e-3, gt=0, le=0.1, description="|SOC_N - SOC_0| the bisection must reach, -")
    max_iterations: int = Field(60, ge=1, le=200, description="bisection steps at most")
    eta_el: float = Field(0.9, gt=0, le=1, description="electrical path efficiency eta_EL of eq. 3.35/3.36 "
                                                        "(s_dis / s_ch = 1 / eta_EL^2), assumption (docs/causal.md)")

    @model_validator(mode="after")
    def _check(self):
        if not self.s_min < self.s_max:
            raise ValueError(f"s_min ({self.s_min:g}) must be < s_max ({self.s_max:g})")
        return self


class AecmsTerms(_Strict):
    """The SOC terms of adaptive ECMS, eq. 3.43-3.44: s(t) = s_0 p_p(SOC) p_i(SOC)."""

    soc_ref: float = Field(0.85, ge=0, le=1, description="SOC_ref of eq. 3.43, -")
    soc_min: float = Field(0.75, ge=0, lt=1, description="SOC_min of eq. 3.43 (scales the P-term), -")
    n_soc: int = Field(1, ge=0, le=10, description="order n_SOC of the P-term (exponent 2 n_SOC + 1)")
    soc_tol: float = Field(0.01, gt=0, le=1, description="SOC_tol of the I-term's tanh, -")

    @model_validator(mode="after")
    def _check_terms(self):
        if not self.soc_min < self.soc_ref:
            raise ValueError(f"soc_min ({self.soc_min:g}) must be < soc_ref ({self.soc_ref:g})")
        return self


class AecmsConfig(AecmsTerms):
    """Adaptive ECMS, eq. 3.43-3.44: s(t) = s_0 p_p(SOC) p_i(SOC)."""

    s0: float | None = Field(None, gt=0, le=100, description="initial/base equivalence factor s_0, - "
                                                              "(null: the ECMS optimum of each training cycle)")
    train_cycles: list[str] | None = Field(None, description="cycles whose constant-s optimum gives s_0 "
                                                              "(null: the case's own cycle)")

    @model_validator(mode="after")
    def _check(self):
        if self.train_cycles is not None and not self.train_cycles:
            raise ValueError("train_cycles needs one or more cycles (or null)")
        return self


def _some(v: list) -> list:
    if not v:
        raise ValueError("needs one or more strategies")
    return v


_S = TypeVar("_S")
Strategies = Annotated[list[_S], AfterValidator(_some)]   # Strategies[Literal[...]]: one or more of them


class CausalConfig(_Strict):
    """Causal operating strategies benchmarked against the DP optimum (thesis ch. 3, docs/causal.md)."""

    strategies: Strategies[Literal[STRATEGIES]] = Field(default_factory=lambda: list(STRATEGIES),
                                                  description="strategies to simulate")
    thermostat: ThermostatConfig = ThermostatConfig()
    power_follower: PowerFollowerConfig = PowerFollowerConfig()
    ecms: EcmsConfig = EcmsConfig()
    aecms: AecmsConfig = AecmsConfig()



REALTIME_STRATEGIES = ("sdp", "sdp_shortest_path", "mpc_preview", "mpc_forecast", "rules", "aecms")


def _increasing(v: list[float]) -> list[float]:
    if len(v) < 1 or any(b <= a for a, b in zip(v, v[1:])):
        raise ValueError("needs one or more edges in increasing order")
    return v


class MarkovConfig(_Strict):
    """The disturbance's Markov chain of the stochastic DP (thesis 4.2, eq. 4.9): its state is
    the bin of (speed, demand power), transitions counted over the training cycles' steps. A key
    left null takes ``hevdp.realtime.markov.MarkovSpec``'s default (docs/realtime.md)."""

    speed_edges_mps: list[float] | None = Field(None, description="inner edges of the speed bins, m/s")
    demand_edges_kW: list[float] | None = Field(None, description="inner edges of the demand-power bins "
                                                                  "(source + battery), kW")
    smoothing: float | None = Field(None, ge=0, le=1e6, description="pseudo-counts per row spread over unseen "
                                                                     "transitions to the same or a neighbouring speed bin")

    @field_validator("speed_edges_mps", "demand_edges_kW")
    @classmethod
    def _edges(cls, v):
        return None if v is None else _increasing(v)


class SdpConfig(_Strict):
    """The iteration of the stochastic DP (eq. 4.11). A key left null takes
    ``hevdp.realtime.sdp.SdpOptions``'s default (docs/realtime.md)."""

    gamma: float | None = Field(None, gt=0, le=1, description="discount factor gamma of eq. 4.11, in (0, 1] "
                                                                "(1: the shortest path only)")
    tol: float | None = Field(None, gt=0, le=1, description="sup-norm change of the cost-to-go that ends the "
                                                            "iteration, L")
    max_iter: int | None = Field(None, ge=1, le=1000000, description="sweeps at most")
    soc_nodes: int | None = Field(None, ge=3, le=10000, description="nodes of the policy's uniform SOC grid")
    soc_min: float | None = Field(None, ge=0, le=1, description="lower end of the policy's SOC window (null: "
                                                                "study.soc_min); below it the controller pays "
                                                                "a penalty, -")
    soc_max: float | None = Field(None, ge=0, le=1, description="upper end of the policy's SOC window (null: "
                                                                "study.soc_max), -")
    current_stride: int | None = Field(None, ge=1, le=1000, description="every n-th current of the case's grid is "
                                                                        "a control of the iteration")
    method: Literal["policy", "value"] | None = Field(None, description="policy: modified policy iteration; "
                                                                      "value: value iteration")
    terminal_s: float | None = Field(None, gt=0, le=100, description="shortest path: equivalence factor of the "
                                                                     "charge-balance cost at key-off (null: the mean "
                                                                     "DP price s(0) of the training cycles)")


class MpcConfig(_Strict):
    """DP over a receding horizon (thesis 3.3.2): at each step a DP over the next H s of a
    forecast demand, the first control applied. A key left null takes
    ``hevdp.realtime.mpc.MpcController``'s default (docs/realtime.md)."""

    horizons_s: list[float] = Field(default_factory=lambda: [10.0, 30.0, 60.0], description="horizons H, s")
    preview_horizons_s: list[float] | None = Field(None, description="horizons of mpc_preview, s (null: horizons_s); "
                                                                     "longer ones show the preview's approach to "
                                                                     "the optimum")
    forecasts: list[Literal["constant_speed", "markov"]] = Field(
        default_factory=lambda: ["constant_speed", "markov"],
        description="the causal forecasts of mpc_forecast, one row each (mpc_preview: the cycle itself); markov: the "
                    "expected demand of the training cycles' Markov chain")
    terminal: Literal["equivalence", "sdp"] = Field(
        "equivalence", description="terminal cost at the horizon's end: A-ECMS's s_0 (from the training cycles) "
                                   "times the battery energy used, or the discounted SDP's cost-to-go")
    soc_step: float | None = Field(None, gt=0, le=0.1, description="SOC grid spacing of each horizon's DP, - "
                                                                   "(null: solver.soc_step)")
    soc_window: float | None = Field(None, gt=0, le=1, description="half-width of the horizon's SOC grid around "
                                                                   "the present SOC, -")
    current_stride: int | None = Field(None, ge=1, le=1000, description="every n-th current of the grid is a "
                                                                        "control of the horizon's DP")

    @field_validator("horizons_s", "preview_horizons_s")
    @classmethod
    def _horizons(cls, v):
        if v is None:
            return v
        if not v or any(h <= 0 for h in v):
            raise ValueError("needs one or more horizons > 0")
        return v

    @field_validator("forecasts")
    @classmethod
    def _forecasts(cls, v):
        if not v:
            raise ValueError("needs one or more forecasts")
        return list(dict.fromkeys(v))


class RulesConfig(_Strict):
    """A look-up table current(SOC, v, P_DEM) of the DP optima of the training cycles (3.3.3).
    A key left null takes ``hevdp.realtime.rules.fit_rules``' default (docs/realtime.md)."""

    soc_step: float | None = Field(None, gt=0, le=1, description="SOC bin width, -")
    speed_step_mps: float | None = Field(None, gt=0, le=50, description="speed bin width, m/s")
    demand_step_kW: float | None = Field(None, gt=0, le=1e3, description="demand-power bin width, kW")


class RealtimeAecmsConfig(AecmsTerms):
    """The A-ECMS of eq. 3.43-3.44 as the baseline; s_0 from the training cycles."""


class RealtimeConfig(_Strict):
    """Real-time strategies from the optimum, trained on some cycles and tested on others
    (docs/realtime.md)."""

    strategies: Strategies[Literal[REALTIME_STRATEGIES]] = Field(default_factory=lambda: list(REALTIME_STRATEGIES),
                                                           description="strategies to train and test")
    split: Literal["leave_one_out", "fixed"] = Field(
        "leave_one_out", description="leave_one_out: each cycle of cycle.name tested, trained on the other cycles of "
                                     "train_cycles; fixed: trained on train_cycles, tested on cycle.name")
    train_cycles: list[str] | None = Field(None, description="the training cycles (leave_one_out: the pool, null: "
                                                             "cycle.name; fixed: required, none of cycle.name)")
    markov: MarkovConfig = MarkovConfig()
    sdp: SdpConfig = SdpConfig()
    shortest_path: SdpConfig = Field(SdpConfig(), description="the shortest-path SDP (key-off ends every trip: "
                                                              "gamma 1 allowed)")
    mpc: MpcConfig = MpcConfig()
    rules: RulesConfig = RulesConfig()
    ecms: EcmsConfig = EcmsConfig()
    aecms: RealtimeAecmsConfig = RealtimeAecmsConfig()

    @field_validator("train_cycles")
    @classmethod
    def _train(cls, v):
        if v is not None and not v:
            raise ValueError("the training set is empty: needs one or more cycles (or null: the cycles of cycle.name)")
        return v

    @model_validator(mode="after")
    def _fixed(self):
        if self.split == "fixed" and self.train_cycles is None:
            raise ValueError("train_cycles: split fixed needs the training set (the cycles to train on)")
        return self


class ArchitecturesConfig(_Strict):
    """Comparison of vehicle architectures at equal battery (docs/architectures.md)."""

    vehicles: list[str] = Field(default_factory=lambda: ["vehicles/series_bus.yaml", "vehicles/parallel_bus.yaml",
                                                         "vehicles/fuelcell_bus.yaml"],
                                description="vehicle files to compare (relative to the scenario or the bundled configs/), "
                                            "each with the scenario's battery")

    @field_validator("vehicles")
    @classmethod
    def _nonempty(cls, v):
        if not v:
            raise ValueError("needs one or more vehicle files")
        return v


class StudyConfig(_Strict):
    kind: Literal[KINDS] = Field("reference", description="which thesis study (hevdp.config.studies)")
    costs: CostStudyConfig = CostStudyConfig()
    sizing: SizingConfig = SizingConfig()
    thermal: ThermalConfig = ThermalConfig()
    start_stop: StartStopConfig = StartStopConfig()
    motors: MotorSizingConfig = MotorSizingConfig()
    causal: CausalConfig = CausalConfig()
    architectures: ArchitecturesConfig = ArchitecturesConfig()
    realtime: RealtimeConfig = RealtimeConfig()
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
        if self.soc_final is not None and not self.soc_min <= self.soc_final <= self.soc_max:
            raise ValueError(f"soc_final {self.soc_final:g} outside [soc_min, soc_max] = "
                             f"[{self.soc_min:g}, {self.soc_max:g}]")
        if self.kind == "causal":
            c = self.causal
            for key, v in (("thermostat.soc_on", c.thermostat.soc_on), ("thermostat.soc_off", c.thermostat.soc_off),
                           ("power_follower.soc_ref", c.power_follower.soc_ref), ("aecms.soc_ref", c.aecms.soc_ref)):
                if not self.soc_min <= v <= self.soc_max:
                    raise ValueError(f"study.causal.{key} = {v:g} outside the SOC window [soc_min, soc_max] = "
                                     f"[{self.soc_min:g}, {self.soc_max:g}]")
        if self.kind == "realtime" and not self.soc_min <= self.realtime.aecms.soc_ref <= self.soc_max:
            raise ValueError(f"study.realtime.aecms.soc_ref = {self.realtime.aecms.soc_ref:g} outside the SOC window "
                             f"[soc_min, soc_max] = [{self.soc_min:g}, {self.soc_max:g}]")
        return self


class OutputConfig(_Strict):
    dir: str | None = Field(None, description="output folder; default results/<scenario name>")
    figure_formats: list[Literal["png", "pdf", "svg"]] = Field(
        ["png", "pdf"], description="formats of every figure; PNG is always written (the report embeds it)")
    plots: bool = Field(True, description="write PNG figures")
    tables_dir: str | None = Field(
        None, description="a folder that also receives the study's tables (tables/*.md) once every case has "
                          "finished, each under the name of the thesis table it stands for (e.g. results/tables; "
                          "relative to the working directory)")


NAME_PATTERN = r"^[A-Za-z0-9_][A-Za-z0-9_.-]*$"


class Scenario(_Strict):
    name: str = Field(..., max_length=100, description="scenario name (output folder name)")
    description: str = ""
    vehicle: AnyVehicleConfig = Field(default_factory=lambda: VehicleConfig(),
                                      description="the vehicle (architecture series, parallel or fuelcell); keys not given "
                                                  "are the reference bus's")
    cycle: CycleConfig = CycleConfig()
    objective: ObjectiveConfig = ObjectiveConfig()
    solver: SolverConfig = SolverConfig()
    study: StudyConfig = StudyConfig()
    output: OutputConfig = OutputConfig()
    sweep: dict[str, list[Any]] = Field(
        default_factory=dict,
        description="dotted parameter path -> list of values; cases are the cartesian product",
    )

    @field_validator("name")
    @classmethod
    def _folder_name(cls, v):
        """The name is the default output folder results/<name>: one plain folder name."""
        if not re.fullmatch(NAME_PATTERN, v) or ".." in v:
            raise ValueError(f"{v!r} is not a valid name: use letters, digits, '_', '-' and '.', "
                             f"starting with a letter, digit or '_' and without '..' (it names the output folder)")
        return v

    @field_validator("sweep")
    @classmethod
    def _sweep_lists(cls, v):
        for key, vals in v.items():
            if not vals:
                raise ValueError(f"sweep {key}: needs at least one value")
            if key.startswith("sweep"):
                raise ValueError(f"sweep {key}: cannot sweep the sweep block")
        return v

    @property
    def cycle_names(self) -> list[str]:
        """The cycles the scenario's cases cover: its sweep's ``cycle.name`` values, else
        ``cycle.name``."""
        return list(self.sweep.get("cycle.name", self.cycle.names))
