"""Rules extracted from DP results (thesis 3.3.3): a look-up table of the battery current over
(SOC, speed, demand power) fitted to the DP optima of training cycles, and its controller.

    table = fit_rules(train_cases)                 # hevdp.causal.case.CausalCase each
    sim = simulate(table.controller(), test_case)
    table.save("rules.npz"); RuleTable.load("rules.npz")

Fit: every time step k of every training case's DP optimum (``hevdp.causal.optimum.Optimum``)
is a sample (SOC x*_k, speed v_k, demand P_DEM,k) -> current I*_k; the table's value in a bin of
the (SOC, v, P_DEM) grid is the **mean of its samples** (binned means, not a regression: the
DP's current is a step function of the demand where the EGU switches on and follows its
operating line, which a low-order regression smooths over; a bin mean keeps the switch where
the optima put it). A bin whose samples all have one current (a *pure* bin) holds that current
exactly. An empty bin holds the value of the **nearest non-empty bin** (Euclidean distance in
bin units, SOC, speed and demand alike; ties: the lower index): a state the optima never
visited gets the decision of the closest one they did. Values outside the grid take the edge
bin's. The request goes to the simulator as a current, which applies the admissible current
of the grid nearest to it (``hevdp.causal.stage.pick``).

The table is stored as ``.npz`` read without pickles: the grids, the table, the sample count
per bin and a JSON metadata string (the training cycles, the method, the fallback, hevdp's
version), written atomically (``hevdp.realtime.store``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import ConfigError, InputError

METHOD = "binned means of the DP optima's currents over (SOC, speed, demand power)"
FALLBACK = "empty bin: the value of the nearest non-empty bin (Euclidean distance in bin units; ties: lower index)"
KIND = "rule table"
MAX_BINS = 2_000_000   # a table of 16 MB (and its fallback's distances) at most
ARRAYS = ("soc_edges", "speed_edges_mps", "demand_edges_W", "current_A", "count")


@dataclass(frozen=True)
class RuleTable:
    """current_A[i_soc, i_speed, i_demand] on the bins between the edges (SI units: SOC as a
    fraction, m/s, W, A); ``count``: training samples per bin (0: filled by the fallback)."""

    soc_edges: np.ndarray
    speed_edges_mps: np.ndarray
    demand_edges_W: np.ndarray
    current_A: np.ndarray
    count: np.ndarray
    training_cycles: tuple[str, ...]
    training_s: float = 0.0
    metadata: dict = field(default_factory=dict)

    def __repr__(self) -> str:
        filled = int(np.count_nonzero(self.count))
        return (f"RuleTable({' x '.join(map(str, self.current_A.shape))} bins (SOC x speed x demand), "
                f"{filled} trained, from {', '.join(self.training_cycles)})")

    @property
    def nbytes(self) -> int:
        return int(sum(getattr(self, a).nbytes for a in ARRAYS))

    def index(self, soc, speed_mps, demand_W):
        """Bin indices (clipped into the grid) of states, arrays or scalars."""
        return tuple(np.clip(np.searchsorted(e, np.asarray(v, dtype=float), side="right") - 1, 0, e.size - 2)
                     for e, v in zip((self.soc_edges, self.speed_edges_mps, self.demand_edges_W),
                                     (soc, speed_mps, demand_W)))

    def lookup(self, soc, speed_mps, demand_W):
        """The table's current (A) at states (arrays or scalars)."""
        return self.current_A[self.index(soc, speed_mps, demand_W)]

    def controller(self, name: str = "dp_rules") -> "RuleController":
        return RuleController(self, name)

    # ------------------------------------------------------------------ storage
    def save(self, path) -> Path:
        """Write the table to ``path`` (``.npz``, atomically: ``store.save_npz``)."""
        from ..version import __version__
        from .store import save_npz

        meta = dict(self.metadata) | {"training_cycles": list(self.training_cycles), "training_s": self.training_s,
                                      "method": METHOD, "fallback": FALLBACK, "hevdp_version": __version__,
                                      "shape": list(self.current_A.shape), "units": {
                                          "soc_edges": "-", "speed_edges_mps": "m/s", "demand_edges_W": "W",
                                          "current_A": "A", "count": "samples"}}
        return save_npz(path, {a: getattr(self, a) for a in ARRAYS}, meta, KIND)

    @classmethod
    def load(cls, path) -> "RuleTable":
        """A table written by ``save`` (read without pickles); ``InputError`` (exit 2) for a
        file that is not one or is damaged."""
        from .store import load_npz

        arrays, meta = load_npz(path, KIND, ARRAYS)
        shape = tuple(arrays[e].size - 1 for e in ARRAYS[:3])
        if arrays["current_A"].shape != shape or arrays["count"].shape != shape:
            raise InputError(f"{path}: the table's shape {arrays['current_A'].shape} does not match its grids {shape}")
        return cls(**{a: np.array(v) for a, v in arrays.items()}, training_cycles=tuple(meta.get("training_cycles", ())),
                   training_s=float(meta.get("training_s", 0.0)), metadata=meta)


class RuleController:
    """The rule table as a controller of the causal interface: the table's current at the
    present (SOC, speed, demand)."""

    def __init__(self, table: RuleTable, name: str = "dp_rules"):
        self.table, self.name = table, name

    def reset(self, context) -> None:
        pass

    def act(self, obs) -> float:
        return float(self.table.lookup(obs.soc, obs.speed_mps, obs.demand_power_W))


def _bins(values: np.ndarray, step: float, floor0: bool = False) -> tuple[float, int]:
    """The first edge and the number of bins of width ``step`` that cover ``values``."""
    lo = 0.0 if floor0 else math.floor(float(values.min()) / step) * step
    hi = math.floor(float(values.max()) / step) * step + step
    return lo, int(round((hi - lo) / step))


def _edges(lo: float, n: int, step: float) -> np.ndarray:
    return lo + step * np.arange(n + 1)


def fit_rules(train_cases, optima=None, *, soc_step: float = 0.01, speed_step_mps: float = 2.0,
              demand_step_W: float = 10e3, cache=None, where: str = "rules.") -> RuleTable:
    """The rule table of the DP optima of ``train_cases`` (module docstring). ``optima``: their
    ``Optimum`` each, when computed already (else solved, or read from ``cache``: a folder as
    ``Optimum`` takes it). Bin widths: ``soc_step``, ``speed_step_mps`` (from 0),
    ``demand_step_W``, over the range the samples span. ``where``: the key prefix named in
    errors."""
    import time

    from ..causal.optimum import Optimum

    cases = list(train_cases)
    if not cases:
        raise ConfigError(f"{where}train_cases: the training set is empty: give at least one case to fit the rules on")
    for key, v in (("soc_step", soc_step), ("speed_step_mps", speed_step_mps), ("demand_step_W", demand_step_W)):
        if isinstance(v, bool) or not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
            raise ConfigError(f"{where}{key}: expected a positive bin width, got {v!r}")
    if optima is not None and len(optima) != len(cases):
        raise ConfigError(f"{where}optima: {len(optima)} optima for {len(cases)} training cases")
    t0 = time.perf_counter()
    opts = list(optima) if optima is not None else [Optimum(c, cache=cache, price=False) for c in cases]
    x = np.concatenate([np.asarray(o.x[:-1], dtype=float) for o in opts])
    v = np.concatenate([np.asarray(c.speed_mps, dtype=float) for c in cases])
    p = np.concatenate([np.asarray(c.demand_W, dtype=float) for c in cases])
    u = np.concatenate([np.asarray(o.control, dtype=float) for o in opts])
    steps = (soc_step, speed_step_mps, demand_step_W)
    bins = (_bins(x, soc_step), _bins(v, speed_step_mps, floor0=True), _bins(p, demand_step_W))
    shape = tuple(n for _, n in bins)
    if math.prod(shape) > MAX_BINS:   # checked before any edge is allocated
        keys = " / ".join(f"{where}{k}" for k in ("soc_step", "speed_step_mps", "demand_step_W"))
        raise ConfigError(f"{keys}: {' x '.join(map(str, shape))} bins over the training optima's range exceed "
                          f"{MAX_BINS:,}: widen the bins")
    edges = tuple(_edges(lo, n, d) for (lo, n), d in zip(bins, steps))
    empty = RuleTable(*edges, np.zeros(shape), np.zeros(shape, dtype=np.int64), ())
    flat = np.ravel_multi_index(empty.index(x, v, p), shape)
    size = int(np.prod(shape))
    count = np.bincount(flat, minlength=size)
    mean = np.bincount(flat, weights=u, minlength=size) / np.maximum(count, 1)
    lo = np.full(size, np.inf)
    hi = np.full(size, -np.inf)
    np.minimum.at(lo, flat, u)
    np.maximum.at(hi, flat, u)
    pure = (count > 0) & (lo == hi)
    mean[pure] = lo[pure]                      # a pure bin holds its current exactly
    table = _nearest_fill(mean, count, shape)
    return RuleTable(*edges, table.reshape(shape), count.reshape(shape),
                     tuple(c.name for c in cases), time.perf_counter() - t0,
                     {"soc_step": soc_step, "speed_step_mps": speed_step_mps, "demand_step_W": demand_step_W,
                      "samples": int(u.size), "pure_bins": int(pure.sum()), "trained_bins": int((count > 0).sum())})


def _nearest_fill(values: np.ndarray, count: np.ndarray, shape: tuple) -> np.ndarray:
    """``values`` with every empty bin (count 0) set to the nearest non-empty bin's value
    (Euclidean distance in bin units; ties: the lower flat index), in chunks of bins."""
    out = values.copy()
    full = np.flatnonzero(count > 0)
    holes = np.flatnonzero(count == 0)
    if holes.size == 0:
        return out
    F = np.stack(np.unravel_index(full, shape), axis=1).astype(float)
    for a in range(0, holes.size, 256):
        h = holes[a:a + 256]
        Hc = np.stack(np.unravel_index(h, shape), axis=1).astype(float)
        d2 = ((Hc[:, None, :] - F[None, :, :]) ** 2).sum(axis=2)
        out[h] = values[full[np.argmin(d2, axis=1)]]
    return out
