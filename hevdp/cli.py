"""Command line: ``hevdp run | validate | cycles | plot | table``. Thin: parse, load the
scenario, hand over to the public API (hevdp/api.py), report. Exit codes: 2 bad input (a
one-line reason), 3 infeasible scenario, 4 a failure of the machine (disk, memory), 130 / 143 /
129 interrupted by SIGINT / SIGTERM / SIGHUP."""

from __future__ import annotations

import dataclasses
import json
import os
import re
import sys
from contextlib import contextmanager
from pathlib import Path
from typing import List, Optional

import typer
from rich.console import Console
from rich.markup import escape
from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn
from rich.table import Table

from . import __version__, cycles as cyc
from .errors import EnvironmentFailure, HevdpWarning, InputError, Interrupted
from .vehicles.compile_ahead import COMPILED


def _plain_metavars() -> None:
    """Help that reads like a command's: ``hevdp run [OPTIONS] CONFIG``, an option's value as
    its metavar (``--set KEY=VALUE``), a flag alone. Typer prints an argument as ``{config}``,
    every value's Python type (``<bool>``, ``<list[str]>``) and ignores an argument's metavar
    in the type column; these two methods of its parameter classes decide that."""
    core = typer.core

    def usage_name(self) -> str:
        name = (self.metavar or self.name).upper()
        return name if self.required else f"[{name}]"

    core.TyperArgument._usage_display_name = usage_name
    core.TyperArgument.display_type_rich = lambda self, ctx: None          # the help text says what it is
    flag_type = core.TyperOption.display_type_rich
    core.TyperOption.display_type_rich = lambda self, ctx: "" if self.is_flag else flag_type(self, ctx)


_plain_metavars()


def _study_ids() -> str:
    """The ids of the report's studies (hevdp/report/studies.yaml), for ``reproduce --only``."""
    text = (Path(__file__).parent / "report" / "studies.yaml").read_text()
    return ", ".join(re.findall(r"^  - id: (\S+)", text, flags=re.M))


app = typer.Typer(add_completion=False, no_args_is_help=True, help="Globally optimal energy management of hybrid electric vehicles by dynamic programming.")
cycles_app = typer.Typer(no_args_is_help=True, help="Driving cycles: list, inspect, import.")
plot_app = typer.Typer(no_args_is_help=True, help="Figures that do not need a DP run.")
app.add_typer(cycles_app, name="cycles")
app.add_typer(plot_app, name="plot")

# emoji=False: user text (file content, names, values) is echoed as is, ':x:' stays ':x:'
err = Console(stderr=True, emoji=False)
out = Console(emoji=False)

SetOpt = typer.Option(None, "--set", metavar="KEY=VALUE", help="override a scenario value: dotted.key=value (repeatable)")


@contextmanager
def _progress(quiet: bool):
    if quiet:
        yield lambda msg, frac: None
        return
    with Progress(TextColumn("{task.description}"), BarColumn(), TextColumn("{task.percentage:>3.0f}%"),
                  TimeElapsedColumn(), TextColumn("ETA"), TimeRemainingColumn(), console=err, transient=False) as p:
        task = p.add_task("starting", total=1.0)

        def update(msg: str, frac: float) -> None:
            if msg.endswith(COMPILED):   # a line that stays: the one-off cost of a cold cache
                p.console.print(msg, markup=False, highlight=False, soft_wrap=True)
            p.update(task, description=msg, completed=frac)

        yield update


def _load(config: Path, sets: Optional[List[str]]):
    from .config.loader import load_scenario
    return load_scenario(config, sets or [])


def _out_dir(ls, out_dir: Optional[Path]) -> Path:
    sc = ls.scenario
    if out_dir:
        return out_dir
    if sc.output.dir:
        return Path(sc.output.dir)
    return Path("results") / sc.name


SUMMARY_COLUMNS = ("cycle", "architecture", "strategy", "soc0", "fuel_L", "gap_to_optimum_pct", "fuel_L_per_100km",
                   "hydrogen_kg", "energy_kWh_per_100km", "soc_final", "runtime_s", "compile_s", "n_states",
                   "n_controls", "iterations")


def print_results(summary) -> None:
    """The summary: the swept parameters first (``param.`` dropped), then the usual columns
    that the study has; a table on a terminal, plain text when redirected."""
    params = [c for c in summary.columns if c.startswith("param.") and not (c == "param.cycle.name" and "cycle" in summary)]
    cols = params + [c for c in SUMMARY_COLUMNS if c in summary.columns]
    shown = summary[cols].rename(columns=lambda c: c.removeprefix("param."))
    diesel_eq = "architecture" in summary.columns and (summary["architecture"] == "fuelcell").any()
    if diesel_eq:   # a fuel cell's fuel_L is its hydrogen as diesel of the same heating value
        shown = shown.rename(columns={"fuel_L": "fuel_L (fuel cell: diesel equivalent)",
                                      "fuel_L_per_100km": "fuel_L_per_100km (diesel eq.)"})
    if not out.is_terminal:
        print(shown.to_string(index=False, float_format=lambda v: f"{v:.5g}"))
        return
    table = Table(box=None, pad_edge=False)
    for c in shown.columns:
        table.add_column(c, justify="left" if shown[c].dtype == object else "right")
    for row in shown.itertuples(index=False):
        table.add_row(*(f"{v:.5g}" if isinstance(v, float) else str(v) for v in row))
    out.print(table)


@app.command(epilog="Example: hevdp run reference --cycle manhattan --set solver.soc_step=0.01 --no-plots")
def run(
    config: Path = typer.Argument(..., help="scenario YAML file, or a bundled scenario's name (reference)"),
    out_dir: Optional[Path] = typer.Option(None, "--out", metavar="DIR", help="output folder (default results/<scenario name>)"),
    cycle: Optional[List[str]] = typer.Option(None, "--cycle", metavar="NAME", help="restrict to these cycles (repeatable)"),
    sets: Optional[List[str]] = SetOpt,
    jobs: Optional[int] = typer.Option(None, "--jobs", "-j", min=1, metavar="N", help="worker processes (default: cores)"),
    quiet: bool = typer.Option(False, "--quiet", "-q", help="no progress output"),
    no_plots: bool = typer.Option(False, "--no-plots", help="no figures (output.plots: false; matplotlib is not loaded)"),
    force: bool = typer.Option(False, "--force", help="replace an output folder of another scenario (atomically)"),
    as_json: bool = typer.Option(False, "--json", help="print one JSON object (output folder, summary rows) on stdout"),
    executor: Optional[str] = typer.Option(None, "--executor", metavar="pool|dask", help="where the cases run: pool (local processes, "
                                           "default) or dask (a LocalCluster of --jobs workers, or --scheduler)"),
    scheduler: Optional[str] = typer.Option(None, "--scheduler", envvar="HEVDP_SCHEDULER", metavar="ADDRESS",
                                            help="Dask scheduler address tcp://HOST:PORT (implies --executor dask)"),
):
    """Run a scenario's study and write summary.parquet, cases/ and plots/."""
    from .api import run as run_scenario
    ls = _load(config, sets)
    if no_plots:   # output is cosmetic: the folder's scenario and the cases' ids stay the same
        ls = dataclasses.replace(ls, scenario=ls.scenario.model_copy(
            update={"output": ls.scenario.output.model_copy(update={"plots": False})}))
    dest = _out_dir(ls, out_dir)
    warn = (lambda m: None) if quiet else (lambda m: err.print(f"[yellow]warning:[/] {escape(m)}"))
    from .runner.executors import executor_from_options, use_executor  # the pool or Dask (docs/sweeps.md)
    with use_executor(executor_from_options(executor, scheduler, jobs)), _progress(quiet) as progress:
        summary = run_scenario(ls, dest, cycles=cycle or None, jobs=jobs, progress=progress, warn=warn,
                               force=force).summary
    if as_json:
        rows = json.loads(summary.to_json(orient="records"))
        print(json.dumps({"output": str(dest), "summary": rows}))
        return
    if not quiet and "note" in summary.columns:   # e.g. a final SOC band widened to the grid
        for note in summary["note"].dropna().unique():
            warn(str(note))
    answer = dest / "answer.md"
    if answer.exists() and not quiet:
        out.print(answer.read_text(), markup=False, highlight=False, soft_wrap=True)   # tables unwrapped
    if not quiet:
        err.print(f"wrote {dest}/summary.parquet ({len(summary)} rows)")
        print_results(summary)


@app.command(epilog="Example: hevdp status results/cost_optimal")
def status(out_dir: Path = typer.Argument(..., help="output folder of a sweep (hevdp run --out)")):
    """Done / failed (with reasons) / remaining cases of the last sweep run into a folder."""
    from .runner.status import status as sweep_status
    st = sweep_status(out_dir)
    out.print(f"{out_dir}: {st.total} cases: {len(st.done)} done, {len(st.failed)} failed, "
              f"{len(st.remaining)} remaining", markup=False, highlight=False, soft_wrap=True)
    for c in st.failed:
        out.print(f"failed  {c['case_id']}  {c['label']}: {c['reason'].splitlines()[0] if c['reason'] else ''}",
                  markup=False, highlight=False, soft_wrap=True)
    for c in st.remaining:
        out.print(f"remaining  {c['case_id']}  {c['label']}", markup=False, highlight=False, soft_wrap=True)


@app.command(epilog="Example: hevdp validate configs/cost_optimal.yaml --set vehicle.battery.capacity_Ah=60")
def validate(config: Path = typer.Argument(..., help="scenario YAML file, or a bundled scenario's name"),
             sets: Optional[List[str]] = SetOpt):
    """Check a scenario (its cycles exist, every case of its sweep block is valid); print it resolved, as YAML that loads again."""
    ls = _load(config, sets)
    from .cycles import resolve_cycles
    # the cycles exist (exit 2 naming the one that does not; one allowed to be missing warns)
    names = resolve_cycles(ls.scenario, None, lambda m: err.print(f"[yellow]warning:[/] {escape(m)}"))
    if ls.scenario.sweep:
        from .runner.expand import count_cases, expand
        count_cases(ls, None, names)  # an absurd sweep is refused before its cases are built
        err.print(f"{len(expand(ls, None, names))} cases")
    sys.stdout.write(ls.to_yaml())


@cycles_app.command("list", epilog="Example: hevdp cycles list --json")
def cycles_list(
    as_json: bool = typer.Option(False, "--json", help="print one JSON list"),
):
    """The cycle library and every named cycle on the search path (./cycles, bundled,
    $HEVDP_CYCLE_PATH, user folder): kind, duration, length, maximum speed, licence, status."""
    from .cycle_listing import library_rows
    rows = library_rows()
    if as_json:
        print(json.dumps(rows))
        return
    width = max([len(r["name"]) for r in rows] + [4])
    out.print(f"{'name':{width}s}  {'kind':5s}  {'time (s)':>8s}  {'km':>6s}  {'max km/h':>8s}  "
              f"{'licence':22s}  status", markup=False, highlight=False, soft_wrap=True)
    for r in rows:
        fig = (lambda k, f: "" if r[k] is None else format(r[k], f))
        out.print(f"{r['name']:{width}s}  {r['kind']:5s}  {fig('duration_s', '.0f'):>8s}  "
                  f"{fig('length_km', '.2f'):>6s}  {fig('max_speed_kmh', '.1f'):>8s}  "
                  f"{r['licence_short']:22s}  {r['status']}", markup=False, highlight=False, soft_wrap=True)


def _bus_for(config: Optional[Path], sets: Optional[List[str]] = None):
    from .config.loader import load_scenario, load_vehicle
    from .vehicles import build_bus
    if config:
        ls = load_scenario(config, sets or [])
        return build_bus(ls.scenario.vehicle, ls.base_dir)
    if sets:
        raise InputError("--set needs --config (a scenario to override)")
    v, base = load_vehicle()
    return build_bus(v, base)


@cycles_app.command("info", epilog="Example: hevdp cycles info manhattan --json")
def cycles_info(
    name: str = typer.Argument(..., help="cycle name, alias (any case) or CSV path"),
    as_json: bool = typer.Option(False, "--json", help="print one JSON object"),
    config: Optional[Path] = typer.Option(None, "--config", metavar="CONFIG", help="scenario whose vehicle gives the power figures"),
    sets: Optional[List[str]] = SetOpt,
):
    """Characteristics of a cycle (Table 6.1 rows, braking energy of Table 6.12) and, for a
    cycle of the library, its provenance: source, licence, checksum, published figures."""
    from .cycle_listing import provenance
    from .vehicles.case import cycle_power_characteristics
    cyc.check_cycle_size(name, 1.0)   # a trace of 1e12 s is refused before it is resampled
    c = cyc.load_cycle(name)
    info = cyc.kinematics(c) | cycle_power_characteristics(_bus_for(config, sets), c)
    keys = ["duration_s", "length_km", "mean_speed_kmh", "max_speed_kmh", "idle_time_s", "mean_power_kW", "max_power_kW", "brake_energy_kWh"]
    info = {k: round(float(info[k]), 4) for k in keys}
    prov = provenance(name, Path(c.source))
    if as_json:
        print(json.dumps(info | ({"provenance": prov} if prov else {})))
        return
    out.print(f"{c.name}  ({c.source})", markup=False, highlight=False)
    for k in keys:
        out.print(f"  {k:18s} {info[k]:.4g}", markup=False, highlight=False)
    for k, v in (prov or {}).items():
        text = ", ".join(f"{a}={b}" for a, b in v.items()) if isinstance(v, dict) else str(v)
        out.print(f"  {k:18s} {text}", markup=False, highlight=False)


@cycles_app.command("import", epilog="Example: hevdp cycles import trace.csv --name my_route")
def cycles_import(
    file: Path = typer.Argument(..., help="CSV (time_s + speed_kmh|speed_mps|speed_mph), DriveCAT/EPA or FASTSim CSV, ADVISOR .mat"),
    name: str = typer.Option(..., "--name", metavar="NAME", help="name under which the cycle is found"),
    dest: Optional[Path] = typer.Option(None, "--dest", metavar="DIR", help="folder (default: the user cycle folder)"),
    overwrite: bool = typer.Option(False, "--overwrite", help="replace an existing cycle of that name"),
    fmt: Optional[str] = typer.Option(None, "--format", metavar="FORMAT", help="kmh-list: a headerless list of km/h at 1 Hz (JRC wltp V_*.txt); other formats are recognised"),
):
    """Bring a trace into the cycle search path and print its characteristics."""
    path = cyc.import_cycle(file, name, dest, overwrite, fmt)
    err.print(f"imported {file} as {name}: {path}")
    cycles_info(str(path), as_json=False, config=None, sets=None)


@cycles_app.command("library-table", epilog="Example: hevdp cycles library-table results/cycle_library")
def cycles_library_table(
    out_dir: Path = typer.Argument(Path("results/cycle_library"), help="folder with architectures/ and causal/ results"),
):
    """Join the library study's runs (configs/cycle_library.yaml into OUT/architectures,
    configs/cycle_library_causal.yaml into OUT/causal) into OUT/tables/cycle_library.md and
    OUT/plots/cycle_library.png."""
    from .studies.cycle_library import summarise
    _, table = summarise(out_dir)
    sys.stdout.write(table.read_text())


@plot_app.command("models", epilog="Example: hevdp plot models --out results/models")
def plot_models(
    config: Optional[Path] = typer.Option(None, "--config", metavar="CONFIG", help="scenario whose vehicle is plotted"),
    out_dir: Path = typer.Option(Path("results/models"), "--out", metavar="DIR", help="output folder"),
    sets: Optional[List[str]] = SetOpt,
):
    """Component figures: motor efficiency map, OCV, PE and EGU efficiency."""
    from .io.outdir import writable_dir
    from .plots.models import plot_all
    from .vehicles import architecture_of
    bus = _bus_for(config, sets)
    if architecture_of(bus).name != "series":   # docs/architectures.md: the figures are the series bus's components
        raise InputError(f"plot models: {config}: the component figures are those of a series vehicle "
                         f"(vehicle.architecture: series); see docs/maps.md for the other maps")
    writable_dir(out_dir)
    for p in plot_all(bus, out_dir):
        err.print(f"wrote {p}")


@app.command(epilog="Example: hevdp table convergence --cycle manhattan")
def table(
    number: str = typer.Argument(..., help="6.2 (thesis Table 6.2) or convergence (fuel over dSOC)"),
    config: Path = typer.Argument(Path("configs/reference.yaml"), help="scenario"),
    cycle: Optional[List[str]] = typer.Option(None, "--cycle", metavar="NAME", help="restrict to these cycles (repeatable)"),
    out_dir: Path = typer.Option(Path("results/tables"), "--out", metavar="DIR", help="output folder"),
    sets: Optional[List[str]] = SetOpt,
    quiet: bool = typer.Option(False, "--quiet", "-q", help="no progress output"),
):
    """Rebuild a thesis table (6.2) into results/tables/."""
    from .studies import table62
    runs = {"6.2": table62.run, "convergence": table62.convergence}
    if number not in runs:
        raise InputError(f"table {number}: available are {', '.join(runs)}")
    ls = _load(config, sets)
    from .io.outdir import writable_dir
    writable_dir(out_dir)
    with _progress(quiet) as progress:
        path = runs[number](ls, out_dir, cycle or None, progress)
    err.print(f"wrote {path}")


@app.command(epilog="Example: hevdp reproduce --quick --only reference")
def reproduce(
    quick: bool = typer.Option(False, "--quick", help="coarse grids and fewer sweep points (minutes, for CI)"),
    root: Path = typer.Option(Path("results"), "--out", metavar="DIR", help="results root (quick mode: <root>/quick)"),
    only: Optional[List[str]] = typer.Option(None, "--only", metavar="ID", help=f"restrict to these studies of the report (repeatable): {_study_ids()}"),
    jobs: Optional[int] = typer.Option(None, "--jobs", "-j", min=1, metavar="N", help="worker processes per study (default: cores)"),
):
    """Run (or resume) every chapter-6 study and write the report beside the thesis's values."""
    from .report.build import reproduce as build
    md, page = build(root, quick, only or None, jobs, log=lambda m: err.print(escape(m)))
    err.print(f"wrote {md} and {page}")


@app.command(epilog="Example: hevdp version")
def version():
    """Print the hevdp version."""
    print(__version__)


def _print_version(value: bool) -> None:
    if value:
        print(__version__)
        raise typer.Exit()


@app.callback()
def _options(_version: bool = typer.Option(False, "--version", callback=_print_version, is_eager=True,
                                           help="print the hevdp version and exit")) -> None:
    """Globally optimal energy management of hybrid electric vehicles by dynamic programming."""


def _notices_as_warning_lines() -> None:
    """hevdp's own notices (``HevdpWarning``, e.g. a deprecated scenario key) as one
    ``warning:`` line each, as the study's notices; other warnings as Python prints them."""
    import warnings
    shown = warnings.showwarning

    def show(message, category, filename, lineno, file=None, line=None):
        if issubclass(category, HevdpWarning):
            err.print(f"[yellow]warning:[/] {escape(str(message))}", highlight=False, soft_wrap=True)
        else:
            shown(message, category, filename, lineno, file, line)

    warnings.showwarning = show


def main() -> None:
    """Entry point: exit 0 done, 2 bad input, 3 infeasible, 4 environment (disk, memory),
    130 / 143 / 129 interrupted by SIGINT / SIGTERM / SIGHUP (docs/reliability.md)."""
    from . import signals
    signals.install()   # SIGTERM (scancel, kill) and SIGHUP (a closed terminal) as Ctrl-C
    _notices_as_warning_lines()
    sys.exit(execute())


def execute(args: Optional[List[str]] = None, prog_name: Optional[str] = None) -> int:
    """One command (``args``, else the process's arguments) and its exit code: a bad input, an
    infeasible scenario or a failure of the machine told in one line on stderr. An interrupted
    command exits the process at once (``_exit_interrupted``). ``main`` wraps it with the
    process's signal handlers and notices; the test suite calls it to run a command in the
    test's process, without a new interpreter."""
    from . import environment, signals
    signals.forget_stopped()
    try:
        environment.check_process()   # a deleted working folder, NUMBA_NUM_THREADS=0, ...
        rc = app(args=args, prog_name=prog_name, standalone_mode=False)
    except Interrupted as exc:  # a sweep stopped by a signal: its finished cases are on disk
        _exit_interrupted(str(exc), exc.exit_code)
    except (InputError, EnvironmentFailure) as exc:
        err.print(f"[bold red]error:[/] {escape(str(exc))}", highlight=False, soft_wrap=True)
        return exc.exit_code
    except (OSError, MemoryError) as exc:   # the machine: a full disk, a read-only folder, no memory
        err.print(f"[bold red]error:[/] {escape(environment.describe(exc))}", highlight=False, soft_wrap=True)
        return EnvironmentFailure.exit_code
    except KeyboardInterrupt as exc:
        _exit_interrupted("interrupted; finished outputs are kept", signals.exit_code(getattr(exc, "signum", None)))
    except typer.Abort:
        if signals.stopped() is not None:
            _exit_interrupted("", 130)
        return 130
    except typer.Exit as exc:
        return getattr(exc, "exit_code", 0) or 0
    except Exception as exc:  # usage errors of the command line itself
        show = getattr(exc, "show", None)
        if show is None or not hasattr(exc, "exit_code"):
            raise
        show()
        return 2
    if rc == 130:  # typer turns a KeyboardInterrupt outside a sweep into the return value 130
        _exit_interrupted("interrupted; finished outputs are kept", signals.exit_code())
    return rc if isinstance(rc, int) else 0


def _exit_interrupted(message: str, code: int = 130) -> None:
    """Exit at once (130, 143, 129): every output is written atomically and the workers are
    stopped, so the interpreter's teardown of numba, pandas and matplotlib (1-2 s) is skipped;
    a further signal meanwhile is ignored. A run a signal stopped reports its kept cases even
    when a further signal replaced its ``Interrupted`` on the way here (``signals.stopped``)."""
    from .signals import ignore_all, stopped
    ignore_all()
    first = stopped()
    if first is not None:   # a further signal cut the unwinding of a stopped run: its report
        message, code = str(first), first.exit_code
    err.print(message, markup=False, highlight=False)
    if "multiprocessing" in sys.modules:   # the stopped pool's semaphores, released (no "leaked" warning)
        from multiprocessing import util
        util._run_finalizers(0)
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)


if __name__ == "__main__":
    main()
