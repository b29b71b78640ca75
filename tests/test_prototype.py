"""The quick path for prototypes (hevdp.dp.prototype): a model as one Python function
step(k, x, u, w, params) -> (x_next, cost) on the engine's grids, bands and IDP."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
import toymodels as toy

from hevdp.dp import StageGrids, StepProblem, solve, solve_idp
from hevdp.errors import InfeasibleError


def toy_step(k, x, u, w, P):
    """The buffer of tests/toymodels.py, rate 1/16: the plain-numpy cost and the shift."""
    return x - u / 16.0, toy.toy_cost_np(P, w, x, u)


def step_problem(demand, controls, x_final, **params):
    N = len(demand)
    W = np.column_stack([np.asarray(demand, float), np.full(N, np.inf)])
    return StepProblem(step=toy_step, controls=np.asarray(controls, float), exo=W, params=toy.toy_params(**params),
                       x0=0.5, x_bounds=(0.0, 1.0), x_final=x_final, x_final_tol=1e-9)


def brute_force(p: StepProblem) -> float:
    best = np.inf
    for seq in itertools.product(range(p.controls.size), repeat=p.n_stages):
        x, c = p.x0, 0.0
        for k, j in enumerate(seq):
            xn, ck = toy_step(k, x, p.controls[j], p.exo[k], p.params)
            c += float(ck)
            x = float(xn)
            if not 0.0 <= x <= 1.0:
                c = np.inf
        if p.x_final is None or abs(x - p.x_final) <= 1e-9:
            best = min(best, c)
    return best


@pytest.mark.parametrize("seed", [0, 1])
def test_step_problem_equals_brute_force_and_the_compiled_engine(seed):
    """On-grid increments (multiples of 1/16): the prototype is exact (brute force) and gives
    the one-state engine's optimum on the same model."""
    rng = np.random.default_rng(seed)
    N, U = 5, [-2.0, -1.0, 0.0, 1.0, 3.0]
    demand = rng.uniform(-2, 3, N)
    p = step_problem(demand, U, 0.5, a=0.3, umax0=2.0, umax1=1.0)
    grids = StageGrids.full(0.0, 1.0, 1 / 16, N)
    sol = solve(p, grids)
    best = brute_force(p)
    assert np.isfinite(best)
    assert sol.cost == pytest.approx(best, rel=1e-12, abs=1e-12)
    assert abs(sol.x[-1] - 0.5) <= 1e-9
    eng = solve(toy.build_toy_problem(demand, U, 0.5, 0.5, 1e-9, a=0.3, umax0=2.0, umax1=1.0), grids)
    assert sol.cost == pytest.approx(eng.cost, rel=1e-12, abs=1e-12)
    idp = solve_idp(p, 1 / 16, 3, 0.5)      # the engine's IDP drives the prototype too
    assert idp.final.cost == pytest.approx(best, rel=1e-9)


def test_step_problem_infeasible_names_the_stage():
    p = step_problem([5.0, 5.0, 5.0], [0.0, 1.0], 0.9)   # 0.9 lies between nodes: never met
    with pytest.raises(InfeasibleError, match="time step"):
        solve(p, StageGrids.full(0.0, 1.0, 1 / 16, 3))
