"""The layered engine (hevdp.dp.layered) on a toy model and the bus studies of thesis
6.5 (battery temperature) and 6.6 (engine start/stop), on short cycle slices and coarse grids."""

from __future__ import annotations

import itertools
import warnings
from dataclasses import replace
from pathlib import Path

import numba
import numpy as np
import pytest
import toymodels2 as toy

from hevdp.dp import StageGrids, core, layered, onestate
from hevdp.dp.layered import LayerGrid, LayeredProblem
from hevdp.errors import InfeasibleError
from hevdp.models import battery_thermal as bt
from hevdp.studies.start_stop import engine_counts
from hevdp.vehicles.series.multistate import build_startstop_problem, build_thermal_problem
from hevdp.vehicles.series.problems import build_soc_problem
from hevdp.vehicles.soc import control_grid

from conftest import slice_demand


def toy_problem(N, U, V, demand, layers, discrete, x_final=0.5, x_tol=1e-9, rate=1 / 16, y0=0.0,
                y_bounds=None, y_final_band=None, **kw) -> LayeredProblem:
    U = np.asarray(U, float)
    return LayeredProblem(
        model=toy.MODEL, controls=U, controls2=np.asarray(V, float),
        shift=np.broadcast_to(-rate * U, (N, U.size)).copy(), exo=np.asarray(demand, float).reshape(N, 1),
        params=toy.params(discrete=discrete, **kw), tables=np.zeros(1), layers=layers,
        x0=0.5, y0=y0, x_bounds=(0.0, 1.0),
        y_bounds=y_bounds if y_bounds is not None else (layers.y0, layers.y0 + layers.dy * (layers.n - 1)),
        x_final=x_final, x_final_tol=x_tol, y_final_band=y_final_band, discrete=discrete,
        cost_lower_bound=False)


def promise(p: LayeredProblem, **kw) -> LayeredProblem:
    """The problem with other promises of its model (y_next_independent_of_x, ...)."""
    return replace(p, model=replace(p.model, **kw))


def assert_same_backward(fast, slow, min_finite: int = 1) -> None:
    """Two ``backward_pass`` results agree bit for bit in the cost-to-go, boundary lines and y
    limits, with at least ``min_finite`` finite cost-to-go values at stage 0 (a test that
    compares two empty problems proves nothing)."""
    for a, b in zip(fast[:5], slow[:5]):
        assert np.array_equal(a, b)
    assert np.isfinite(fast[0][0]).sum() >= min_finite


def assert_bound_changes_nothing(p: LayeredProblem, grids, min_finite: int = 1):
    """The branch and bound (``cost_lower_bound``) on and off: the same cost-to-go, boundary
    lines and y limits bit for bit, the same optimum, bounds evaluated only with it. Returns
    (backward pass with it, without it, solution with it, without it)."""
    on, off = replace(p, cost_lower_bound=True), replace(p, cost_lower_bound=False)
    assert on.uses_lower_bound
    fast, slow = layered.backward_pass(on, grids), layered.backward_pass(off, grids)
    assert_same_backward(fast, slow, min_finite)
    assert fast[7] > 0 and slow[7] == 0
    a, b = layered.solve(on, grids), layered.solve(off, grids)
    assert a.cost == b.cost and np.array_equal(a.control_index, b.control_index)
    return fast, slow, a, b


def brute_force(p: LayeredProblem):
    """Exact enumeration of all control sequences with the plain-Python twin of the model."""
    N = p.n_stages
    lo, hi = p.y_bounds
    band = p.y_final_band if p.y_final_band is not None else (lo, hi)
    best, count = np.inf, 0
    pairs = list(itertools.product(range(p.controls.size), range(p.controls2.size)))
    for seq in itertools.product(pairs, repeat=N):
        x, y, c = p.x0, p.y0, 0.0
        ok = True
        for k, (j, m) in enumerate(seq):
            u, v = p.controls[j], p.controls2[m]
            c += toy.cost_np(p.params, p.exo[k], y, u, v)
            y = toy.next_np(p.params, y, u, v)
            x = x + p.shift[k, j]
            yl, yh = (band if k == N - 1 else (lo, hi))
            if not (np.isfinite(c) and yl - 1e-12 <= y <= yh + 1e-12 and 0.0 <= x <= 1.0):
                ok = False
                break
        if ok and p.x_final is not None and abs(x - p.x_final) > p.x_final_tol + 1e-12:
            ok = False
        if ok:
            count += 1
            best = min(best, c)
    return best, count


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_discrete_layers_equal_brute_force(seed):
    """On-grid shifts (multiples of 1/16) and layer-valued next states: DP is exact."""
    rng = np.random.default_rng(seed)
    N = 4
    p = toy_problem(N, [-2.0, 0.0, 1.0, 3.0], [0.0, 1.0], rng.uniform(-2, 3, N), LayerGrid(0.0, 1.0, 3), True,
                    umax0=2.5, umax1=1.0, y_final_band=(0.0, 1.0))
    best, count = brute_force(p)
    assert np.isfinite(best) and count > 1
    grids = StageGrids.full(0.5 - 12 / 16, 0.5 + 12 / 16, 1 / 16, N)
    grids = StageGrids(np.full(N + 1, 0.5 - 8 / 16), 1 / 16, 17)
    sol = layered.solve(p, grids)
    assert sol.cost == pytest.approx(best, rel=1e-12, abs=1e-12)
    assert sol.y[-1] in (0.0, 1.0) and abs(sol.x[-1] - 0.5) < 1e-9


def test_continuous_layers_not_below_brute_force_and_close():
    """Continuous y (interpolated between layers): the DP trajectory is a feasible sequence
    evaluated exactly, so it is never below the enumerated optimum, and close to it."""
    rng = np.random.default_rng(5)
    N = 5
    p = toy_problem(N, [-2.0, -1.0, 0.0, 1.0, 2.0], [0.0, 1.0], rng.uniform(-1, 2, N), LayerGrid(0.0, 0.25, 9),
                    False, x_final=None, y0=0.5, y_final_band=(0.0, 1.0), g=0.05, h=0.2)
    best, count = brute_force(p)
    assert np.isfinite(best) and count > 10
    sol = layered.solve(p, StageGrids(np.full(N + 1, 0.5 - 12 / 16), 1 / 16, 25))
    assert sol.cost >= best - 1e-9
    assert sol.cost <= best * 1.05 + 1e-9
    assert np.all((sol.y >= -1e-12) & (sol.y <= 2.0 + 1e-12)) and 0.0 <= sol.y[-1] <= 1.0 + 1e-12


def test_parallel_kernel_equals_single_thread():
    """The stage kernel runs prange over (layer, block of 256 nodes); one thread must give
    bit-identical cost-to-go (no shared writes, no fused copies)."""
    rng = np.random.default_rng(3)
    N = 8
    p = toy_problem(N, np.linspace(-3, 3, 13), [0.0, 0.5, 1.0], rng.uniform(-2, 3, N), LayerGrid(0.0, 0.5, 5),
                    False, x_final=None, y0=1.0, rate=1 / 300, g=0.01, h=0.3)
    grids = StageGrids.full(0.0, 1.0, 1 / 600, N)   # 601 nodes: three blocks
    J_par = layered.backward_pass(p, grids)[0]
    old = numba.get_num_threads()
    numba.set_num_threads(1)
    try:
        J_ser = layered.backward_pass(p, grids)[0]
    finally:
        numba.set_num_threads(old)
    assert np.array_equal(J_par, J_ser)
    assert np.isfinite(J_par[0]).any() and not np.isnan(J_par).any()


def test_single_layer_equals_one_state_engine(bus, braunschweig):
    """With one start/stop layer pair and t_idle,min = 0 the start/stop problem equals the
    one-state problem whose engine is off at zero power (same costs, same optimum)."""
    demand = slice_demand(braunschweig[1], 0, 200)
    U = control_grid(-120.0, 480.0, 4.0)
    sur = 4.0 * bus.battery.ocv_max_V
    grids = StageGrids.full(0.0, 1.0, 0.005, 200)
    one = onestate.solve(build_soc_problem(bus, demand, U, 0.85, 0.85, 2e-5, 1.0, engine_off_at_zero=True,
                                        surplus_W=sur), grids)
    two = layered.solve(build_startstop_problem(bus, demand, U, 0.0, 0.85, 0.85, 2e-5, 1.0, sur,
                                               engine_final_off=False), grids)
    assert two.cost == pytest.approx(one.cost, rel=1e-9)


def _compiled_stage_kernels(problem) -> set[str]:
    """The stage kernels of the problem's layered kernel module that numba's disk cache holds
    (a compiled function has an index file; numba's cache internals, as ``codegen.in_numba_cache``)."""
    k = core.kernels(problem)
    names = {"_reset_phase", "_stage_resets", "_stage_yshared", "_stage_yshared_bb", "_stage_yfix",
             "_block_table", "_block_flags", "_stage_general"}
    return {n for n in names if Path(getattr(k, n)._cache._cache_file._index_path).is_file()}


def test_a_layered_kernel_compiles_only_the_stage_kernels_of_its_model(bus, braunschweig):
    """A model's layered kernel module compiles the stage kernels its model can run and no
    others (the model's constants in the generated module): the thermal model with a constant
    resistance (shared cost, branch and bound) no reset kernels, no yfix kernels, no general
    kernel; the start/stop model (resets) no branch and bound, no yfix or shared-cost kernels
    (its general kernel stays: ``resets=False`` runs it)."""
    demand = slice_demand(braunschweig[1], 0, 300)
    grids = StageGrids.full(0.0, 1.0, 0.005, 300)
    thermal = _thermal(bus, demand, 1e9, 0.0)
    layered.solve(thermal, grids)
    assert _compiled_stage_kernels(thermal) == {"_stage_yshared", "_stage_yshared_bb", "_block_table"}
    U = control_grid(-120.0, 480.0, 4.0)
    ss = build_startstop_problem(bus, slice_demand(braunschweig[1], 0, 200), U, 0.0, 0.85, 0.85, 2e-5, 1.0,
                                 4.0 * bus.battery.ocv_max_V, engine_final_off=False)
    layered.solve(ss, StageGrids.full(0.0, 1.0, 0.005, 200))
    assert _compiled_stage_kernels(ss) == {"_reset_phase", "_stage_resets", "_stage_general"}


# --------------------------------------------------------------------- start/stop (6.6)
@pytest.fixture(scope="module")
def startstop_runs(bus, braunschweig):
    """First 400 s of Braunschweig, coarse grid: (t_idle,min, fuel, starts) for a sweep."""
    demand = slice_demand(braunschweig[1], 0, 400)
    U = control_grid(-120.0, 480.0, 4.0)
    sur = 4.0 * bus.battery.ocv_max_V
    grids = StageGrids.full(0.0, 1.0, 0.005, 400)
    out = []
    for t in [0, 2, 5, 10, 30]:
        p = build_startstop_problem(bus, demand, U, float(t), 0.85, 0.85, 2e-5, 1.0, sur, engine_final_off=False)
        s = layered.solve(p, grids)
        from hevdp.vehicles.series.powertrain import evaluate
        yk = np.rint(s.y[:-1]).astype(int)
        zero = np.where((yk >= 1) & (yk <= t), bus.egu.idle_fuel_rate_L_per_s, 0.0)
        sig = evaluate(bus, demand, s.x, s.control, zero_power_fuel_L_per_s=zero)
        fuel = float(sig.fuel_rate_L_per_s.sum())
        out.append((t, fuel, engine_counts(s.y, sig.egu_power_W, t)["n_starts"], s.cost, s))
    return out


def test_startstop_fuel_and_starts_monotone(startstop_runs):
    fuels = [r[1] for r in startstop_runs]
    starts = [r[2] for r in startstop_runs]
    assert all(b >= a - 1e-9 for a, b in zip(fuels, fuels[1:])), fuels
    assert all(b <= a for a, b in zip(starts, starts[1:])), starts
    assert starts[0] > starts[-1] >= 1
    for t, fuel, _, cost, _ in startstop_runs:   # the fuel recomputed from the signals is the DP cost
        assert fuel == pytest.approx(cost, rel=1e-6)  # table (DP) vs map (signals) interpolation


def test_startstop_idles_exactly_t_idle_min(startstop_runs):
    """Along the optimum: every stop of the engine comes after exactly t_idle,min idle stages."""
    for t, _, _, _, s in startstop_runs:
        yk = np.rint(s.y).astype(int)
        assert yk[0] == 0 and yk.max() <= t + 1
        for k in range(1, yk.size):
            if yk[k] == 0 and yk[k - 1] != 0:
                assert yk[k - 1] == t + 1


def test_startstop_final_engine_stopped(bus, braunschweig):
    demand = slice_demand(braunschweig[1], 0, 300)
    U = control_grid(-120.0, 480.0, 4.0)
    p = build_startstop_problem(bus, demand, U, 10.0, 0.85, 0.85, 2e-5, 1.0, 4.0 * bus.battery.ocv_max_V,
                                engine_final_off=True)
    s = layered.solve(p, StageGrids.full(0.0, 1.0, 0.005, 300))
    assert s.y[-1] == 0.0


# ------------------------------------------------------------------------ thermal (6.5)
def _thermal(bus, demand, cop, ea, band=(24.0, 26.0), t_bounds=(20.0, 30.0)):
    U = control_grid(-120.0, 480.0, 4.0)
    return build_thermal_problem(bus, demand, U, np.array([0.0, 5e3, 10e3]), cop, ea, 0.85, 0.85, 2e-5,
                                 t_bounds, 1.0, 25.0, band, 1.0)


def test_thermal_free_cooling_approaches_one_state_optimum(bus, braunschweig):
    demand = slice_demand(braunschweig[1], 0, 300)
    grids = StageGrids.full(0.0, 1.0, 0.005, 300)
    one = onestate.solve(build_soc_problem(bus, demand, control_grid(-120.0, 480.0, 4.0), 0.85, 0.85, 2e-5, 1.0), grids)
    two = layered.solve(_thermal(bus, demand, 1e9, 0.0), grids)
    assert two.cost == pytest.approx(one.cost, rel=2e-3)
    # paying for cooling cannot be cheaper than free cooling
    paid = layered.solve(_thermal(bus, demand, 2.0, 0.0), grids)
    assert paid.cost >= two.cost - 1e-3 * two.cost


def test_thermal_temperature_stays_in_bounds_and_matches_numpy_model(bus, braunschweig):
    demand = slice_demand(braunschweig[1], 0, 300)
    p = _thermal(bus, demand, 2.0, 34700.0)
    s = layered.solve(p, StageGrids.full(0.0, 1.0, 0.005, 300))
    assert np.all((s.y >= 20.0 - 1e-9) & (s.y <= 30.0 + 1e-9))
    assert 24.0 - 1e-9 <= s.y[-1] <= 26.0 + 1e-9
    b = bus.battery
    r = bt.resistance_ohm(b.resistance_ohm, s.y[:-1], 34700.0)
    y_np = bt.temperature_step_C(s.y[:-1], r * s.control ** 2, s.control2, b.mass_kg, b.specific_heat_J_per_kgK, 1.0)
    assert np.allclose(y_np, s.y[1:], atol=1e-9)


def test_thermal_tight_band_reaches_it():
    """A final band narrower than a layer spacing is met through the boundary lines in y."""
    rng = np.random.default_rng(7)
    N = 12
    p = toy_problem(N, np.linspace(-2, 2, 9), [0.0, 1.0], rng.uniform(0, 2, N), LayerGrid(0.0, 1.0, 6), False,
                    x_final=None, y0=1.0, y_final_band=(0.95, 1.05), g=0.05, h=0.15)
    s = layered.solve(p, StageGrids(np.full(N + 1, 0.0), 1 / 64, 65))
    assert 0.95 - 1e-9 <= s.y[-1] <= 1.05 + 1e-9


def test_arrhenius_resistance():
    r = bt.resistance_ohm(0.1, np.array([20.0, 25.0, 30.0]), 34700.0)
    assert r[0] == pytest.approx(0.1) and r[0] > r[1] > r[2]
    assert np.allclose(bt.resistance_ohm(0.1, np.array([20.0, 30.0]), 0.0), 0.1)


def test_thermal_step_steady_state_and_zero_load():
    y = bt.temperature_step_C(25.0, 1000.0, 1000.0, 130.0, 650.0, 1.0)
    assert y == 25.0
    y = bt.temperature_step_C(25.0, 650.0 * 130.0, 0.0, 130.0, 650.0, 1.0)
    assert y == pytest.approx(26.0)


def test_infeasible_two_state_reports_stage(bus, braunschweig):
    """A bus whose EGU is too small: the two-state engine names the time step and the reason."""
    import dataclasses
    small = dataclasses.replace(bus, egu=dataclasses.replace(bus.egu, max_power_W=20e3))
    demand = slice_demand(braunschweig[1], 0, 120)
    U = control_grid(-120.0, 480.0, 8.0)
    p = build_startstop_problem(small, demand, U, 5.0, 0.85, 0.85, 2e-5, 1.0, 8.0 * 420, engine_final_off=False)
    with pytest.raises(InfeasibleError, match="time step"):
        layered.solve(p, StageGrids.full(0.0, 1.0, 0.01, 120))


def test_reset_transitions_evaluated_once_give_the_same_cost_to_go(bus, braunschweig):
    """The start/stop model marks "engine on" transitions as resets; evaluating them once per
    state (resets=True) must give exactly the cost-to-go of evaluating them per layer."""
    demand = slice_demand(braunschweig[1], 0, 150)
    U = control_grid(-120.0, 480.0, 4.0)
    p = build_startstop_problem(bus, demand, U, 5.0, 0.85, 0.85, 2e-5, 1.0, 4.0 * bus.battery.ocv_max_V,
                                engine_final_off=True)
    grids = StageGrids.full(0.0, 1.0, 0.005, 150)
    J1 = layered.backward_pass(p, grids)[0]
    J2 = layered.backward_pass(replace(p, resets=False), grids)[0]
    assert np.array_equal(J1, J2)
    assert np.isfinite(J1[0]).sum() > 100


def test_window_control_range_does_not_change_the_optimum(bus, braunschweig):
    """The per-window control range (OCV range of each IDP tube) is a superset: the same IDP
    result with and without it, and fewer transitions with it."""
    demand = slice_demand(braunschweig[1], 0, 200)
    U = control_grid(-120.0, 480.0, 4.0)
    ocv = bus.battery.ocv_V(np.linspace(0, 1, 2001))
    assert np.all(np.diff(ocv) >= 0)   # the window range relies on a rising OCV
    p = build_startstop_problem(bus, demand, U, 5.0, 0.85, 0.85, 2e-5, 1.0, 4.0 * bus.battery.ocv_max_V,
                                engine_final_off=False)
    a = core.solve_idp(p, 0.005, 3, 0.5)
    b = core.solve_idp(replace(p, control_range_fn=None), 0.005, 3, 0.5)
    assert a.final.cost == pytest.approx(b.final.cost, rel=1e-12)
    assert a.transitions < b.transitions


def test_yfix_kernel_equals_generic_kernel_on_thermal(bus, braunschweig):
    """The kernel for models whose next y does not depend on x (``_stage_yfix``: next y once per
    layer and control pair, node ranges clipped to the layers' boundary lines, controls
    restricted to the model's admissible range per sub-block) leaves out only transitions with
    an infinite value: the same cost-to-go, bounds and y limits bit for bit, fewer transitions."""
    demand = slice_demand(braunschweig[1], 300, 420)
    p = _thermal(bus, demand, 2.0, 34700.0)
    grids = StageGrids.full(0.0, 1.0, 0.004, 120)
    fast = layered.backward_pass(p, grids)
    slow = layered.backward_pass(promise(p, y_next_independent_of_x=False), grids)
    assert_same_backward(fast, slow, 101)
    assert fast[5] < 0.85 * slow[5]


@pytest.mark.parametrize("threads", [1, 2])
def test_yfix_kernel_equals_generic_kernel_on_toy(threads):
    """The same on the toy model with a layer-dependent admissible range (u <= 2.2 - 0.5 y),
    with the parallel kernel and with one thread."""
    rng = np.random.default_rng(11)
    N = 8
    p = toy_problem(N, np.linspace(-3, 3, 25), [0.0, 0.5, 1.0], rng.uniform(-2, 3, N), LayerGrid(0.0, 0.5, 5),
                    False, x_final=None, y0=1.0, rate=1 / 300, g=0.01, h=0.3, umax0=2.2, umax1=0.5)
    grids = StageGrids.full(0.0, 1.0, 1 / 600, N)
    old = numba.get_num_threads()
    numba.set_num_threads(min(threads, old))
    try:
        fast = layered.backward_pass(promise(p, y_next_independent_of_x=True), grids)
        slow = layered.backward_pass(p, grids)
    finally:
        numba.set_num_threads(old)
    assert_same_backward(fast, slow)
    assert fast[5] < slow[5]
    a = layered.solve(promise(p, y_next_independent_of_x=True), grids)
    b = layered.solve(p, grids)
    assert a.cost == b.cost and np.array_equal(a.control_index, b.control_index)


def test_branch_and_bound_gives_the_same_cost_to_go_on_thermal(bus, braunschweig):
    """The thermal model's stage-cost bound (``thermal_cost_lb``) lets ``_stage_yfix`` skip
    blocks of currents that cannot beat a probe's value: the same cost-to-go, bounds and y
    limits bit for bit as without it, on a dense current grid (0.5 A: blocks of 32 currents lie
    inside one SOC cell), with fewer transitions evaluated."""
    demand = slice_demand(braunschweig[1], 300, 400)
    p = build_thermal_problem(bus, demand, control_grid(-120.0, 480.0, 0.5), np.array([0.0, 5e3, 10e3]), 2.0,
                              34700.0, 0.85, 0.85, 2e-5, (20.0, 30.0), 1.0, 25.0, (24.0, 26.0), 1.0)
    assert p.cost_lower_bound
    fast, slow, _, _ = assert_bound_changes_nothing(p, StageGrids.full(0.0, 1.0, 0.004, 100), 101)
    assert fast[5] < 0.5 * slow[5]


def test_branch_and_bound_without_an_affine_shift_changes_nothing(bus, braunschweig):
    """A SOC increment that is not affine in the current (here a kink at zero) turns the line of
    the bound off (``affine_rows``): the branch and bound keeps the constant bound and still
    gives the cost-to-go bit for bit, evaluating fewer transitions, though far more than with
    the line on the affine increment."""
    demand = slice_demand(braunschweig[1], 300, 360)
    p = build_thermal_problem(bus, demand, control_grid(-120.0, 480.0, 0.5), np.array([0.0, 5e3]), 2.0,
                              34700.0, 0.85, 0.85, 2e-5, (20.0, 30.0), 1.0, 25.0, None, 1.0)
    assert layered.affine_rows(p.shift, p.controls)
    S = np.where(p.shift > 0, 0.95 * p.shift, p.shift)    # charging at 95 % efficiency
    kinked = replace(p, shift=np.ascontiguousarray(S))
    assert not layered.affine_rows(kinked.shift, kinked.controls)
    with warnings.catch_warnings():
        warnings.simplefilter("error")     # one control: no line, and no division by zero
        assert not layered.affine_rows(p.shift[:, :1], p.controls[:1])
    grids = StageGrids.full(0.0, 1.0, 0.004, 60)
    fast, slow, _, _ = assert_bound_changes_nothing(kinked, grids, 101)
    with_line = layered.backward_pass(replace(p, cost_lower_bound=True), grids)
    assert with_line[5] < 0.5 * fast[5] and fast[5] < slow[5]   # the line prunes far more


@pytest.mark.parametrize("threads", [1, 2])
def test_branch_and_bound_gives_the_same_cost_to_go_on_toy(threads):
    """The same on random toy problems (cost bound: a line, the quadratic term by its tangent),
    with the parallel kernels and with one thread: bit-identical cost-to-go and optimum."""
    old = numba.get_num_threads()
    numba.set_num_threads(min(threads, old))
    try:
        for seed in range(4):
            rng = np.random.default_rng(40 + seed)
            N = 6
            U = np.linspace(-3, 3, int(rng.integers(40, 90)))
            p = toy_problem(N, U, [0.0, 0.5, 1.0], rng.uniform(-2, 3, N), LayerGrid(0.0, 0.5, 5), False,
                            x_final=None, y0=1.0, rate=1 / 900, g=0.01, h=0.3, umax0=2.2, umax1=0.5,
                            a=float(rng.uniform(0.0, 0.5)))
            p = promise(p, y_next_independent_of_x=True)
            assert_bound_changes_nothing(p, StageGrids.full(0.0, 1.0, 1 / 600, N))
    finally:
        numba.set_num_threads(old)


def test_cost_lower_bound_is_checked():
    """A model whose bound is not one (the toy bound assumes a >= 0; with a < 0 the |u| term is
    smallest at the largest |u|, not at the smallest) is caught by the spot check with a clear
    error, not wrong costs-to-go."""
    rng = np.random.default_rng(3)
    N = 6
    p = toy_problem(N, np.linspace(-3, 3, 41), [0.0, 0.5], rng.uniform(-2, 3, N), LayerGrid(0.0, 0.5, 5), False,
                    x_final=None, y0=1.0, rate=1 / 900, a=-2.0)
    grids = StageGrids.full(0.0, 1.0, 1 / 600, N)
    with pytest.raises(ValueError, match="bounds the stage cost from below"):
        layered.backward_pass(replace(promise(p, y_next_independent_of_x=True), cost_lower_bound=True), grids)
    layered.backward_pass(replace(p, cost_lower_bound=True), grids)   # unused without y_next_independent_of_x


def test_fuel_chord_slopes_keep_the_floor_above_their_lines():
    """``fuel_rate_chord_table``: from any power p of cell m, the fuel-rate floor stays above the
    line through its value at p with slope s[m] for powers up to ``cells`` cells further (a
    jittery, partly falling table; random powers), the slopes are nonnegative, and on a straight
    table they are its slope."""
    from hevdp.vehicles.series import dp_model as sd

    rng = np.random.default_rng(8)
    inv_dp = 1 / 40.0
    fuel = np.cumsum(rng.uniform(-0.2, 1.0, 300)) * 1e-4
    floor = sd.fuel_rate_floor_table(fuel)
    cells = 16
    s = sd.fuel_rate_chord_table(floor, inv_dp, cells)
    assert s.shape == floor.shape and np.all(s >= 0)
    grid = np.arange(floor.size) / inv_dp
    for _ in range(2000):
        p = rng.uniform(0, (floor.size - 1.5) / inv_dp)
        m = int(p * inv_dp)
        q = rng.uniform(p, min(p + cells / inv_dp, grid[-1]))
        fp, fq = np.interp([p, q], grid, floor)
        assert fq >= fp + s[m] * (q - p) - 1e-15
    straight = 2e-3 + 3e-6 * np.arange(100)
    assert np.allclose(sd.fuel_rate_chord_table(straight, inv_dp, cells)[:-1], 3e-6 * inv_dp, rtol=1e-9)


def test_thermal_cost_bound_lies_below_every_cost_of_its_interval(bus, braunschweig):
    """The line of ``thermal_cost_lb`` over [ua, ub] lies below ``thermal_cost`` at every current
    inside (random stages, SOC, temperatures, cooling powers and intervals of 1-40 currents, both
    resistance models), and is tight: where every current of a short interval is feasible its
    value at ub is the smallest cost there (the fuel table is monotone, so its floor is the table
    itself) and it rises towards ua by most of the cost's rise. The fuel floor table does not
    decrease and lies below the fuel table."""
    from hevdp.vehicles.series import dp_model as sd

    demand = slice_demand(braunschweig[1], 0, 1740)
    U = control_grid(-120.0, 480.0, 0.5)
    rng = np.random.default_rng(5)
    F = np.empty((sd.N_FEATURES, 1))
    col = np.empty(sd.N_FEATURES)
    checked = 0
    rises = []
    for ea in (0.0, 34700.0):
        p = _thermal(bus, demand, 2.0, ea)
        P, T = p.params, p.tables
        fuel, floor = T.fuel, T.fuel_floor
        assert np.all(np.diff(floor) >= 0) and np.all(floor <= fuel)
        for _ in range(300):
            k = int(rng.integers(p.n_stages))
            sd.soc_features(float(rng.uniform(0.0, 1.0)), P, T, col)
            F[:, 0] = col
            y = float(rng.uniform(20.0, 30.0))
            v = float(rng.choice(p.controls2))
            j = int(rng.integers(U.size - 1))
            jb = min(U.size - 1, j + int(rng.integers(1, 40)))
            la, lb = sd.thermal_cost_lb.py_func(k, F, 0, y, U[j], U[jb], v, p.exo[k], P, T)
            c = np.array([sd.thermal_cost.py_func(k, F, 0, y, u, v, p.exo[k], P, T) for u in U[j:jb + 1]])
            line = la + (U[j:jb + 1] - U[j]) / (U[jb] - U[j]) * (lb - la)
            fin = np.isfinite(c)
            if fin.any():
                assert np.all(line[fin] <= c[fin] + 1e-15 * np.abs(c[fin]))
                checked += 1
                if fin.all() and jb - j <= 8:
                    assert c.min() - lb <= 1e-12 + 1e-9 * c.min()   # at ub: the cost at the top current
                    if c[0] - c[-1] > 1e-9 * c[0]:    # (not where the EGU is off throughout)
                        rises.append((la - lb) / (c[0] - c[-1]))
    assert checked > 200
    # the line follows the cost's fall with the current (most of it; nothing without the slope)
    assert len(rises) > 50 and np.median(rises) > 0.8 and max(rises) <= 1.0 + 1e-9


def test_thermal_current_range_contains_every_admissible_current(bus, braunschweig):
    """``thermal_current_range`` is a superset of the currents with a finite thermal cost, and
    tight: its ends lie within one control step of the admissible currents."""
    from hevdp.vehicles.series import dp_model as sd

    demand = slice_demand(braunschweig[1], 0, 1740)
    p = _thermal(bus, demand, 2.0, 34700.0)
    U = control_grid(-120.0, 480.0, 0.5)
    rng = np.random.default_rng(2)
    F = np.empty((sd.N_FEATURES, 1))
    col = np.empty(sd.N_FEATURES)
    loose = 0
    checked = 0
    for _ in range(400):
        k = int(rng.integers(p.n_stages))
        sd.soc_features(float(rng.uniform(0.0, 1.0)), p.params, p.tables, col)
        F[:, 0] = col
        y = float(rng.uniform(20.0, 30.0))
        v = float(rng.choice(p.controls2))
        w = p.exo[k]
        lo, hi = sd.thermal_current_range.py_func(k, F, 0, y, v, w, p.params, p.tables)
        ok = np.array([np.isfinite(sd.thermal_cost.py_func(k, F, 0, y, u, v, w, p.params, p.tables)) for u in U])
        if ok.any():
            assert lo <= U[ok].min() and U[ok].max() <= hi
            checked += 1
            inside = (U >= lo) & (U <= hi)
            loose += int(inside.sum() - ok.sum() > 2)
    assert checked > 100 and loose <= 0.05 * checked


def test_two_state_engine_needs_ascending_controls():
    rng = np.random.default_rng(0)
    p = toy_problem(4, [1.0, 0.0, -1.0], [0.0], rng.uniform(0, 1, 4), LayerGrid(0.0, 1.0, 2), True, x_final=None)
    with pytest.raises(ValueError, match="ascending"):
        layered.solve(p, StageGrids.full(0.0, 1.0, 0.25, 4))


def test_y_next_independent_of_x_is_checked(bus, braunschweig):
    """A model whose next y depends on x (start/stop: the engine state follows the EGU power,
    which depends on the OCV) must not claim the contrary: a clear error, not wrong costs."""
    demand = slice_demand(braunschweig[1], 0, 60)
    U = control_grid(-120.0, 480.0, 8.0)
    p = build_startstop_problem(bus, demand, U, 5.0, 0.85, 0.85, 2e-5, 1.0, 8.0 * bus.battery.ocv_max_V,
                                engine_final_off=False)
    bad = replace(promise(p, y_next_independent_of_x=True), resets=False)
    with pytest.raises(ValueError, match="does not depend on x"):
        layered.backward_pass(bad, StageGrids.full(0.0, 1.0, 0.05, 60))


def test_shared_cost_kernel_equals_generic_kernel_on_constant_resistance(bus, braunschweig):
    """With a constant resistance the stage cost does not depend on the temperature: the kernel
    that evaluates it once for all layers (``_stage_yshared``) gives the general kernel's
    cost-to-go, bounds and y limits bit for bit, and the same optimum."""
    demand = slice_demand(braunschweig[1], 300, 420)
    p = _thermal(bus, demand, 2.0, 0.0)
    assert p.model.cost_independent_of_y and p.model.y_next_independent_of_x
    grids = StageGrids.full(0.0, 1.0, 0.004, 120)
    fast = layered.backward_pass(p, grids)
    slow = layered.backward_pass(promise(p, y_next_independent_of_x=False, cost_independent_of_y=False), grids)
    assert_same_backward(fast, slow, 101)
    assert layered.solve(p, grids).cost == layered.solve(promise(p, cost_independent_of_y=False), grids).cost


@pytest.mark.parametrize("threads", [1, 2])
def test_shared_cost_branch_and_bound_changes_nothing(bus, braunschweig, threads):
    """The branch and bound of the shared-cost kernel (``_stage_yshared_bb``: the stage cost and
    its bound evaluated once for all layers) on the constant-resistance thermal problem at
    0.5 A: bit for bit the shared-cost kernel without it and the general kernel, the same
    optimum, bounds evaluated, fewer transitions; with two threads and with one."""
    demand = slice_demand(braunschweig[1], 300, 400)
    p = build_thermal_problem(bus, demand, control_grid(-120.0, 480.0, 0.5), np.array([0.0, 5e3, 10e3]), 2.0,
                              0.0, 0.85, 0.85, 2e-5, (20.0, 30.0), 1.0, 25.0, (24.0, 26.0), 1.0)
    assert p.model.cost_independent_of_y and p.uses_lower_bound
    grids = StageGrids.full(0.0, 1.0, 0.004, 100)
    old = numba.get_num_threads()
    numba.set_num_threads(min(threads, old))
    try:
        fast, slow, _, _ = assert_bound_changes_nothing(p, grids, 101)
        general = layered.backward_pass(
            replace(promise(p, y_next_independent_of_x=False, cost_independent_of_y=False), cost_lower_bound=False),
            grids)
    finally:
        numba.set_num_threads(old)
    assert_same_backward(fast, general, 101)
    assert fast[5] < 0.5 * slow[5]


def test_cost_independent_of_y_is_checked(bus, braunschweig):
    demand = slice_demand(braunschweig[1], 0, 60)
    p = _thermal(bus, demand, 2.0, 34700.0)       # R(theta): the cost depends on the temperature
    with pytest.raises(ValueError, match="does not depend on y"):
        layered.backward_pass(promise(p, cost_independent_of_y=True), StageGrids.full(0.0, 1.0, 0.05, 60))
    with pytest.raises(ValueError, match="needs y_next_independent_of_x"):
        layered.backward_pass(promise(p, cost_independent_of_y=True, y_next_independent_of_x=False),
                             StageGrids.full(0.0, 1.0, 0.05, 60))


@pytest.mark.parametrize("threads", [1, 2])
def test_reset_kernels_equal_the_general_kernel_in_parallel_and_serial(bus, braunschweig, threads):
    """The reset kernels (``_reset_phase``, ``_stage_resets``: resets once per state, the next
    layer of each transition class looked up once per layer from ``next_of_class``) against the
    general kernel evaluating every transition per layer: the same cost-to-go, bounds and y
    limits bit for bit, with two threads and with one, and the same optimum."""
    demand = slice_demand(braunschweig[1], 0, 150)
    U = control_grid(-120.0, 480.0, 4.0)
    p = build_startstop_problem(bus, demand, U, 5.0, 0.85, 0.85, 2e-5, 1.0, 4.0 * bus.battery.ocv_max_V,
                                engine_final_off=False)
    assert p.uses_resets
    slow_p = replace(p, resets=False)
    grids = StageGrids.full(0.0, 1.0, 0.005, 150)
    old = numba.get_num_threads()
    numba.set_num_threads(min(threads, old))
    try:
        fast = layered.backward_pass(p, grids)
        slow = layered.backward_pass(slow_p, grids)
        a, b = layered.solve(p, grids), layered.solve(slow_p, grids)
    finally:
        numba.set_num_threads(old)
    assert_same_backward(fast, slow, 101)
    assert fast[5] < slow[5]
    assert a.cost == b.cost and np.array_equal(a.control_index, b.control_index) and np.array_equal(a.y, b.y)
    assert 0 < (a.y[:-1] == 0).sum() < a.y.size - 1   # the optimum switches the engine off and on


def test_next_of_class_is_checked(bus, braunschweig):
    """A next_of_class that disagrees with the model's next y is a clear error, not wrong costs;
    a model with resets must have one."""
    from hevdp.dp.model import same_layer_of_class

    demand = slice_demand(braunschweig[1], 0, 60)
    U = control_grid(-120.0, 480.0, 8.0)
    p = build_startstop_problem(bus, demand, U, 5.0, 0.85, 0.85, 2e-5, 1.0, 8.0 * bus.battery.ocv_max_V,
                                engine_final_off=False)
    with pytest.raises(ValueError, match="next_of_class"):
        layered.backward_pass(promise(p, next_of_class=same_layer_of_class), StageGrids.full(0.0, 1.0, 0.05, 60))
    with pytest.raises(ValueError, match="reset_class and next_of_class go together"):
        promise(p, next_of_class=None)


def _gear_problem(bus, braunschweig, start, stop, di_A, soc_final=0.85):
    """A two-gear problem (second ratio 1.6 x the first) on a cut of Braunschweig."""
    from hevdp.vehicles.series.powertrain import traction_demand
    from hevdp.models.vehicle import stage_kinematics
    from hevdp.vehicles.series.multistate import build_gear_problem

    c = braunschweig[0]
    kin = stage_kinematics(c.speed_mps, c.grade_percent, c.dt_s)
    demands = [slice_demand(traction_demand(bus, kin, gear_ratio=g), start, stop)
               for g in (bus.drive.gear_ratio, 1.6 * bus.drive.gear_ratio)]
    return build_gear_problem(bus, demands, control_grid(-120.0, 480.0, di_A), 0.85, soc_final, 2e-5, 1.0)


def test_branch_and_bound_gives_the_same_cost_to_go_on_gears(bus, braunschweig):
    """The gear model's stage-cost bound (``gear_cost_lb``) turns on the branch and bound of
    ``_stage_yfix`` for the two-speed gearbox: the same cost-to-go and optimum bit for bit as
    without it, with fewer transitions evaluated."""
    p = _gear_problem(bus, braunschweig, 300, 400, 0.5, soc_final=None)
    assert p.cost_lower_bound and p.model.prunes
    fast, slow, a, b = assert_bound_changes_nothing(p, StageGrids.full(0.0, 1.0, 0.004, 100), 101)
    assert fast[5] < 0.5 * slow[5]
    assert np.array_equal(a.control2, b.control2) and set(np.unique(a.control2)) == {0.0, 1.0}


def test_gear_cost_bound_lies_below_every_cost_of_its_interval(bus, braunschweig):
    """The line of ``gear_cost_lb`` over [ua, ub] lies below ``gear_cost`` at every current
    inside, in both gears (random stages, SOC and intervals of 1-40 currents), and is tight where
    every current of a short interval is feasible (at ub the smallest cost: the fuel table is
    monotone, so its floor is the table; towards ua most of the cost's rise)."""
    from hevdp.vehicles.series import dp_model as sd

    p = _gear_problem(bus, braunschweig, 0, 1740, 0.5)
    P, T, U = p.params, p.tables, p.controls
    assert np.all(np.diff(T.fuel_floor) >= 0) and np.all(T.fuel_floor <= T.fuel)
    rng = np.random.default_rng(11)
    F = np.empty((sd.N_FEATURES, 1))
    col = np.empty(sd.N_FEATURES)
    checked = 0
    rises = []
    for _ in range(600):
        k = int(rng.integers(p.n_stages))
        sd.soc_features(float(rng.uniform(0.0, 1.0)), P, T, col)
        F[:, 0] = col
        v = float(rng.choice(p.controls2))
        j = int(rng.integers(U.size - 1))
        jb = min(U.size - 1, j + int(rng.integers(1, 40)))
        la, lb = sd.gear_cost_lb.py_func(k, F, 0, 0.0, U[j], U[jb], v, p.exo[k], P, T)
        c = np.array([sd.gear_cost.py_func(k, F, 0, 0.0, u, v, p.exo[k], P, T) for u in U[j:jb + 1]])
        line = la + (U[j:jb + 1] - U[j]) / (U[jb] - U[j]) * (lb - la)
        fin = np.isfinite(c)
        if fin.any():
            assert np.all(line[fin] <= c[fin] + 1e-15 * np.abs(c[fin]))
            checked += 1
            if fin.all() and jb - j <= 8:
                assert c.min() - lb <= 1e-12 + 1e-9 * c.min()
                if c[0] - c[-1] > 1e-9 * c[0]:
                    rises.append((la - lb) / (c[0] - c[-1]))
    assert checked > 150 and len(rises) > 20 and np.median(rises) > 0.8
