"""Driving cycles: find, read, validate, resample, repeat, characterise and import speed traces,
and a scenario's cycles found (``resolve_cycles``).

A cycle is a speed trace over time, optionally with a road grade. Inside the package everything
is SI: time in s, speed in m/s, grade in percent. Supported input formats:

1. plain CSV: header ``time_s`` plus exactly one of ``speed_kmh``, ``speed_mps``, ``speed_mph``,
   optional ``grade_percent``; other columns are ignored;
2. DriveCAT / EPA schedule CSV: header ``"Test Time, secs","Target Speed, mph"``, possibly
   after a few description lines;
3. ADVISOR ``.mat`` files with the variable ``cyc_mph`` (N x 2: time in s, speed in mph),
   read with scipy (optional extra ``hevdp[mat]``); a trace that starts after 0 s gets a first
   sample at 0 s with its first speed, as ADVISOR's ``CYC_*.m`` files do;
4. FASTSim cycle CSV: header ``cycSecs,cycMps[,cycGrade,...]``, grade as a fraction (rise/run);
5. only when asked for (``fmt="kmh-list"``): a headerless list of speeds in km/h at 1 Hz from
   0 s, separated by blanks, tabs or newlines (the JRC ``wltp`` package's ``V_*.txt`` files).

Only regular files up to MAX_FILE_BYTES are read (a FIFO or a device is refused, not waited on).

Named cycles are ``NAME.csv`` files in the folders of :func:`cycle_search_path`.
Every bad input raises :class:`~hevdp.errors.CycleError` with a message naming the file.
"""

from __future__ import annotations

import csv
import functools
import io
import math
import os
import re
import stat
from dataclasses import dataclass, replace
from numbers import Integral, Real
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from hevdp import cycle_index
from hevdp.errors import CycleError
from hevdp.io.text import write_text_atomic
from hevdp.resources import bundled, user_data_dir

if TYPE_CHECKING:
    from hevdp.config.schema import Scenario

KMH_PER_MPS = 3.6
MPS_PER_MPH = 0.44704  # exact: 1609.344 m / 3600 s
IDLE_SPEED_KMH = 0.1  # a sample counts as idle below this speed
GRADE_LIMIT_PERCENT = 30.0
# Plausibility limits of a road vehicle's trace (docs/reliability.md): no road vehicle the model
# describes drives faster than 300 km/h (also the upper bound of vehicle.body.max_speed_kmh), and
# tyre-road friction (mu <= ~1 on dry asphalt) bounds traction and braking to about 1 g.
SPEED_LIMIT_KMH = 300.0
ACCEL_LIMIT_MPS2 = 10.0
TIME_TOL_S = 1e-6  # samples closer than this to the uniform grid count as on it
NAME_PATTERN = re.compile(r"[A-Za-z0-9_][A-Za-z0-9_-]*")  # no leading '-': not an option

TIME_COLUMN = "time_s"
GRADE_COLUMN = "grade_percent"
SPEED_COLUMNS = {"speed_kmh": ("km/h", 1.0 / KMH_PER_MPS), "speed_mps": ("m/s", 1.0),
                 "speed_mph": ("mph", MPS_PER_MPH)}  # column -> (unit label, factor to m/s)
DRIVECAT_TIME = "test time, secs"
DRIVECAT_SPEED = "target speed, mph"
MAT_VARIABLE = "cyc_mph"
FASTSIM_TIME, FASTSIM_SPEED, FASTSIM_GRADE = "cycsecs", "cycmps", "cycgrade"
MAX_FILE_BYTES = 64 * 1024 * 1024  # a 10 Hz trace of a whole day is ~20 MB as CSV


@dataclass(frozen=True)
class Cycle:
    """A driving cycle in SI units.

    ``time_s`` (s) starts at 0; after :func:`load_cycle` it is uniform with step ``dt_s``
    (a raw trace from :func:`read_cycle_file` may be non-uniform). ``speed_mps`` (m/s) and
    ``grade_percent`` (%, zeros when the file has no grade) have the same length.
    """

    name: str
    time_s: np.ndarray
    speed_mps: np.ndarray
    grade_percent: np.ndarray
    source: str

    @property
    def dt_s(self) -> float:
        """Sample step in s (the first step for a non-uniform raw trace)."""
        return float(self.time_s[1] - self.time_s[0])

    @property
    def n_samples(self) -> int:
        """Number of samples."""
        return int(self.time_s.size)


@dataclass(frozen=True)
class _Samples:
    """Samples as found in a file, before validation. Speed in the file's unit."""

    time: np.ndarray
    speed: np.ndarray
    grade: np.ndarray | None
    columns: tuple[str, str, str | None]  # time, speed, grade column names for messages
    speed_unit: str
    mps_per_unit: float
    where: list[str]  # per sample, e.g. "line 12"


@dataclass(frozen=True)
class _Layout:
    """Where the columns of a text file are (0-based field indices) and what they mean."""

    header_line: int  # 1-based
    names: tuple[str, str, str | None]
    indices: tuple[int, int, int | None]
    speed_unit: str
    mps_per_unit: float
    percent_per_grade_unit: float = 1.0   # FASTSim writes the grade as rise/run: 100


# ----------------------------------------------------------------------------- search path

def user_cycle_dir() -> Path:
    """The user's cycle folder: ``$HEVDP_HOME/cycles``, else ``cycles`` in the platform's user
    data folder (``~/.local/share/hevdp/cycles`` on Linux)."""
    return user_data_dir() / "cycles"


def _candidate_folders() -> list[Path]:
    """The folders of the search order, resolved and without duplicates, existing or not."""
    env = os.environ.get("HEVDP_CYCLE_PATH", "")
    candidates = [Path.cwd() / "cycles", bundled("cycles")]
    candidates += [Path(p).expanduser() for p in env.split(os.pathsep) if p]
    candidates.append(user_cycle_dir())
    found: list[Path] = []
    for folder in candidates:
        folder = folder.resolve()
        if folder not in found:
            found.append(folder)
    return found


def cycle_search_path() -> list[Path]:
    """Existing folders searched for named cycles, first match wins.

    Order: ``./cycles``, the project's bundled ``cycles/``, each folder of ``HEVDP_CYCLE_PATH``
    (``os.pathsep``-separated), then :func:`user_cycle_dir`. Duplicates are removed.
    """
    return [folder for folder in _candidate_folders() if folder.is_dir()]


def list_cycles() -> list[tuple[str, Path]]:
    """(name, file) of every ``NAME.csv`` in the search path, sorted by name.

    When a name occurs in several folders, the file in the earliest folder is listed.
    """
    first: dict[str, Path] = {}
    for folder in cycle_search_path():
        for file in sorted(folder.glob("*.csv")):
            if NAME_PATTERN.fullmatch(file.stem):
                first.setdefault(file.stem, file)
    return sorted(first.items())


def find_cycle(name_or_path: str) -> Path:
    """The file for a cycle: an existing file path as-is, else ``NAME.csv`` in the search path.

    A name that is not found as given is looked up as an alias of the cycle library
    (cycles/index.yaml) and then case-insensitively among the listed cycles.
    """
    path = Path(name_or_path).expanduser()
    if path.is_file():
        return path
    if not NAME_PATTERN.fullmatch(name_or_path):
        raise CycleError(f"{name_or_path}: no such file, and not a cycle name")
    folders = cycle_search_path()
    names = list(dict.fromkeys([name_or_path, cycle_index.resolve(name_or_path) or name_or_path]))
    for name in names:
        for folder in folders:
            if (folder / f"{name}.csv").is_file():
                return folder / f"{name}.csv"
    listed = list_cycles()
    for name in names:
        for stem, file in listed:
            if stem.lower() == name.lower():
                return file
    known = cycle_index.entry(name_or_path)
    if known is not None and not known.shipped:
        raise CycleError(f"cycle '{known.name}' is not shipped with hevdp (licence: "
                         f"{known.licence}); {known.recipe}")
    hints = cycle_index.suggest(name_or_path, [stem for stem, _ in listed])
    did_you_mean = f" Did you mean {' or '.join(hints)}?" if hints else ""
    searched = ", ".join(str(f) for f in folders) or "no existing folder"
    available = ", ".join(name for name, _ in listed) or "none"
    raise CycleError(
        f"unknown cycle '{name_or_path}': no {name_or_path}.csv in the search path "
        f"(searched: {searched}); available cycles: {available}. Add a folder with "
        f"HEVDP_CYCLE_PATH or import a file with `hevdp cycles import FILE --name NAME`."
        f"{did_you_mean}"
    )


def resolve_cycles(sc: Scenario, only: list[str] | None = None, warn=print) -> list[str]:
    """A scenario's cycle names (``Scenario.cycle_names``), restricted to ``only``, each found
    (``find_cycle``); a missing one is skipped with a warning where the scenario allows it
    (``cycle.missing: skip``), else a ``CycleError``."""
    names = sc.cycle_names
    if only:
        unknown = [n for n in only if n not in names]
        if unknown:
            raise CycleError(f"--cycle {', '.join(unknown)}: not in the scenario's cycles ({', '.join(names)})")
        names = [n for n in names if n in only]
    found = []
    for n in names:
        try:
            find_cycle(n)
            found.append(n)
        except CycleError as exc:
            if sc.cycle.missing == "skip":
                warn(f"skipping cycle {n}: {str(exc).splitlines()[0]}")
            else:
                raise
    if not found:
        raise CycleError(f"none of the cycles {', '.join(names)} was found")
    return found


# ----------------------------------------------------------------------------- reading

FORMATS = ("kmh-list",)   # formats read only when named; the others are recognised


def read_cycle_file(path: Path, name: str | None = None, fmt: str | None = None) -> Cycle:
    """Read and validate a cycle file (any supported format) without resampling.

    Time is shifted to start at 0 s; speed is converted to m/s. ``name`` defaults to the
    file name without extension. ``fmt="kmh-list"`` reads a headerless speed list (format 5),
    which cannot be told apart from other headerless text safely and so is never guessed.
    """
    path = Path(path)
    if fmt is not None and fmt not in FORMATS:
        raise CycleError(f"unknown cycle file format {fmt!r}; named formats: {', '.join(FORMATS)} "
                         f"(the others are recognised from the file)")
    data = _read_regular_file(path)
    if not data.strip():
        raise CycleError(f"{path}: file is empty")
    if fmt == "kmh-list":
        samples = _read_kmh_list(path, data)
    elif path.suffix.lower() == ".mat" or data.startswith(b"MATLAB"):
        samples = _read_mat(path, data)
    else:
        samples = _read_text(path, data)
    _validate(samples, path)
    return _to_cycle(samples, name or path.stem, path)


def _read_regular_file(path: Path) -> bytes:
    """The bytes of ``path`` (symlinks followed) if it is a regular file of at most
    MAX_FILE_BYTES; a FIFO, socket or device is refused before it is opened."""
    try:
        info = os.stat(path)
    except OSError as exc:
        raise CycleError(f"{path}: cannot read file ({exc.strerror or exc})") from exc
    if not stat.S_ISREG(info.st_mode):
        raise CycleError(f"{path}: not a regular file (a cycle is read from a file, not a "
                         f"device, pipe or folder)")
    if info.st_size > MAX_FILE_BYTES:
        raise CycleError(f"{path}: file is {info.st_size / 2**20:.0f} MiB, more than the "
                         f"{MAX_FILE_BYTES // 2**20} MiB a cycle file may have")
    try:
        with open(path, "rb") as f:
            data = f.read(MAX_FILE_BYTES + 1)
    except OSError as exc:
        raise CycleError(f"{path}: cannot read file ({exc.strerror or exc})") from exc
    if len(data) > MAX_FILE_BYTES:   # grew while being read
        raise CycleError(f"{path}: more than the {MAX_FILE_BYTES // 2**20} MiB a cycle file "
                         f"may have")
    return data


def _read_kmh_list(path: Path, data: bytes) -> _Samples:
    """Samples of a headerless whitespace-separated list of speeds in km/h at 1 Hz."""
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise CycleError(f"{path}: not a UTF-8 text file") from exc
    speeds, where = [], []
    for number, line in enumerate(text.splitlines(), 1):
        for field in line.split():
            try:
                speeds.append(float(field))
            except ValueError:
                raise CycleError(f"{path}: line {number}: {field!r} is not a number; a kmh-list "
                                 f"file holds only speeds in km/h") from None
            where.append(f"value {len(speeds)} (line {number})")
    speed = np.array(speeds)
    return _Samples(np.arange(speed.size, dtype=float), speed, None, ("(1 Hz)", "speed", None),
                    "km/h", 1.0 / KMH_PER_MPS, where)


def _read_text(path: Path, data: bytes) -> _Samples:
    """Samples of a plain or DriveCAT CSV file."""
    try:
        lines = data.decode("utf-8-sig").splitlines()
    except UnicodeDecodeError as exc:
        raise CycleError(f"{path}: not a UTF-8 text file and not a MATLAB .mat file") from exc
    layout = _find_layout(path, lines)
    rows = [(n, line) for n, line in enumerate(lines[layout.header_line:], layout.header_line + 1)
            if line.strip()]
    if not rows:
        raise CycleError(f"{path}: no data rows after the header (line {layout.header_line})")
    values = np.array([_parse_row(path, n, line, layout) for n, line in rows])
    grade = values[:, 2] * layout.percent_per_grade_unit if layout.indices[2] is not None else None
    return _Samples(values[:, 0], values[:, 1], grade, layout.names, layout.speed_unit,
                    layout.mps_per_unit, [f"line {n}" for n, _ in rows])


def _find_layout(path: Path, lines: list[str]) -> _Layout:
    """The column layout of the first header line (plain or DriveCAT); lines before it are
    skipped as descriptions."""
    for number, line in enumerate(lines, 1):
        fields = [f.strip() for f in next(csv.reader([line]), [])]
        keys = [" ".join(f.lower().split()) for f in fields]
        if TIME_COLUMN in keys:
            return _plain_layout(path, number, fields, keys)
        if DRIVECAT_TIME in keys and DRIVECAT_SPEED in keys:
            return _drivecat_layout(number, fields, keys)
        if FASTSIM_TIME in keys and FASTSIM_SPEED in keys:
            return _fastsim_layout(number, fields, keys)
    first = next((line.strip() for line in lines if line.strip()), "")
    raise CycleError(
        f"{path}: no header line found (first line: {first[:60]!r}); expected "
        f"`time_s,speed_kmh[,grade_percent]`, the DriveCAT header "
        f'`"Test Time, secs","Target Speed, mph"` or the FASTSim header `cycSecs,cycMps`'
    )


def _plain_layout(path: Path, number: int, fields: list[str], keys: list[str]) -> _Layout:
    """The layout of a plain ``time_s,speed_*[,grade_percent]`` header at line ``number``."""
    for key in (TIME_COLUMN, GRADE_COLUMN):
        if keys.count(key) > 1:
            raise CycleError(f"{path}: line {number}: column {key} appears twice")
    speeds = [k for k in keys if k in SPEED_COLUMNS]
    if not speeds:
        raise CycleError(f"{path}: line {number}: no speed column; expected one of "
                         f"{', '.join(SPEED_COLUMNS)}")
    if len(speeds) > 1:
        raise CycleError(f"{path}: line {number}: more than one speed column "
                         f"({', '.join(speeds)}); keep exactly one")
    speed = speeds[0]
    grade = keys.index(GRADE_COLUMN) if GRADE_COLUMN in keys else None
    names = (fields[keys.index(TIME_COLUMN)], fields[keys.index(speed)],
             None if grade is None else fields[grade])
    unit, factor = SPEED_COLUMNS[speed]
    return _Layout(number, names, (keys.index(TIME_COLUMN), keys.index(speed), grade),
                   unit, factor)


def _drivecat_layout(number: int, fields: list[str], keys: list[str]) -> _Layout:
    """The layout of a DriveCAT ``"Test Time, secs","Target Speed, mph"`` header at line
    ``number``."""
    time, speed = keys.index(DRIVECAT_TIME), keys.index(DRIVECAT_SPEED)
    names = (f'"{fields[time]}"', f'"{fields[speed]}"', None)
    return _Layout(number, names, (time, speed, None), "mph", MPS_PER_MPH)


def _fastsim_layout(number: int, fields: list[str], keys: list[str]) -> _Layout:
    """The layout of a FASTSim ``cycSecs,cycMps[,cycGrade]`` header at line ``number`` (speed in
    m/s, grade as a fraction)."""
    grade = keys.index(FASTSIM_GRADE) if FASTSIM_GRADE in keys else None
    indices = (keys.index(FASTSIM_TIME), keys.index(FASTSIM_SPEED), grade)
    names = tuple(None if i is None else fields[i] for i in indices)
    return _Layout(number, names, indices, "m/s", 1.0, percent_per_grade_unit=100.0)


def _parse_row(path: Path, number: int, line: str, layout: _Layout) -> list[float]:
    """The time, speed and (if present) grade values of data line ``number``."""
    fields = next(csv.reader([line]))
    used = [(i, col) for i, col in zip(layout.indices, layout.names) if i is not None]
    needed = max(i for i, _ in used) + 1
    if len(fields) < needed:
        raise CycleError(f"{path}: line {number}: expected at least {needed} fields, "
                         f"found {len(fields)}")
    values = []
    for index, column in used:
        text = fields[index].strip()
        try:
            values.append(float(text))
        except ValueError:
            what = "missing value" if not text else f"non-numeric value {text!r}"
            raise CycleError(f"{path}: line {number}: {what} in column {column}") from None
    return values


def _read_mat(path: Path, data: bytes) -> _Samples:
    """Samples of an ADVISOR ``.mat`` file (variable ``cyc_mph``: time in s, speed in mph)."""
    try:
        from scipy.io import loadmat
    except ImportError:
        raise CycleError(f"{path}: reading .mat files needs scipy: "
                         f"pip install hevdp[mat]") from None
    try:
        content = loadmat(io.BytesIO(data))   # the bytes already checked, not the path again
    except Exception as exc:  # scipy raises many types for damaged or unsupported files
        raise CycleError(f"{path}: cannot read as a MATLAB file "
                         f"({type(exc).__name__}: {exc})") from exc
    if MAT_VARIABLE not in content:
        found = ", ".join(k for k in content if not k.startswith("__")) or "none"
        raise CycleError(f"{path}: no variable {MAT_VARIABLE} (variables found: {found})")
    try:
        table = np.asarray(content[MAT_VARIABLE], dtype=float)
    except (TypeError, ValueError) as exc:
        raise CycleError(f"{path}: variable {MAT_VARIABLE} is not numeric") from exc
    if table.ndim != 2 or table.shape[1] != 2:
        raise CycleError(f"{path}: variable {MAT_VARIABLE} has shape "
                         f"{' x '.join(map(str, table.shape))}; expected N x 2 (time s, speed mph)")
    where = [f"row {i} of {MAT_VARIABLE}" for i in range(1, len(table) + 1)]
    if table.shape[0] and np.isfinite(table[0, 0]) and table[0, 0] > 0:
        table = np.vstack([[0.0, table[0, 1]], table])   # as ADVISOR's CYC_*.m files do
        where = [f"row 1 of {MAT_VARIABLE} (repeated at t = 0)"] + where
    columns = (f"{MAT_VARIABLE}[:, 0] (time)", f"{MAT_VARIABLE}[:, 1] (speed)", None)
    return _Samples(table[:, 0], table[:, 1], None, columns, "mph", MPS_PER_MPH, where)


# ----------------------------------------------------------------------------- validation

def _validate(s: _Samples, path: Path) -> None:
    """Raise CycleError for non-finite values, too few samples, negative speed, speed above
    SPEED_LIMIT_KMH, time that is not strictly increasing, acceleration or deceleration above
    ACCEL_LIMIT_MPS2 or grade outside ±GRADE_LIMIT_PERCENT."""
    if s.time.size == 0:
        raise CycleError(f"{path}: no data rows")
    arrays = [(s.time, s.columns[0]), (s.speed, s.columns[1])]
    if s.grade is not None:
        arrays.append((s.grade, s.columns[2]))
    for values, column in arrays:
        _check_finite(values, column, s.where, path)
    if s.time.size < 2:
        raise CycleError(f"{path}: only 1 sample ({s.where[0]}); a cycle needs at least 2")
    negative = np.flatnonzero(s.speed < 0)
    if negative.size:
        i = negative[0]
        raise CycleError(f"{path}: {s.where[i]}: speed is negative "
                         f"({s.speed[i]:g} {s.speed_unit})")
    fast = np.flatnonzero(s.speed * s.mps_per_unit * KMH_PER_MPS > SPEED_LIMIT_KMH)
    if fast.size:
        i = fast[0]
        raise CycleError(f"{path}: {s.where[i]}: speed {s.speed[i]:g} {s.speed_unit} is above "
                         f"{SPEED_LIMIT_KMH:g} km/h, the plausibility limit of a road vehicle")
    steps = np.flatnonzero(np.diff(s.time) <= 0)
    if steps.size:
        i = steps[0] + 1
        raise CycleError(f"{path}: time is not increasing at {s.where[i]} "
                         f"(t={float(s.time[i])} after t={float(s.time[i - 1])})")
    accel = np.diff(s.speed * s.mps_per_unit) / np.diff(s.time)
    steep = np.flatnonzero(np.abs(accel) > ACCEL_LIMIT_MPS2)
    if steep.size:
        i = steep[0] + 1
        what = "acceleration" if accel[i - 1] > 0 else "deceleration"
        raise CycleError(f"{path}: {s.where[i]}: {what} {abs(accel[i - 1]):.3g} m/s^2 from the previous "
                         f"sample is above {ACCEL_LIMIT_MPS2:g} m/s^2 (about 1 g, the tyre-road friction "
                         f"limit of a road vehicle)")
    if s.grade is not None:
        steep = np.flatnonzero(np.abs(s.grade) > GRADE_LIMIT_PERCENT)
        if steep.size:
            i = steep[0]
            raise CycleError(f"{path}: {s.where[i]}: grade {s.grade[i]:g} % is outside "
                             f"[-{GRADE_LIMIT_PERCENT:g}, {GRADE_LIMIT_PERCENT:g}] %")


def _check_finite(values: np.ndarray, column: str, where: list[str], path: Path) -> None:
    """Raise CycleError at the first NaN or infinite value of ``column``."""
    bad = np.flatnonzero(~np.isfinite(values))
    if bad.size:
        i = bad[0]
        what = "NaN" if math.isnan(values[i]) else "infinite value"
        raise CycleError(f"{path}: {what} in column {column} at {where[i]}")


def _to_cycle(s: _Samples, name: str, path: Path) -> Cycle:
    """A Cycle in SI units from validated samples, time shifted to start at 0 s."""
    grade = np.zeros_like(s.time) if s.grade is None else s.grade.astype(float)
    return Cycle(name=name, time_s=s.time - s.time[0], speed_mps=s.speed * s.mps_per_unit,
                 grade_percent=grade, source=str(path))


# ----------------------------------------------------------------------------- loading

def load_cycle(name_or_path: str, dt_s: float = 1.0, repetitions: int = 1) -> Cycle:
    """Find and read a cycle, resample it to the uniform step ``dt_s`` (s) by linear
    interpolation and repeat it ``repetitions`` times."""
    if not (isinstance(dt_s, Real) and math.isfinite(dt_s) and dt_s > 0):
        raise CycleError(f"time step must be a positive number of seconds, got {dt_s!r}")
    if isinstance(repetitions, bool) or not isinstance(repetitions, Integral) or repetitions < 1:
        raise CycleError(f"repetitions must be a whole number >= 1, got {repetitions!r}")
    cycle = read_cycle_file(find_cycle(name_or_path))
    return _repeat(_resample(cycle, float(dt_s)), int(repetitions))


def _is_uniform(time_s: np.ndarray, dt_s: float) -> bool:
    """Whether ``time_s`` is 0, dt_s, 2 dt_s, ... within TIME_TOL_S."""
    grid = np.arange(time_s.size) * dt_s
    return bool(np.allclose(time_s, grid, rtol=0.0, atol=TIME_TOL_S))


def _resample(cycle: Cycle, dt_s: float) -> Cycle:
    """The cycle on the grid 0, dt_s, ... <= its duration, linearly interpolated where needed.

    A duration that is not a multiple of dt_s loses its last partial step (< dt_s).
    """
    duration = float(cycle.time_s[-1])
    n = int(math.floor(duration / dt_s + 1e-9)) + 1
    if n < 2:
        raise CycleError(f"{cycle.source}: time step {dt_s:g} s is longer than the cycle "
                         f"({duration:g} s)")
    grid = np.arange(n) * dt_s
    if n == cycle.n_samples and _is_uniform(cycle.time_s, dt_s):
        return replace(cycle, time_s=grid)
    return replace(cycle, time_s=grid, speed_mps=np.interp(grid, cycle.time_s, cycle.speed_mps),
                   grade_percent=np.interp(grid, cycle.time_s, cycle.grade_percent))


def _repeat(cycle: Cycle, repetitions: int) -> Cycle:
    """The uniform cycle driven ``repetitions`` times in a row; the first sample of each
    repetition after the first is dropped, since it coincides in time with the previous end."""
    if repetitions == 1:
        return cycle
    speed = np.concatenate([cycle.speed_mps] + [cycle.speed_mps[1:]] * (repetitions - 1))
    grade = np.concatenate([cycle.grade_percent] + [cycle.grade_percent[1:]] * (repetitions - 1))
    return replace(cycle, time_s=np.arange(speed.size) * cycle.dt_s, speed_mps=speed,
                   grade_percent=grade)


# ----------------------------------------------------------------------------- characteristics

def kinematics(cycle: Cycle) -> dict:
    """Table 6.1 characteristics of a uniformly sampled cycle.

    Keys: ``duration_s`` (s), ``length_km`` (trapezoid integral of speed, km),
    ``mean_speed_kmh`` (length / duration), ``max_speed_kmh``, ``idle_time_s`` (number of
    samples below IDLE_SPEED_KMH times dt_s, s).
    """
    if not _is_uniform(cycle.time_s, cycle.dt_s):
        raise CycleError(f"{cycle.source}: cycle '{cycle.name}' is not uniformly sampled; "
                         f"load it with load_cycle() to resample")
    speed_kmh = cycle.speed_mps * KMH_PER_MPS
    duration = float(cycle.time_s[-1] - cycle.time_s[0])
    v = cycle.speed_mps
    length_km = float(np.sum(0.5 * (v[1:] + v[:-1]) * np.diff(cycle.time_s))) / 1000.0
    return {
        "duration_s": duration,
        "length_km": length_km,
        "mean_speed_kmh": length_km / (duration / 3600.0),
        "max_speed_kmh": float(speed_kmh.max()),
        "idle_time_s": float(np.count_nonzero(speed_kmh < IDLE_SPEED_KMH)) * cycle.dt_s,
    }


def idle_span_s(cycle: Cycle) -> float:
    """Idle time as the regulations tabulate it: the summed duration (s) of the stretches of a
    uniform cycle at rest (speed below IDLE_SPEED_KMH), i.e. per stretch of n samples (n - 1)
    steps, so a single zero sample between a deceleration and an acceleration counts 0 s.
    :func:`kinematics`'s ``idle_time_s`` counts samples instead (the thesis's Table 6.1)."""
    idle = np.concatenate([[False], cycle.speed_mps * KMH_PER_MPS < IDLE_SPEED_KMH, [False]])
    edges = np.flatnonzero(np.diff(idle.astype(np.int8)))
    runs = edges[1::2] - edges[0::2]
    return float(np.sum(runs - 1)) * cycle.dt_s


# ----------------------------------------------------------------------------- import

def import_cycle(path: Path, name: str, dest_dir: Path | None = None,
                 overwrite: bool = False, fmt: str | None = None) -> Path:
    """Convert a cycle file (any supported format) to ``dest_dir/NAME.csv`` and return that path.

    The file has the header ``time_s,speed_kmh`` (plus ``grade_percent`` when the grade is not
    all zero), speeds with 4 decimals, the raw samples (no resampling). ``dest_dir`` defaults to
    :func:`user_cycle_dir`. The file is written atomically; an existing one is only replaced
    with ``overwrite=True``. ``fmt``: see :func:`read_cycle_file`.
    """
    if not NAME_PATTERN.fullmatch(name):
        raise CycleError(f"invalid cycle name {name!r}: use only letters, digits, '_' and '-'")
    cycle = read_cycle_file(Path(path), name, fmt)
    folder = Path(dest_dir) if dest_dir is not None else user_cycle_dir()
    target = folder / f"{name}.csv"
    _refuse_shadowed(name, folder)
    if target.exists() and not overwrite:
        raise CycleError(f"{target}: cycle '{name}' already exists; choose another name or "
                         f"overwrite it")
    try:
        folder.mkdir(parents=True, exist_ok=True)
        write_text_atomic(target, _csv_text(cycle))
    except OSError as exc:
        raise CycleError(f"{target}: cannot write cycle ({exc.strerror or exc})") from exc
    return target


def _refuse_shadowed(name: str, folder: Path) -> None:
    """Refuse an import into a folder of the search path when an earlier folder already holds
    a cycle of that name (any case): the imported file would never be the one found."""
    try:
        where = folder.resolve()
    except OSError:
        return
    order = _candidate_folders()
    if where not in order:   # not searched by name: nothing can hide it
        return
    for earlier in order[:order.index(where)]:
        for file in (earlier.glob("*.csv") if earlier.is_dir() else ()):
            if file.stem.lower() == name.lower():
                raise CycleError(
                    f"cycle '{name}' already exists in {earlier}, which is searched before "
                    f"{where}: the imported file would never be used. Choose another name "
                    f"(e.g. {name}_own) or import into ./cycles with --dest cycles")


def _csv_text(cycle: Cycle) -> str:
    """The cycle as ``time_s,speed_kmh[,grade_percent]`` CSV text, values with 4 decimals
    (trailing zeros of the time removed)."""
    with_grade = bool(np.any(cycle.grade_percent != 0))
    lines = ["time_s,speed_kmh" + (",grade_percent" if with_grade else "")]
    for t, v, g in zip(cycle.time_s, cycle.speed_mps * KMH_PER_MPS, cycle.grade_percent):
        time = f"{t:.4f}".rstrip("0").rstrip(".")
        lines.append(f"{time},{v:.4f}" + (f",{g:.4f}" if with_grade else ""))
    return "\n".join(lines) + "\n"


# float64 arrays per stage that a case derives from its cycle before the DP (time, speed,
# grade, their resampling, kinematics, wheel and source powers, per-stage limits): an upper
# estimate, so a time step or a trace that would need more than the memory is refused first
CYCLE_ARRAYS = 32


def check_cycle_size(name_or_path: str, dt_s: float, repetitions: int = 1) -> int:
    """The stages of a cycle resampled to ``dt_s`` and repeated (its trace read, nothing
    resampled); ``SizeError`` when its per-stage arrays cannot fit in the memory available."""
    from .limits import require_memory
    path = find_cycle(name_or_path)
    st = Path(path).stat()
    duration, name = _cycle_duration(str(path), st.st_mtime_ns, st.st_size)
    if not (dt_s > 0 and math.isfinite(dt_s)):
        return 0   # load_cycle refuses it with its own message
    n = (math.floor(duration / dt_s + 1e-9) + 1) * max(int(repetitions), 1)
    require_memory(n * 8.0 * CYCLE_ARRAYS,
                   f"the cycle {name} ({duration:g} s at a time step of {dt_s:g} s"
                   f"{f' x {repetitions} repetitions' if repetitions > 1 else ''}: {n:,} stages)",
                   "raise cycle.dt_s (the time step) or use a shorter cycle")
    return n


@functools.lru_cache(maxsize=64)
def _cycle_duration(path: str, mtime_ns: int, size: int) -> tuple[float, str]:
    c = read_cycle_file(Path(path))
    return float(c.time_s[-1] - c.time_s[0]), c.name
