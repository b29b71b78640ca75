"""Stochastic dynamic programming (thesis 4.2, eqs. 4.9-4.11): a stationary policy over the
state (SOC, Markov state of the disturbance), control the battery current.

    J(x, m) = min_u  L(x, u, m) + gamma * sum_m' P[m, m'] J(x + dSOC(u), m')          (4.11)

``variant="discounted"``: eq. 4.11 with 0 < gamma < 1. ``variant="shortest_path"`` (Tate,
Grizzle and Peng): after a step in state m the bus is keyed off with the chain's probability
p_end[m], and then pays the charge-balance cost Phi(x) = s (E_BAT(x_target) - E_BAT(x)) /
(rho H_LV) (the fuel the SOC difference is worth at the equivalence factor s, eq. 3.42's price):

    J(x, m) = min_u  L + gamma ((1 - p_end[m]) sum_m' P[m, m'] J(x', m') + p_end[m] Phi(x'))

with gamma = 1 allowed (key-off ends every trip).

* The Markov chain: ``markov.MarkovChain`` (bins, counted transitions, smoothing, key-off).
* Stage costs L[m, u, x] (l: the DP's stage cost, fuel plus the current weight) once, before
  the iteration: the stage kernel of the causal simulator (``hevdp.causal.stage``, the DP's own
  model functions and limits) at every SOC node of the state's representative step
  (``markov``: the training step nearest the mean of the state's steps). +inf where the
  current is inadmissible or the next SOC leaves the SDP's window.
* The next SOC x + dSOC(u) (Coulomb counting: the same shift at every node) is interpolated
  linearly on the uniform SOC grid.
* Value iteration: per sweep the expectation over the next Markov state (``expectation``,
  numba: the counted transitions and one smoothing prior per speed bin) and the minimisation
  over the currents (``bellman``, numba); with ``method="policy"`` (default, modified policy
  iteration) ``eval_sweeps`` sweeps of the last policy alone (``evaluate``) after each. Stops
  when the sup-norm change of a Bellman sweep is below ``tol`` (l). The policy is that sweep's
  minimiser: stationary (one current per SOC node and Markov state).
* A node from which the state's peak step (its largest training demand) cannot be served is
  inadmissible in that state (``peak_feasible``): the policy keeps the SOC where every demand
  the state has seen can be met.
* A node from which no current is admissible is a penalty step: ``infeasible_cost_L`` and the
  SOC unchanged (finite, so that the expectation stays finite; affine in J, so that the
  extrapolation below holds).
* Extrapolation (``extrapolate``): each sweep adds the sum of the slowest mode's future
  changes (discounted: McQueen-Porteus's bounds; shortest path: the Perron mode of the chain,
  ``_slow_mode``): the same fixed point in fewer sweeps.

The controller (``SdpPolicy.controller``) uses the cost-to-go: at each step it takes the
admissible current minimising the step's exact stage cost (the observation's) plus the
expected cost-to-go of the next SOC (``mode="lookahead"``, default), or the policy table's
current interpolated in SOC (``mode="table"``).
"""

from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass, field

import numpy as np
from numba import njit

from ..errors import ConfigError, warn_user
from .markov import MarkovChain, MarkovSpec
from .store import load_npz, save_npz

VARIANTS = ("discounted", "shortest_path")
MODES = ("lookahead", "table")
METHODS = ("value", "policy")
DEFAULT_GAMMA = {"shortest_path": 1.0, "discounted": 0.9995}


# --------------------------------------------------------------------------- options
@dataclass(frozen=True)
class SdpOptions:
    """Settings of ``train_sdp``; every one validated (``ConfigError`` naming ``key.<field>``).

    variant: "shortest_path" or "discounted"; gamma: discount in (0, 1] (1 only with
    shortest_path; None: 1 for shortest_path, 0.9995 for discounted); tol: the sup-norm change
    of a Bellman sweep that ends the iteration, l; max_iter: Bellman sweeps at most; soc_nodes:
    nodes of the uniform SOC grid; soc_min, soc_max: its window (None: the case's);
    current_stride: every n-th current of the case's grid is a control of the iteration;
    terminal_s: equivalence factor of the charge-balance cost (shortest_path; None: the mean of
    the training cycles' DP price s(0), ``causal.optimum``); infeasible_cost_L: the penalty of
    a node with no admissible current, l; extrapolate: add the slowest mode's future changes
    each sweep (``_slow_mode``); peak_feasible: a SOC node from which a state's largest
    training demand cannot be served is inadmissible in that state (``stage_cost_table``);
    method: "policy" (modified policy iteration: ``eval_sweeps`` sweeps of the last policy
    after each Bellman sweep) or "value" (value iteration)."""

    variant: str = "shortest_path"
    gamma: float | None = None
    tol: float = 1e-6
    max_iter: int = 20000
    soc_nodes: int = 101
    soc_min: float | None = None
    soc_max: float | None = None
    current_stride: int = 1
    terminal_s: float | None = None
    infeasible_cost_L: float = 10.0
    extrapolate: bool = True
    peak_feasible: bool = True
    method: str = "policy"
    eval_sweeps: int = 20
    key: str = field(default="sdp", compare=False)

    def __post_init__(self):
        k = self.key
        if self.variant not in VARIANTS:
            raise ConfigError(f"{k}.variant: expected one of {', '.join(VARIANTS)}, got {self.variant!r}")
        if self.gamma is None:
            object.__setattr__(self, "gamma", DEFAULT_GAMMA[self.variant])
        g = _number(self.gamma, f"{k}.gamma")
        if not 0.0 < g <= 1.0:
            raise ConfigError(f"{k}.gamma: the discount factor must lie in (0, 1], got {g}")
        if g == 1.0 and self.variant == "discounted":
            raise ConfigError(f"{k}.gamma: 1 needs variant shortest_path (a discounted problem with gamma = 1 "
                              f"has no finite cost-to-go); choose gamma < 1 or {k}.variant: shortest_path")
        if not _number(self.tol, f"{k}.tol") > 0:
            raise ConfigError(f"{k}.tol: must be > 0 (l), got {self.tol}")
        _count(self.max_iter, f"{k}.max_iter", 1)
        if self.method not in METHODS:
            raise ConfigError(f"{k}.method: expected one of {', '.join(METHODS)}, got {self.method!r}")
        _count(self.eval_sweeps, f"{k}.eval_sweeps", 1)
        _count(self.soc_nodes, f"{k}.soc_nodes", 3)
        _count(self.current_stride, f"{k}.current_stride", 1)
        for name in ("soc_min", "soc_max"):
            v = getattr(self, name)
            if v is not None and not 0.0 <= _number(v, f"{k}.{name}") <= 1.0:
                raise ConfigError(f"{k}.{name}: a SOC in [0, 1], got {v}")
        if self.soc_min is not None and self.soc_max is not None and not self.soc_min < self.soc_max:
            raise ConfigError(f"{k}.soc_min: must lie below {k}.soc_max ({self.soc_min} >= {self.soc_max})")
        if self.terminal_s is not None and not _number(self.terminal_s, f"{k}.terminal_s") > 0:
            raise ConfigError(f"{k}.terminal_s: an equivalence factor > 0, got {self.terminal_s}")
        if not _number(self.infeasible_cost_L, f"{k}.infeasible_cost_L") > 0:
            raise ConfigError(f"{k}.infeasible_cost_L: must be > 0 (l), got {self.infeasible_cost_L}")
        for name in ("extrapolate", "peak_feasible"):
            if not isinstance(getattr(self, name), (bool, np.bool_)):
                raise ConfigError(f"{k}.{name}: expected true or false, got {getattr(self, name)!r}")


def _number(v, key: str) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)) or not math.isfinite(v):
        raise ConfigError(f"{key}: expected a finite number, got {v!r}")
    return float(v)


def _count(v, key: str, least: int) -> int:
    if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < least:
        raise ConfigError(f"{key}: expected an integer >= {least}, got {v!r}")
    return int(v)


# --------------------------------------------------------------------------- kernels
@njit(cache=True)
def expectation(indptr, indices, probs, group, beta, g_indptr, g_indices, g_probs, V, cont, stop, phi, pad, Q, out):
    """out[m, pad + i] = cont[m] (P V)[m, i] + stop[m] phi[i], P = C + diag(beta) G[group]
    (``MarkovChain``: the counted part C in CSR form (indptr, indices, probs), the prior G of
    each group in CSR form (g_*), computed once per group into Q (n_groups, n_x)); the ``pad``
    entries on either side of a row repeat its edge values (the Bellman sweep reads them
    branch-free). V (n_m, n_x), out (n_m, n_x + 2 pad)."""
    n_m, n_x = V.shape
    for g in range(g_indptr.size - 1):
        q = Q[g]
        q[:] = 0.0
        for k in range(g_indptr[g], g_indptr[g + 1]):
            p = g_probs[k]
            src = V[g_indices[k]]
            for i in range(n_x):
                q[i] += p * src[i]
    for m in range(n_m):
        row = out[m]
        b = beta[m]
        q = Q[group[m]]
        for i in range(n_x):
            row[pad + i] = b * q[i]
        for k in range(indptr[m], indptr[m + 1]):
            p = probs[k]
            src = V[indices[k]]
            for i in range(n_x):
                row[pad + i] += p * src[i]
        c, s = cont[m], stop[m]
        for i in range(n_x):
            row[pad + i] = c * row[pad + i] + s * phi[i]
        for i in range(pad):
            row[i] = row[pad]
            row[pad + n_x + i] = row[pad + n_x - 1]


@njit(cache=True)
def bellman(L, EV, off, wt, jlo, jhi, pad, none_cost, V, pol):
    """One sweep of eq. 4.11: V[m, i] = min_j L[m, j, i] + EV[m, x_i + dSOC_j] (EV from
    ``expectation``, interpolated linearly: grid offset off[j] and weight wt[j] of the shift),
    pol[m, i] the minimising j; where no j is admissible -1 and ``none_cost`` + EV[m, x_i] (a
    penalty step that leaves the SOC unchanged: J stays affine in EV, so a constant added to J
    comes out times gamma, as McQueen-Porteus's bounds need). L (n_m, n_u,
    n_x): +inf marks inadmissible currents; jlo, jhi: per m the range of j worth trying."""
    n_m, n_u, n_x = L.shape
    best = np.empty(n_x)
    arg = np.empty(n_x, dtype=np.int64)
    for m in range(n_m):
        e = EV[m]
        best[:] = np.inf
        arg[:] = -1
        for j in range(jlo[m], jhi[m] + 1):
            o = pad + off[j]
            w = wt[j]
            Lj = L[m, j]
            for i in range(n_x):
                e0 = e[o + i]
                v = Lj[i] + e0 + w * (e[o + i + 1] - e0)
                b = best[i]
                arg[i] = j if v < b else arg[i]   # branch-free: the loop vectorises
                best[i] = min(v, b)
        for i in range(n_x):
            if arg[i] < 0:   # a penalty step that leaves the SOC where it is
                V[m, i] = none_cost + e[pad + i]
            else:
                V[m, i] = best[i]
            pol[m, i] = arg[i]


@njit(cache=True)
def evaluate(L, EV, off, wt, pad, none_cost, pol, V):
    """One sweep of the fixed policy ``pol`` (policy evaluation): V[m, i] = L[m, j, i] +
    EV[m, x_i + dSOC_j] with j = pol[m, i]; the penalty step where j is -1 (as ``bellman``)."""
    n_m, n_x = V.shape
    for m in range(n_m):
        e = EV[m]
        for i in range(n_x):
            j = pol[m, i]
            if j < 0:
                V[m, i] = none_cost + e[pad + i]
            else:
                o = pad + off[j] + i
                V[m, i] = L[m, j, i] + e[o] + wt[j] * (e[o + 1] - e[o])


# --------------------------------------------------------------------------- training
def stage_cost_table(cases, chain: MarkovChain, soc_grid: np.ndarray, stride: int, peak: bool = True) -> np.ndarray:
    """L[m, j, i]: the stage cost (l) of current j (every ``stride``-th of the case grid) from
    SOC node i at the representative step of state m (the stage kernel of its training case's
    problem; +inf where inadmissible or the next SOC leaves the grid's window). ``peak``: also
    +inf for every current at a node from which the state's peak step (its largest demand) has
    no admissible current."""
    lo, hi = float(soc_grid[0]), float(soc_grid[-1])
    prepared = []
    for c in cases:
        p = c.problem
        S = np.asarray(p.shift)[:, ::stride]
        U = np.ascontiguousarray(np.asarray(p.controls, dtype=float)[::stride])
        prepared.append((c.stage_costs, S, U, np.ascontiguousarray(p.exo), p.params, p.tables, int(p.model.n_features)))
    nu = prepared[0][2].size
    L = np.empty((chain.n_states, nu, soc_grid.size))
    out = np.empty(nu)
    for m in range(chain.n_states):
        fn, S, U, W, P, T, nf = prepared[int(chain.rep_case[m])]
        k = int(chain.rep_step[m])
        for i, x in enumerate(soc_grid):
            fn(k, float(x), lo, hi, S, U, W[k], P, T, nf, 0, nu - 1, out)
            L[m, :, i] = out
        if peak and (chain.peak_case[m], chain.peak_step[m]) != (chain.rep_case[m], chain.rep_step[m]):
            fn, S, U, W, P, T, nf = prepared[int(chain.peak_case[m])]
            k = int(chain.peak_step[m])
            for i, x in enumerate(soc_grid):
                _, n = fn(k, float(x), lo, hi, S, U, W[k], P, T, nf, 0, nu - 1, out)
                if n == 0:
                    L[m, :, i] = np.inf
    return L


@dataclass
class Iteration:
    """The outcome of ``value_iteration``: J (n_m, n_x), the policy (n_m, n_x; -1: none
    admissible), the expected continuation EV (n_m, n_x: gamma times the expectation of eq.
    4.11's second term, at the grid nodes), Bellman sweeps run, the last one's sup-norm change,
    converged; evaluation_sweeps: the sweeps of a fixed policy between them (method "policy")."""

    J: np.ndarray
    policy: np.ndarray
    EV: np.ndarray
    iterations: int
    change: float
    converged: bool
    evaluation_sweeps: int = 0


def value_iteration(L, shift, soc_grid, chain: MarkovChain, options: SdpOptions, phi=None, J0=None) -> Iteration:
    """Value iteration of eq. 4.11 on the stage costs ``L`` (``stage_cost_table``), the SOC
    shift of each control (``shift``, per control) and the chain (``options``: variant, gamma,
    tol, max_iter, infeasible_cost_L; ``phi``: the terminal cost at the SOC nodes for the
    shortest-path variant)."""
    n_m, n_u, n_x = L.shape
    dx = float(soc_grid[1] - soc_grid[0])
    pos = np.asarray(shift, dtype=float) / dx
    off = np.floor(pos).astype(np.int64)
    wt = pos - off
    pad = int(np.abs(off).max()) + 2
    finite = np.isfinite(L).any(axis=2)
    has = finite.any(axis=1)
    jlo = np.where(has, np.argmax(finite, axis=1), 0).astype(np.int64)
    jhi = np.where(has, n_u - 1 - np.argmax(finite[:, ::-1], axis=1), -1).astype(np.int64)
    g = float(options.gamma)
    if options.variant == "shortest_path":
        if phi is None:
            raise ValueError("the shortest-path variant needs the terminal cost phi")
        cont, stop = g * (1.0 - chain.p_end), g * chain.p_end
    else:
        cont, stop = np.full(n_m, g), np.zeros(n_m)
    phi = np.zeros(n_x) if phi is None else np.ascontiguousarray(phi, dtype=float)
    J = np.zeros((n_m, n_x)) if J0 is None else np.array(J0, dtype=float)
    Jn = np.empty_like(J)
    pol = np.empty((n_m, n_x), dtype=np.int64)
    EV = np.empty((n_m, n_x + 2 * pad))
    args = (chain.indptr, chain.indices, chain.probs, chain.group, chain.beta, chain.g_indptr, chain.g_indices,
            chain.g_probs)
    Q = np.empty((max(chain.g_indptr.size - 1, 1), n_x))
    change, it, none_cost = np.inf, 0, float(options.infeasible_cost_L)
    slow = _slow_mode(chain, cont, g, options) if options.extrapolate else None
    evals = options.eval_sweeps if options.method == "policy" else 0
    n_eval = 0
    while it < options.max_iter:
        expectation(*args, J, cont, stop, phi, pad, Q, EV)
        bellman(L, EV, off, wt, jlo, jhi, pad, none_cost, Jn, pol)
        d = Jn - J
        change = float(np.max(np.abs(d)))
        if slow is not None and change >= options.tol:
            Jn += slow(d)
        J, Jn = Jn, J
        it += 1
        if change < options.tol:
            break
        for _ in range(evals):   # modified policy iteration: sweeps of the policy alone
            expectation(*args, J, cont, stop, phi, pad, Q, EV)
            evaluate(L, EV, off, wt, pad, none_cost, pol, Jn)
            if slow is not None:
                Jn += slow(Jn - J)
            J, Jn = Jn, J
            n_eval += 1
    expectation(*args, J, cont, stop, phi, pad, Q, EV)
    return Iteration(J=J, policy=pol, EV=EV[:, pad:pad + n_x].copy(), iterations=it, change=change,
                     converged=change < options.tol, evaluation_sweeps=n_eval)


def _slow_mode(chain: MarkovChain, cont: np.ndarray, g: float, options: SdpOptions):
    """The extrapolation of the iteration's slowest mode: a function of the change d of a
    sweep giving what to add to J. Discounted: McQueen-Porteus (J* lies within J_n+1 + gamma /
    (1 - gamma) [min d, max d]; the middle of the bounds). Shortest path: the slow mode is a
    function u(m) of the Markov state alone, the Perron vector of M = diag(cont) P (a function
    of m alone is shifted along the SOC unchanged, so M_pi u = lambda u under every policy pi);
    the component alpha of d along it (weighted by M's left Perron vector, averaged over SOC)
    would come back lambda^k alpha u in the sweeps to follow: their sum lambda / (1 - lambda)
    alpha u is added at once. Neither changes the fixed point, only the sweeps to reach it."""
    if options.variant == "discounted":
        return lambda d: g / (1.0 - g) * 0.5 * (float(d.min()) + float(d.max()))
    M = cont[:, None] * chain.dense()
    vals, right = np.linalg.eig(M)
    k = int(np.argmax(vals.real))
    lam = float(vals[k].real)
    if not 0.0 < lam < 1.0 - 1e-12:
        return None
    u = np.abs(right[:, k].real)
    vals_l, left = np.linalg.eig(M.T)
    w = np.abs(left[:, int(np.argmax(vals_l.real))].real)
    scale = lam / (1.0 - lam) / float(w @ u)
    return lambda d: (scale * float(w @ d.mean(axis=1))) * u[:, None]


def _check_cases(cases, key: str):
    cases = list(cases)
    if not cases:
        raise ConfigError(f"{key}.train_cycles: the training set is empty (no training cycle)")
    first = cases[0]
    U0 = np.asarray(first.problem.controls)
    for c in cases[1:]:
        if c.architecture.name != first.architecture.name:
            raise ConfigError(f"{key}.train_cycles: the training cases mix architectures "
                              f"({first.architecture.name}, {c.architecture.name})")
        if not np.array_equal(np.asarray(c.problem.controls), U0) or c.dt_s != first.dt_s:
            raise ConfigError(f"{key}.train_cycles: the training cases differ in their current grid or time step")
    for c in cases:
        S = np.asarray(c.problem.shift)
        if not np.array_equal(S[0], S[-1]):
            raise ConfigError(f"{key}: the SOC shift of {c.name} changes over the stages; SDP needs a "
                              f"time-invariant SOC dynamics (Coulomb counting)")
    return cases


def terminal_cost(vehicle, soc_grid: np.ndarray, soc_target: float, s: float) -> np.ndarray:
    """Phi(x) = s (E_BAT(x_target) - E_BAT(x)) / (rho H_LV), l: the charge-balance cost."""
    from ..causal.case import fuel_power_per_L
    from ..causal.strategies import battery_energy_J

    E = battery_energy_J(vehicle, np.concatenate([[soc_target], soc_grid]))
    return s * (E[0] - E[1:]) / fuel_power_per_L(vehicle)


def train_sdp(train_cases, spec: MarkovSpec | None = None, options: SdpOptions | None = None, *,
              chain: MarkovChain | None = None, optima=None) -> "SdpPolicy":
    """The SDP policy of the training cases (``CausalCase``s of one vehicle and grid): the chain
    (``MarkovChain.fit(train_cases, spec)``, or ``chain`` given), the stage-cost table, value
    iteration. ``optima``: the training cases' ``causal.optimum.Optimum``s (the shortest-path
    variant's default terminal_s; computed when not given)."""
    options = options or SdpOptions()
    cases = _check_cases(train_cases, options.key)
    t0 = time.perf_counter()
    chain = chain if chain is not None else MarkovChain.fit(cases, spec or MarkovSpec(key=f"{options.key}.markov"))
    first = cases[0]
    ctx = first.context()
    lo = ctx.soc_min if options.soc_min is None else options.soc_min
    hi = ctx.soc_max if options.soc_max is None else options.soc_max
    if not lo < hi:
        raise ConfigError(f"{options.key}.soc_min: the SDP's SOC window [{lo}, {hi}] is empty")
    soc_grid = np.linspace(lo, hi, options.soc_nodes)
    stride = options.current_stride
    currents = np.asarray(first.problem.controls, dtype=float)
    shift_all = np.asarray(first.problem.shift)[0].astype(float)
    L = stage_cost_table(cases, chain, soc_grid, stride, options.peak_feasible)
    phi, s = None, math.nan
    if options.variant == "shortest_path":
        s = options.terminal_s
        if s is None:
            if optima is None:
                from ..causal.optimum import Optimum
                optima = [Optimum(c) for c in cases]
            s = float(np.mean([o.s_initial for o in optima]))
            if not (math.isfinite(s) and s > 0):
                raise ConfigError(f"{options.key}.terminal_s: the training cycles' DP price of SOC_0 is undefined "
                                  f"({s}); give the equivalence factor of the charge-balance cost")
        phi = terminal_cost(first.vehicle, soc_grid, ctx.soc_target, s)
    t1 = time.perf_counter()
    res = value_iteration(L, shift_all[::stride], soc_grid, chain, options, phi)
    t_iter = time.perf_counter() - t1
    if not res.converged:
        warn_user(f"SDP: value iteration stopped after {res.iterations} sweeps (sup-norm change {res.change:.3g} l "
                  f">= tol {options.tol:g}); raise {options.key}.max_iter or {options.key}.tol")
    return SdpPolicy(soc_grid=soc_grid, controls_A=currents[::stride].copy(), currents_A=currents,
                     shift=shift_all, policy=res.policy, J=res.J, EV=res.EV, chain=chain, options=options,
                     training_cycles=[c.name for c in cases], training_s=time.perf_counter() - t0, iteration_s=t_iter,
                     iterations=res.iterations, evaluation_sweeps=res.evaluation_sweeps, change=res.change,
                     converged=res.converged,
                     architecture=first.architecture.name, dt_s=float(first.dt_s), soc_target=float(ctx.soc_target),
                     terminal_s=float(s))


# --------------------------------------------------------------------------- the policy
_CHAIN_ARRAYS = ("cells", "indptr", "indices", "probs", "group", "beta", "g_indptr", "g_indices", "g_probs", "p_end", "visits", "rep_case", "rep_step", "rep_speed_mps",
                 "rep_demand_W", "peak_case", "peak_step", "nearest")
_ARRAYS = ("soc_grid", "controls_A", "currents_A", "shift", "policy", "J", "EV")
KIND = "hevdp SDP policy"


@dataclass(eq=False)
class SdpPolicy:
    """A trained SDP policy. soc_grid (n_x); controls_A: the iteration's currents (A);
    currents_A, shift: the case's current grid and the SOC increment of each current (the
    controller's next-SOC); policy (n_m, n_x): index into controls_A (-1: none admissible);
    J: the cost-to-go (l); EV: the expected continuation at each node (l); chain; options;
    training_cycles, training_s (s: chain, stage costs, the training DP optima where
    ``train_sdp`` solved them, and iteration), iteration_s (s: the value
    iteration alone), iterations (Bellman sweeps), evaluation_sweeps (policy sweeps between
    them), change (the last Bellman sweep's sup-norm change, l)."""

    soc_grid: np.ndarray
    controls_A: np.ndarray
    currents_A: np.ndarray
    shift: np.ndarray
    policy: np.ndarray
    J: np.ndarray
    EV: np.ndarray
    chain: MarkovChain
    options: SdpOptions
    training_cycles: list
    training_s: float
    iteration_s: float
    iterations: int
    evaluation_sweeps: int
    change: float
    converged: bool
    architecture: str
    dt_s: float
    soc_target: float
    terminal_s: float = math.nan

    def __repr__(self) -> str:
        return (f"SdpPolicy({self.options.variant}, gamma={self.options.gamma:g}, {self.chain.n_states} Markov states "
                f"x {self.soc_grid.size} SOC nodes x {self.controls_A.size} currents, trained on "
                f"{', '.join(self.training_cycles)} in {self.training_s:.1f} s, {self.iterations} sweeps)")

    @property
    def nbytes(self) -> int:
        """Bytes of the arrays a controller reads (policy, cost-to-go, grids, chain)."""
        return int(sum(getattr(self, n).nbytes for n in _ARRAYS)
                   + sum(getattr(self.chain, n).nbytes for n in _CHAIN_ARRAYS))

    @property
    def n_states(self) -> int:
        return self.chain.n_states

    def cost_to_go(self, soc: float, markov_state: int) -> float:
        """J(soc, m), l, interpolated linearly in SOC (clamped to the grid's window)."""
        return float(np.interp(soc, self.soc_grid, self.J[int(markov_state)]))

    def current(self, soc: float, markov_state: int) -> float:
        """The policy's current (A) at ``soc`` in state m, interpolated linearly between the
        two SOC nodes around it (a node with none admissible: the other one's)."""
        row = self.policy[int(markov_state)]
        x = min(max(float(soc), self.soc_grid[0]), self.soc_grid[-1])
        i = min(int((x - self.soc_grid[0]) / (self.soc_grid[1] - self.soc_grid[0])), self.soc_grid.size - 2)
        a, b = row[i], row[i + 1]
        if a < 0 and b < 0:
            return 0.0
        if a < 0 or b < 0:
            return float(self.controls_A[max(a, b)])
        w = (x - self.soc_grid[i]) / (self.soc_grid[i + 1] - self.soc_grid[i])
        return float((1 - w) * self.controls_A[a] + w * self.controls_A[b])

    def policy_map(self, speed_mps: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The policy at one speed, for a heat map: (SOC grid (n_x), demand bin edges (W, the
        spec's inner edges), currents (A, n_demand_bins x n_x) of the speed's bin; NaN in a
        cell no training step visited or at a node with no admissible current)."""
        spec = self.chain.spec
        if spec is None:
            raise ValueError("a cyclic chain has no bins")
        sb = int(np.searchsorted(np.asarray(spec.speed_edges_mps), float(speed_mps), side="right"))
        out = np.full((spec.n_demand, self.soc_grid.size), np.nan)
        for m in np.flatnonzero(self.chain.cells // spec.n_demand == sb):
            row = self.policy[m]
            out[int(self.chain.cells[m] % spec.n_demand)] = np.where(row >= 0, self.controls_A[np.maximum(row, 0)], np.nan)
        return self.soc_grid.copy(), np.asarray(spec.demand_edges_W, dtype=float), out

    def controller(self, mode: str = "lookahead") -> "SdpController":
        """A controller of the causal interface (``hevdp.causal.controller``) running this
        policy: ``mode`` "lookahead" or "table" (see the module doc)."""
        return SdpController(self, mode)

    # ---- file
    def save(self, path):
        """Write the policy to ``path`` (.npz, atomically; grids, training cycles and options
        in its metadata)."""
        arrays = {n: getattr(self, n) for n in _ARRAYS} | {f"chain_{n}": getattr(self.chain, n) for n in _CHAIN_ARRAYS}
        spec = self.chain.spec
        meta = {"options": asdict(self.options), "training_cycles": list(self.training_cycles),
                "training_s": self.training_s, "iteration_s": self.iteration_s, "iterations": self.iterations,
                "evaluation_sweeps": self.evaluation_sweeps, "change": self.change,
                "converged": self.converged, "architecture": self.architecture, "dt_s": self.dt_s,
                "soc_target": self.soc_target, "terminal_s": self.terminal_s,
                "soc_window": [float(self.soc_grid[0]), float(self.soc_grid[-1])], "soc_nodes": int(self.soc_grid.size),
                "markov": None if spec is None else {"speed_edges_mps": list(spec.speed_edges_mps),
                                                     "demand_edges_W": list(spec.demand_edges_W),
                                                     "smoothing": spec.smoothing},
                "units": {"soc_grid": "1", "controls_A": "A", "currents_A": "A", "shift": "1", "J": "l", "EV": "l"}}
        return save_npz(path, arrays, meta, KIND)

    @classmethod
    def load(cls, path) -> "SdpPolicy":
        """A policy written by ``save``: ``InputError`` (exit 2) for a missing or damaged file."""
        from ..errors import InputError

        arrays, meta = load_npz(path, KIND, list(_ARRAYS) + [f"chain_{n}" for n in _CHAIN_ARRAYS])
        try:
            m = meta["markov"]
            spec = None if m is None else MarkovSpec(tuple(m["speed_edges_mps"]), tuple(m["demand_edges_W"]),
                                                     float(m["smoothing"]))
            chain = MarkovChain(**{n: arrays[f"chain_{n}"] for n in _CHAIN_ARRAYS}, spec=spec)
            pol = cls(**{n: arrays[n] for n in _ARRAYS}, chain=chain, options=SdpOptions(**meta["options"]),
                      training_cycles=list(meta["training_cycles"]), training_s=float(meta["training_s"]),
                      iteration_s=float(meta["iteration_s"]),
                      iterations=int(meta["iterations"]), evaluation_sweeps=int(meta["evaluation_sweeps"]), change=float(meta["change"]),
                      converged=bool(meta["converged"]), architecture=str(meta["architecture"]),
                      dt_s=float(meta["dt_s"]), soc_target=float(meta["soc_target"]),
                      terminal_s=float(meta["terminal_s"]))
        except (KeyError, TypeError, ValueError) as exc:
            raise InputError(f"{path}: a damaged {KIND} file ({type(exc).__name__}: {exc}); train it again") from None
        n_m, n_x = pol.chain.n_states, pol.soc_grid.size
        if pol.policy.shape != (n_m, n_x) or pol.J.shape != (n_m, n_x) or pol.EV.shape != (n_m, n_x) \
                or pol.shift.shape != pol.currents_A.shape:
            raise InputError(f"{path}: a damaged {KIND} file (array shapes do not match its grids); train it again")
        return pol


# --------------------------------------------------------------------------- the controller
class SdpController:
    """The SDP policy as a controller of the causal interface. Per step: the Markov state of the
    observation (``MarkovChain.state_at``; an unseen cell maps to the nearest state), then

    * "lookahead": the admissible current minimising the step's stage cost (the observation's
      ``stage_fuel_L``) plus EV[m] at the next SOC (interpolated; beyond the SDP's SOC window
      the edge value plus ``infeasible_cost_L``);
    * "table": the policy's current at the SOC (``SdpPolicy.current``).

    ``states_unseen``: the steps of the last run in a cell no training step visited."""

    def __init__(self, policy: SdpPolicy, mode: str = "lookahead"):
        if mode not in MODES:
            raise ConfigError(f"sdp.mode: expected one of {', '.join(MODES)}, got {mode!r}")
        self.policy, self.mode = policy, mode
        self.name = "sdp" if policy.options.variant == "discounted" else "sdp_shortest_path"
        if mode == "table":
            self.name += "_table"
        self.states_unseen = 0

    def reset(self, context) -> None:
        p = self.policy
        if context.architecture != p.architecture:
            raise ConfigError(f"sdp: the policy was trained on a {p.architecture} vehicle, this run is a "
                              f"{context.architecture} one")
        if abs(context.dt_s - p.dt_s) > 1e-12:
            raise ConfigError(f"sdp: the policy was trained at dt = {p.dt_s:g} s, this run has {context.dt_s:g} s")
        storage = getattr(context.vehicle, "battery", None)
        if storage is not None and hasattr(storage, "soc_increment") and not np.allclose(
                storage.soc_increment(p.currents_A, p.dt_s), p.shift, rtol=1e-9, atol=0.0):
            raise ConfigError("sdp: the policy was trained on a battery of another capacity (its SOC moves "
                              "otherwise per ampere); train it for this vehicle")
        self.context = context
        self.states_unseen = 0

    def act(self, obs) -> float:
        p = self.policy
        ch = p.chain
        m = ch.state_at(obs)
        if ch.spec is not None and not ch.seen(obs.speed_mps, obs.demand_power_W):
            self.states_unseen += 1
        if self.mode == "table":
            return p.current(obs.soc, m)
        u = obs.currents_A
        xn = obs.soc + np.interp(u, p.currents_A, p.shift)
        g = p.soc_grid
        ev = np.interp(xn, g, p.EV[m])
        out = (xn < g[0] - 1e-12) | (xn > g[-1] + 1e-12)
        if out.any():
            ev = np.where(out, ev + p.options.infeasible_cost_L, ev)
        return float(u[int(np.argmin(obs.stage_fuel_L + ev))])
