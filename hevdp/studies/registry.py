"""Which function runs a scenario of each study kind (``study.kind``; the kinds and what they
allow are ``hevdp.config.studies``). Each study's module is imported when a scenario of its
kind runs: importing all of them (pandas, matplotlib, every architecture) took seconds of
every command's start."""

from __future__ import annotations

from importlib import import_module
from pathlib import Path

from ..config.loader import LoadedScenario
from ..config.studies import BY_KIND

# study.kind -> (module of hevdp.studies, function)
STUDIES = {"reference": ("reference", "run_reference"), "periodic": ("reference", "run_periodic"),
           "cost_optimal": ("cost_optimal", "run_cost_optimal"), "sizing_sources": ("sizing_sources", "run_sizing_sources"),
           "thermal": ("thermal", "run_thermal"), "start_stop": ("start_stop", "run_start_stop"),
           "sizing_motors": ("sizing_motors", "run_sizing_motors"), "causal": ("causal", "run_causal"),
           "realtime": ("realtime", "run_realtime"),
           "architectures": ("architectures", "run_architectures")}


def study_function(kind: str):
    module, name = STUDIES[kind]
    return getattr(import_module(f"{__package__}.{module}"), name)


def run_study(ls: LoadedScenario, out: Path, only, progress, warn, jobs: int | None = None):
    kind = ls.scenario.study.kind
    fn = study_function(kind)
    from ..vehicles import require_study
    require_study(ls.scenario.vehicle, kind, f"{ls.path}: ")
    if ls.scenario.sweep and not BY_KIND[kind].sweep:
        from ..errors import ConfigError
        raise ConfigError(f"{ls.path}: sweep: the {kind} study does not take a sweep block")
    return fn(ls, Path(out), only, progress, warn, jobs=jobs)
