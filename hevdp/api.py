"""The public Python API of hevdp (re-exported by ``hevdp/__init__.py``; see docs/api.md).

    import hevdp
    sc = hevdp.load_scenario("reference", {"cycle.name": "manhattan", "vehicle.battery.capacity_Ah": 60})
    sol = hevdp.solve(sc)                       # one case in memory: fuel, trajectory, IDP passes
    res = hevdp.run(sc, "results/ref60")        # the scenario's study, written to a folder
    res = hevdp.load_results("results/ref60")   # a finished output folder, read back

The command line (``hevdp run``, ``hevdp validate``) is a thin layer over these functions.
"""

from __future__ import annotations

import dataclasses
import tempfile
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Callable

from .config.loader import LoadedScenario, apply_overrides, load_any
from .config.schema import Scenario
from .errors import ConfigError, HevdpWarning, InputError, Interrupted  # noqa: F401 (HevdpWarning: the API's name)
from .errors import warn_user as _warn

if TYPE_CHECKING:   # pandas (and the pyarrow it loads, 100 MB) only when results are read
    import pandas as pd

Progress = Callable[[str, float], None]   # (message, fraction of the study done)
Overrides = Mapping[str, Any] | Sequence[str] | None

# the studies whose case is the one-state SOC problem of fuel_optimal.solve_case
SOLVABLE_KINDS = ("reference", "periodic", "cost_optimal", "sizing_sources")




def load_scenario(source: str | Path | Mapping | Scenario | LoadedScenario, overrides: Overrides = None,
                  *, base_dir: str | Path | None = None) -> LoadedScenario:
    """A validated scenario from a YAML file, a bundled scenario's name (``"reference"``), a
    mapping (the YAML's structure) or a ``Scenario``. ``overrides``: ``{"dotted.key": value}``
    or ``["dotted.key=value", ...]`` (values parsed as YAML, like ``--set``). A mapping's
    relative paths (``vehicle.base``, tables, cycle files) resolve against ``base_dir``
    (default: the current folder). Bad input raises ``ConfigError`` naming the dotted key."""
    return load_any(source, overrides, base_dir=base_dir)


def _loaded(scenario) -> LoadedScenario:
    return scenario if isinstance(scenario, LoadedScenario) else load_scenario(scenario)


def _as_named(ls: LoadedScenario, cycles: Sequence[str] | None) -> list[str] | None:
    """``cycles`` (a run's restriction) as the scenario names them: a cycle file given by its
    relative path resolves against the scenario's folder at load (``config.loader``), so
    ``bs60.csv`` or its path from here means that scenario cycle."""
    if not cycles:
        return None
    sc = ls.scenario
    names = sc.cycle_names
    alias = {a: n for n in names for a in (Path(n).name, str(Path(n).resolve())) if a not in names}
    return [c if c in names else alias.get(c, alias.get(str(Path(c).resolve()), c)) for c in cycles]


# --------------------------------------------------------------------------- results
@dataclass(frozen=True)
class Results:
    """A study's results: the summary (one row per case), each case's trajectory and the
    study's other tables (e.g. ``limits`` of the start/stop study), and the scenario."""

    scenario: Scenario
    summary: pd.DataFrame
    trajectories: Mapping[str, pd.DataFrame] = field(repr=False)   # case_id -> trajectory (read on access)
    tables: dict[str, pd.DataFrame] = field(default_factory=dict, repr=False)
    path: Path | None = None                                   # the output folder (None: in memory)

    @property
    def case_ids(self) -> list[str]:
        return list(self.trajectories)

    def trajectory(self, case_id: str | None = None, *, cycle: str | None = None) -> pd.DataFrame:
        """One case's trajectory, by case id or by cycle name (when that is unique)."""
        if case_id is None:
            ids = [c for c, t in self.trajectories.items() if cycle is None or t["cycle"].iloc[0] == cycle]
            if len(ids) != 1:
                raise KeyError(f"{len(ids)} cases match cycle={cycle!r}; pass a case_id of {self.case_ids}")
            case_id = ids[0]
        return self.trajectories[case_id]

    def all_trajectories(self) -> pd.DataFrame:
        """Every case's trajectory in one frame (the ``cycle`` and ``case_id`` columns tell them apart)."""
        import pandas as pd

        frames = list(self.trajectories.values())
        return pd.concat(frames, ignore_index=True) if frames else pd.DataFrame()

    def passes(self, case_id: str | None = None, *, cycle: str | None = None) -> pd.DataFrame:
        """The SOC trajectory of every IDP pass of a case (long form: pass, time_s, soc)."""
        return _passes_long(self.trajectory(case_id, cycle=cycle))

    def _fields(self) -> dict:
        from .reprs import scenario_fields
        return {**scenario_fields(self.scenario), "cases": len(self.summary),
                "summary": f"{self.summary.shape[0]} rows x {self.summary.shape[1]} columns",
                "path": str(self.path) if self.path else "in memory"}

    def __repr__(self) -> str:
        from .reprs import describe
        return describe("Results", self._fields())

    def _repr_html_(self) -> str:
        from .reprs import html_table
        return html_table("hevdp.Results", self._fields(), self.summary)


def _passes_long(traj: pd.DataFrame) -> pd.DataFrame:
    import pandas as pd

    cols = sorted((c for c in traj.columns if c.startswith("soc_iteration_")), key=lambda c: int(c.rsplit("_", 1)[1]))
    frames = [pd.DataFrame({"pass": int(c.rsplit("_", 1)[1]), "time_s": traj["time_s"], "soc": traj[c]}) for c in cols]
    return pd.concat(frames, ignore_index=True) if frames else pd.DataFrame(columns=["pass", "time_s", "soc"])


def load_results(folder: str | Path) -> Results:
    """Read a finished output folder (``hevdp run``'s or ``hevdp.run``'s) back into memory.
    A damaged or foreign file raises ``DamagedFile`` (an ``InputError``) naming it; each file
    is read once, so a summary rewritten meanwhile is seen old or new, whole. Every frame has
    the unit of each column in ``attrs["units"]``."""
    from .io.parquet import frame_of, read_frame, read_whole

    folder = Path(folder)
    summary_path = folder / "summary.parquet"
    if not summary_path.is_file():
        raise ConfigError(f"{folder}: no summary.parquet (not a finished hevdp output folder)")
    table, meta = read_whole(summary_path)   # the rows and the scenario of one and the same file
    scenario = _stored_scenario(meta, summary_path)
    summary = frame_of(table, meta)   # attrs["units"]: the unit of every column
    paths = {}
    for cid in summary["case_id"] if "case_id" in summary.columns else []:
        p = folder / "cases" / f"case={cid}" / "part.parquet"
        if p.is_file():
            paths[str(cid)] = p
    tables = {p.stem: read_frame(p) for p in sorted(folder.glob("*.parquet")) if p.name != "summary.parquet"}
    return Results(scenario, summary, _Frames(paths), tables, folder.resolve())


def _stored_scenario(meta: dict, path: Path) -> Scenario:
    """The scenario in a file's metadata, read with the loader's limited parser (a folder may
    come from elsewhere: alias bombs, duplicate keys, Python tags); ``DamagedFile`` otherwise."""
    import yaml
    from pydantic import ValidationError

    from .config.loader import load_yaml_text, shorten
    from .io.parquet import DamagedFile

    try:
        return Scenario.model_validate(load_yaml_text(meta["scenario"], f"{path}: hevdp.scenario"))
    except ConfigError:
        raise
    except (yaml.YAMLError, ValidationError, ValueError, TypeError) as exc:
        raise DamagedFile(f"{path}: its stored scenario (hevdp.scenario) is not one this hevdp reads "
                          f"({shorten(str(exc).splitlines()[0] if str(exc) else type(exc).__name__, 160)})") from None


class _Frames(Mapping):
    """case_id -> trajectory, each file read when first asked for (a sweep can be large)."""

    def __init__(self, paths: dict[str, Path]):
        self._paths, self._read = paths, {}

    def __getitem__(self, key: str) -> pd.DataFrame:
        if key not in self._read:
            from .io.parquet import read_frame

            self._read[key] = read_frame(self._paths[key])
        return self._read[key]

    def __iter__(self):
        return iter(self._paths)

    def __len__(self) -> int:
        return len(self._paths)


def run(scenario, out: str | Path | None = None, *, cycles: Sequence[str] | None = None, jobs: int | None = None,
        progress: Progress | None = None, warn: Callable[[str], None] | None = None,
        force: bool = False) -> Results:
    """Run the scenario's study (every case of its sweep block and cycles). With ``out``, the
    outputs are written there (summary.parquet, cases/, plots/, tables/; an interrupted run
    resumes); the folder is checked before any solving and holds one scenario's results
    (``force`` replaces a folder of another scenario atomically; docs/reliability.md). Without
    ``out``, the study runs in a temporary folder, without figures, and the results are
    returned in memory. Raises ``InfeasibleError`` when cases fail."""
    from .io.outdir import prepare_output
    from .studies import registry

    ls = _loaded(scenario)
    progress = progress or (lambda msg, frac: None)
    warn = warn or _warn
    if out is not None:
        with prepare_output(Path(out), ls.scenario, ls.to_yaml(), force, ls.path) as work:
            try:
                registry.run_study(ls, work, _as_named(ls, cycles), progress, warn, jobs=jobs)
            except KeyboardInterrupt as exc:  # before the cases' loop or after it (figures, tables)
                from .signals import shielded
                with shielded():
                    stopped = _interrupted(work, getattr(exc, "signum", None))
                raise stopped from None
        return load_results(out)
    sc = ls.scenario.model_copy(update={"output": ls.scenario.output.model_copy(update={"plots": False})})
    ls = dataclasses.replace(ls, scenario=sc)
    with tempfile.TemporaryDirectory(prefix="hevdp-") as tmp:
        registry.run_study(ls, Path(tmp), _as_named(ls, cycles), progress, warn, jobs=jobs)
        res = load_results(tmp)
        return dataclasses.replace(res, trajectories=dict(res.trajectories), path=None)


def _interrupted(folder: Path, signum: int | None = None) -> Interrupted:
    """An interrupt outside the cases' loop, with the cases of the folder's last sweep that are
    finished and on disk (``hevdp status``)."""
    import signal

    from .runner.status import status

    signum = signal.SIGINT if signum is None else signum
    try:
        st = status(folder)
    except InputError:  # no case had started
        return Interrupted(0, None, signum)
    return Interrupted(len(st.done), st.total, signum)


# --------------------------------------------------------------------------- one case
@dataclass(frozen=True)
class Solution:
    """One solved case: its summary row, its trajectory (with ``cycle`` and ``case_id``
    columns, as ``run`` writes it) and its IDP passes."""

    scenario: Scenario
    case_id: str
    summary: dict
    trajectory: pd.DataFrame = field(repr=False)
    passes: pd.DataFrame = field(repr=False)       # per pass: cost, grid, runtime
    case: Any = field(repr=False, default=None)    # the studies' CaseResult (signals, DP result)

    @property
    def fuel_L(self) -> float:
        return float(self.summary["fuel_L"])

    @property
    def cycle(self) -> str:
        return str(self.summary["cycle"])

    def pass_trajectories(self) -> pd.DataFrame:
        """The SOC trajectory of every IDP pass (long form: pass, time_s, soc)."""
        return _passes_long(self.trajectory)

    def _fields(self) -> dict:
        s = self.summary
        fields = {"cycle": self.cycle, "case_id": self.case_id, "architecture": s.get("architecture", "series"),
                  "fuel_L": round(self.fuel_L, 5), "soc_final": round(float(s["soc_final"]), 5),
                  "passes": len(self.passes), "runtime_s": round(float(s["runtime_s"]), 3)}
        if "note" in s:
            fields["note"] = s["note"]
        return fields

    def __repr__(self) -> str:
        from .reprs import describe
        return describe("Solution", {k: v for k, v in self._fields().items() if k != "note"})

    def _repr_html_(self) -> str:
        from .reprs import html_table
        return html_table("hevdp.Solution", self._fields(), self.passes)


def solve(scenario, cycle: str | None = None, *, soc0: float | None = None,
          on_pass: Callable[[int, int, float], None] | None = None,
          warn: Callable[[str], None] | None = None) -> Solution:
    """Solve one case in memory: the one-state SOC problem (fuel or cost, thesis 6.1/6.4) of
    the scenario on one cycle (default: its first cycle found) with its solver settings, the
    case the reference study runs. ``on_pass(k, n_passes, cost)`` is called after each IDP
    pass. A scenario with a sweep block is one case only with the sweep removed
    (``overrides={"sweep": {}}``, plus the values you want)."""
    from .cycles import resolve_cycles
    from .io.parquet import with_case_columns, with_units
    from .runner.expand import expand
    from .studies.reference import trajectory_with_passes
    from .vehicles import case_setup, solve_case

    ls = _loaded(scenario)
    sc = ls.scenario
    if sc.study.kind not in SOLVABLE_KINDS:
        raise ConfigError(f"{ls.path}: study.kind: solve() takes the one-state SOC problem "
                          f"({', '.join(SOLVABLE_KINDS)}), got {sc.study.kind}; use hevdp.run()")
    if sc.sweep:
        raise ConfigError(f"{ls.path}: sweep: solve() takes one case, the scenario sweeps "
                          f"{', '.join(sc.sweep)}; remove it with overrides={{'sweep': {{}}}} or use hevdp.run()")
    if soc0 is not None:   # validated as study.soc0 is: a finite number within [soc_min, soc_max]
        soc0 = apply_overrides(sc, {"study.soc0": soc0}, origin=f"{ls.path}: solve(soc0={soc0!r:.80})").study.soc0
    names = [cycle] if cycle is not None else resolve_cycles(sc, None, warn or _warn)[:1]
    case = expand(ls, None, names)[0]
    csc = case.scenario
    bus, cc = case_setup(csc, ls.base_dir)
    n_pass = csc.solver.iterations if csc.solver.method == "idp" else 1
    cb = (lambda k, s: on_pass(k + 1, n_pass, float(s.cost))) if on_pass else None
    res = solve_case(csc, bus, cc, soc0=soc0, on_iteration=cb)
    row = {"case_id": case.case_id, **res.summary(), "feasible": True}
    traj = trajectory_with_passes(res)
    import pandas as pd

    passes = pd.DataFrame([{"pass": k + 1, "cost_objective": s.cost, "n_states": s.grids.n, "soc_step": s.grids.d,
                            "transitions": s.transitions, "runtime_s": s.runtime_s}
                           for k, s in enumerate(res.result.iterations)])
    traj = with_units(with_case_columns(traj, case.case_id, row["cycle"]))
    return Solution(csc, case.case_id, row, traj, with_units(passes), res)


# --------------------------------------------------------------------------- controllers
def benchmark(controller, scenario="causal", cycles: Sequence[str] | None = None, *, out: str | Path | None = None,
              overrides: Overrides = None, progress: Callable[[str], None] | None = None,
              warn: Callable[[str], None] | None = None) -> pd.DataFrame:
    """The gap-to-optimum table of any controller (``hevdp.causal.Controller``: ``reset``,
    ``act``) on ``cycles`` (default: the scenario's), one row per cycle: fuel, fuel corrected to
    the optimum's final SOC, gap in %, final SOC, engine starts, real-time factor. The DP
    optimum is computed once per vehicle, cycle and grid and cached in ``out/optimum/``; the
    table is written to ``out/benchmark/`` (docs/causal.md)."""
    from .causal.benchmarking import benchmark as run
    from .causal.controller import ControllerError

    try:
        return run(controller, scenario, cycles, out=out, overrides=overrides, progress=progress, warn=warn)
    except ControllerError as exc:   # out with the user's frames only (``causal.controller.user_facing``)
        raise exc.with_traceback(None) from exc.__cause__
