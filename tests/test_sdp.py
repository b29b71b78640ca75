"""Stochastic DP (hevdp.realtime: markov, sdp): the Markov chain of the demand, the numba
expectation and Bellman kernels against NumPy, value iteration against the deterministic DP on
a deterministic chain, the policy file and bad parameters. Small problems: a 120 s head of
Braunschweig on the coarse current grid of the controller tests (10 A)."""

from __future__ import annotations

import numpy as np
import pytest

import hevdp
from hevdp.causal.case import make_case
from hevdp.causal.optimum import Optimum
from hevdp.causal.simulator import simulate
from hevdp.errors import ConfigError, InputError
from hevdp.realtime import sdp as S
from hevdp.realtime.markov import MarkovChain, MarkovSpec

from conftest import braunschweig_head

ROOT = __import__("pathlib").Path(__file__).resolve().parents[1]
COARSE = {"solver.current_step_A": 10.0, "solver.soc_step": 1e-3, "solver.iterations": 1}
SMALL = dict(soc_nodes=51, soc_min=0.80, soc_max=0.90)   # the SOC grid of the small problems: dSOC 2e-3


@pytest.fixture(scope="module")
def head(tmp_path_factory):
    """(case, DP optimum) of the first 120 s of Braunschweig, SOC 0.85 -> 0.85."""
    p = braunschweig_head(120, tmp_path_factory.mktemp("sdp"))
    ls = hevdp.load_scenario(ROOT / "configs/causal.yaml", COARSE | {"cycle.name": str(p)})
    case = make_case(ls.scenario, ls.base_dir)
    return case, Optimum(case)


# --------------------------------------------------------------------------- Markov chain
def _signals():
    """Two short training cycles: speed (m/s) and demand (W) per step."""
    v1 = np.array([0.0, 1.0, 3.0, 5.0, 5.0, 3.0, 1.0, 0.0, 0.0])
    d1 = np.array([5e3, 40e3, 80e3, 60e3, 20e3, -40e3, -60e3, 5e3, 5e3])
    v2 = np.array([0.0, 1.0, 3.0, 3.0, 1.0, 0.0])
    d2 = np.array([5e3, 45e3, 75e3, 15e3, -55e3, 5e3])
    return [v1, v2], [d1, d2]


SPEC = MarkovSpec(speed_edges_mps=(0.5, 2.0, 4.0), demand_edges_W=(0.0, 30e3, 70e3), smoothing=0.5)


def test_transition_rows_sum_to_one_and_follow_the_counts():
    ch = MarkovChain.from_signals(*_signals(), SPEC)
    P = ch.dense()
    assert np.allclose(P.sum(axis=1), 1.0)
    assert (P >= 0).all()
    v, d = _signals()
    cells = [SPEC.cells(a, b) for a, b in zip(v, d)]
    st = [np.searchsorted(ch.cells, c) for c in cells]
    # standstill at 5 kW was followed twice by (1 m/s, 40-45 kW), once by itself
    start, go = ch.state_of(0.0, 5e3), ch.state_of(1.0, 40e3)
    assert np.argmax(P[start]) == go and P[start, go] > P[start, start] > 0
    # smoothing only between the same or adjacent speed bins
    sbin = ch.cells // SPEC.n_demand
    far = np.abs(sbin[:, None] - sbin[None, :]) > 1
    assert (P[far] == 0).all()
    # without smoothing the rows are the counted frequencies
    raw = MarkovChain.from_signals(v, d, MarkovSpec(SPEC.speed_edges_mps, SPEC.demand_edges_W, 0.0)).dense()
    counts = np.zeros_like(raw)
    for s in st:
        np.add.at(counts, (s[:-1], s[1:]), 1.0)
    seen = counts.sum(axis=1) > 0
    assert np.allclose(raw[seen], counts[seen] / counts[seen].sum(axis=1, keepdims=True))
    # key-off: the share of a state's visits that ended a cycle (both end at standstill)
    assert ch.p_end[st[0][-1]] == pytest.approx(2 / ch.visits[st[0][-1]])


def test_unseen_cell_maps_to_the_nearest_state():
    ch = MarkovChain.from_signals(*_signals(), SPEC)
    assert ch.seen(3.0, 80e3)
    m = ch.state_of(3.0, 80e3)
    # 30 m/s at 200 kW: no training step there; the nearest state is the fastest, highest-demand one
    assert not ch.seen(30.0, 200e3)
    far = ch.state_of(30.0, 200e3)
    assert ch.cells[far] == ch.cells.max() and far != ch.state_of(0.0, 5e3)
    assert 0 <= m < ch.n_states


# --------------------------------------------------------------------------- kernels
def _csr(A):
    nz = A > 0
    r, c = np.nonzero(nz)
    return np.concatenate([[0], np.cumsum(nz.sum(axis=1))]).astype(np.int64), c.astype(np.int64), A[r, c]


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_expectation_kernel_equals_numpy(seed):
    """P = C + diag(beta) G[group] on random small problems: the kernel against cont (P V) +
    stop phi in NumPy, and against the dense P of a fitted chain."""
    rng = np.random.default_rng(seed)
    n, nx, pad, ng = 7, 9, 3, 3
    C = rng.random((n, n)) * (rng.random((n, n)) < 0.4)
    G = rng.random((ng, n)) * (rng.random((ng, n)) < 0.6)
    group, beta = rng.integers(0, ng, n), rng.random(n)
    P = C + beta[:, None] * G[group]
    V = rng.random((n, nx))
    cont, stop, phi = rng.random(n), rng.random(n), rng.random(nx)
    out = np.full((n, nx + 2 * pad), np.nan)
    S.expectation(*_csr(C), group, beta, *_csr(G), V, cont, stop, phi, pad, np.empty((ng, nx)), out)
    ref = cont[:, None] * (P @ V) + stop[:, None] * phi[None, :]
    assert np.allclose(out[:, pad:pad + nx], ref, rtol=1e-13, atol=1e-14)
    assert np.allclose(out[:, :pad], ref[:, :1]) and np.allclose(out[:, pad + nx:], ref[:, -1:])
    ch = MarkovChain.from_signals(*_signals(), SPEC)
    V = rng.random((ch.n_states, nx))
    one, zero = np.ones(ch.n_states), np.zeros(ch.n_states)
    out = np.empty((ch.n_states, nx + 2 * pad))
    S.expectation(ch.indptr, ch.indices, ch.probs, ch.group, ch.beta, ch.g_indptr, ch.g_indices, ch.g_probs, V, one,
                  zero, phi, pad, np.empty((ch.g_indptr.size - 1, nx)), out)
    assert np.allclose(out[:, pad:pad + nx], ch.dense() @ V, rtol=1e-13)


@pytest.mark.parametrize("seed", [0, 1])
def test_bellman_kernel_equals_numpy(seed):
    rng = np.random.default_rng(seed)
    n, nu, nx = 5, 6, 8
    L = rng.random((n, nu, nx))
    L[rng.random(L.shape) < 0.3] = np.inf
    L[0, :, 0] = np.inf                                  # a node with no admissible current
    shift = rng.uniform(-1.6, 1.6, nu)                   # in grid cells
    off = np.floor(shift).astype(np.int64)
    wt = shift - off
    pad = int(np.abs(off).max()) + 2
    EVc = rng.random((n, nx))
    EV = np.concatenate([np.repeat(EVc[:, :1], pad, 1), EVc, np.repeat(EVc[:, -1:], pad, 1)], axis=1)
    jlo, jhi = np.zeros(n, dtype=np.int64), np.full(n, nu - 1, dtype=np.int64)
    V, pol = np.empty((n, nx)), np.empty((n, nx), dtype=np.int64)
    S.bellman(L, EV, off, wt, jlo, jhi, pad, 10.0, V, pol)
    xs = np.arange(nx)
    for m in range(n):
        nxt = np.stack([np.interp(xs + s, np.arange(-pad, nx + pad), EV[m]) for s in shift])   # (nu, nx)
        tot = L[m] + nxt
        ref = tot.min(axis=0)
        none = ~np.isfinite(ref)
        assert np.allclose(V[m][~none], ref[~none], rtol=1e-13)
        assert (pol[m][~none] == np.argmin(tot, axis=0)[~none]).all()
        assert (pol[m][none] == -1).all() and np.allclose(V[m][none], 10.0 + EVc[m][none])


def test_policy_evaluation_kernel_equals_numpy():
    rng = np.random.default_rng(3)
    n, nu, nx, pad = 4, 5, 7, 4
    L = rng.random((n, nu, nx))
    pol = rng.integers(-1, nu, (n, nx))
    shift = rng.uniform(-1.5, 1.5, nu)
    off = np.floor(shift).astype(np.int64)
    wt = shift - off
    EVc = rng.random((n, nx))
    EV = np.concatenate([np.repeat(EVc[:, :1], pad, 1), EVc, np.repeat(EVc[:, -1:], pad, 1)], axis=1)
    V = np.empty((n, nx))
    S.evaluate(L, EV, off, wt, pad, 10.0, pol, V)
    grid = np.arange(-pad, nx + pad)
    for m in range(n):
        for i in range(nx):
            j = pol[m, i]
            ref = 10.0 + EVc[m, i] if j < 0 else L[m, j, i] + np.interp(i + shift[j], grid, EV[m])
            assert V[m, i] == pytest.approx(ref, rel=1e-13)


# --------------------------------------------------------------------------- against the DP
HEAD_SPEC = MarkovSpec(speed_edges_mps=(0.5, 3.0, 6.0, 9.0), demand_edges_W=tuple(np.arange(-100e3, 200e3, 25e3)))


@pytest.mark.parametrize("variant", ["discounted", "shortest_path"])
def test_value_iteration_converges_to_a_stationary_policy(head, variant):
    case, opt = head
    kw = dict(variant=variant, gamma=0.99 if variant == "discounted" else 1.0, tol=1e-9, **SMALL)
    opts = S.SdpOptions(method="value", **kw)
    pol = S.train_sdp([case], HEAD_SPEC, opts, optima=[opt])
    assert pol.converged and pol.change < opts.tol and pol.iterations < opts.max_iter
    # one more sweep from the converged J: the same policy, a change below tol
    grid = pol.soc_grid
    L = S.stage_cost_table([case], pol.chain, grid, 1)
    phi = S.terminal_cost(case.vehicle, grid, 0.85, pol.terminal_s) if variant == "shortest_path" else None
    again = S.value_iteration(L, pol.shift, grid, pol.chain, S.SdpOptions(method="value", **kw | {"tol": 1.0}), phi,
                              J0=pol.J)
    assert again.change < opts.tol and again.iterations == 1
    assert (again.policy == pol.policy).all()
    # the extrapolation of the slowest mode and modified policy iteration change the sweeps, not the policy
    plain = S.value_iteration(L, pol.shift, grid, pol.chain, S.SdpOptions(method="value", extrapolate=False, **kw), phi)
    assert plain.converged and plain.iterations > pol.iterations and (plain.policy == pol.policy).all()
    mpi = S.value_iteration(L, pol.shift, grid, pol.chain, S.SdpOptions(method="policy", eval_sweeps=10, **kw), phi)
    assert mpi.converged and mpi.iterations < pol.iterations and mpi.evaluation_sweeps > 0
    assert (mpi.policy == pol.policy).all()
    assert np.abs(mpi.J - pol.J).max() < 1e-5


def test_repeated_cycle_chain_gives_the_dp_policy_and_cost(head):
    """Each step its own Markov state, the last one followed by the first (the cycle driven
    again and again), gamma 0.9999 (a horizon of 83 cycles): the SDP controller's SOC-corrected
    fuel on the cycle within 0.2 % of the DP optimum, its currents the DP's within one current
    step (10 A) at >= 80 % of the steps (the others near-ties: the repeated cycle's optimum need
    not return to SOC_0 after each pass)."""
    case, opt = head
    pol = S.train_sdp([case], chain=MarkovChain.cyclic(case),
                      options=S.SdpOptions(variant="discounted", gamma=0.9999, eval_sweeps=50, tol=1e-6, **SMALL))
    assert pol.converged
    sim = simulate(pol.controller(), case)
    row, _ = opt.row(sim)
    assert abs(row["gap_to_optimum_pct"]) < 0.2
    assert np.mean(np.abs(sim.control - opt.control) <= 10.0 + 1e-9) >= 0.8


def test_shortest_path_on_the_cycle_chain_is_the_dp(head):
    """Key-off after the cycle's last step (probability 1), the charge-balance cost at the DP's
    price of SOC_0: the shortest-path iteration is the backward DP (N + 1 sweeps), its J at
    (SOC_0, first step) the DP optimum within 0.2 %, and its currents on the DP's SOC trajectory
    the DP's within one current step (10 A) at >= 80 % of the steps (the others near-ties)."""
    case, opt = head
    opts = S.SdpOptions(variant="shortest_path", gamma=1.0, tol=1e-12, method="value", **SMALL)
    pol = S.train_sdp([case], chain=MarkovChain.cyclic(case, repeat=False), options=opts, optima=[opt])
    assert pol.converged and pol.iterations == case.n_steps + 1
    assert pol.terminal_s == pytest.approx(opt.s_initial)
    assert pol.cost_to_go(float(case.problem.x0), 0) == pytest.approx(opt.fuel_L, rel=2e-3)
    on_dp = np.array([pol.current(opt.x[k], k) for k in range(case.n_steps)])
    assert np.mean(np.abs(on_dp - opt.control) <= 10.0 + 1e-9) >= 0.8
    row, _ = opt.row(simulate(pol.controller(), case))
    assert abs(row["gap_to_optimum_pct"]) < 0.5


# --------------------------------------------------------------------------- file, controller
def test_policy_file_round_trip_and_damaged_file(head, tmp_path):
    case, _ = head
    pol = S.train_sdp([case], MarkovSpec(speed_edges_mps=(0.5, 5.0), demand_edges_W=(0.0, 50e3)),
                      S.SdpOptions(variant="discounted", gamma=0.95, **SMALL))
    f = pol.save(tmp_path / "policy.npz")
    back = S.SdpPolicy.load(f)
    for name in ("soc_grid", "policy", "J", "EV", "shift"):
        assert np.array_equal(getattr(back, name), getattr(pol, name))
    assert back.training_cycles == pol.training_cycles and back.options == pol.options
    assert back.chain.spec == pol.chain.spec and np.array_equal(back.chain.dense(), pol.chain.dense())
    a, b = simulate(pol.controller(), case), simulate(back.controller(), case)
    assert np.array_equal(a.control, b.control)
    assert back.cost_to_go(0.85, 1) == pol.cost_to_go(0.85, 1) and pol.nbytes > 0
    soc, edges, cur = pol.policy_map(3.0)        # the bin 0.5..5 m/s
    m = pol.chain.state_of(3.0, 30e3)
    assert cur.shape == (edges.size + 1, soc.size)
    assert np.allclose(cur[1][pol.policy[m] >= 0], pol.controls_A[pol.policy[m][pol.policy[m] >= 0]])
    seen = set((pol.chain.cells[pol.chain.cells // 3 == 1] % 3).tolist())
    assert all(np.isnan(cur[d]).all() == (d not in seen) for d in range(3))
    assert not list(tmp_path.glob(".*tmp"))              # no temporary file left behind
    bad = tmp_path / "damaged.npz"
    bad.write_bytes(f.read_bytes()[:200])
    with pytest.raises(InputError, match="damaged"):
        S.SdpPolicy.load(bad)
    with pytest.raises(InputError, match="no such"):
        S.SdpPolicy.load(tmp_path / "missing.npz")


@pytest.mark.parametrize("kw, key", [
    ({"gamma": 0.0}, "sdp.gamma"), ({"gamma": 1.5}, "sdp.gamma"), ({"gamma": 1.0, "variant": "discounted"}, "sdp.gamma"),
    ({"gamma": float("nan")}, "sdp.gamma"), ({"variant": "average"}, "sdp.variant"), ({"tol": 0.0}, "sdp.tol"),
    ({"max_iter": 0}, "sdp.max_iter"), ({"soc_nodes": 2}, "sdp.soc_nodes"), ({"soc_min": 1.2}, "sdp.soc_min"),
    ({"soc_min": 0.9, "soc_max": 0.8}, "sdp.soc_min"), ({"current_stride": 0}, "sdp.current_stride"),
    ({"terminal_s": -1.0}, "sdp.terminal_s"), ({"method": "newton"}, "sdp.method"), ({"eval_sweeps": 0}, "sdp.eval_sweeps"),
    ({"peak_feasible": "yes"}, "sdp.peak_feasible"), ({"infeasible_cost_L": 0.0}, "sdp.infeasible_cost_L"),
])
def test_bad_options_name_the_key(kw, key):
    with pytest.raises(ConfigError, match=key.replace(".", r"\.")):
        S.SdpOptions(**kw)


@pytest.mark.parametrize("kw, key", [
    ({"speed_edges_mps": (2.0, 1.0)}, "sdp.markov.speed_edges_mps"),
    ({"demand_edges_W": (0.0, float("inf"))}, "sdp.markov.demand_edges_W"),
    ({"demand_edges_W": "many"}, "sdp.markov.demand_edges_W"),
    ({"speed_edges_mps": (), "demand_edges_W": ()}, "sdp.markov"),
    ({"smoothing": -1.0}, "sdp.markov.smoothing"),
])
def test_bad_bins_name_the_key(kw, key):
    with pytest.raises(ConfigError, match=key.replace(".", r"\.")):
        MarkovSpec(**kw)


def test_empty_training_set_names_the_key():
    with pytest.raises(ConfigError, match=r"sdp\.train_cycles"):
        S.train_sdp([])
    with pytest.raises(ConfigError, match=r"sdp\.markov"):
        MarkovChain.fit([])


@pytest.mark.parametrize("arch, config", [("fuelcell", "configs/causal_fuelcell.yaml"),
                                          ("parallel", "configs/causal_parallel.yaml")])
def test_other_buses_through_their_stage_kernels(arch, config, tmp_path):
    """The fuel-cell and parallel buses: their stage kernels give the stage costs; the policy
    trained on the 120 s head drives it within 1 % of its DP optimum."""
    p = braunschweig_head(120, tmp_path)
    ls = hevdp.load_scenario(ROOT / config, COARSE | {"cycle.name": str(p)})
    case = make_case(ls.scenario, ls.base_dir)
    opt = Optimum(case)
    pol = S.train_sdp([case], HEAD_SPEC, S.SdpOptions(**SMALL), optima=[opt])
    assert pol.architecture == arch and pol.converged
    row, _ = opt.row(simulate(pol.controller(), case))
    assert abs(row["gap_to_optimum_pct"]) < 1.0
    with pytest.raises(InputError, match="trained on a"):
        simulate(pol.controller(), _head_series(tmp_path))


def test_policy_refuses_another_battery(head, tmp_path):
    case, opt = head
    pol = S.train_sdp([case], HEAD_SPEC, S.SdpOptions(**SMALL), optima=[opt])
    ls = hevdp.load_scenario(ROOT / "configs/causal.yaml", COARSE | {"cycle.name": str(braunschweig_head(120, tmp_path)),
                                                                     "vehicle.battery.capacity_Ah": 60})
    with pytest.raises(InputError, match="another capacity"):
        simulate(pol.controller(), make_case(ls.scenario, ls.base_dir))


def _head_series(folder):
    ls = hevdp.load_scenario(ROOT / "configs/causal.yaml", COARSE | {"cycle.name": str(braunschweig_head(120, folder))})
    return make_case(ls.scenario, ls.base_dir)


def test_nodes_where_a_state_peak_cannot_be_served_are_inadmissible():
    ls = hevdp.load_scenario(ROOT / "configs/causal.yaml", COARSE | {"cycle.name": "braunschweig"})
    case = make_case(ls.scenario, ls.base_dir)   # the whole cycle: peaks of 300 kW
    ch = MarkovChain.fit([case], HEAD_SPEC)
    grid = np.linspace(0.2, 0.9, 15)
    plain = S.stage_cost_table([case], ch, grid, 1, peak=False)
    robust = S.stage_cost_table([case], ch, grid, 1, peak=True)
    lost = np.isfinite(plain).any(axis=1) & ~np.isfinite(robust).any(axis=1)      # (state, node)
    assert lost.any()
    assert np.array_equal(np.isfinite(robust), np.isfinite(plain) & ~lost[:, None, :])
    p = case.problem
    out = np.empty(p.controls.size)
    for m, i in zip(*np.nonzero(lost)):
        k = int(ch.peak_step[m])
        assert ch.rep_demand_W[m] <= case.demand_W[k]
        _, n = case.stage_costs(k, float(grid[i]), 0.2, 0.9, np.asarray(p.shift), np.ascontiguousarray(p.controls),
                                np.ascontiguousarray(p.exo)[k], p.params, p.tables, 3, 0, p.controls.size - 1, out)
        assert n == 0
