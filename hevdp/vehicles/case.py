"""A case of any architecture: the cycle with the vehicle's per-stage demand on it
(``CaseCycle``, ``checked_case_cycle``), a cycle's power characteristics
(``cycle_power_characteristics``) and the bridge to the DP engine with the scenario's solver
settings and progress per pass (``run_solver``, ``pass_progress``; ``solve_one_by_one`` for a
family of cases without shared work)."""

from __future__ import annotations

import math
import time
from contextlib import contextmanager
from contextvars import ContextVar
from dataclasses import dataclass
from typing import Any, Callable

import numpy as np

from .. import cycles as cyc
from ..config.schema import Scenario
from ..dp import IDPResult, run
from ..dp.blocks import STAGE_PROGRESS
from ..errors import InfeasibleError, VehicleCannotFollowCycle
from ..models.vehicle import stage_kinematics, wheel_power_W
from .compile_ahead import NOTICE as COMPILE_NOTICE


@dataclass(frozen=True)
class CaseCycle:
    name: str
    cycle: cyc.Cycle
    demand: Any          # the architecture's per-stage demand (e.g. ``series.powertrain.TractionDemand``)


def checked_case_cycle(bus, name: str, dt_s: float, repetitions: int, demand, infeasibility):
    """The cycle ``name`` and the vehicle's per-stage demand on it, ``demand(bus, kinematics)``
    (``CaseCycle``); a stage that ``infeasibility(bus, demand, dt_s)`` reports as
    (time step, cause) is an error of the vehicle (``VehicleCannotFollowCycle``, exit 2)."""
    cyc.check_cycle_size(name, dt_s, repetitions)   # before any array of the resampled trace
    c = cyc.load_cycle(name, dt_s=dt_s, repetitions=repetitions)
    dem = demand(bus, stage_kinematics(c.speed_mps, c.grade_percent, c.dt_s))
    bad = infeasibility(bus, dem, c.dt_s)
    if bad is not None:
        raise VehicleCannotFollowCycle(f"the vehicle cannot follow cycle {c.name} (time step {bad[0]}): {bad[1]}")
    return CaseCycle(c.name, c, dem)


def cycle_power_characteristics(bus, c: cyc.Cycle) -> dict:
    """Power rows of Tables 6.1/6.12: mean positive wheel power over the whole cycle (no
    recuperation), maximum wheel power, braking energy at the wheels."""
    kin = stage_kinematics(c.speed_mps, c.grade_percent, c.dt_s)
    pw = wheel_power_W(kin, bus.body, bus.mass_kg)
    dur = kin.dt_s * pw.size
    return {
        "mean_power_kW": float(np.sum(np.maximum(pw, 0.0)) * kin.dt_s / dur / 1e3),
        "max_power_kW": float(np.max(pw) / 1e3),
        "brake_energy_kWh": float(np.sum(np.maximum(-pw, 0.0)) * kin.dt_s / 3.6e6),
    }


# set by pass_progress: called with (pass, passes) after each DP pass of this process's case
PASS_PROGRESS: ContextVar[Callable[[int, int], None] | None] = ContextVar("hevdp_pass_progress", default=None)


@contextmanager
def pass_progress(progress: Callable[[str, float], None], label: str):
    """Report each DP pass of the case run inside (``progress(message, fraction)``) with the
    time so far and an estimate of the time left (passes take about equally long)."""
    t0 = time.perf_counter()

    def hook(k: float, n: int) -> None:
        """``k``: passes done, fractional inside a pass (its backward stages done)."""
        spent = time.perf_counter() - t0
        now = min(n, math.floor(k) + (k > math.floor(k)))
        left = f", about {spent / k * (n - k):.0f} s left" if k > 0 else ""
        progress(f"{label}: DP pass {max(now, 1)}/{n}, {spent:.0f} s{left}", k / n)

    token = PASS_PROGRESS.set(hook)
    told = COMPILE_NOTICE.set(lambda msg: progress(f"{label}: {msg}", 0.0))
    try:
        yield
    finally:
        COMPILE_NOTICE.reset(told)
        PASS_PROGRESS.reset(token)


def run_solver(sc: Scenario, prob, on_iteration=None, method: str | None = None, first=None) -> IDPResult:
    """IDP or one full-grid DP pass (``hevdp.dp.run``) with the scenario's solver settings, for
    either engine, reporting progress to ``pass_progress``. The problem's SOC range is the
    scenario's (study.soc_min .. soc_max). ``first``: the IDP's full-grid pass, solved already
    (``hevdp.dp.first_pass_family``), or the InfeasibleError that pass raised."""
    so = sc.solver
    hint = f"raise solver.soc_step (now {so.soc_step:g}; it sets the state grid) or solver.current_step_A"
    hook = PASS_PROGRESS.get()
    token = None
    if hook is not None:  # progress per pass and, inside a pass, per block of backward stages
        n_pass = so.iterations if (method or so.method) == "idp" else 1
        inner, passes = on_iteration, [0]

        def on_iteration(k, sol):
            if inner:
                inner(k, sol)
            passes[0] = k + 1
            hook(k + 1, n_pass)

        token = STAGE_PROGRESS.set(lambda done, total: hook(passes[0] + done / total, n_pass))
    from .compile_ahead import compile_kernels
    from .final_band import run_with_band

    def solve(p):
        return run(p, so.soc_step, method or so.method, so.iterations, so.reduction_factor, on_iteration, hint,
                   first=first if p is prob else None)
    try:
        compile_s = compile_kernels(prob, so.soc_step)   # apart from the passes' runtime_s
        # a final band finer than the SOC grid can hit is widened to half a cell (recorded)
        res = run_with_band(sc, prob, solve, sc.cycle.dt_s)
        res.compile_s = compile_s
        return res
    finally:
        if token is not None:
            STAGE_PROGRESS.reset(token)


def solve_one_by_one(solve, cases: list) -> list:
    """``solve(sc, vehicle, cc)`` for each case of ``cases``: per case its result or the
    ``InfeasibleError`` it raised (``Architecture.solve_family`` of a bus without shared work)."""
    out = []
    for sc, bus, cc in cases:
        try:
            out.append(solve(sc, bus, cc))
        except InfeasibleError as exc:
            out.append(exc)
    return out
