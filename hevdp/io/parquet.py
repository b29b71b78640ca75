"""Parquet output: atomic writes (temp file + rename). Each file stands alone: its metadata
holds the resolved scenario, the hevdp version, the git commit of the source (when it runs from
a checkout), the numpy and numba versions and the unit of every column.

Every file is written with page checksums (CRC32 of each data page), and a file written with
``digest=True`` (a sweep's summary row) also carries a digest of its content; ``read_whole``
reads a file once into memory (a reader sees the old or the new file whole, never a file
replaced half way through its reading), verifies both and raises ``DamagedFile`` for anything
it cannot read."""

from __future__ import annotations

import hashlib
import json
import os
import re
import subprocess
from functools import lru_cache
from pathlib import Path

import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq

from ..version import __version__
from ..errors import InputError

META_SCENARIO = b"hevdp.scenario"
META_VERSION = b"hevdp.version"
META_EXTRA = b"hevdp.extra"
META_ENV = b"hevdp.environment"   # JSON: git commit, numpy, numba, python versions
META_UNITS = b"hevdp.units"       # JSON: column -> unit ("1": dimensionless, "text": a text column)
META_DIGEST = b"hevdp.digest"     # sha256 of the rows (content_digest), for files written with digest=True

# unit of a column from its name's suffix (longest first); a per-pass or per-repetition column
# (``fuel_L_iteration_2``, ``soc_end_rep_3``) has the unit of its quantity, a ``_per_100km``
# column that of its quantity per 100 km; text columns are declared "text"
TEXT = "text"
_SUFFIX_UNITS = [
    ("_L_per_h", "L/h"), ("_L_per_s", "L/s"), ("_per_s", "1/s"),
    ("_EUR_per_kWh", "EUR/kWh"), ("_EUR_per_kW", "EUR/kW"), ("_EUR_per_L", "EUR/L"), ("_kEUR", "kEUR"), ("_EUR", "EUR"),
    ("_J_per_mol", "J/mol"), ("_kWh", "kWh"), ("_kW", "kW"), ("_W", "W"), ("_kmh", "km/h"), ("_km", "km"),
    ("_Ah", "Ah"), ("_A", "A"), ("_V", "V"), ("_ohm", "ohm"), ("_Nm", "N m"), ("_rpm", "rpm"),
    ("_degC", "degC"), ("_K", "K"), ("_F", "F"), ("_kg", "kg"), ("_s", "s"), ("_h", "h"),
    ("_L", "L"), ("_m", "m"), ("_pct", "%"), ("_bytes", "B"),
]
_NAMED_UNITS = {
    "cost_objective": "objective units: L (fuel) or L + beta I^2/1e5 (cost, eq. 6.4)",
    "hours_per_year": "h/year", "life_years": "year",
    "beta": "eq. 6.4: the weight of I^2/1e5 (cost_objective units per 1e5 A^2 and time step)",
    "beta_opt": "eq. 6.4: the weight of I^2/1e5 (as beta)",
}
# dimensionless by name ("1"): states of charge, counts, ratios, factors, flags
_DIMENSIONLESS = re.compile(
    r"^(soc.*|n_.*|aging.*|.*_wear.*|.*_stages|.*_runs|minimum_capacitance|.*_count|iterations|transitions|"
    r"feasible|causal|bounds|.*_starts|gear_shifts|gear|engine_on|clutch.*|.*_efficiency|efficiency.*|.*_ratio|ratio.*|.*_factor|factor.*|s|s_.*|beta|cop|"
    r"tuning_.*|balance_residual.*|.*_share|share_.*|voltage_dependent|off_stages|.*_index|pass|repetitions?|"
    r"converged|met|.*_met|in_envelope|ok|.*_ok)$")
_PER_PASS = re.compile(r"_(iteration_\d+|rep_\d+|at_s\d)$")   # per IDP pass, repetition, S1/S2 case
_TEMPERATURE_C = ("temperature", "winding", "rest", "coolant", "ambient")


def column_unit(name: str, dtype, strict: bool = False) -> str | None:
    """The unit of a column: by name (``_NAMED_UNITS``), by its name's suffix (``_SUFFIX_UNITS``;
    ``_per_100km`` per 100 km), "1" for a dimensionless name (``_DIMENSIONLESS``), "text" for
    a text column. A numeric column matching none of these is "1" unless ``strict`` (None: a
    column whose unit no rule gives, which the tests refuse)."""
    if name in _NAMED_UNITS:
        return _NAMED_UNITS[name]
    if not (pd.api.types.is_numeric_dtype(dtype) or pd.api.types.is_bool_dtype(dtype)):
        return TEXT
    base = _PER_PASS.sub("", name.rsplit(".", 1)[-1])
    if base.endswith("_per_100km"):
        inner = column_unit(base.removesuffix("_per_100km"), dtype, strict=True)
        return f"{inner}/(100 km)" if inner not in (None, "1") else (None if strict else "1/(100 km)")
    if base.endswith("_C"):   # a temperature, else a C-rate (current / capacity)
        return "degC" if any(w in base for w in _TEMPERATURE_C) else "1/h"
    for suffix, unit in _SUFFIX_UNITS:
        if base.endswith(suffix):
            return unit
    if _DIMENSIONLESS.match(base) or base == "soc_step_final":
        return "1"
    return None if strict else "1"


@lru_cache(maxsize=1)
def environment() -> dict:
    """Versions behind a result: hevdp, its git commit (a source checkout only), numpy, numba."""
    import platform

    import numba
    import numpy

    env = {"hevdp": __version__, "numpy": numpy.__version__, "numba": numba.__version__,
           "python": platform.python_version()}
    src = Path(__file__).resolve().parents[2]
    if (src / ".git").exists():
        try:
            r = subprocess.run(["git", "-C", str(src), "rev-parse", "HEAD"], capture_output=True, text=True, timeout=10)
            if r.returncode == 0:
                env["git_commit"] = r.stdout.strip()
                dirty = subprocess.run(["git", "-C", str(src), "status", "--porcelain", "--untracked-files=no"],
                                       capture_output=True, text=True, timeout=10)
                env["git_dirty"] = bool(dirty.stdout.strip())
        except (OSError, subprocess.SubprocessError):
            pass
    return env


def with_case_columns(df: pd.DataFrame, case_id: str, cycle: str) -> pd.DataFrame:
    """A case's trajectory with its ``cycle`` and ``case_id`` as the first columns."""
    df = df.drop(columns=[c for c in ("cycle", "case_id") if c in df.columns])
    df.insert(0, "case_id", case_id)
    df.insert(0, "cycle", cycle)
    return df


def column_units(df: pd.DataFrame) -> dict[str, str]:
    """Column -> unit of every column of ``df`` (``column_unit``)."""
    return {str(c): column_unit(str(c), df[c].dtype) for c in df.columns}


def with_units(df: pd.DataFrame) -> pd.DataFrame:
    """``df`` with ``attrs["units"]``: the unit of every column (as the Parquet metadata has it)."""
    df.attrs["units"] = column_units(df)
    return df


class DamagedFile(InputError):
    """A parquet file that is not whole: truncated, bit-flipped (a page checksum or the content
    digest does not match), foreign or not parquet at all (exit code 2)."""


def content_digest(table: pa.Table) -> str:
    """sha256 of a table's rows, values as Python sees them (floats exactly, by repr)."""
    text = json.dumps(table.to_pylist(), sort_keys=True, default=repr)
    return hashlib.sha256(text.encode()).hexdigest()[:32]


def temporary_path(path: Path, pid: int) -> Path:
    """The temporary file process ``pid`` writes ``path`` through (renamed into place whole)."""
    return path.with_name(f".{path.name}.tmp{pid}")


def remove_temporaries(folders: "list[Path]", pids: "list[int]") -> None:
    """Remove what killed processes ``pids`` left half-written in ``folders``: a process killed
    with SIGKILL while writing cannot remove its own temporary file."""
    ends = tuple(temporary_path(Path("x"), pid).name.removeprefix(".x") for pid in pids)   # ".tmp<pid>"
    if not ends:
        return
    for folder in folders:   # one listing per folder (a sweep has a folder per case)
        for tmp in Path(folder).glob(".*.tmp*"):
            if tmp.name.endswith(ends):
                tmp.unlink(missing_ok=True)


def write_parquet(df: pd.DataFrame, path: Path, scenario_yaml: str, extra: dict | None = None,
                  digest: bool = False) -> Path:
    """``df`` written atomically with hevdp's metadata and page checksums; ``digest``: with the
    digest of its rows too (small tables: a sweep's summary rows)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    table = pa.Table.from_pandas(df, preserve_index=False)
    meta = dict(table.schema.metadata or {})
    if digest:
        meta[META_DIGEST] = content_digest(table).encode()
    meta[META_SCENARIO] = scenario_yaml.encode()
    meta[META_VERSION] = __version__.encode()
    meta[META_ENV] = json.dumps(environment()).encode()
    units = column_units(df)
    meta[META_UNITS] = json.dumps(units).encode()
    if extra:
        meta[META_EXTRA] = json.dumps(extra, default=float).encode()
    table = table.replace_schema_metadata(meta)
    tmp = temporary_path(path, os.getpid())
    try:
        pq.write_table(table, tmp, write_page_checksum=True)
        os.replace(tmp, path)
    except BaseException as exc:   # a full disk or a signal: no half-written temporary file stays
        tmp.unlink(missing_ok=True)
        if isinstance(exc, OSError) and not exc.filename:   # pyarrow's errors name no file
            exc.filename = str(path)
        raise
    return path


def _metadata(meta: dict | None) -> dict:
    meta = meta or {}
    out = {"scenario": meta.get(META_SCENARIO, b"").decode(), "version": meta.get(META_VERSION, b"").decode()}
    for key, name in ((META_EXTRA, "extra"), (META_ENV, "environment"), (META_UNITS, "units")):
        if key in meta:
            out[name] = json.loads(meta[key])
    return out


def read_metadata(path: Path) -> dict:
    return _metadata(pq.read_schema(path).metadata)


def read_whole(path: Path) -> tuple[pa.Table, dict]:
    """(the table, its hevdp metadata as ``read_metadata`` gives it) of one parquet file, read
    once into memory with its page checksums and content digest verified; ``DamagedFile``
    naming the file for anything it cannot read."""
    path = Path(path)
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise DamagedFile(f"{path}: cannot read ({exc.strerror or exc})") from None
    try:
        pf = pq.ParquetFile(pa.BufferReader(data), page_checksum_verification=True)
        table = pf.read()
        raw = table.schema.metadata or {}
        meta = _metadata(raw)
    except Exception as exc:   # ArrowInvalid, thrift's OSError, bad JSON, bad UTF-8: not whole
        reason = str(exc).splitlines()[0][:160] if str(exc) else type(exc).__name__
        raise DamagedFile(f"{path}: damaged or not an hevdp parquet file ({reason})") from None
    if META_DIGEST in raw and content_digest(table) != raw[META_DIGEST].decode(errors="replace"):
        raise DamagedFile(f"{path}: damaged (its rows do not match their digest)")
    return table, meta


def frame_of(table: pa.Table, meta: dict) -> pd.DataFrame:
    """A table read by ``read_whole`` as a frame whose ``attrs["units"]`` are the file's units
    (the units of the columns the metadata does not name from ``column_unit``)."""
    df = table.to_pandas()
    units = column_units(df) | meta.get("units", {})
    df.attrs["units"] = {c: units[c] for c in map(str, df.columns)}
    return df


def read_frame(path: Path) -> pd.DataFrame:
    """A Parquet file of hevdp, read whole and verified (``read_whole``), as a frame with the
    unit of every column in ``attrs["units"]``."""
    return frame_of(*read_whole(path))
