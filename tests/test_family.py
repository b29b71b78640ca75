"""Families: problems that differ only in one model parameter (the current weight beta) solved
in one backward recursion (``onestate.solve_family``, ``hevdp.dp.first_pass_family``) must
give every member, bit for bit, what ``solve`` gives it alone; whatever is no family falls
back to solving one by one; the cost study's grouped cases equal its cases run alone."""

from __future__ import annotations

import re
from dataclasses import replace

import numpy as np
import pytest
from numba import njit

from conftest import slice_demand
from hevdp.dp import ModelSpec, first_pass_family, solve
from hevdp.dp.core import StageGrids
from hevdp.dp.onestate import family_of, solve_family
from hevdp.threads import limit
from hevdp.vehicles.series import dp_model as sd
from hevdp.vehicles.series.problems import build_soc_problem
from hevdp.vehicles.soc import control_grid

BETAS = (0.0, 0.05, 0.3, 1.0)


@njit(cache=True, inline="always")
def doubled_finish(s, u, beta, p):
    """A wrong split: twice the current weight (the spot check must refuse it)."""
    return (s + 2.0 * beta * u * u * 1e-5) * p.dt


def _family(bus, braunschweig, stages=300, betas=BETAS):
    demand = slice_demand(braunschweig[1], 0, stages)
    U = control_grid(-120.0, 480.0, 2.0)
    base = build_soc_problem(bus, demand, U, 0.85, 0.85, 2e-5, 1.0)
    return [replace(base, params=base.params._replace(beta=b)) for b in betas]


def _grids(p, dx=2e-3):
    lo, hi = p.x_bounds
    return StageGrids.full(lo, hi, dx, p.n_stages)


def _same_solution(a, b):
    return (np.array_equal(a.x, b.x) and np.array_equal(a.control_index, b.control_index)
            and np.array_equal(a.stage_cost, b.stage_cost) and a.cost == b.cost and a.transitions == b.transitions
            and np.array_equal(a.bounds_lo, b.bounds_lo, equal_nan=True)
            and np.array_equal(a.bounds_hi, b.bounds_hi, equal_nan=True) and a.cost_to_go_x0 == b.cost_to_go_x0)


def _shared_equals_alone(shared_pass, probs, threads: int) -> list:
    """``shared_pass(probs, grids)`` on ``threads`` threads: each member's solution bit for bit
    what ``solve`` gives it alone (returned)."""
    grids = _grids(probs[0])
    with limit(threads):
        shared = shared_pass(probs, grids)
        alone = [solve(p, grids) for p in probs]
    assert shared is not None and len(shared) == len(probs)
    for a, b in zip(shared, alone):
        assert _same_solution(a, b)
    return shared


@pytest.mark.parametrize("threads", [1, 2])
def test_family_pass_equals_each_member_alone(bus, braunschweig, threads):
    probs = _family(bus, braunschweig)
    assert family_of(probs)
    fam = _shared_equals_alone(solve_family, probs, threads)
    costs = [s.cost for s in fam]
    assert costs == sorted(costs) and costs[0] < costs[-1]   # the weight costs something


def test_first_pass_family_is_the_first_pass_of_run(bus, braunschweig):
    """``run(first=)`` with the family's pass gives the IDP of the problem alone."""
    from hevdp.dp import run

    probs = _family(bus, braunschweig, betas=(0.0, 0.5))
    firsts = first_pass_family(probs, 2e-3)
    for p, f in zip(probs, firsts):
        a, b = run(p, 2e-3, "idp", 3, 0.5, first=f), run(p, 2e-3, "idp", 3, 0.5)
        assert len(a.iterations) == 3 and all(_same_solution(x, y) for x, y in zip(a.iterations, b.iterations))


def test_what_is_no_family_is_solved_one_by_one(bus, braunschweig):
    probs = _family(bus, braunschweig, betas=(0.0, 0.5))
    other_start = [probs[0], replace(probs[1], x0=0.8)]
    other_model = [replace(p, model=sd.SOC_VMIN) for p in probs]
    other_r = [probs[0], replace(probs[1], params=probs[1].params._replace(r=probs[1].params.r * 1.1))]
    for group in (other_start, other_model, other_r, probs[:1]):
        assert not family_of(group)
        assert first_pass_family(group, 2e-3) is None


def test_a_family_that_fails_leaves_the_error_to_the_solve(bus, braunschweig):
    """A final band off the grid: the shared pass gives up (None), ``solve`` reports it."""
    from hevdp.errors import InfeasibleError

    probs = [replace(p, x_final=0.99) for p in _family(bus, braunschweig, betas=(0.0, 0.5))]
    assert family_of(probs)
    assert solve_family(probs, _grids(probs[0])) is None
    with pytest.raises(InfeasibleError):
        solve(probs[0], _grids(probs[0]))


def test_a_wrong_cost_split_is_refused(bus, braunschweig):
    spec = ModelSpec(features=sd.soc_features, cost=sd.soc_cost, n_features=sd.N_FEATURES,
                     family_parameter="beta", cost_shared=sd.soc_cost_shared, cost_finish=doubled_finish)
    probs = [replace(p, model=spec) for p in _family(bus, braunschweig, betas=(0.0, 0.5))]
    with pytest.raises(ValueError, match="cost split"):
        solve_family(probs, _grids(probs[0]))


def test_the_split_goes_together():
    with pytest.raises(ValueError, match="go together"):
        ModelSpec(features=sd.soc_features, cost=sd.soc_cost, n_features=sd.N_FEATURES, family_parameter="beta")


def test_cost_study_groups_equal_its_cases_alone(tmp_path):
    """The cost study's tasks (one per cycle and capacity, its betas together) give the rows
    and trajectories of its cases run one by one, an infeasible capacity included."""
    import os

    import pandas as pd

    from conftest import braunschweig_head
    from hevdp.config.loader import load_scenario
    from hevdp.studies import cost_optimal
    from hevdp.runner import sweep

    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    cyc = braunschweig_head(200, tmp_path)
    ls = load_scenario(os.path.join(root, "configs", "cost_optimal.yaml"), overrides=[
        f"cycle.name={cyc}", "solver.soc_step=0.005", "sweep.vehicle.battery.capacity_Ah=[3, 60]",
        "sweep.objective.beta=[0, 0.2, 1]"])
    cases = sweep.expand(ls)
    units = sweep._units(cost_optimal.COST_CASES, cases)
    assert [len(u) for u in units] == [3, 3]
    from hevdp.vehicles import case_setup
    from hevdp.vehicles.series.problems import case_problem

    probs = [case_problem(c.scenario, *case_setup(c.scenario, ls.base_dir)) for c in units[1]]
    assert first_pass_family(probs, 0.005) is not None   # the feasible group shares its pass
    grouped = [r for u in units for r in cost_optimal.cost_cases(u, ls.base_dir)]
    alone = [cost_optimal.cost_case(c, ls.base_dir) for c in cases]
    assert [r["feasible"] for r, _ in alone] == [False] * 3 + [True] * 3
    for (ra, ta), (rb, tb) in zip(grouped, alone):
        ra, rb = dict(ra, runtime_s=0.0), dict(rb, runtime_s=0.0)
        assert pd.Series(ra).equals(pd.Series(rb))
        assert (ta is None and tb is None) or ta.equals(tb)


# --- starts: one problem from several initial states ------------------------------------------

def _starts(bus, braunschweig, starts=(0.85, 0.6, 0.95), stages=300):
    """The family's problem with a free end from several SOC_0 (the periodic study's case)."""
    base = replace(_family(bus, braunschweig, stages, betas=(0.0,))[0], x_final=None)
    return [replace(base, x0=s) for s in starts]


@pytest.mark.parametrize("threads", [1, 2])
def test_starts_pass_equals_each_start_alone(bus, braunschweig, threads):
    from hevdp.dp.onestate import solve_starts, starts_of

    probs = _starts(bus, braunschweig)
    assert starts_of(probs) and not family_of(probs)
    shared = _shared_equals_alone(solve_starts, probs, threads)
    assert len({s.cost for s in shared}) == len(probs)   # the starts do differ


def test_first_pass_of_starts_is_the_first_pass_of_run(bus, braunschweig):
    from hevdp.dp import run

    probs = _starts(bus, braunschweig, starts=(0.85, 0.6))
    firsts = first_pass_family(probs, 2e-3)
    assert firsts is not None
    for p, f in zip(probs, firsts):
        a, b = run(p, 2e-3, "idp", 3, 0.5, first=f), run(p, 2e-3, "idp", 3, 0.5)
        assert len(a.iterations) == 3 and all(_same_solution(x, y) for x, y in zip(a.iterations, b.iterations))


def test_a_start_that_fails_is_left_to_its_own_solve(bus, braunschweig):
    """A start outside the states from which the end can be reached: its member is the error
    its own solve raises (and ``run(first=)`` raises it), the others share the pass; a final
    band off the grid: no shared pass; problems that differ in more than x0 are no group."""
    from hevdp.dp import run
    from hevdp.dp.onestate import solve_starts, starts_of
    from hevdp.errors import InfeasibleError

    probs = [replace(p, x_final=0.85) for p in _starts(bus, braunschweig, starts=(0.85, 0.02))]
    grids = _grids(probs[0])
    shared = solve_starts(probs, grids)
    assert shared is not None and _same_solution(shared[0], solve(probs[0], grids))
    with pytest.raises(InfeasibleError) as alone:
        solve(probs[1], grids)
    assert isinstance(shared[1], InfeasibleError) and str(shared[1]) == str(alone.value)
    assert (shared[1].stage, shared[1].reason) == (alone.value.stage, alone.value.reason)
    with pytest.raises(InfeasibleError, match=re.escape(str(alone.value))):
        run(probs[1], 2e-3, "idp", 3, 0.5, first=shared[1])
    assert solve_starts([replace(p, x_final=0.99) for p in probs], grids) is None
    assert not starts_of([probs[0], replace(probs[1], params=probs[1].params._replace(beta=0.5))])
    assert not starts_of(probs[:1])


def test_periodic_starts_equal_each_start_alone(tmp_path):
    """The periodic study's cases of one cycle (SOC_0 swept, free end, the cycle repeated)
    sharing their full-grid pass give every case, bit for bit, what ``solve_case`` gives it."""
    import os

    from conftest import braunschweig_head
    from hevdp.config.loader import load_scenario
    from hevdp.studies.reference import solve_from_each_start
    from hevdp.vehicles import build_bus, case_cycle, solve_case

    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    ls = load_scenario(os.path.join(root, "configs", "periodic.yaml"), overrides=[
        f"cycle.name={braunschweig_head(150, tmp_path)}", "solver.soc_step=0.005", "solver.current_step_A=2",
        "study.repetitions=2"])
    sc = ls.scenario
    bus = build_bus(sc.vehicle, ls.base_dir)
    cc = case_cycle(bus, sc.cycle.names[0], sc.cycle.dt_s, sc.study.repetitions)
    shared = solve_from_each_start(sc, bus, cc, sc.study.soc0_values)
    alone = [solve_case(sc, bus, cc, soc0=s, soc_final=sc.study.soc_final) for s in sc.study.soc0_values]
    assert len(shared) == 3
    for a, b in zip(shared, alone):
        timing = {"runtime_s": 0, "compile_s": 0, "transitions_per_s": 0}
        assert a.summary() | timing == b.summary() | timing
        assert a.trajectory().equals(b.trajectory())
        assert all(_same_solution(x, y) for x, y in zip(a.result.iterations, b.result.iterations))
