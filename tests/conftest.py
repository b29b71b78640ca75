"""Shared fixtures of the engine and model tests: the reference bus and slices of a cycle's
traction demand (no fixture here is autouse, so other test modules are not affected)."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from hevdp import cycles as cyc
from hevdp.errors import CycleError

from cli_harness import hevdp

# the shared folder beside the checkout (CI lays it there); cycles there are never committed
SHARED_CYCLES = Path(__file__).resolve().parents[2] / "shared" / "cycles"


def cycle_file(name: str) -> Path:
    """A cycle's file through the search path (HEVDP_CYCLE_PATH), else the shared folder
    beside the checkout."""
    try:
        return cyc.find_cycle(name)
    except CycleError:
        p = SHARED_CYCLES / f"{name}.csv"
        if p.is_file():
            return p
        raise


def slice_demand(demand, start: int, stop: int):
    """The TractionDemand of stages start..stop-1 (every per-stage field sliced)."""
    kw = {}
    for f in dataclasses.fields(demand):
        val = getattr(demand, f.name)
        kw[f.name] = val[start:stop] if isinstance(val, (np.ndarray, list)) else val
    return type(demand)(**kw)


@pytest.fixture(scope="session")
def bus():
    from hevdp.config.loader import load_vehicle
    from hevdp.vehicles import build_bus

    v, base = load_vehicle()
    return build_bus(v, base)


@pytest.fixture(scope="session")
def braunschweig(bus):
    """(cycle, full traction demand) of Braunschweig at dt = 1 s."""
    from hevdp.vehicles.series.powertrain import traction_demand
    from hevdp.models.vehicle import stage_kinematics

    c = cyc.load_cycle(str(cycle_file("braunschweig")), dt_s=1.0)
    kin = stage_kinematics(c.speed_mps, c.grade_percent, c.dt_s)
    return c, traction_demand(bus, kin)


@pytest.fixture(scope="session")
def short_problem(bus, braunschweig):
    """First 300 s of Braunschweig, SOC 0.85 -> 0.85 (band 2e-5), controls -120..480 A step 2 A."""
    from hevdp.vehicles.series.problems import build_soc_problem
    from hevdp.vehicles.soc import control_grid

    demand = slice_demand(braunschweig[1], 0, 300)
    U = control_grid(-120.0, 480.0, 2.0)
    return build_soc_problem(bus, demand, U, 0.85, 0.85, 2e-5, 1.0)


def braunschweig_head(seconds: int, folder: Path) -> Path:
    """A CSV of the first ``seconds`` of Braunschweig in ``folder`` (short cases for tests)."""
    root = Path(__file__).resolve().parents[1]
    d = np.loadtxt(root / "cycles" / "braunschweig.csv", delimiter=",", skiprows=1)[: seconds + 1]
    p = Path(folder) / f"bs{seconds}.csv"
    np.savetxt(p, d, delimiter=",", header="time_s,speed_kmh", comments="", fmt="%.4f")
    return p


def brute_force_onestate(prob, features, cost, n_features: int) -> tuple[float, int]:
    """Exact minimum over all control sequences of a one-state problem's stage costs, by its
    model's own numba functions called from Python (``features``, ``cost``), with the final
    state within 1e-9 of ``prob.x_final``: (minimum cost, number of feasible sequences)."""
    import itertools

    P, T, U, S, W = prob.params, prob.tables, prob.controls, prob.shift, prob.exo
    F = np.empty((n_features, 1))
    col = np.empty(n_features)
    best, count = np.inf, 0
    for seq in itertools.product(range(U.size), repeat=prob.n_stages):
        x, total = prob.x0, 0.0
        for k, j in enumerate(seq):
            features(x, P, T, col)
            F[:, 0] = col
            total += cost(k, F, 0, U[j], W[k], P, T)
            x += S[k, j]
        if np.isfinite(total) and abs(x - prob.x_final) <= 1e-9:
            count += 1
            best = min(best, total)
    return best, count


def run_cost_study(tmp_path: Path, vehicle_file: str, cycle: Path):
    """The cost-optimal study (eq. 6.4) with beta 0 and 1 on a cycle cut and a packaged vehicle
    file (``configs/vehicles/<vehicle_file>``), through the CLI; its summary sorted by beta."""
    import pandas as pd

    root = Path(__file__).resolve().parents[1]
    f = tmp_path / "cost.yaml"
    f.write_text(f"""name: cost_{Path(vehicle_file).stem}
vehicle: {{base: {root / 'configs' / 'vehicles' / vehicle_file}}}
cycle: {{name: {cycle}}}
objective: {{kind: cost}}
solver: {{method: dp, soc_step: 0.005, current_step_A: 5.0}}
study: {{kind: cost_optimal, costs: {{hours_per_year: [2000], fuel_prices_EUR_per_L: [1], battery_prices_EUR_per_kWh: [500]}}}}
output: {{plots: false}}
sweep: {{objective.beta: [0, 1]}}
""")
    r = hevdp("run", str(f), "--quiet", "--out", str(tmp_path / "o"), cwd=root, timeout=600)
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "o" / "answer.md").exists()
    return pd.read_parquet(tmp_path / "o" / "summary.parquet").sort_values("beta")


def check_source_sizing(ls, source_key: str) -> tuple[float, float, int]:
    """sizing_sources of a loaded (short-cut) scenario with a 20 Ah battery, bracket 5..300 kW
    to 2 kW: the architecture's source key is ``source_key``, the size found lies inside the
    bracket and is feasible with the same fuel, one tolerance below is not. Returns (size kW,
    fuel, DP runs)."""
    from hevdp.config.loader import apply_overrides
    from hevdp.studies.sizing_sources import _feasible, min_source_power
    from hevdp.vehicles import architecture_of

    sc = apply_overrides(ls.scenario, {"study.kind": "sizing_sources", "vehicle.battery.capacity_Ah": 20,
                                       "study.sizing.source_power_min_kW": 5, "study.sizing.source_power_max_kW": 300,
                                       "study.sizing.tolerance_kW": 2})
    assert architecture_of(sc.vehicle).source_power_key == source_key
    p, fuel, runs = min_source_power(sc, ls.base_dir)
    assert 5 < p < 300 and np.isfinite(fuel) and runs > 3
    ok, f = _feasible(sc, ls.base_dir, p)
    assert ok and f == pytest.approx(fuel, rel=1e-12)
    assert not _feasible(sc, ls.base_dir, p - 2)[0]
    return p, fuel, runs


@pytest.fixture(scope="module")
def bench():
    """``benchmarks/run.py`` as a module (its problem builders and workers)."""
    import importlib.util

    spec = importlib.util.spec_from_file_location("bench_run", Path(__file__).resolve().parents[1] / "benchmarks" / "run.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod
