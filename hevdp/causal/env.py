"""A Gymnasium environment of the causal simulator: an agent drives the energy management of a
bus over a cycle on the DP's own problem, and each episode ends with its gap to the DP optimum
(docs/causal.md, "Reinforcement learning"). Needs the optional extra ``rl``
(``pip install hevdp[rl]``: the ``gymnasium`` package).

    import gymnasium as gym
    import hevdp.causal.env          # registers the ids below
    env = gym.make("hevdp/SeriesBus-v0", cycles=["braunschweig", "manhattan"])

Registered ids (scenario, action space):

    hevdp/SeriesBus-v0,   hevdp/SeriesBusDiscrete-v0     configs/causal.yaml
    hevdp/ParallelBus-v0, hevdp/ParallelBusDiscrete-v0   configs/causal_parallel.yaml
    hevdp/FuelCellBus-v0, hevdp/FuelCellBusDiscrete-v0   configs/causal_fuelcell.yaml

One episode is one cycle: ``cycles`` fixed (one name) or a list, drawn uniformly with the
environment's ``np_random`` at each reset (``reset(options={"cycle": name})`` picks one).

Observation (``Box``, float32, 7 values, ``OBSERVATION``): SOC (-, 0..1), speed (m/s, 0..100),
acceleration (m/s^2, -20..20), demand power (kW, what source and battery deliver together,
-1e4..1e4), time since the start (s, 0..1e7), the last battery current (A, 0 at the first
step; the current grid's range), the battery's open-circuit voltage (V, 0..1e4).

Action: ``Box`` (1 value, float32) battery current in A (positive discharges), applied as the
admissible current of the DP's grid nearest to it; ``Discrete(n)``: the index of a current of
the DP's grid (``env.unwrapped.currents_A``), an inadmissible one applied as the nearest
admissible. ``info["action_mask"]`` marks the admissible grid currents of the present step.

Reward per step: minus the stage cost in litres (the fuel of the step; with the cost objective
of eq. 6.4 also its current weight). At the last step, a terminal charge-balance term is
added: + s(0) (E_BAT(SOC_N) - E_BAT(SOC_0)) / (rho H_LV) litres, s(0) the DP's price of SOC_0
(eq. 3.42 at stage 0), so that the return is minus the linearly SOC-corrected fuel. An episode
that reaches a state with no admissible current (the battery drained before a peak it cannot
serve) terminates there with the terminal term and ``-infeasible_penalty_L`` (default: the DP
optimum's fuel of the cycle), ``info["infeasible"]`` holds the time step and the cause.

``info`` at the episode's end: ``fuel_L`` (the episode's fuel), ``fuel_corrected_L`` (corrected
to the optimum's final SOC: ``correction="linear"`` the terminal term's correction, the
default; ``"dp"`` the causal study's F*(SOC_0) - F*(SOC_N), one DP pass per new SOC_N),
``optimum_fuel_L``, ``gap_pct``, ``soc_final``, ``cycle``, ``correction``. The fuels are those of
the trajectory's signals (the architecture's ``evaluate``, as ``hevdp.benchmark``); with
``fuel="stage_cost"`` the sums of the DP's stage costs instead (no evaluation at the episode's
end: the parallel bus's takes about 0.8 s; differences from the signals' fuel are the fuel
tables' interpolation, 1e-8 relative for the series bus, 1e-4 for the parallel).
``env.unwrapped.observation`` is the present ``hevdp.causal.Observation``, the one a
``Controller`` would get (the admissible currents with their stage fuel), so a model-based
controller can drive the environment.
"""

from __future__ import annotations

import math
from pathlib import Path

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from ..errors import ConfigError, InfeasibleError
from .simulator import Stepper
from .stage import BY_CURRENT

SCENARIOS = {"Series": "causal", "Parallel": "causal_parallel", "FuelCell": "causal_fuelcell"}   # hevdp/<key>Bus-v0
OBSERVATION = ("soc", "speed_mps", "acceleration_mps2", "demand_power_kW", "time_s", "last_current_A", "ocv_V")
# bounds of the observation space (generous physical ones; the last current's: the current grid)
OBSERVATION_BOUNDS = ((0.0, 1.0), (0.0, 100.0), (-20.0, 20.0), (-1e4, 1e4), (0.0, 1e7), (0.0, 0.0), (0.0, 1e4))


class HevEnv(gym.Env):
    """The causal simulator as a Gymnasium environment (module docstring).

    scenario: as ``hevdp.load_scenario`` takes it (``overrides`` likewise); cycles: a name or a
    list (default: the scenario's cycles found); discrete: the ``Discrete`` action space over
    the DP's current grid; correction: ``"linear"`` or ``"dp"`` (``info["fuel_corrected_L"]``);
    cache: a folder for the DP optima (``hevdp.benchmark``'s cache; None: memory only); fuel:
    ``"signals"`` or ``"stage_cost"`` (``info``'s fuels, module docstring)."""

    metadata = {"render_modes": []}

    def __init__(self, scenario="causal", cycles=None, overrides=None, discrete: bool = False,
                 correction: str = "linear", cache: str | Path | None = None,
                 infeasible_penalty_L: float | None = None, fuel: str = "signals"):
        from ..config.loader import load_any as load_scenario
        from ..cycles import resolve_cycles

        if correction not in ("linear", "dp"):
            raise ConfigError(f"correction: 'linear' or 'dp', got {correction!r}")
        if fuel not in ("signals", "stage_cost") or (fuel == "stage_cost" and correction == "dp"):
            raise ConfigError(f"fuel: 'signals' or 'stage_cost' (the latter with correction='linear'), got {fuel!r}")
        self.fuel = fuel
        self._ls = load_scenario(scenario, overrides)
        sc = self._ls.scenario
        if sc.study.soc_final is None:
            raise ConfigError(f"{self._ls.path}: study.soc_final: the environment needs the optimum's final SOC")
        names = [cycles] if isinstance(cycles, str) else list(cycles or resolve_cycles(sc, None, lambda m: None))
        if not names:
            raise ConfigError(f"{self._ls.path}: cycle.name: no cycle found for the environment")
        self.cycles = names
        self.correction, self.cache = correction, None if cache is None else Path(cache)
        self.infeasible_penalty_L = infeasible_penalty_L
        self._cases: dict = {}
        self._optima: dict = {}
        self._vehicle = None
        first = self._case(names[0])
        self.currents_A = np.array(first.problem.controls, dtype=float)
        self.discrete = discrete
        if discrete:
            self.action_space = spaces.Discrete(self.currents_A.size)
        else:
            self.action_space = spaces.Box(np.float32(self.currents_A[0]), np.float32(self.currents_A[-1]), (1,),
                                           np.float32)
        lo, hi = zip(*OBSERVATION_BOUNDS)
        lo, hi = np.array(lo, dtype=np.float32), np.array(hi, dtype=np.float32)
        lo[5], hi[5] = self.currents_A[0], self.currents_A[-1]
        self.observation_space = spaces.Box(lo, hi, dtype=np.float32)
        self._st: Stepper | None = None
        self._observation = None

    # ---- cases and optima, per cycle, built once
    def _case(self, name: str):
        from .case import make_case

        if name not in self._cases:
            c = make_case(self._ls.scenario, self._ls.base_dir, name, self._vehicle)
            if self._cases and not np.array_equal(c.problem.controls, next(iter(self._cases.values())).problem.controls):
                raise ConfigError(f"cycle {name}: its current grid differs from the first cycle's")
            self._vehicle = c.vehicle
            self._cases[name] = c
        return self._cases[name]

    def optimum(self, name: str):
        """The DP optimum of cycle ``name`` (``hevdp.causal.optimum.Optimum``), solved once."""
        from .optimum import Optimum

        if name not in self._optima:
            self._optima[name] = Optimum(self._case(name), cache=self.cache)
        return self._optima[name]

    @property
    def observation(self):
        """The present ``hevdp.causal.Observation`` (after reset), made when asked for."""
        if self._observation is None and self._st is not None and not self._st.done:
            self._observation = self._st.observation()
        return self._observation

    @property
    def context(self):
        """The present episode's ``hevdp.causal.Context`` (after reset): what a controller
        may know in advance."""
        return self._st.case.context()

    # ---- the Gymnasium API
    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        name = (options or {}).get("cycle")
        if name is None:
            name = self.cycles[int(self.np_random.integers(len(self.cycles)))] if len(self.cycles) > 1 else self.cycles[0]
        case = self._case(name)
        self._opt = self.optimum(name)      # before the first step: the episode's steps stay cheap
        self._st = Stepper(case, "agent")
        self._observation = None
        self._st.prepare()
        return self._vector(), self._info()

    def step(self, action):
        st = self._st
        if st is None or st.done:
            raise RuntimeError("step() after the episode's end: call reset()")
        st.apply(BY_CURRENT, self._current(action))
        reward = -float(st.L[st.k - 1])
        if st.done:
            return self._end(reward, None)
        self._observation = None
        try:
            st.prepare()
        except InfeasibleError as exc:
            return self._end(reward, exc)
        return self._vector(), reward, False, False, self._info()

    def _current(self, action) -> float:
        if self.discrete:
            a = int(np.asarray(action).reshape(-1)[0])
            if not 0 <= a < self.currents_A.size:
                raise ValueError(f"action {a} outside Discrete({self.currents_A.size})")
            return float(self.currents_A[a])
        v = float(np.asarray(action, dtype=float).reshape(-1)[0])
        if not math.isfinite(v):
            raise ValueError(f"time step {self._st.k}: action {v} is not a finite battery current")
        return v

    def _vector(self) -> np.ndarray:
        st, c = self._st, self._st.case
        k = st.k
        last = 0.0 if math.isnan(st.last_current) else st.last_current
        return np.array([st.X[k], c.speed_mps[k], c.accel_mps2[k], c.demand_W[k] / 1e3, k * c.dt_s, last, st.uoc],
                        dtype=np.float32)

    def _info(self) -> dict:
        mask = (self._st.cost < np.inf).view(np.int8)
        return {"action_mask": mask, "step": self._st.k}

    def _end(self, reward: float, exc: InfeasibleError | None):
        """The last step's return: the terminal charge-balance term, the episode's summary."""
        from .strategies import Simulation

        st, opt = self._st, self._opt
        k = st.k
        x = st.X[:k + 1]
        soc_n = float(x[-1])
        fuel = float(np.sum(st.L[:k]))
        reward += fuel - opt.linear_corrected(fuel, soc_n)     # + s(0) dE_BAT / (rho H_LV)
        info = {"cycle": st.case.name, "steps": k, "soc_final": soc_n, "optimum_fuel_L": opt.fuel_L,
                "correction": self.correction}
        if exc is None and self.fuel == "stage_cost":   # the DP's objective, summed: no evaluation
            info["optimum_fuel_L"] = float(np.sum(opt.stage_cost))
            info["fuel_L"] = fuel
            info["fuel_corrected_L"] = opt.linear_corrected(fuel, soc_n)
            info["gap_pct"] = 100.0 * (info["fuel_corrected_L"] - info["optimum_fuel_L"]) / info["optimum_fuel_L"]
        elif exc is None:
            control = st.U[st.J]
            info["fuel_L"] = st.case.fuel_L(st.case.evaluate(x, control))
            if self.correction == "dp":
                sim = Simulation("agent", x, st.J, control, st.L, np.full(k, np.nan), np.full(k, np.nan), 0.0)
                info["fuel_corrected_L"] = opt.row(sim)[0]["fuel_corrected_L"]
            else:
                info["fuel_corrected_L"] = opt.linear_corrected(info["fuel_L"], soc_n)
            info["gap_pct"] = 100.0 * (info["fuel_corrected_L"] - opt.fuel_L) / opt.fuel_L
        else:
            reward -= opt.fuel_L if self.infeasible_penalty_L is None else self.infeasible_penalty_L
            info |= {"infeasible": str(exc).splitlines()[0], "fuel_L": fuel, "fuel_corrected_L": math.nan,
                     "gap_pct": math.nan}
            st.k = st.N      # the episode is over
        c, j = st.case, k - 1    # the terminal observation: the state reached, the last step's inputs
        terminal = np.array([soc_n, c.speed_mps[j], c.accel_mps2[j], c.demand_W[j] / 1e3, k * c.dt_s, st.last_current,
                             st.uoc], dtype=np.float32)
        info |= {"action_mask": np.zeros(self.currents_A.size, dtype=np.int8)}
        return terminal, reward, True, False, info


def _register() -> None:
    for arch, scenario in SCENARIOS.items():
        for suffix, discrete in (("", False), ("Discrete", True)):
            env_id = f"hevdp/{arch}Bus{suffix}-v0"
            if env_id not in gym.registry:
                gym.register(env_id, entry_point="hevdp.causal.env:HevEnv",
                             kwargs={"scenario": scenario, "discrete": discrete})


_register()
