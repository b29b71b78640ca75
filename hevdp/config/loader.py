"""YAML loading: base vehicle files, dotted overrides, validation with file-and-path errors."""

from __future__ import annotations

import copy
import difflib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml
from pydantic import BaseModel, ValidationError

from ..errors import ConfigError
from ..resources import bundled, bundled_config, reference_vehicle_path
from .schema import Scenario, VehicleConfig


@dataclass(frozen=True)
class LoadedScenario:
    scenario: Scenario
    path: Path            # the scenario file
    base_dir: Path        # folder against which relative table / cycle paths resolve

    def to_yaml(self) -> str:
        return dump_yaml(self.scenario)


def dump_yaml(model: BaseModel) -> str:
    return yaml.safe_dump(model.model_dump(mode="json"), sort_keys=False, default_flow_style=None, width=1 << 30)  # no line wrapping


def _read_yaml(path: Path) -> dict:
    if not path.is_file():
        raise ConfigError(f"{path}: file not found")
    try:
        data = yaml.safe_load(path.read_text())
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f"line {mark.line + 1}, column {mark.column + 1}: " if mark else ""
        raise ConfigError(f"{path}: {where}not valid YAML ({getattr(exc, 'problem', exc)})") from None
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: the top level must be a mapping of keys, got {type(data).__name__}")
    return data


def deep_merge(base: dict, over: dict) -> dict:
    out = copy.deepcopy(base)
    for key, val in over.items():
        if isinstance(val, dict) and isinstance(out.get(key), dict):
            out[key] = deep_merge(out[key], val)
        else:
            out[key] = copy.deepcopy(val)
    return out


def parse_override(text: str) -> tuple[list[str], Any]:
    """``dotted.key=value`` -> (["dotted", "key"], value parsed as YAML)."""
    if "=" not in text:
        raise ConfigError(f"--set {text}: expected dotted.key=value")
    key, raw = text.split("=", 1)
    parts = [p for p in key.strip().split(".") if p]
    if not parts:
        raise ConfigError(f"--set {text}: empty key")
    try:
        value = yaml.safe_load(raw) if raw.strip() else ""
    except yaml.YAMLError:
        value = raw
    return parts, value


def set_dotted(data: dict, parts: list[str], value: Any, origin: str) -> None:
    node = data
    for p in parts[:-1]:
        nxt = node.get(p)
        if nxt is None:
            nxt = node[p] = {}
        if not isinstance(nxt, dict):
            raise ConfigError(f"{origin}: {'.'.join(parts)}: {p} is not a mapping")
        node = nxt
    node[parts[-1]] = value


def _resolve_vehicle(raw: dict, scenario_path: Path) -> dict:
    """Merge ``vehicle.base`` (relative to the scenario's folder, else to the bundled
    ``configs/``) under the scenario's vehicle keys."""
    veh = raw.get("vehicle")
    if veh is None:
        return raw
    if not isinstance(veh, dict):
        raise ConfigError(f"{scenario_path}: vehicle: expected a mapping")
    base = veh.get("base")
    if base is None:
        return raw
    base_path = (scenario_path.parent / base).resolve()
    if not base_path.is_file() and not Path(base).is_absolute() and bundled("configs", base).is_file():
        base_path = bundled("configs", base)
    base_data = _read_yaml(base_path)
    _validate(VehicleConfig, base_data, base_path, prefix="")
    merged = deep_merge(base_data, {k: v for k, v in veh.items() if k != "base"})
    out = dict(raw)
    out["vehicle"] = merged
    return out


def _allowed_keys(model: type[BaseModel], loc: tuple) -> list[str]:
    """Field names of the sub-model at ``loc`` (for 'did you mean' hints)."""
    cur: Any = model
    for part in loc[:-1]:
        if isinstance(part, int):
            continue
        fields = getattr(cur, "model_fields", None)
        if not fields or part not in fields:
            return []
        ann = fields[part].annotation
        cur = ann if isinstance(ann, type) and issubclass(ann, BaseModel) else None
        if cur is None:
            return []
    return list(getattr(cur, "model_fields", {}).keys())


def _num(v) -> str:
    return f"{v:g}" if isinstance(v, (int, float)) else str(v)


_MESSAGES = {
    "greater_than": lambda c: f"must be > {_num(c['gt'])}",
    "greater_than_equal": lambda c: f"must be >= {_num(c['ge'])}",
    "less_than": lambda c: f"must be < {_num(c['lt'])}",
    "less_than_equal": lambda c: f"must be <= {_num(c['le'])}",
}


def format_validation_error(exc: ValidationError, model: type[BaseModel], origin: Path | str, prefix: str = "") -> str:
    lines = []
    for err in exc.errors():
        loc = tuple(err["loc"])
        dotted = prefix + ".".join(str(p) for p in loc) if loc else (prefix.rstrip(".") or "(top level)")
        etype = err["type"]
        ctx = err.get("ctx", {})
        if etype == "extra_forbidden":
            allowed = _allowed_keys(model, loc)
            hint = difflib.get_close_matches(str(loc[-1]), allowed, n=1)
            msg = "unknown key" + (f" (did you mean {hint[0]!r}?)" if hint else "")
            if allowed:
                msg += f"; allowed: {', '.join(allowed)}"
        elif etype in _MESSAGES:
            msg = f"{_MESSAGES[etype](ctx)}, got {_num(err['input'])}"
        elif etype == "missing":
            msg = "required key is missing"
        elif etype == "value_error":
            msg = str(ctx.get("error", err["msg"]))
        else:
            msg = f"{err['msg'][0].lower()}{err['msg'][1:]}, got {err.get('input')!r}"
        lines.append(f"{origin}: {dotted}: {msg}")
    return "\n".join(lines)


def _validate(model: type[BaseModel], data: dict, origin: Path | str, prefix: str = "") -> BaseModel:
    try:
        return model.model_validate(data)
    except ValidationError as exc:
        raise ConfigError(format_validation_error(exc, model, origin, prefix)) from None


def load_scenario(path: str | Path, overrides: list[str] | None = None) -> LoadedScenario:
    """Read, merge the vehicle base file, apply ``--set`` overrides, validate. A name that is
    not a file but a bundled scenario (``reference``) loads that one."""
    path = Path(path)
    if not path.is_file() and bundled_config(str(path)) is not None:
        path = bundled_config(str(path))
    return load_scenario_data(_read_yaml(path), path, overrides)


def load_scenario_data(raw: dict, path: str | Path, overrides: list[str] | dict[str, Any] | None = None) -> LoadedScenario:
    """A scenario from a mapping; ``path`` is the file it stands for (errors name it, relative
    ``vehicle.base``, table and cycle paths resolve against its folder). ``overrides``: dotted
    ``key=value`` texts (values parsed as YAML) or a mapping of dotted keys to values."""
    path = Path(path)
    if not isinstance(raw, dict):
        raise ConfigError(f"{path}: the top level must be a mapping of keys, got {type(raw).__name__}")
    raw = _resolve_vehicle(copy.deepcopy(raw), path)
    if isinstance(overrides, dict):
        items = [(str(k).split("."), v, f"override {k}={v!r}") for k, v in overrides.items()]
    else:
        items = [(*parse_override(t), f"--set {t}") for t in overrides or []]
    for parts, value, where in items:
        if parts[0] == "sweep" and len(parts) > 2:  # sweep keys are dotted paths themselves
            parts = ["sweep", ".".join(parts[1:])]
        set_dotted(raw, parts, value, where)
    origin = (f"{path} (with {'' if isinstance(overrides, dict) else '--set '}overrides)") if overrides else path
    scenario = _validate(Scenario, raw, origin)
    return LoadedScenario(scenario, path.resolve(), path.resolve().parent)


def apply_overrides(scenario: Scenario, assignments: dict[str, Any], origin: str = "sweep") -> Scenario:
    """A copy of a validated scenario with dotted assignments applied and re-validated."""
    raw = scenario.model_dump(mode="json")
    for key, value in assignments.items():
        set_dotted(raw, key.split("."), value, origin)
    return _validate(Scenario, raw, origin)


def default_vehicle_path() -> Path:
    """The packaged reference bus (``configs/vehicles/series_bus.yaml``)."""
    return reference_vehicle_path()


def load_vehicle(path: str | Path | None = None) -> tuple[VehicleConfig, Path]:
    p = Path(path) if path else default_vehicle_path()
    return _validate(VehicleConfig, _read_yaml(p), p), p.resolve().parent
