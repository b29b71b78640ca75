"""The two engines of a step problem (hevdp.dp.prototype: NumPy; hevdp.dp.general: the step
function compiled into the general kernel): the same optimum, equal to brute force, with
state-dependent dynamics, one and two states, one and two controls; boundary lines and the
penalty for steps smaller than a grid cell."""

from __future__ import annotations

import itertools
from dataclasses import replace

import numpy as np
import pytest
import stepmodels as sm

from hevdp.dp import SecondState, StageGrids, StepProblem, solve
from hevdp.dp import general, shift_step
from hevdp.dp.prototype import control_table
from hevdp.errors import InfeasibleError, InputError

DX, DY = 1 / 16, 1 / 8


def on_general(p: StepProblem) -> StepProblem:
    return replace(p, engine="general")


def node_problem(seed: int, states: int, controls: int, N: int = 4) -> StepProblem:
    rng = np.random.default_rng(seed)
    W = np.column_stack([rng.integers(1, 3, N), rng.uniform(0.5, 2, N), rng.uniform(-1, 1, N), rng.uniform(0.3, 2, N)])
    grid = np.array([-2.0, -1.0, 0.0, 1.0, 2.0])
    ctrl = grid if controls == 1 else {"a": grid, "b": np.array([-1.0, 0.0, 1.0])}
    step = {(1, 1): sm.node_1x1u, (1, 2): sm.node_1x2u, (2, 1): sm.node_2x1u, (2, 2): sm.node_2x2u}[states, controls]
    second = SecondState("y", (0.0, 1.0), 9, x0=0.5, final=0.5, final_tol=DY) if states == 2 else None
    return StepProblem(step=step, controls=ctrl, exo=W, params=np.array([0.0, DX, 0.0, DY]), x0=0.5,
                       x_bounds=(0.0, 1.0), x_final=0.5, x_final_tol=DX, state="level", second=second)


def brute_force(p: StepProblem) -> float:
    """The cheapest control sequence from x0 that keeps every state in bounds and ends in the
    final bands (the model called point by point, as plain Python)."""
    U = control_table(p.controls)[1]
    tol = 1e-9
    best = np.inf
    for seq in itertools.product(range(U.shape[0]), repeat=p.n_stages):
        x = p.x0 if p.second is None else (p.x0, p.second.x0)
        cost = 0.0
        for k, j in enumerate(seq):
            u = float(U[j, 0]) if U.shape[1] == 1 else tuple(map(float, U[j]))
            xn, c = p.step(k, x, u, p.exo[k], p.params)
            cost += float(c)
            x = float(xn) if p.second is None else tuple(map(float, xn))
            xs = (x,) if p.second is None else x
            bounds = [p.x_bounds] + ([p.second.bounds] if p.second is not None else [])
            if any(not lo - tol <= v <= hi + tol for v, (lo, hi) in zip(xs, bounds)):
                cost = np.inf
                break
        xs = (x,) if p.second is None else x
        finals = [(p.x_final, p.x_final_tol)] + ([(p.second.final, p.second.final_tol)] if p.second else [])
        if all(abs(v - f) <= t + tol for v, (f, t) in zip(xs, finals)):
            best = min(best, cost)
    return best


def both_equal_brute_force(p: StepProblem) -> tuple:
    """(prototype, general kernel) solutions of p on the DX grid, both at its brute-force optimum."""
    grids = StageGrids.full(0.0, 1.0, DX, p.n_stages)
    best = brute_force(p)
    assert np.isfinite(best)
    proto = solve(p, grids)
    comp = solve(on_general(p), grids)
    assert proto.cost == pytest.approx(best, rel=1e-12, abs=1e-12)
    assert comp.cost == pytest.approx(proto.cost, rel=1e-12, abs=1e-12)
    return proto, comp


@pytest.mark.parametrize("states,controls", [(1, 1), (1, 2), (2, 1), (2, 2)])
@pytest.mark.parametrize("seed", [0, 1])
def test_prototype_and_compiled_equal_brute_force(states, controls, seed):
    p = node_problem(seed, states, controls)
    proto, comp = both_equal_brute_force(p)
    assert np.array_equal(comp.control_index, proto.control_index)
    # results by the model's own names
    assert np.array_equal(comp["level"], comp.x)
    if states == 2:
        assert np.array_equal(comp["y"], comp.y) and abs(comp.y[-1] - 0.5) <= DY + 1e-9
    if controls == 2:
        assert set(comp.named) >= {"a", "b"} and np.array_equal(comp["b"], comp.control2)


@pytest.mark.parametrize("model,states", [(sm.smooth_1x2u, 1), (sm.smooth_2x1u, 2)])
@pytest.mark.parametrize("penalty", [None, 50.0])
def test_prototype_and_compiled_equal_between_nodes(model, states, penalty):
    """Next states off the nodes: interpolation, boundary lines (one state) or the penalty; the
    two engines follow one rule (1e-12)."""
    rng = np.random.default_rng(3)
    N = 12
    W = rng.uniform(-0.5, 1.0, (N, 1))
    ctrl = {"a": np.linspace(-1, 1, 7), "b": np.array([0.0, 0.5])} if states == 1 else np.linspace(-1, 1, 9)
    second = SecondState("heat", (0.0, 1.0), 11, x0=0.2) if states == 2 else None
    p = StepProblem(step=model, controls=ctrl, exo=W, params=np.array([0.03, 0.01]), x0=0.5, x_bounds=(0.0, 1.0),
                    x_final=0.55, x_final_tol=0.02, second=second, penalty=penalty)
    grids = StageGrids.full(0.0, 1.0, 1 / 20, N)
    proto, comp = solve(p, grids), solve(on_general(p), grids)
    assert np.isfinite(proto.cost)
    assert comp.cost == pytest.approx(proto.cost, rel=1e-12)
    assert np.allclose(comp.x, proto.x, rtol=0, atol=1e-12)
    assert np.array_equal(comp.control_index, proto.control_index)


@pytest.mark.parametrize("states", [1, 2])
def test_parallel_stage_kernel_equals_serial_twin(states):
    rng = np.random.default_rng(5)
    N = 8
    model = sm.smooth_1x2u if states == 1 else sm.smooth_2x1u
    ctrl = {"a": np.linspace(-1, 1, 7), "b": np.array([0.0, 0.5])} if states == 1 else np.linspace(-1, 1, 9)
    second = SecondState("heat", (0.0, 1.0), 11, x0=0.2) if states == 2 else None
    p = StepProblem(step=model, controls=ctrl, exo=rng.uniform(-0.5, 1.0, (N, 1)), params=np.array([0.03, 0.01]),
                    x0=0.5, x_bounds=(0.0, 1.0), x_final=None, second=second, engine="general")
    grids = StageGrids.full(0.0, 1.0, 1 / 300, N)      # more nodes than threads x blocks
    par = general.backward_pass(p, grids, parallel=True)
    ser = general.backward_pass(p, grids, parallel=False)
    for a, b in zip(par[:5], ser[:5]):
        assert (a is None and b is None) or np.array_equal(a, b, equal_nan=True)
    assert par[5:] == ser[5:]


def slow_problem(**kw) -> StepProblem:
    """Steps of at most 0.1 of a cell of the coarse grid (1/20), a final window 3 coarse nodes wide."""
    N = 60
    W = np.random.default_rng(7).uniform(-1, 1, (N, 1))
    return StepProblem(step=sm.slow_step, controls=np.linspace(-1, 1, 11), exo=W, params=np.array([0.1 / 20]),
                       x0=0.3, x_bounds=(0.0, 1.0), x_final=0.5, x_final_tol=1 / 20, **kw)


def test_steps_below_a_grid_cell_are_solved_and_converge():
    p = slow_problem()
    costs = [solve(p, StageGrids.full(0.0, 1.0, 1 / (20 * r), p.n_stages)).cost for r in (1, 2, 4, 8, 16)]
    assert all(np.isfinite(costs))
    diffs = np.abs(np.diff(costs))
    assert diffs[-1] < 0.2 * diffs[0] and diffs[-1] < 1e-3 * abs(costs[-1])
    coarse = StageGrids.full(0.0, 1.0, 1 / 20, p.n_stages)
    comp = solve(on_general(p), coarse)
    assert comp.cost == pytest.approx(costs[0], rel=1e-12)
    assert abs(comp.x[-1] - 0.5) <= 1 / 20 + 1e-9
    # without boundary lines the same problem is refused, and the message names the grid as the cause
    with pytest.raises(InfeasibleError, match="the cause may be the grid.*0.1 of a grid cell.*boundary_lines=True"):
        solve(slow_problem(boundary_lines=False), coarse)
    # the penalty solves it too, with an admissible trajectory no cheaper than the exact optimum
    pen = solve(slow_problem(penalty=1e3), coarse)
    assert abs(pen.x[-1] - 0.5) <= 1 / 20 + 1e-9 and pen.cost >= costs[-1] - 1e-3 * abs(costs[-1])
    assert solve(slow_problem(penalty=1e3, engine="general"), coarse).cost == pytest.approx(pen.cost, rel=1e-12)


MAIN_GAIN = 0.5
MAIN_TABLE = np.array([1.0, 2.0])


def main_helper(x, u):
    return MAIN_GAIN * x * u


def main_step(k, x, u, w, p):
    return x + 0.25 * u, np.where(u > w[0], np.inf, main_helper(x, u) + u * u)


def main_table_step(k, x, u, w, p):
    return x + u, MAIN_TABLE[0] * u


def test_step_defined_in_main_is_compiled_from_its_source():
    """A step function of a notebook or a script (module __main__): the kernel module holds its
    source and that of the helper it calls, its constants and imports; data it reads from
    __main__ gets an error that says to pass it in params."""
    for f in (main_step, main_helper, main_table_step):
        f.__module__ = "__main__"
    p = StepProblem(step=main_step, controls=[-1.0, 0.0, 1.0], exo=np.array([[0.5], [1.0], [1.0]]), x0=0.5,
                    x_bounds=(0.0, 1.0), x_final=0.5, x_final_tol=0.3)
    grids = StageGrids.full(0.0, 1.0, 0.25, 3)
    assert solve(p.compiled(), grids).cost == pytest.approx(solve(p, grids).cost, rel=1e-12)
    source = general.main_source(main_step)
    assert "MAIN_GAIN = float('0.5')" in source and "def main_helper" in source and "import numpy as np" in source
    with pytest.raises(InputError, match="reads MAIN_TABLE .* pass it in params"):
        solve(replace(p, step=main_table_step).compiled(), grids)


def test_compiled_engine_takes_the_shift_engine_for_a_state_independent_increment():
    rng = np.random.default_rng(11)
    N = 10
    p = StepProblem(step=sm.coulomb_1x2u, controls={"a": np.linspace(-1, 1, 9), "b": [0.0, 1.0]},
                    exo=rng.uniform(-1, 1, (N, 1)), params=np.array([0.03, 0.01]), x0=0.5, x_bounds=(0.0, 1.0),
                    x_final=0.5, x_final_tol=0.01, state="level")
    assert shift_step.shift_problem(p) is not None
    assert shift_step.shift_problem(node_problem(0, 1, 2)) is None          # a state-dependent increment
    grids = StageGrids.full(0.0, 1.0, 1 / 40, N)
    proto, fast, gen = solve(p, grids), solve(p.compiled(), grids), solve(on_general(p), grids)
    assert fast.cost == pytest.approx(proto.cost, rel=1e-12) and gen.cost == pytest.approx(proto.cost, rel=1e-12)
    assert np.array_equal(fast.control_index, proto.control_index) and np.allclose(fast.x, proto.x, atol=1e-12)
    assert np.array_equal(fast["b"], proto["b"]) and np.array_equal(fast["level"], fast.x)
    # a broken promise is refused; False keeps the general kernel
    with pytest.raises(InputError, match="depends on the state"):
        solve(replace(node_problem(0, 1, 2), engine="compiled", increment_independent_of_x=True),
              StageGrids.full(0.0, 1.0, DX, 4))
    assert shift_step.shift_problem(replace(p, increment_independent_of_x=False)) is None


def test_memory_estimate_counts_combinations_and_the_second_state():
    from hevdp.dp.memory import estimate

    nbytes, transitions, shape = estimate(node_problem(0, 2, 2), 17)
    assert transitions == 4 * 17 * 9 * 15 and "9 y nodes" in shape and "15 control combinations" in shape
    assert nbytes >= 8 * 5 * 18 * 10


def test_a_step_numba_cannot_compile_is_an_input_error_naming_the_way_out():
    p = StepProblem(step=sm.uncompilable_step, controls=[0.0, 1.0], exo=2, x0=0.0, x_bounds=(0.0, 4.0), x_final=None)
    grids = StageGrids.full(0.0, 4.0, 1.0, 2)
    with pytest.raises(InputError, match=r"(?s)numba cannot compile the step function.*engine=\"prototype\" runs any"):
        solve(on_general(p), grids)
    assert solve(p, grids).cost == 0.0


@pytest.mark.parametrize("states,controls", [(1, 1), (2, 1), (2, 2)])
@pytest.mark.parametrize("seed", [2, 3])
def test_boundary_lines_between_the_nodes_keep_the_brute_force_optimum(states, controls, seed):
    """Final windows whose edges lie between the nodes: the boundary lines (one pair per stage,
    and per y node with two states, where y stays on its nodes as a discrete layer) sit
    between the nodes, and both engines still give the brute-force optimum."""
    p = node_problem(seed, states, controls)
    p = replace(p, x_final_tol=1.5 * DX,
                second=None if states == 1 else replace(p.second, final_tol=1.5 * DY))
    both_equal_brute_force(p)
    _, BL, BH, *_ = general.backward_pass(on_general(p), StageGrids.full(0.0, 1.0, DX, p.n_stages))
    pos = np.concatenate([BL[:-1].ravel(), BH[:-1].ravel()]) / DX
    pos = pos[np.isfinite(pos)]
    assert np.any(np.abs(pos - np.round(pos)) > 1e-6)       # some boundary state lies between nodes


def slow_two_state(discrete: bool, **kw) -> StepProblem:
    """Steps of at most 0.1 of a cell of the coarse grid (1/20) in the first state, a final
    window 3 coarse nodes wide; the second state continuous (a temperature on 5 nodes) or
    discrete (an engine on/off, its step returns only 0 or 1)."""
    N = 60
    W = np.random.default_rng(7).uniform(-1, 1, (N, 1))
    a = np.linspace(-1, 1, 41)
    if discrete:
        step, ctrl, params = sm.slow_onoff, {"a": a, "b": [0.0, 1.0]}, np.array([0.1 / 20])
        second = SecondState("on", (0.0, 1.0), 2, x0=0.0)
    else:
        step, ctrl, params = sm.smooth_2x1u, a, np.array([0.1 / 20 / 1.5, 0.0])
        second = SecondState("heat", (0.0, 1.0), 5, x0=0.2)
    return StepProblem(step=step, controls=ctrl, exo=W, params=params, x0=0.3, x_bounds=(0.0, 1.0), x_final=0.5,
                       x_final_tol=1 / 20, second=second, **kw)


@pytest.mark.slow
@pytest.mark.parametrize("discrete", [False, True])
def test_two_state_steps_below_a_grid_cell_are_solved_and_converge(discrete):
    p = slow_two_state(discrete)
    coarse = StageGrids.full(0.0, 1.0, 1 / 20, p.n_stages)
    for r in (1, 2):
        g = StageGrids.full(0.0, 1.0, 1 / (20 * r), p.n_stages)
        proto, comp = solve(p, g), solve(on_general(p), g)
        assert np.isfinite(proto.cost) and comp.cost == pytest.approx(proto.cost, rel=1e-12)
        assert np.array_equal(comp.control_index, proto.control_index)
        assert np.allclose(comp.x, proto.x, rtol=0, atol=1e-12) and np.allclose(comp.y, proto.y, rtol=0, atol=1e-12)
    costs = [solve(on_general(p), StageGrids.full(0.0, 1.0, 1 / (20 * r), p.n_stages)).cost
             for r in (1, 2, 4, 8, 16, 32)]
    diffs = np.abs(np.diff(costs))
    assert diffs[-1] < 0.2 * diffs[0] and diffs[-1] < 1e-3 * abs(costs[-1])
    if discrete:
        assert set(np.unique(comp.y)) <= {0.0, 1.0}
    # without boundary lines the same problem is refused, and the message names the grid as the cause
    with pytest.raises(InfeasibleError, match="the cause may be the grid.*of a grid cell.*boundary_lines=True"):
        solve(slow_two_state(discrete, boundary_lines=False), coarse)
    # the penalty solves it too, on both engines alike
    pen = solve(slow_two_state(discrete, penalty=1e3), coarse)
    assert abs(pen.x[-1] - 0.5) <= 1 / 20 + 1e-9
    assert solve(slow_two_state(discrete, penalty=1e3, engine="general"), coarse).cost == pytest.approx(pen.cost,
                                                                                                         rel=1e-12)
