"""Tests of the one-state DP engine (hevdp.dp.onestate, template_onestate, codegen) on the bus model and
on a second, non-bus model (tests/toymodels.py: an energy buffer), which shows the engine is
generic: exhaustive enumeration on tiny problems, a plain-numpy reference recursion on random
problems, infeasibility, final-state handling, IDP, grid convergence and a rule-based bound."""

from __future__ import annotations

import itertools
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from numba import njit

import toymodels as toy
from conftest import slice_demand
from hevdp.dp import StageGrids, codegen, solve, solve_idp
from hevdp.errors import InfeasibleError
from hevdp.vehicles.series import dp_model as sd
from hevdp.vehicles.series.problems import build_soc_problem
from hevdp.vehicles.soc import control_grid

EPS_INDEX = 1e-9  # the kernel's next-state range slack, in grid cells


# --------------------------------------------------------------------------- helpers
@pytest.fixture
def one_thread():
    """Run numba's parallel kernels on one thread. The result does not depend on the thread
    count (test_kernel_matches_serial_reference runs multi-threaded); the per-stage parallel
    regions cost far more than they save for these small grids, dramatically so when another
    process occupies a core (0.07 s vs 6.5 s per 300-stage solve measured), which would
    make the suite's run time depend on the machine's load."""
    import numba

    old = numba.get_num_threads()
    numba.set_num_threads(1)
    yield
    numba.set_num_threads(old)


def model_functions(problem):
    return problem.model.features, problem.model.cost


def brute_force(problem, grids):
    """Minimum over ALL control sequences (exhaustive enumeration) of the total cost, with the
    engine's constraints: states of stages 1..N inside the stage's grid window, the final
    state in the hard band (or the terminal penalty), stage costs finite.
    Returns (best cost, best control index sequence, number of feasible sequences)."""
    feat, cost = model_functions(problem)
    S, U, W = problem.shift, problem.controls, problem.exo
    P, T, nf = problem.params, problem.tables, problem.model.n_features
    N = problem.n_stages
    slack = EPS_INDEX * grids.d

    def in_window(k, x):
        lo = grids.g0[k]
        return lo - slack <= x <= lo + (grids.n - 1) * grids.d + slack

    best, arg, count = np.inf, None, 0
    for seq in itertools.product(range(U.size), repeat=N):
        x, total = problem.x0, 0.0
        for k, j in enumerate(seq):
            F = np.empty((nf, 1))
            col = np.empty(nf)
            feat(x, P, T, col)
            F[:, 0] = col
            total += cost(k, F, 0, U[j], W[k], P, T)
            x = x + S[k, j]
            if not (total < np.inf) or not in_window(k + 1, x):
                total = np.inf
                break
        if not (total < np.inf):
            continue
        if problem.terminal_weight is not None:
            total += problem.terminal_weight * (x - problem.x_final) ** 2
        elif problem.x_final is not None and abs(x - problem.x_final) > problem.x_final_tol + slack:
            continue
        count += 1
        if total < best:
            best, arg = total, seq
    return best, arg, count


def raw_backward(problem, grids):
    """The engine's backward pass alone: the cost-to-go arrays Jext (N+1, n+1)."""
    from hevdp.dp import backward_pass

    Jext, BL, BH, _, bad = backward_pass(problem, grids)
    return Jext, BL, BH, bad


def reference_dp(problem, grids):
    """Plain-numpy serial DP (free final state or terminal penalty, no infeasible region):
    J_k(x_i) = min_j L_k(x_i, u_j) + lerp(J_{k+1}, x_i + S[k, j]) over next states inside the
    next grid window; forward pass re-minimises from x0. Returns (J (N+1, n), X, jidx, L)."""
    N, n, d = problem.n_stages, grids.n, grids.d
    S, U, W, P = problem.shift, problem.controls, problem.exo, problem.params
    J = np.empty((N + 1, n))
    xN = grids.g0[N] + d * np.arange(n)
    J[N] = 0.0 if problem.terminal_weight is None else problem.terminal_weight * (xN - problem.x_final) ** 2

    def lookup(k1, xn):
        pos = (xn - grids.g0[k1]) / d
        ok = (pos >= -EPS_INDEX) & (pos <= n - 1 + EPS_INDEX)
        p = np.clip(pos, 0.0, n - 1.0)
        m = np.minimum(np.floor(p).astype(int), n - 2)
        val = J[k1, m] + (p - m) * (J[k1, m + 1] - J[k1, m])
        return np.where(ok, val, np.inf)

    for k in range(N - 1, -1, -1):
        x = grids.g0[k] + d * np.arange(n)
        tot = np.stack([toy.toy_cost_np(P, W[k], x, U[j]) + lookup(k + 1, x + S[k, j]) for j in range(U.size)])
        J[k] = tot.min(axis=0)
    X = np.empty(N + 1)
    X[0] = problem.x0
    jidx = np.empty(N, dtype=int)
    L = np.empty(N)
    for k in range(N):
        tot = [float(toy.toy_cost_np(P, W[k], X[k], U[j]) + lookup(k + 1, np.array([X[k] + S[k, j]]))[0])
               for j in range(U.size)]
        jidx[k] = int(np.argmin(tot))
        L[k] = float(toy.toy_cost_np(P, W[k], X[k], U[jidx[k]]))
        X[k + 1] = X[k] + S[k, jidx[k]]
    return J, X, jidx, L


def assert_no_nan(sol):
    for name in ("x", "control", "stage_cost", "bounds_lo", "bounds_hi"):
        arr = getattr(sol, name)
        assert not np.isnan(arr).any(), f"NaN in solution.{name}: {arr}"
    assert np.isfinite(sol.cost) and np.isfinite(sol.cost_to_go_x0)


# --------------------------------------------------------------------------- brute force
@pytest.mark.parametrize("seed,N,nu", [(0, 4, 7), (1, 5, 7), (2, 6, 5)])
def test_toy_dp_equals_brute_force_on_grid(seed, N, nu):
    """Shifts are whole multiples of the grid spacing 1/16 (exact in binary) and x0 is a node:
    every reachable state is a node, so DP must equal exhaustive enumeration to round-off.
    The state-dependent limit u <= -1 + 6 x and the [0, 1] window are active."""
    rng = np.random.default_rng(seed)
    h = nu // 2
    controls = np.arange(-h, h + 1, dtype=float)
    demand = rng.uniform(-h, h, N)
    p = toy.build_toy_problem(demand, controls, x0=0.5, x_final=0.5, x_final_tol=1e-3, rate=1 / 16,
                              a=0.3, umax0=-1.0, umax1=6.0, q=2.0, x_ref=0.3)
    grids = StageGrids.full(0.0, 1.0, 1 / 16, N)
    assert grids.n == 17 and grids.d == 1 / 16
    best, seq, count = brute_force(p, grids)
    assert count > 1 and np.isfinite(best)
    sol = solve(p, grids)
    assert sol.cost == pytest.approx(best, abs=1e-12, rel=1e-12)
    assert sol.cost_to_go_x0 == pytest.approx(best, abs=1e-12, rel=1e-12)
    # the stage costs of the reconstructed controls add up to the cost
    assert sol.cost == pytest.approx(float(sol.stage_cost.sum()), abs=1e-14)
    assert abs(sol.x[-1] - 0.5) <= 1e-3


def test_toy_dp_equals_brute_force_terminal_weight():
    """Soft terminal cost on the same exactly-on-grid problem: equal to enumeration too."""
    rng = np.random.default_rng(7)
    N = 5
    p = toy.build_toy_problem(rng.uniform(-3, 3, N), np.arange(-3.0, 4.0), x0=0.5, x_final=0.625,
                              rate=1 / 16, terminal_weight=40.0, a=0.2, q=1.0)
    grids = StageGrids.full(0.0, 1.0, 1 / 16, N)
    best, _, _ = brute_force(p, grids)
    sol = solve(p, grids)
    assert sol.cost == pytest.approx(best, abs=1e-12, rel=1e-12)
    assert sol.cost == pytest.approx(sol.stage_cost.sum() + 40.0 * (sol.x[-1] - 0.625) ** 2, abs=1e-13)


def test_toy_dp_off_grid_not_below_brute_force():
    """Off-grid shifts (rate 0.037 on a grid of 1/64): the reconstructed trajectory is one of
    the enumerated sequences, so its cost cannot be below the optimum, and interpolation of
    the cost-to-go must keep it close to it."""
    rng = np.random.default_rng(3)
    N = 6
    p = toy.build_toy_problem(rng.uniform(-2, 2, N), np.arange(-2.0, 3.0), x0=0.5, x_final=0.5,
                              x_final_tol=0.03, rate=0.037, a=0.3, umax0=-1.0, umax1=6.0, q=2.0, x_ref=0.3)
    grids = StageGrids.full(0.0, 1.0, 1 / 64, N)
    best, _, _ = brute_force(p, grids)
    sol = solve(p, grids)
    assert sol.cost >= best - 1e-12
    assert sol.cost <= best + 0.01 * abs(best)
    assert abs(sol.x[-1] - 0.5) <= 0.03 + 1e-12


def _bus_tiny(bus, braunschweig, controls, start=54, N=5):
    demand = slice_demand(braunschweig[1], start, start + N)
    return build_soc_problem(bus, demand, np.asarray(controls, float), 0.85, 0.85, 0.0, 1.0)


def test_bus_dp_equals_brute_force_on_grid(bus, braunschweig):
    """Bus on 5 stages (traction then braking): controls are multiples of 20 A and the grid
    spacing is the SOC change of 20 A over 1 s, so all next states are grid nodes (up to
    round-off: 20 A / 144000 is not a binary fraction). Consecutive multiples, so that the
    feasible nodes of every stage are contiguous."""
    controls = np.arange(-40.0, 81.0, 20.0)
    p = _bus_tiny(bus, braunschweig, controls)
    d = float(-bus.battery.soc_increment(20.0, 1.0))
    n = 121
    grids = StageGrids(np.full(p.n_stages + 1, 0.85 - 60 * d), d, n)
    p = replace(p, x_final_tol=0.25 * d)
    best, seq, count = brute_force(p, grids)
    assert np.isfinite(best) and count > 1
    sol = solve(p, grids)
    assert sol.cost == pytest.approx(best, rel=1e-12, abs=1e-12)
    assert sol.cost_to_go_x0 == pytest.approx(best, rel=1e-9, abs=1e-12)
    assert abs(sol.x[-1] - 0.85) <= 0.25 * d


def test_on_grid_sparse_controls_isolated_feasible_nodes():
    """Exact binary arithmetic (shift multiples of 1/16), non-consecutive controls and a band
    narrower than a cell: the feasible states of the last stages are isolated nodes. Brute
    force finds 40 admissible sequences; DP must find the same optimum. (The bus shows the
    same with controls [-100, -40, 0, 60, 120, 200] A on a grid of 20 A s / 144000 As.)"""
    rng = np.random.default_rng(0)
    N = 5
    p = toy.build_toy_problem(rng.uniform(-3, 3, N), np.array([-5.0, -2.0, 0.0, 3.0, 6.0]), x0=0.5,
                              x_final=0.5, x_final_tol=1 / 64, rate=1 / 16)
    grids = StageGrids.full(0.5 - 5 / 16, 0.5 + 5 / 16, 1 / 16, N)
    best, _, count = brute_force(p, grids)
    assert np.isfinite(best) and count == 40
    sol = solve(p, grids)
    assert sol.cost == pytest.approx(best, rel=1e-12, abs=1e-12)


def test_bus_dp_off_grid_not_below_brute_force(bus, braunschweig):
    """Bus with off-grid shifts (controls not multiples of the grid's current step)."""
    controls = [-117.0, -53.0, 0.0, 41.0, 97.0, 163.0, 251.0]
    p = _bus_tiny(bus, braunschweig, controls, start=40, N=5)
    p = replace(p, x_final_tol=2e-4)
    grids = StageGrids.full(0.8, 0.9, 5e-5, p.n_stages)
    best, _, _ = brute_force(p, grids)
    sol = solve(p, grids)
    assert np.isfinite(best)
    assert sol.cost >= best - 1e-12
    assert sol.cost <= best * 1.01
    assert abs(sol.x[-1] - 0.85) <= 2e-4 + 1e-12


# --------------------------------------------------------------------------- reference recursion
@pytest.mark.parametrize("seed", [11, 12, 13])
@pytest.mark.parametrize("terminal", ["free", "penalty"])
def test_kernel_matches_serial_reference(seed, terminal):
    """Random buffer problems (random controls, shifts, demand, tube grids that move per stage)
    without infeasible regions: the parallel kernel's cost-to-go arrays and the reconstructed
    trajectory equal a plain-numpy serial recursion."""
    rng = np.random.default_rng(seed)
    N, n = 12, 300  # n > 256: more than one parallel block
    controls = np.sort(np.concatenate([[0.0], rng.uniform(-1, 1, 8)]))
    rate = rng.uniform(0.01, 0.05)
    p = toy.build_toy_problem(rng.uniform(-1, 1, N), controls, x0=rng.uniform(0.4, 0.6),
                              x_final=None if terminal == "free" else 0.5,
                              terminal_weight=None if terminal == "free" else 3.0,
                              rate=rate, a=rng.uniform(0, 0.5), q=rng.uniform(0, 2), x_ref=0.4)
    # window of width 0.5 whose start drifts by less than the smallest step either way
    g0 = 0.25 + np.cumsum(np.concatenate([[0.0], rng.uniform(-0.005, 0.005, N)]))
    grids = StageGrids(g0, 0.5 / (n - 1), n)
    J, X, jidx, L = reference_dp(p, grids)
    assert np.isfinite(J).all()  # premise: no infeasible node
    Jext, BL, BH, bad = raw_backward(p, grids)
    assert bad == -1
    np.testing.assert_allclose(Jext[:, :n], J, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(BL, g0)  # no boundary inside the window
    sol = solve(p, grids)
    np.testing.assert_array_equal(sol.control_index, jidx)
    np.testing.assert_allclose(sol.x, X, rtol=0, atol=1e-12)
    np.testing.assert_allclose(sol.stage_cost, L, rtol=1e-12, atol=1e-12)
    ref_cost = L.sum() + (0.0 if terminal == "free" else 3.0 * (X[-1] - 0.5) ** 2)
    assert sol.cost == pytest.approx(ref_cost, rel=1e-9, abs=1e-9)
    pos = (p.x0 - g0[0]) / grids.d
    m = int(np.floor(pos))
    assert sol.cost_to_go_x0 == pytest.approx(J[0, m] + (pos - m) * (J[0, m + 1] - J[0, m]), rel=1e-9, abs=1e-9)


def test_stage_tasks_leave_the_cost_to_go_bit_for_bit(short_problem):
    """The stage kernel splits the nodes that lead into the next stage's band into tasks for
    the kernel's threads (``_node_span``, ``_node_blocks``): on the full grid over [0, 1],
    where the band covers part of it near the final band, any task count gives the same
    cost-to-go, bands and transitions to the bit, the nodes outside the span +inf."""
    from hevdp.dp import core, onestate

    grids = StageGrids.full(0.0, 1.0, 1e-3, short_problem.n_stages)
    k, (model, P, T) = core.prepared(short_problem, grids)
    JR = core.window_control_range(short_problem, grids)
    N = short_problem.n_stages
    runs = []
    for tasks in (1, 2, 3, 8):
        Jext = np.full((N + 1, grids.n + 1), np.inf)
        BL, BH = np.full(N + 1, np.nan), np.full(N + 1, np.nan)
        Jext[N], BL[N], BH[N] = onestate.terminal_cost(short_problem, grids)
        tr, bad = k.backward(model, P, T, grids.kernel_grid(), (Jext, BL, BH), core.BISECT_ITERS, JR, 0, N, tasks)
        runs.append((Jext, BL, BH, tr, bad))
    Jext0, BL0, BH0, tr0, bad0 = runs[0]
    assert bad0 == -1
    finite = np.isfinite(Jext0[:N, :grids.n]).sum(axis=1)
    assert finite.max() < 0.5 * grids.n and finite.max() > 256   # part of the grid, more than one block of nodes
    for Jext, BL, BH, tr, bad in runs[1:]:
        assert np.array_equal(Jext, Jext0) and np.array_equal(BL, BL0, equal_nan=True)
        assert np.array_equal(BH, BH0, equal_nan=True) and (tr, bad) == (tr0, bad0)


# --------------------------------------------------------------------------- infeasibility
def test_infeasible_stage_raises_with_stage_number():
    """Stage 3 admits no control at all (u <= -10 with controls >= -2)."""
    ucap = np.full(8, np.inf)
    ucap[3] = -10.0
    p = toy.build_toy_problem(np.zeros(8), np.arange(-2.0, 3.0), x0=0.5, x_final=0.5, x_final_tol=0.01,
                              ucap=ucap, explain=lambda k, *span: f"nothing admissible at stage {k}")
    with pytest.raises(InfeasibleError) as ei:
        solve(p, StageGrids.full(0, 1, 1 / 32, p.n_stages))
    assert ei.value.stage == 3
    assert "time step 3" in str(ei.value)
    assert ei.value.reason == "nothing admissible at stage 3"


def test_unreachable_final_state_raises():
    p = toy.build_toy_problem(np.zeros(3), np.arange(-2.0, 3.0), x0=0.5, x_final=0.95, x_final_tol=0.01)
    with pytest.raises(InfeasibleError) as ei:
        solve(p, StageGrids.full(0, 1, 1 / 32, p.n_stages))
    assert isinstance(ei.value.stage, int) and 0 <= ei.value.stage <= p.n_stages


def test_final_state_outside_grid_raises():
    p = toy.build_toy_problem(np.zeros(3), np.arange(-2.0, 3.0), x0=0.5, x_final=0.5, x_final_tol=0.01)
    with pytest.raises(InfeasibleError) as ei:
        solve(p, StageGrids(np.full(4, 0.0), 0.01, 21))  # last window [0, 0.2]
    assert ei.value.stage == 3


@pytest.mark.usefixtures("one_thread")
def test_bus_infeasible_demand_stage(bus, braunschweig):
    """A stage the drivetrain cannot follow is reported with its stage and physical reason."""
    demand = slice_demand(braunschweig[1], 0, 40)
    infeasible = demand.infeasible.copy()
    infeasible[17] = True
    reason = list(demand.reason)
    reason[17] = "test: motor torque exceeds the S2 envelope"
    demand = replace(demand, infeasible=infeasible, reason=reason)
    p = build_soc_problem(bus, demand, control_grid(-120, 480, 4), 0.85, 0.85, 2e-5, 1.0)
    with pytest.raises(InfeasibleError) as ei:
        solve(p, StageGrids.full(0, 1, 1e-3, p.n_stages))
    assert ei.value.stage == 17
    assert "S2 envelope" in str(ei.value)


def test_infeasible_nodes_give_no_nan():
    """Nodes with no admissible control (x < 1/32: u <= -0.5 + 16 x with controls >= 0, and the
    non-convex hole 0.3 < x < 0.34, narrower than the largest step) must stay +inf and never turn into NaN."""
    rng = np.random.default_rng(5)
    N = 14
    p = toy.build_toy_problem(rng.uniform(0, 3, N), np.arange(0.0, 4.5, 0.5), x0=0.9, x_final=0.2,
                              x_final_tol=0.01, rate=0.021, a=0.1, umax0=-0.5, umax1=16.0, hole=(0.3, 0.34))
    grids = StageGrids.full(0, 1, 1 / 50, N)
    sol = solve(p, grids)
    assert_no_nan(sol)
    Jext, BL, BH, bad = raw_backward(p, grids)
    assert bad == -1
    assert not np.isnan(Jext).any() and not np.isnan(BL).any() and not np.isnan(BH).any()
    assert np.isinf(Jext[:N, :2]).all()  # x <= 0.02: no admissible control
    assert not ((sol.x[:-1] > 0.3) & (sol.x[:-1] < 0.34)).any()  # never stops in the hole
    assert abs(sol.x[-1] - 0.2) <= 0.01 + 1e-12


# --------------------------------------------------------------------------- final state
@pytest.mark.usefixtures("one_thread")
def test_final_state_hard_band_bus(short_problem):
    sol = solve(short_problem, StageGrids.full(0, 1, 1e-3, short_problem.n_stages))
    assert abs(sol.x[-1] - 0.85) <= 2e-5 + 1e-12
    assert_no_nan(sol)


@pytest.mark.usefixtures("one_thread")
def test_final_state_terminal_weight_bus(short_problem):
    """Soft terminal cost: a larger weight pulls the final SOC closer to the target."""
    devs = []
    for w in (1e2, 1e6):
        p = replace(short_problem, terminal_weight=w)
        sol = solve(p, StageGrids.full(0, 1, 1e-3, p.n_stages))
        assert sol.cost == pytest.approx(sol.stage_cost.sum() + w * (sol.x[-1] - 0.85) ** 2, rel=1e-12)
        devs.append(abs(sol.x[-1] - 0.85))
    assert devs[1] <= 1e-4
    assert devs[1] < devs[0]


# --------------------------------------------------------------------------- IDP / convergence
@pytest.mark.usefixtures("one_thread")
def test_idp_close_to_fine_grid(short_problem):
    res = solve_idp(short_problem, 2e-3, iterations=4, reduction=0.5)
    assert len(res.iterations) == 4
    fine = solve(short_problem, StageGrids.full(0, 1, 2e-3 * 0.5**3, short_problem.n_stages))
    assert abs(res.final.cost - fine.cost) <= 2e-3 * fine.cost
    assert res.final.grids.d == pytest.approx(2e-3 * 0.5**3, rel=1e-6)
    assert abs(res.final.x[-1] - 0.85) <= 2e-5 + 1e-12
    assert res.transitions == sum(s.transitions for s in res.iterations)


@pytest.mark.usefixtures("one_thread")
def test_grid_convergence_boundary_lines(short_problem):
    """Fuel for dSOC 2e-3 .. 2.5e-4 is finite; the interpolated cost-to-go J(0, x0) converges
    monotonically from above, and the trajectory cost settles (differences within 5e-5 l)."""
    steps = [2e-3, 1e-3, 5e-4, 2.5e-4]
    sols = [solve(short_problem, StageGrids.full(0, 1, d, short_problem.n_stages)) for d in steps]
    cost = np.array([s.cost for s in sols])
    j0 = np.array([s.cost_to_go_x0 for s in sols])
    assert np.isfinite(cost).all() and (cost > 0).all()
    dj = np.abs(np.diff(j0))
    assert (dj[1:] < dj[:-1]).all(), j0
    dc = np.abs(np.diff(cost))
    assert (dc[1:] <= dc[:-1] + 5e-5).all(), cost
    assert np.abs(cost - cost[-1]).max() <= 1e-4 * cost[-1]
    gap = np.abs(j0 - cost)  # interpolation error of J(0, x0) shrinks with the grid
    assert (gap[1:] < gap[:-1]).all(), gap


@pytest.mark.usefixtures("one_thread")
def test_coarse_grid_with_band_between_nodes(short_problem):
    sol = solve(short_problem, StageGrids.full(0, 1, 4e-3, short_problem.n_stages))
    assert np.isfinite(sol.cost)


# --------------------------------------------------------------------------- rule-based bound
@njit
def _bus_stage_costs(k, x, U, W, P, T, nf):
    """The bus model's stage cost of every control at one SOC (numba, for speed)."""
    F = np.empty((nf, 1))
    col = np.empty(nf)
    sd.soc_features(x, P, T, col)
    for q in range(nf):
        F[q, 0] = col[q]
    c = np.empty(U.size)
    for j in range(U.size):
        c[j] = sd.soc_cost(k, F, 0, U[j], W[k], P, T)
    return c, col[0]


def thermostat(problem, p_on_W=60e3, soc_on=0.85):
    """Rule-based strategy on the same model and control grid: the EGU is meant to run at
    p_on_W while SOC < soc_on and to be off otherwise; per stage the battery current is the
    admissible grid current whose EGU power (from the balance P_EGU = P_need - P_bat) is
    closest to that target. Evaluated with the model's own cost function (same fuel).
    Returns (SOC trajectory, stage costs) or None when it runs into an infeasible stage."""
    P, T, U, W, S = problem.params, problem.tables, problem.controls, problem.exo, problem.shift
    x = problem.x0
    X, L = [x], []
    for k in range(problem.n_stages):
        c, u_oc = _bus_stage_costs(k, x, U, W, P, T, problem.model.n_features)
        target = p_on_W if x < soc_on else 0.0
        pg = np.maximum(W[k, 0] - (u_oc * U - P.r * U * U), 0.0)
        score = np.where(np.isfinite(c), np.abs(pg - target), np.inf)
        j = int(np.argmin(score))
        if not np.isfinite(c[j]):
            return None
        L.append(c[j])
        x = x + S[k, j]
        X.append(x)
    return np.array(X), np.array(L)


@pytest.mark.usefixtures("one_thread")
def test_dp_not_worse_than_thermostat(short_problem):
    """The rule-based run ends at some SOC_rule. DP solves the same problem with the final band
    [SOC_rule, SOC_rule + 2 tol] (it must end with at least as much charge, which only
    disadvantages DP), so the rule's trajectory is admissible for DP: DP fuel <= rule fuel."""
    rb = thermostat(short_problem)
    assert rb is not None, "the thermostat strategy must be feasible on this cycle"
    X, L = rb
    rule_fuel = float(L.sum())
    tol = 1e-4
    p = replace(short_problem, x_final=X[-1] + tol, x_final_tol=tol)
    sol = solve(p, StageGrids.full(0, 1, 2.5e-4, p.n_stages))
    assert sol.x[-1] >= X[-1] - 1e-12
    assert sol.cost <= rule_fuel
    assert sol.cost < 0.995 * rule_fuel  # and noticeably better than a thermostat


# --------------------------------------------------------------------------- codegen
def test_load_kernels_caches_module_and_writes_file(tmp_path, monkeypatch):
    """A fresh model module (unique source, so a fresh kernel name): the generated kernel file
    lands in $HEVDP_CACHE_DIR/kernels with the placeholders bound, and a second call returns
    the very same module object without rewriting the file."""
    src = Path(toy.__file__).read_text() + f"\n# unique copy for {tmp_path.name}\n"
    moddir = tmp_path / "models"
    moddir.mkdir()
    (moddir / "toy_fresh_model.py").write_text(src)
    monkeypatch.syspath_prepend(str(moddir))
    monkeypatch.setenv("HEVDP_CACHE_DIR", str(tmp_path / "cache"))
    monkeypatch.setattr(codegen, "_LOADED", {})
    fns = codegen.ModelFunctions("toy_fresh_model", tuple((ph, name) if mod == toy.__name__ else (ph, mod, name)
                                                          for ph, mod, name in toy.MODEL.functions(False).names))
    m1 = codegen.load_kernels("template_onestate", fns)
    try:
        files = list((tmp_path / "cache" / "kernels").glob("hevdp_kernel_template_onestate_*.py"))
        assert len(files) == 1
        text = files[0].read_text()
        assert "from toy_fresh_model import toy_features as MODEL_FEATURES" in text
        assert "from toy_fresh_model import toy_cost as MODEL_COST" in text
        assert "__MODEL_" not in text
        assert Path(m1.__file__).resolve() == files[0].resolve()
        mtime = files[0].stat().st_mtime_ns
        m2 = codegen.load_kernels("template_onestate", fns)
        assert m2 is m1
        assert files[0].stat().st_mtime_ns == mtime
        assert hasattr(m1, "backward") and hasattr(m1, "forward")
    finally:
        sys.modules.pop(m1.__name__, None)
        sys.modules.pop("toy_fresh_model", None)


def test_load_kernels_name_changes_with_model():
    """Different bound functions give a different kernel module."""
    a = codegen.load_kernels("template_onestate", toy.MODEL.functions(False))
    b = codegen.load_kernels("template_onestate", sd.SOC.functions(False))
    assert a is not b and a.__name__ != b.__name__
    assert codegen.load_kernels("template_onestate", toy.MODEL.functions(False)) is a


@pytest.mark.usefixtures("one_thread")
def test_control_range_is_a_superset(short_problem):
    """The bus model's per-stage admissible control range only skips hopeless controls:
    the optimum with it equals the optimum over all controls, with fewer evaluations."""
    import dataclasses

    grids = StageGrids.full(0, 1, 2e-3, short_problem.n_stages)
    assert short_problem.control_range is not None and short_problem.control_range_fn is not None
    a = solve(short_problem, grids)
    b = solve(dataclasses.replace(short_problem, control_range=None, control_range_fn=None), grids)
    assert a.cost == pytest.approx(b.cost, rel=1e-12)
    np.testing.assert_allclose(a.x, b.x, atol=1e-12)
    assert a.transitions < b.transitions


def test_window_control_range_changes_nothing_but_the_work(short_problem):
    """The per-window range (``control_range_fn``: the power balance at the OCV range of an IDP
    tube) skips only controls that no state of the tube admits: the same cost-to-go bit for
    bit, the same optimum, fewer evaluations on a narrow tube."""
    import dataclasses

    from hevdp.dp import backward_pass

    full = StageGrids.full(0.5, 0.95, 2e-3, short_problem.n_stages)
    tube = StageGrids.tube(solve(short_problem, full).x, 0.05, full.n, 0.5, 0.95)
    plain = dataclasses.replace(short_problem, control_range_fn=None)
    a, b = backward_pass(short_problem, tube), backward_pass(plain, tube)
    for x, y in zip(a[:3], b[:3]):
        np.testing.assert_array_equal(x, y)
    assert a[3] < 0.95 * b[3]
    sa, sb = solve(short_problem, tube), solve(plain, tube)
    assert sa.cost == sb.cost
    np.testing.assert_array_equal(sa.x, sb.x)


def test_ocv_window_holds_every_ocv_of_the_window():
    """The OCV range of a SOC window (for the per-window control range) holds the OCV at every
    SOC inside, for a table that rises with the SOC and for one that does not."""
    from hevdp.vehicles.soc import ocv_window

    rng = np.random.default_rng(3)
    soc_tab = np.linspace(0.0, 1.0, 201)
    for table in (300 + 100 * soc_tab, 300 + 100 * soc_tab + 8 * np.sin(40 * soc_tab)):
        x_lo = rng.uniform(0, 0.9, 50)
        x_hi = x_lo + rng.uniform(0, 0.1, 50)
        lo, hi = ocv_window(table, x_lo, x_hi)
        for a, b, ul, uh in zip(x_lo, x_hi, lo, hi):
            inside = np.interp(np.linspace(a, b, 997), soc_tab, table)
            assert ul <= inside.min() + 1e-12 and uh >= inside.max() - 1e-12


def test_admissible_control_range_against_numpy():
    """The bus model's per-stage current range (a numba loop from both ends) against a NumPy
    transcription of its rule over every (stage, current), OCV ranges per stage or scalar."""
    from hevdp.dp.core import empty_range
    from hevdp.vehicles.soc import admissible_control_range

    rng = np.random.default_rng(7)
    U = np.arange(-120.0, 480.5, 2.5)
    W = np.column_stack([rng.uniform(-2e5, 4e5, 400), rng.uniform(-1e5, 4e5, 400)])
    W[:5] = [[9e5, 9e5]] * 5                      # no current can serve these
    lo = rng.uniform(280, 360, 400)
    for a, b in ((lo, lo + rng.uniform(0, 60, 400)), (300.0, 400.0)):
        got = admissible_control_range(U, W, 0.12, a, b, 1.6e5, 5e3)
        aa, bb = np.broadcast_to(a, (400,))[:, None], np.broadcast_to(b, (400,))[:, None]
        u = U[None, :]
        pmin = np.where(u >= 0, aa, bb) * u - 0.12 * u * u
        pmax = np.where(u >= 0, bb, aa) * u - 0.12 * u * u
        ok = (pmin <= W[:, 1:2] + 5e3 + 1e-9) & (pmax >= W[:, 0:1] - 1.6e5 - 1e-9)
        for k in range(400):
            idx = np.flatnonzero(ok[k])
            assert tuple(got[k]) == ((idx[0], idx[-1]) if idx.size else empty_range(U.size)), k
        assert (got[:5, 0] > got[:5, 1]).all() and (got[5:, 0] <= got[5:, 1]).any()
