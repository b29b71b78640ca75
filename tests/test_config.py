"""Tests of scenario loading (hevdp.config.loader / schema): error messages with file and
dotted path, --set overrides, base vehicle merge, YAML syntax errors, re-validation."""

from __future__ import annotations

from pathlib import Path

import pytest

from hevdp.config.loader import apply_overrides, load_scenario, load_vehicle, parse_override
from hevdp.config.schema import Scenario
from hevdp.errors import ConfigError, InputError

PROJECT = Path(__file__).resolve().parents[1]
BASE_VEHICLE = PROJECT / "configs" / "vehicles" / "series_bus.yaml"


def write(path: Path, text: str) -> Path:
    path.write_text(text)
    return path


@pytest.fixture
def scenario_file(tmp_path):
    """A scenario on the project's base vehicle with one vehicle override."""
    return write(tmp_path / "sc.yaml", f"""\
name: test_case
vehicle:
  base: {BASE_VEHICLE}
  battery:
    capacity_Ah: 60
solver:
  soc_step: 2.0e-3
""")


def test_reference_scenario_loads():
    ls = load_scenario(PROJECT / "configs" / "reference.yaml")
    sc = ls.scenario
    assert sc.name == "reference"
    assert sc.vehicle.battery.max_discharge_C == 12  # from the base vehicle file
    assert sc.solver.current_max_A is None and sc.solver.current_max_C is None  # the battery's 12C
    assert ls.base_dir == (PROJECT / "configs").resolve()


def test_base_vehicle_merge(scenario_file):
    sc = load_scenario(scenario_file).scenario
    assert sc.vehicle.battery.capacity_Ah == 60            # scenario overrides the base
    assert sc.vehicle.battery.cells_in_series == 96        # sibling key kept from the base
    assert sc.vehicle.battery.max_discharge_C == 12        # base value
    assert sc.vehicle.egu.max_power_kW == 160
    assert sc.solver.soc_step == pytest.approx(2e-3)
    v, _ = load_vehicle(BASE_VEHICLE)
    assert sc.vehicle.model_copy(update={"battery": v.battery}) == v


def test_unknown_key_names_file_path_and_suggestion(tmp_path):
    f = write(tmp_path / "typo.yaml", f"""\
name: t
vehicle:
  base: {BASE_VEHICLE}
  battery:
    capacty_Ah: 30
""")
    with pytest.raises(ConfigError) as ei:
        load_scenario(f)
    msg = str(ei.value)
    assert msg.startswith(f"{f}: vehicle.battery.capacty_Ah: unknown key")
    assert "did you mean 'capacity_Ah'?" in msg
    assert isinstance(ei.value, InputError)


def test_unknown_top_level_key(tmp_path):
    f = write(tmp_path / "top.yaml", "name: t\nsolverr:\n  soc_step: 1.0e-3\n")
    with pytest.raises(ConfigError) as ei:
        load_scenario(f)
    assert f"{f}: solverr: unknown key (did you mean 'solver'?)" in str(ei.value)


def test_unknown_key_in_base_vehicle_names_base_file(tmp_path):
    base = write(tmp_path / "veh.yaml", BASE_VEHICLE.read_text().replace("gear_ratio:", "gear_ratioo:"))
    f = write(tmp_path / "sc.yaml", "name: t\nvehicle:\n  base: veh.yaml\n")
    with pytest.raises(ConfigError) as ei:
        load_scenario(f)
    msg = str(ei.value)
    assert msg.startswith(f"{base.resolve()}: drivetrain.gear_ratioo: unknown key")
    assert "did you mean 'gear_ratio'?" in msg


def test_negative_capacity_message(tmp_path):
    f = write(tmp_path / "neg.yaml", "name: t\nvehicle:\n  battery:\n    capacity_Ah: -40\n")
    with pytest.raises(ConfigError) as ei:
        load_scenario(f)
    assert str(ei.value) == f"{f}: vehicle.battery.capacity_Ah: must be > 0, got -40"


def test_invalid_yaml_gives_line(tmp_path):
    f = write(tmp_path / "bad.yaml", "name: t\nsolver:\n  soc_step: 1.0e-3\n  iterations: [1,\n  x: 2\n")
    with pytest.raises(ConfigError) as ei:
        load_scenario(f)
    msg = str(ei.value)
    assert msg.startswith(f"{f}: line ")
    assert "not valid YAML" in msg
    line = int(msg.split("line ")[1].split(",")[0])
    assert 4 <= line <= 6


def test_missing_file(tmp_path):
    with pytest.raises(ConfigError, match="file not found"):
        load_scenario(tmp_path / "nope.yaml")


@pytest.mark.parametrize("text,parts,value", [
    ("solver.soc_step=0.002", ["solver", "soc_step"], 0.002),
    ("vehicle.battery.capacity_Ah=60", ["vehicle", "battery", "capacity_Ah"], 60),
    ("cycle.name=[manhattan, braunschweig]", ["cycle", "name"], ["manhattan", "braunschweig"]),
    ("study.soc_final=null", ["study", "soc_final"], None),
    ("output.plots=false", ["output", "plots"], False),
    ("description=a=b", ["description"], "a=b"),
])
def test_parse_override(text, parts, value):
    assert parse_override(text) == (parts, value)


@pytest.mark.parametrize("bad", ["solver.soc_step", "=3"])
def test_parse_override_errors(bad):
    with pytest.raises(ConfigError, match="--set"):
        parse_override(bad)


def test_load_scenario_with_overrides(scenario_file):
    ls = load_scenario(scenario_file, ["vehicle.battery.capacity_Ah=80", "solver.soc_step=5.0e-4",
                                       "vehicle.egu.max_power_kW=120",
                                       "study.soc_final=null", "solver.current_min_A=-1e2"])
    sc = ls.scenario
    assert sc.vehicle.battery.capacity_Ah == 80  # override beats the scenario's own value
    assert sc.solver.soc_step == pytest.approx(5e-4)
    assert sc.vehicle.egu.max_power_kW == 120
    assert sc.study.soc_final is None
    assert sc.solver.current_min_A == -100.0  # YAML 1.1 reads "-1e2" as a string: still a number
    assert sc.vehicle.battery.cells_in_series == 96  # base file still merged


def test_override_errors_are_validated(scenario_file):
    with pytest.raises(ConfigError) as ei:
        load_scenario(scenario_file, ["vehicle.battery.capacity_Ah=-5"])
    assert "vehicle.battery.capacity_Ah: must be > 0, got -5" in str(ei.value)
    assert "--set" in str(ei.value)
    with pytest.raises(ConfigError) as ei:
        load_scenario(scenario_file, ["solver.soc_stepp=1.0e-3"])
    assert "solver.soc_stepp: unknown key (did you mean 'soc_step'?)" in str(ei.value)
    with pytest.raises(ConfigError, match="not a mapping"):
        load_scenario(scenario_file, ["name.x=1"])


def test_apply_overrides_revalidates(scenario_file):
    sc = load_scenario(scenario_file).scenario
    sc2 = apply_overrides(sc, {"vehicle.battery.capacity_Ah": 100, "solver.iterations": 3})
    assert isinstance(sc2, Scenario)
    assert sc2.vehicle.battery.capacity_Ah == 100 and sc2.solver.iterations == 3
    assert sc.vehicle.battery.capacity_Ah == 60  # the original is untouched
    assert sc2.vehicle.battery.max_discharge_C == sc.vehicle.battery.max_discharge_C
    with pytest.raises(ConfigError) as ei:
        apply_overrides(sc, {"vehicle.battery.capacity_Ah": -1}, origin="sweep capacity")
    assert str(ei.value) == "sweep capacity: vehicle.battery.capacity_Ah: must be > 0, got -1"
    with pytest.raises(ConfigError, match="unknown key"):
        apply_overrides(sc, {"solver.iterationz": 3})
    with pytest.raises(ConfigError, match="soc_min must be < soc_max"):
        apply_overrides(sc, {"study.soc_min": 0.9, "study.soc_max": 0.5})


def test_cross_field_validation(tmp_path):
    f = write(tmp_path / "m.yaml", "name: t\nvehicle:\n  motor:\n    continuous_torque_Nm: 700\n")
    with pytest.raises(ConfigError) as ei:
        load_scenario(f)
    msg = str(ei.value)
    assert msg.startswith(f"{f}: vehicle.motor: ")
    assert "max_torque_Nm (600.0) must be >= continuous_torque_Nm (700.0)" in msg
