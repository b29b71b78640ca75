"""The cases of a scenario: its cycles x the cartesian product of its sweep block
(``expand``), and how many there are before any is built (``count_cases``). Light on purpose:
``hevdp validate`` lists a sweep's cases without loading pandas, numba or the engine; the
runner (``hevdp.runner.sweep``) runs them."""

from __future__ import annotations

import itertools

from ..config.keys import case_key, stable_hash
from ..config.loader import LoadedScenario, apply_overrides
from ..config.loader import shorten as short
from .cases import Case
from .fingerprints import fingerprint


def _axes(ls: LoadedScenario, only_cycles: list[str] | None, cycle_names: list[str] | None) -> dict[str, list]:
    """The sweep's axes, cycles first: the cycle names (``cycle_names``, else the scenario's,
    restricted to ``only_cycles``), then every other swept key with its values."""
    sc = ls.scenario
    names = cycle_names if cycle_names is not None else sc.cycle_names
    axes = {"cycle.name": [n for n in names if not only_cycles or n in only_cycles]}
    axes.update({k: list(v) for k, v in sc.sweep.items() if k != "cycle.name"})
    return axes


def expand(ls: LoadedScenario, only_cycles: list[str] | None = None, cycle_names: list[str] | None = None) -> list[Case]:
    """Cases of a scenario: its cycles x the cartesian product of its sweep block. A sweep
    key that is not a valid scenario path is an error naming it."""
    axes = _axes(ls, only_cycles, cycle_names)
    base = ls.scenario.model_copy(update={"sweep": {}})
    cases = []
    for combo in itertools.product(*axes.values()):
        assign = dict(zip(axes.keys(), combo))
        case_sc = apply_overrides(base, assign, origin=f"{ls.path}: sweep case {short(assign)}")
        cases.append(Case(stable_hash(case_key(case_sc))[:12], assign, case_sc, fingerprint(case_sc, ls.base_dir)))
    return cases


def count_cases(ls: LoadedScenario, only_cycles: list[str] | None = None, cycle_names: list[str] | None = None) -> int:
    """How many cases ``expand`` gives (the product of the axis lengths, nothing built);
    ``SizeError`` above the limit of ``hevdp.limits.max_cases``."""
    from ..limits import check_case_count
    axes = _axes(ls, only_cycles, cycle_names)
    return check_case_count({k: len(v) for k, v in axes.items()}, str(ls.path))
