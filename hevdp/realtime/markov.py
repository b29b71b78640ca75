"""The disturbance of stochastic DP as a Markov chain (thesis 4.2): each time step of a cycle is
binned by its speed (m/s) and its demand power (W: what source and battery deliver together,
``CausalCase.demand_W``), and the transitions between the bins visited by the training cycles
are counted.

* **States**: the (speed bin, demand bin) cells that at least one training step falls into,
  in ascending cell order. A cell no training step visited is not a state.
* **Transitions** ``P[m, m']``: counted transitions from step k to step k + 1 within each
  training cycle (none across the end of a cycle), plus ``smoothing`` pseudo-counts per row
  spread over the states of the same or an adjacent speed bin in proportion to their visits
  (a bus does not change its speed by more than one bin in a time step, so no probability goes
  where it cannot): ``P[m] = (c[m] + alpha q[m]) / (sum c[m] + alpha)``. Every row sums to 1.
  A state with no counted successor (only visited at a cycle's last step) gets ``q[m]`` alone.
  Stored as the counted part plus the prior of each speed bin (one per bin, shared by its
  states), so that the expectation reads the counted transitions and one prior row per state.
* **Key-off** ``p_end[m]``: the share of the visits to m that were the last step of a training
  cycle (the shortest-path variant's terminal transition, Tate, Grizzle and Peng).
* **Representative** of a state: the training step whose (speed, demand) is nearest to the mean
  of the state's steps (in units of the bin widths): its stage (exogenous inputs, per-stage
  tables) gives the state's stage costs (``sdp``). An actual step, not a mean, so that every
  model's per-stage data (e.g. the parallel bus's gear tables) stays consistent. The **peak**
  of a state: its training step of the largest demand (``sdp``: a SOC from which the peak
  cannot be served is no place to be in that state).
* **An unseen cell at run time** (a step of a test cycle in a cell no training step visited):
  ``state_of`` maps it to the nearest state, in bin indices (speed bins counted
  ``SPEED_WEIGHT`` times a demand bin; ties to the lower state); ``seen`` tells which.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..errors import ConfigError

SPEED_WEIGHT = 2.0   # an unseen cell's distance: a speed bin counts as this many demand bins


def _edges(values, key: str) -> tuple[float, ...]:
    try:
        e = tuple(float(v) for v in values)
    except (TypeError, ValueError):
        raise ConfigError(f"{key}: expected a list of numbers (bin edges), got {values!r}") from None
    if not all(math.isfinite(v) for v in e):
        raise ConfigError(f"{key}: bin edges must be finite, got {list(e)}")
    if any(b <= a for a, b in zip(e, e[1:])):
        raise ConfigError(f"{key}: bin edges must increase strictly, got {list(e)}")
    return e


@dataclass(frozen=True)
class MarkovSpec:
    """Bins of the disturbance: inner edges of the speed bins (m/s) and of the demand-power bins
    (W); the outer bins are open (below the first edge, from the last edge up). ``smoothing``:
    pseudo-counts per row for unseen transitions (>= 0; 0: counted transitions only). ``key``:
    the config key named by errors."""

    speed_edges_mps: tuple[float, ...] = (0.5, 2.0, 4.0, 6.0, 8.0, 10.0, 12.0, 14.0, 16.0, 18.0)
    demand_edges_W: tuple[float, ...] = tuple(float(v) for v in np.arange(-150e3, 250e3 + 1, 10e3))
    smoothing: float = 0.5
    key: str = field(default="sdp.markov", compare=False)

    def __post_init__(self):
        object.__setattr__(self, "speed_edges_mps", _edges(self.speed_edges_mps, f"{self.key}.speed_edges_mps"))
        object.__setattr__(self, "demand_edges_W", _edges(self.demand_edges_W, f"{self.key}.demand_edges_W"))
        if not self.speed_edges_mps and not self.demand_edges_W:
            raise ConfigError(f"{self.key}: no bin edges (speed_edges_mps and demand_edges_W both empty): "
                              f"the chain would have one state")
        s = self.smoothing
        if isinstance(s, bool) or not isinstance(s, (int, float)) or not math.isfinite(s) or s < 0:
            raise ConfigError(f"{self.key}.smoothing: expected a finite number >= 0, got {s!r}")

    @property
    def n_speed(self) -> int:
        return len(self.speed_edges_mps) + 1

    @property
    def n_demand(self) -> int:
        return len(self.demand_edges_W) + 1

    def cells(self, speed_mps, demand_W) -> np.ndarray:
        """Flat cell index (speed bin * n_demand + demand bin) of each (speed, demand)."""
        sb = np.searchsorted(np.asarray(self.speed_edges_mps), np.asarray(speed_mps, dtype=float), side="right")
        db = np.searchsorted(np.asarray(self.demand_edges_W), np.asarray(demand_W, dtype=float), side="right")
        return sb * self.n_demand + db

    def widths(self) -> tuple[float, float]:
        """Typical bin width of speed and demand (the mean inner width; 1 without inner bins)."""
        def w(e):
            return float(np.mean(np.diff(e))) if len(e) > 1 else 1.0
        return w(self.speed_edges_mps), w(self.demand_edges_W)


@dataclass(frozen=True)
class MarkovChain:
    """A fitted chain (``fit``) or the deterministic chain of one cycle (``cyclic``).

    cells (n,): flat cell of each state (binned chains; -1 for a cyclic chain's steps);
    P = C + diag(beta) G[group] (rows sum to 1; ``dense``): indptr, indices, probs the counted
    part C in CSR form (c[m] / (sum c[m] + alpha)); group (n,) the speed-bin group of each state,
    beta (n,) the weight of its smoothing prior; g_indptr, g_indices, g_probs the prior q of each
    group in CSR form (one row per group: the expectation computes each group's once);
    p_end (n,): key-off probability after a step in each state;
    visits (n,): training steps in each state; rep_case, rep_step (n,): the representative
    training step (index into the training cases, step); rep_speed_mps, rep_demand_W (n,);
    peak_case, peak_step (n,): the state's training step of the largest demand;
    nearest: state of every cell (the nearest visited for unseen ones), empty for a cyclic
    chain; spec: the bins (None for a cyclic chain)."""

    cells: np.ndarray
    indptr: np.ndarray
    indices: np.ndarray
    probs: np.ndarray
    group: np.ndarray
    beta: np.ndarray
    g_indptr: np.ndarray
    g_indices: np.ndarray
    g_probs: np.ndarray
    p_end: np.ndarray
    visits: np.ndarray
    rep_case: np.ndarray
    rep_step: np.ndarray
    rep_speed_mps: np.ndarray
    rep_demand_W: np.ndarray
    peak_case: np.ndarray
    peak_step: np.ndarray
    nearest: np.ndarray
    spec: MarkovSpec | None

    @property
    def n_states(self) -> int:
        return int(self.cells.size)

    @property
    def cyclic_chain(self) -> bool:
        return self.spec is None

    def dense(self) -> np.ndarray:
        """P as a dense (n, n) array."""
        n = self.n_states
        P = np.zeros((n, n))
        G = np.zeros((self.g_indptr.size - 1, n))
        for g in range(G.shape[0]):
            a, b = self.g_indptr[g], self.g_indptr[g + 1]
            G[g, self.g_indices[a:b]] = self.g_probs[a:b]
        for m in range(n):
            a, b = self.indptr[m], self.indptr[m + 1]
            P[m, self.indices[a:b]] += self.probs[a:b]
            P[m] += self.beta[m] * G[self.group[m]]
        return P

    # ---- run time
    def state_of(self, speed_mps: float, demand_W: float) -> int:
        """The state of a step (an unseen cell: the nearest state, see the module doc)."""
        if self.spec is None:
            raise ValueError("a cyclic chain's state is the time step (state_at)")
        return int(self.nearest[int(self.spec.cells(speed_mps, demand_W))])

    def seen(self, speed_mps: float, demand_W: float) -> bool:
        """True when the step's cell is a state (some training step visited it)."""
        c = int(self.spec.cells(speed_mps, demand_W))
        return bool(self.cells[self.nearest[c]] == c)

    def state_at(self, observation) -> int:
        """The state of a controller's observation (a cyclic chain: its time step)."""
        if self.spec is None:
            return int(observation.step) % self.n_states
        return self.state_of(observation.speed_mps, observation.demand_power_W)

    # ---- construction
    @classmethod
    def fit(cls, cases, spec: MarkovSpec | None = None) -> "MarkovChain":
        """The chain of the training ``cases`` (``CausalCase``; their speed and demand per
        step), see the module doc. ``ConfigError`` for an empty training set."""
        spec = spec or MarkovSpec()
        cases = list(cases)
        if not cases:
            raise ConfigError(f"{spec.key}: the training set is empty (no training cycle)")
        speed = [np.asarray(c.speed_mps, dtype=float) for c in cases]
        demand = [np.asarray(c.demand_W, dtype=float) for c in cases]
        return cls.from_signals(speed, demand, spec)

    @classmethod
    def from_signals(cls, speeds, demands, spec: MarkovSpec) -> "MarkovChain":
        """The chain of training signals: per cycle the speed (m/s) and the demand (W) per step."""
        if not speeds or all(np.size(s) == 0 for s in speeds):
            raise ConfigError(f"{spec.key}: the training set is empty (no training step)")
        cell_of = [spec.cells(s, d) for s, d in zip(speeds, demands)]
        all_cells = np.concatenate(cell_of)
        cells = np.unique(all_cells)
        n = cells.size
        st = [np.searchsorted(cells, c) for c in cell_of]
        counts = np.zeros((n, n))
        visits = np.zeros(n)
        ends = np.zeros(n)
        for s in st:
            np.add.at(visits, s, 1.0)
            np.add.at(counts, (s[:-1], s[1:]), 1.0)
            ends[s[-1]] += 1.0
        # the prior q of a row: the states of the same or an adjacent speed bin, by visits (one
        # per speed bin: a group)
        sbin = cells // spec.n_demand
        bins, group = np.unique(sbin, return_inverse=True)
        q = (np.abs(bins[:, None] - sbin[None, :]) <= 1) * visits[None, :]
        q /= q.sum(axis=1, keepdims=True)
        alpha = float(spec.smoothing)
        rows = counts.sum(axis=1)
        has = rows > 0
        C = np.zeros_like(counts)
        C[has] = counts[has] / (rows[has] + alpha)[:, None]
        beta = np.where(has, alpha / np.maximum(rows + alpha, 1e-300), 1.0)
        indptr, indices, probs = _csr(C)
        g_indptr, g_indices, g_probs = _csr(q)
        # representatives: the step nearest the state's mean, in bin widths
        wv, wd = spec.widths()
        v_all = np.concatenate([np.asarray(s, dtype=float) for s in speeds])
        d_all = np.concatenate([np.asarray(d, dtype=float) for d in demands])
        case_all = np.concatenate([np.full(len(s), i) for i, s in enumerate(speeds)])
        step_all = np.concatenate([np.arange(len(s)) for s in speeds])
        s_all = np.concatenate(st)
        rep = np.empty(n, dtype=np.int64)
        peak = np.empty(n, dtype=np.int64)
        for m in range(n):
            idx = np.flatnonzero(s_all == m)
            dist = ((v_all[idx] - v_all[idx].mean()) / wv) ** 2 + ((d_all[idx] - d_all[idx].mean()) / wd) ** 2
            rep[m] = idx[int(np.argmin(dist))]
            peak[m] = idx[int(np.argmax(d_all[idx]))]
        nearest = _nearest(cells, spec)
        return cls(cells=cells.astype(np.int64), indptr=indptr, indices=indices, probs=probs,
                   group=group.astype(np.int64), beta=beta, g_indptr=g_indptr, g_indices=g_indices, g_probs=g_probs,
                   p_end=ends / visits,
                   visits=visits, rep_case=case_all[rep].astype(np.int64), rep_step=step_all[rep].astype(np.int64),
                   rep_speed_mps=v_all[rep], rep_demand_W=d_all[rep], peak_case=case_all[peak].astype(np.int64),
                   peak_step=step_all[peak].astype(np.int64), nearest=nearest, spec=spec)

    @classmethod
    def cyclic(cls, case, repeat: bool = True) -> "MarkovChain":
        """The deterministic chain of one case: state k is time step k, its one successor
        k + 1; the last step's successor is the first (``repeat``: the cycle driven again and
        again) or key-off (``p_end`` 1). For checking SDP against DP."""
        N = int(case.n_steps)
        nxt = (np.arange(N) + 1) % N
        p_end = np.zeros(N)
        if not repeat:
            p_end[-1] = 1.0
        return cls(cells=np.full(N, -1, dtype=np.int64), indptr=np.arange(N + 1, dtype=np.int64),
                   indices=nxt.astype(np.int64), probs=np.ones(N), group=np.zeros(N, dtype=np.int64),
                   beta=np.zeros(N), g_indptr=np.zeros(2, dtype=np.int64), g_indices=np.zeros(0, dtype=np.int64),
                   g_probs=np.zeros(0), p_end=p_end, visits=np.ones(N),
                   rep_case=np.zeros(N, dtype=np.int64), rep_step=np.arange(N, dtype=np.int64),
                   rep_speed_mps=np.asarray(case.speed_mps, dtype=float)[:N].copy(),
                   rep_demand_W=np.asarray(case.demand_W, dtype=float)[:N].copy(),
                   peak_case=np.zeros(N, dtype=np.int64), peak_step=np.arange(N, dtype=np.int64),
                   nearest=np.zeros(0, dtype=np.int64), spec=None)


def _csr(P: np.ndarray):
    nz = P > 0
    indptr = np.concatenate([[0], np.cumsum(nz.sum(axis=1))]).astype(np.int64)
    rows, cols = np.nonzero(nz)
    return indptr, cols.astype(np.int64), P[rows, cols].astype(float)


def _nearest(cells: np.ndarray, spec: MarkovSpec) -> np.ndarray:
    """State of every cell of the spec: itself where visited, else the nearest visited one."""
    nd = spec.n_demand
    all_c = np.arange(spec.n_speed * nd)
    ds = (all_c[:, None] // nd - cells[None, :] // nd) * SPEED_WEIGHT
    dd = all_c[:, None] % nd - cells[None, :] % nd
    return np.argmin(ds * ds + dd * dd, axis=1).astype(np.int64)
