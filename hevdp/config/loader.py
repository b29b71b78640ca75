"""YAML loading: base vehicle files, dotted overrides, validation with file-and-path errors."""

from __future__ import annotations

import copy
import difflib
import os
import reprlib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml
from pydantic import BaseModel, ValidationError

from ..errors import ConfigError
from ..resources import bundled, bundled_config, list_bundled_configs, reference_vehicle_path
from .schema import ARCHITECTURES, Scenario, VehicleConfig, current_key, deep_merge, vehicle_model


@dataclass(frozen=True)
class LoadedScenario:
    scenario: Scenario
    path: Path            # the scenario file
    base_dir: Path        # folder against which relative table / cycle paths resolve

    def to_yaml(self) -> str:
        return dump_yaml(self.scenario)

    def __repr__(self) -> str:
        from ..reprs import describe, scenario_fields
        return describe("LoadedScenario", {**scenario_fields(self.scenario), "path": str(self.path)})

    def _repr_html_(self) -> str:
        from ..reprs import html_table, scenario_fields
        return html_table("hevdp.LoadedScenario", {**scenario_fields(self.scenario), "path": str(self.path)})


def dump_yaml(model: BaseModel) -> str:
    return yaml.safe_dump(model.model_dump(mode="json"), sort_keys=False, default_flow_style=None, width=1 << 30)  # no line wrapping


# Limits of a scenario / vehicle YAML file (docs/reliability.md): a scenario is a few hundred
# lines; these stop a small hostile file (an alias bomb) from exhausting memory and time.
MAX_FILE_BYTES = 1_000_000     # file size
MAX_NODES = 100_000            # values after alias expansion (each use of an alias counts in full)
MAX_ECHO_CHARS = 80            # an input value echoed in an error message is cut to this
MAX_ERROR_LINES = 20           # validation errors listed per message


class _LimitError(Exception):
    """A file beyond the limits above (caught in ``_read_yaml`` and given the file name)."""


def _check_expansion(root: yaml.Node | None) -> None:
    """Refuse a node graph that expands to more than MAX_NODES values or refers to itself.

    Sizes are memoised per node, so the check is linear in the size of the file, not of the
    expansion."""
    size: dict[int, int] = {}
    active: set[int] = set()

    def count(node: yaml.Node) -> int:
        key = id(node)
        if key in size:
            return size[key]
        if key in active:
            raise _LimitError(f"line {node.start_mark.line + 1}: a recursive alias (a value that contains itself)")
        active.add(key)
        if isinstance(node, yaml.SequenceNode):
            n = 1 + sum(count(c) for c in node.value)
        elif isinstance(node, yaml.MappingNode):
            n = 1 + sum(count(k) + count(v) for k, v in node.value)
        else:
            n = 1
        active.discard(key)
        if n > MAX_NODES:
            raise _LimitError(f"aliases expand this to more than {MAX_NODES} values "
                              f"(the limit of a scenario; an alias bomb?)")
        size[key] = n
        return n

    if root is not None:
        count(root)


class _Loader(yaml.SafeLoader):
    """SafeLoader that refuses duplicate keys and alias expansions beyond MAX_NODES."""

    def compose_document(self):
        node = super().compose_document()
        _check_expansion(node)
        return node

    def construct_mapping(self, node, deep=False):
        if isinstance(node, yaml.MappingNode):
            seen: dict = {}
            for key_node, _ in node.value:
                if key_node.tag == "tag:yaml.org,2002:merge":  # '<<' merges may be overridden
                    continue
                key = self.construct_object(key_node, deep=True)
                mark = key_node.start_mark
                try:
                    first = seen.get(key)
                except TypeError:  # an unhashable key: the base class reports it
                    continue
                if first is not None:
                    where = (f"line {first.line + 1} and line {mark.line + 1}" if first.line != mark.line else
                             f"line {mark.line + 1}, columns {first.column + 1} and {mark.column + 1}")
                    raise _LimitError(f"duplicate key {_short(key)!r} at {where} (the first would be dropped silently)")
                seen[key] = mark
        return super().construct_mapping(node, deep)


def _short(text: Any, limit: int = MAX_ECHO_CHARS) -> str:
    """``str(text)`` cut to ``limit`` characters (echoed input must not flood the terminal).
    Only the first characters of a huge value's text are built."""
    text = _repr(text) if isinstance(text, (list, dict, tuple)) else str(text)
    return text if len(text) <= limit else f"{text[:limit]}... ({len(text)} characters)"


shorten = _short   # the same cut for messages built elsewhere (a sweep case's origin and label)

_REPR = reprlib.Repr()
_REPR.maxstring = _REPR.maxother = MAX_ECHO_CHARS
_REPR.maxlevel, _REPR.maxlist, _REPR.maxdict = 3, 6, 6
_repr = _REPR.repr


def load_yaml_text(text: str, origin: str) -> Any:
    """YAML text parsed with the limits of scenario files (no duplicate keys, alias expansion
    within MAX_NODES); ConfigError naming ``origin`` otherwise."""
    try:
        return yaml.load(text, Loader=_Loader)  # noqa: S506 - a SafeLoader subclass
    except _LimitError as exc:
        raise ConfigError(f"{origin}: {exc}") from None
    except RecursionError:
        raise ConfigError(f"{origin}: nested too deeply") from None


def _read_yaml(path: Path, what: str = "") -> dict:
    """The mapping of a YAML file. ``what`` (e.g. "vehicle.base: ") prefixes the file errors."""
    if path.is_dir():
        raise ConfigError(f"{what}{path}: is a folder, not a file")
    if not path.is_file():
        raise ConfigError(f"{what}{path}: file not found")
    try:
        size = path.stat().st_size
        if size > MAX_FILE_BYTES:
            raise ConfigError(f"{what}{path}: {size} bytes, larger than the {MAX_FILE_BYTES} bytes a "
                              f"scenario file may have")
        raw = path.read_bytes()
    except OSError as exc:
        raise ConfigError(f"{what}{path}: cannot read ({exc.strerror or exc})") from None
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise ConfigError(f"{what}{path}: not a UTF-8 text file (byte 0x{raw[exc.start]:02x} at offset "
                          f"{exc.start}); save it as UTF-8") from None
    try:
        data = load_yaml_text(text, str(path))
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f"line {mark.line + 1}, column {mark.column + 1}: " if mark else ""
        raise ConfigError(f"{path}: {where}not valid YAML ({_short(getattr(exc, 'problem', exc), 200)})") from None
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: the top level must be a mapping of keys, got {type(data).__name__}")
    return data


def parse_override(text: str) -> tuple[list[str], Any]:
    """``dotted.key=value`` -> (["dotted", "key"], value parsed as YAML)."""
    if "=" not in text:
        raise ConfigError(f"--set {text}: expected dotted.key=value")
    key, raw = text.split("=", 1)
    parts = [p for p in key.strip().split(".") if p]
    if not parts:
        raise ConfigError(f"--set {text}: empty key")
    try:
        value = load_yaml_text(raw, f"--set {_short(text)}") if raw.strip() else ""
    except yaml.YAMLError:
        value = raw
    return parts, value


def set_dotted(data: dict, parts: list[str], value: Any, origin: str) -> None:
    key = ".".join(parts)
    current = current_key(key)
    if current != key:   # a renamed key sets its current name
        parts = current.split(".")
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
    if not isinstance(base, str) or not base.strip():
        raise ConfigError(f"{scenario_path}: vehicle.base: expected the path of a vehicle file, got {_short(repr(base))}")
    base_path = (scenario_path.parent / base).resolve()
    if not base_path.is_file() and not Path(base).is_absolute() and bundled("configs", base).is_file():
        base_path = bundled("configs", base)
    base_data = _read_yaml(base_path, what=f"{scenario_path}: vehicle.base: ")
    _validate(vehicle_model(base_data), base_data, base_path, prefix="")
    merged = deep_merge(base_data, {k: v for k, v in veh.items() if k != "base"})
    out = dict(raw)
    out["vehicle"] = merged
    return out


def _resolve_cycle_paths(raw: dict, base_dir: Path) -> None:
    """Cycle files given by a relative path (``cycle.name``, a sweep's ``cycle.name``) resolve
    against the scenario's folder, as ``vehicle.base`` and the map tables do, so the scenario
    means the same from any current folder. A path not found there is left as it is (the
    current folder, then the error naming it); a cycle name (``manhattan``) is looked up in
    the cycle search path when it runs."""
    from ..cycles import NAME_PATTERN

    def resolved(name):
        if not isinstance(name, str) or NAME_PATTERN.fullmatch(name) or Path(name).expanduser().is_absolute():
            return name
        candidate = base_dir / name
        return str(candidate.resolve()) if candidate.is_file() else name

    cycle = raw.get("cycle")
    if isinstance(cycle, dict) and "name" in cycle:
        cycle["name"] = [resolved(n) for n in cycle["name"]] if isinstance(cycle["name"], list) else resolved(cycle["name"])
    sweep = raw.get("sweep")
    if isinstance(sweep, dict) and isinstance(sweep.get("cycle.name"), list):
        sweep["cycle.name"] = [resolved(n) for n in sweep["cycle.name"]]


def _allowed_keys(model: type[BaseModel], loc: tuple) -> list[str]:
    """Field names of the sub-model at ``loc`` (for 'did you mean' hints; ``loc`` with the
    vehicle union's architecture tag, as pydantic reports it)."""
    cur: Any = model
    for part in loc[:-1]:
        if isinstance(part, int):
            continue
        if cur is None and part in ARCHITECTURES:   # the tag of the vehicle union
            cur = ARCHITECTURES[part]
            continue
        if cur is None:
            return []
        fields = getattr(cur, "model_fields", None)
        if not fields or part not in fields:
            return []
        ann = fields[part].annotation
        cur = ann if isinstance(ann, type) and issubclass(ann, BaseModel) else None
    return list(getattr(cur, "model_fields", {}).keys()) if cur is not None else []


def _without_tags(loc: tuple) -> tuple:
    """A validation error's location without the vehicle union's architecture tag
    (``vehicle.series.battery`` -> ``vehicle.battery``)."""
    return tuple(p for q, p in enumerate(loc) if not (q > 0 and loc[q - 1] == "vehicle" and p in ARCHITECTURES))


def _num(v) -> str:
    return f"{v:g}" if isinstance(v, (int, float)) else _short(v)


_MESSAGES = {
    "greater_than": lambda c: f"must be > {_num(c['gt'])}",
    "greater_than_equal": lambda c: f"must be >= {_num(c['ge'])}",
    "less_than": lambda c: f"must be < {_num(c['lt'])}",
    "less_than_equal": lambda c: f"must be <= {_num(c['le'])}",
}


def format_validation_error(exc: ValidationError, model: type[BaseModel], origin: Path | str, prefix: str = "") -> str:
    lines = []
    errors = exc.errors()
    for err in errors[:MAX_ERROR_LINES]:
        tagged = tuple(err["loc"])
        loc = _without_tags(tagged)
        dotted = prefix + ".".join(str(p) for p in loc) if loc else (prefix.rstrip(".") or "(top level)")
        etype = err["type"]
        ctx = err.get("ctx", {})
        if etype == "extra_forbidden":
            allowed = _allowed_keys(model, tagged)
            hint = difflib.get_close_matches(str(loc[-1]), allowed, n=1)
            msg = "unknown key" + (f" (did you mean {hint[0]!r}?)" if hint else "")
            if allowed:
                msg += f"; allowed: {', '.join(allowed)}"
        elif etype in _MESSAGES:
            msg = f"{_MESSAGES[etype](ctx)}, got {_num(err['input'])}"
        elif etype == "finite_number":
            msg = f"must be a finite number, got {_num(err['input'])}"
        elif etype == "union_tag_invalid":   # vehicle.architecture
            dotted += ".architecture"
            msg = f"unknown architecture {ctx.get('tag')!r}; known: {', '.join(ARCHITECTURES)}"
        elif etype == "missing":
            msg = "required key is missing"
        elif etype == "value_error":
            msg = str(ctx.get("error", err["msg"]))
        else:
            msg = f"{err['msg'][0].lower()}{err['msg'][1:]}, got {_short(_repr(err.get('input')))}"
        lines.append(f"{origin}: {dotted}: {msg}")
    if len(errors) > MAX_ERROR_LINES:
        lines.append(f"{origin}: ... and {len(errors) - MAX_ERROR_LINES} more errors")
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
    if not path.exists():
        names = ", ".join(p.stem for p in list_bundled_configs())
        raise ConfigError(f"{path}: file not found, and not a bundled scenario (bundled: {names})")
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
    _resolve_cycle_paths(raw, path.resolve().parent)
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
    data = _read_yaml(p)
    return _validate(vehicle_model(data), data, p), p.resolve().parent


def load_any(source: str | Path | Mapping | Scenario | LoadedScenario, overrides=None,
             *, base_dir: str | Path | None = None) -> LoadedScenario:
    """``hevdp.load_scenario``: a validated scenario from a YAML file, a bundled scenario's
    name (``"reference"``), a mapping (the YAML's structure) or a ``Scenario``. ``overrides``: ``{"dotted.key": value}``
    or ``["dotted.key=value", ...]`` (values parsed as YAML, like ``--set``). A mapping's
    relative paths (``vehicle.base``, tables, cycle files) resolve against ``base_dir``
    (default: the current folder). Bad input raises ``ConfigError`` naming the dotted key."""
    if not isinstance(source, (str, os.PathLike, Mapping, Scenario, LoadedScenario)):
        raise ConfigError(f"load_scenario: expected a YAML file, a bundled scenario's name, a mapping or a "
                          f"Scenario, got {type(source).__name__}")
    if not (overrides is None or isinstance(overrides, Mapping)
            or (isinstance(overrides, Sequence) and not isinstance(overrides, (str, bytes))
                and all(isinstance(t, str) for t in overrides))):
        raise ConfigError(f"load_scenario: overrides: expected {{'dotted.key': value}} or ['dotted.key=value', ...], "
                          f"got {type(overrides).__name__}")
    if isinstance(source, LoadedScenario):
        if not overrides:
            return source
        return load_scenario_data(source.scenario.model_dump(mode="json"), source.path, overrides)
    if isinstance(source, Scenario):
        source = source.model_dump(mode="json")
    if isinstance(source, Mapping):
        origin = Path(base_dir) / "<mapping>" if base_dir is not None else Path("<mapping>")
        return load_scenario_data(dict(source), origin, overrides)
    if isinstance(overrides, Mapping):
        ls = load_scenario(source)
        return load_scenario_data(ls.scenario.model_dump(mode="json"), ls.path, overrides)
    return load_scenario(source, list(overrides or []))
