"""Model predictive control with DP over a receding horizon (thesis 3.3.2): at each time step a
DP over the next ``horizon_s`` seconds of a forecast demand, from the present SOC, with a
terminal cost on the SOC at the horizon's end; the first control of its solution is applied.

    mpc = MpcController(60.0, forecast="constant_speed", equivalence_factor=2.6).bind(case)
    sim = hevdp.causal.simulator.simulate(mpc, case)
    mpc.step_times_s          # compute time of every step, s

The horizon DP is the engine's own: the one-state shift engine's backward kernel
(``hevdp.dp.template_onestate.backward``, the boundary-line method) and its forward step, on the
case's DP problem (model, stage cost, current grid, SOC increments: the stage costs the causal
simulator applies), called on the horizon's slice of the problem's arrays with a preallocated
cost-to-go array. The horizon's SOC grid is a window of ``soc_window`` around the present SOC
(the whole SOC range when None), narrowed to the states the horizon can reach at the
grid's largest currents, with spacing ``soc_step`` (the currents tried per stage narrowed to
those admissible at the window's open-circuit voltages); ``current_stride`` takes every n-th
current of the grid.

Forecasts of the demand over stages 1 .. H - 1 of the horizon (stage 0 is the present, known
exactly: the observation's stage costs are computed from it):

* ``preview``: the cycle itself (a perfect forecast: the upper bound of any forecast);
* ``constant_speed``: the present speed held, no acceleration, no grade (their demand from
  ``series.powertrain.traction_demand``, tabulated over speed when bound);
* ``markov``: the expected demand of a Markov chain of the disturbance
  (``hevdp.realtime.markov.MarkovChain``, fitted on ``chain_cases``): from the present state
  m_0 the distribution p_t = p_{t-1} P, each step's exogenous row the p_t-weighted mean of the
  states' representative rows (a certainty-equivalent forecast; the chain's key-off is not
  used: the horizon ends with the cycle, whose length is known).

The controller takes the series and fuel-cell buses (their one-state model reads the stage
only through its exogenous inputs, which are powers: a slice of the problem is a problem, a
mean of rows a demand; the parallel bus's model reads per-stage tables by the time step). The
forecasts' control ranges are those of the forecast rows at any SOC
(``hevdp.vehicles.soc.admissible_control_range``).

Terminal cost at the horizon's end x_H, litres of fuel: ``equivalence_factor`` s (a number or
one per time step, e.g. the DP's s(k) of eq. 3.42, ``Optimum.s_dp``, which prices the SOC of
stage k + 1: the horizon's end k + H takes s(k + H - 1)) times the battery energy the horizon
used, s (E_BAT(SOC_target) - E_BAT(x_H)) / (rho H_LV) (the ECMS's price of battery energy,
eq. 3.34), or ``terminal(soc_nodes, observation) -> litres per node`` (e.g. an SDP policy's
cost-to-go). Where the horizon reaches the end of the cycle the problem's own final condition
replaces it (the DP's final SOC band), as the DP over the whole cycle has it: with a horizon of
the whole cycle and the preview, every step solves the rest of the cycle's DP, and the run is
the DP optimum on the horizon's grid. Where the final band cannot be met from the forecast
(a wrong forecast), the terminal cost serves instead; where no current is admissible in the
horizon DP at all, the current of least equivalent fuel power of the present step (ECMS with
the terminal's s; the least fuel with a callable terminal) is applied.
"""

from __future__ import annotations

import copy
import math
import time
from types import SimpleNamespace

import numba
import numpy as np

from ..causal.case import source_of
from ..causal.controller import Context, Observation
from ..causal.strategies import battery_energy_J, fuel_power_per_L, hold_nan
from ..dp import core
from ..errors import ConfigError, InfeasibleError
from ..vehicles.series import dp_model as sd

FORECASTS = ("preview", "constant_speed", "markov")
SPEED_TABLE_STEP_MPS = 0.05   # speed resolution of the constant-speed forecast's demand table


def _check_positive(value, key: str, where: str, integer: bool = False) -> float:
    if isinstance(value, bool):
        raise ConfigError(f"{where}{key}: expected a number, got {value!r}")
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ConfigError(f"{where}{key}: expected a number, got {value!r}") from None
    if not math.isfinite(v) or v <= 0 or (integer and v != int(v)):
        what = "a positive integer" if integer else "a positive finite number"
        raise ConfigError(f"{where}{key}: expected {what}, got {value!r}")
    return v


class MpcController:
    """DP over a receding horizon (module docstring). ``horizon_s``: the horizon, s (at least
    one time step; longer than the cycle: the rest of the cycle). ``where``: the prefix of the
    option keys named in errors (e.g. ``study.realtime.mpc.``). Bind it to a case
    (``bind(case)``: the case's DP problem) before a run."""

    def __init__(self, horizon_s: float, forecast: str = "preview", equivalence_factor=None, terminal=None,
                 soc_step: float | None = None, soc_window: float | None = 0.05, current_stride: int = 1,
                 chain=None, chain_cases=None, name: str | None = None, where: str = "mpc."):
        self.horizon_s = _check_positive(horizon_s, "horizon_s", where)
        if forecast not in FORECASTS:
            raise ConfigError(f"{where}forecast: {forecast!r} is none of {', '.join(FORECASTS)}")
        self.forecast = forecast
        if forecast == "markov" and (chain is None or chain_cases is None):
            raise ConfigError(f"{where}chain: the markov forecast needs a MarkovChain (hevdp.realtime.markov) and "
                              f"the training cases it was fitted on (chain_cases)")
        self.chain, self.chain_cases = chain, None if chain_cases is None else list(chain_cases)
        if (equivalence_factor is None) == (terminal is None):
            raise ConfigError(f"{where}equivalence_factor / {where}terminal: give one terminal cost, an equivalence "
                              f"factor or a callable terminal(soc, observation)")
        if terminal is not None and not callable(terminal):
            raise ConfigError(f"{where}terminal: expected a callable terminal(soc, observation), got "
                              f"{type(terminal).__name__}")
        if equivalence_factor is not None:
            s = np.asarray(equivalence_factor, dtype=float)
            if s.ndim > 1 or (s.ndim == 0 and not math.isfinite(float(s))) or (s.ndim == 1 and not np.isfinite(s).any()):
                raise ConfigError(f"{where}equivalence_factor: expected a finite number or one per time step, "
                                  f"got {equivalence_factor!r}")
            equivalence_factor = float(s) if s.ndim == 0 else s
        self.equivalence_factor, self.terminal = equivalence_factor, terminal
        self.soc_step = None if soc_step is None else _check_positive(soc_step, "soc_step", where)
        self.soc_window = None if soc_window is None else _check_positive(soc_window, "soc_window", where)
        self.current_stride = int(_check_positive(current_stride, "current_stride", where, integer=True))
        self.where = where
        self.name = name or f"mpc_{forecast}_{self.horizon_s:g}s"
        self.case = None
        self.step_times_s = np.zeros(0)

    def __repr__(self) -> str:
        return (f"MpcController(horizon_s={self.horizon_s:g}, forecast={self.forecast!r}, "
                f"{'bound to ' + self.case.name if self.case is not None else 'unbound'})")

    # ------------------------------------------------------------------ binding to a case
    def bind(self, case) -> "MpcController":
        """A copy of this controller for ``case`` (``hevdp.causal.case.CausalCase``): its DP
        problem's arrays, the horizon's grids and buffers (a horizon beyond the cycle's end is
        the rest of the cycle)."""
        w = self.where
        c = copy.copy(self)
        c.case = case
        p = case.problem
        dt = case.dt_s
        c.N = p.n_stages
        steps = max(1, int(round(self.horizon_s / dt)))
        if abs(steps * dt - self.horizon_s) > 1e-9 * max(1.0, self.horizon_s):
            raise ConfigError(f"{w}horizon_s: {self.horizon_s:g} s is not a whole number of time steps "
                              f"({dt:g} s)")
        c.H = min(steps, c.N)
        if p.model is not sd.SOC:
            raise ConfigError(f"{self.name}: the horizon DP runs the engine on the horizon's slice of the problem, "
                              f"which takes a model whose stage cost reads the stage through its exogenous inputs "
                              f"only (the series and fuel-cell buses); this case's {case.architecture.name} model "
                              f"reads per-stage tables by the time step")
        c.kern, (model, c.P, c.T) = core.kernels(p), core.kernel_model(p)
        S, U, W, c.nf = model
        st = self.current_stride
        c.U_full = np.asarray(p.controls, dtype=float)
        c.U = np.ascontiguousarray(U[::st])
        c.S = np.broadcast_to(np.ascontiguousarray(S[0, ::st]), (c.N, c.U.size)) if S.strides[0] == 0 \
            else np.ascontiguousarray(S[:, ::st])
        c.W = W
        c.JR = _strided_range(core.control_range(p), st, c.U.size)
        c.lo, c.hi = (float(v) for v in p.x_bounds)
        d = self.soc_step or float(case.scenario.solver.soc_step)
        reach = c.H * float(np.max(np.abs(np.asarray(c.S[:1] if S.strides[0] == 0 else c.S))))
        half = math.inf if self.soc_window is None else min(self.soc_window, reach + d)
        width = min(2.0 * half, c.hi - c.lo)
        c.n = core.StageGrids.nodes(0.0, width, d)
        c.d = width / (c.n - 1)
        c.width = width
        c.one_block = c.n <= core.template_constant("BLOCK")   # the stage kernel's nodes per parallel task
        c.Jext = np.full((c.H + 1, c.n + 1), np.inf)
        c.BL = np.full(c.H + 1, np.nan)
        c.BH = np.full(c.H + 1, np.nan)
        c.G0 = np.empty(c.H + 1)
        c.x_final, c.x_final_tol, c.terminal_weight = p.x_final, p.x_final_tol, p.terminal_weight
        bus = case.vehicle
        c.rho = fuel_power_per_L(bus)
        g = np.linspace(0.0, 1.0, 4001)
        c.E_soc, c.E_J = g, battery_energy_J(bus, g)
        ref = p.x_final if p.x_final is not None else p.x0
        c.E_ref = float(np.interp(ref, g, c.E_J))
        s = self.equivalence_factor
        if isinstance(s, np.ndarray):
            if s.size < c.N:
                raise ConfigError(f"{w}equivalence_factor: {s.size} values for a cycle of {c.N} time steps")
            fill = float(s[np.isfinite(s)][0])
            c.s_per_step = hold_nan(s[:c.N], fill)
        else:
            c.s_per_step = None
        c.narrow = width < c.hi - c.lo       # the control ranges of the SOC window
        if c.narrow:
            c.ocv = np.ascontiguousarray(c.T.ocv, dtype=float)
            c.ocv_soc = np.linspace(0.0, 1.0, c.ocv.size)
            c.ocv_rises = bool(np.all(np.diff(c.ocv) >= 0))
            c.source_max_W = float(source_of(bus).max_power_W)
            c.uoc_lo, c.uoc_hi = np.empty(c.H), np.empty(c.H)
            c.JRw, c.JRn = np.empty((c.H, 2), dtype=np.int64), np.empty((c.H, 2), dtype=np.int64)
        if self.forecast != "preview":
            c._forecast_tables(case)
        return c

    def _forecast_tables(self, case) -> None:
        """What a forecast needs: the buffers of the horizon's rows and, for the constant
        speed, the exogenous rows and control ranges over a speed grid; for the Markov chain,
        each state's representative row (memo of the forecasts per present state)."""
        from ..models.vehicle import StageKinematics
        from ..vehicles.series.powertrain import traction_demand
        from ..vehicles.series.problems import stage_exo

        self.Wbuf = np.empty((self.H, self.W.shape[1]))
        self.JRbuf = np.empty((self.H, 2), dtype=np.int64)
        if self.forecast == "constant_speed":
            bus = case.vehicle
            vmax = float(np.max(case.speed_mps)) if case.speed_mps.size else 0.0
            v = np.arange(0.0, 1.5 * vmax + 5.0, SPEED_TABLE_STEP_MPS)
            kin = StageKinematics(v, np.zeros_like(v), np.zeros_like(v), case.dt_s)
            self.Wv = np.ascontiguousarray(stage_exo(bus, traction_demand(bus, kin)), dtype=float)
            self.JRv = self._ranges(self.Wv)
            return
        ch = self.chain
        try:
            self.Wrep = np.stack([np.asarray(self.chain_cases[int(c)].problem.exo[int(k)], dtype=float)
                                  for c, k in zip(ch.rep_case, ch.rep_step)])
        except (IndexError, AttributeError) as exc:
            raise ConfigError(f"{self.where}chain_cases: not the cases the chain was fitted on ({exc})") from None
        if self.Wrep.shape[1] != self.W.shape[1]:
            raise ConfigError(f"{self.where}chain_cases: their problems' exogenous inputs ({self.Wrep.shape[1]} per "
                              f"step) are not this case's ({self.W.shape[1]})")
        self.rows = np.repeat(np.arange(ch.n_states), np.diff(ch.indptr))
        self.memo = {}

    def _ranges(self, W: np.ndarray, uoc: tuple[float, float] | None = None) -> np.ndarray:
        """The control ranges (strided) of exogenous rows ``W`` at any SOC, or at the open-circuit
        voltages ``uoc`` = (lowest, highest) of a SOC window (``soc.admissible_control_range``)."""
        from ..vehicles.soc import admissible_control_range

        ocv = np.asarray(self.T.ocv)
        lo, hi = (float(ocv.min()), float(ocv.max())) if uoc is None else uoc
        JR = admissible_control_range(self.U_full, W, float(self.P.r), lo, hi,
                                      float(source_of(self.case.vehicle).max_power_W), float(self.P.surplus))
        return _strided_range(JR, self.current_stride, self.U.size)

    def _window_ranges(self, W: np.ndarray, JR: np.ndarray, g0: float) -> np.ndarray:
        """``JR`` narrowed to the currents that can be admissible from the horizon's SOC window
        [g0, g0 + width] (its OCV range, ``soc.ocv_window``; the engine's ``control_range_fn``
        of an IDP tube), in the controller's buffers (``soc.admissible_current_indices``)."""
        from ..vehicles.soc import admissible_current_indices, ocv_window

        h = W.shape[0]
        if self.ocv_rises:   # ocv_window's ends of a rising table, without its table grid per call
            a, b = np.interp(g0, self.ocv_soc, self.ocv), np.interp(g0 + self.width, self.ocv_soc, self.ocv)
        else:
            a, b = ocv_window(self.ocv, g0, g0 + self.width)
        lo, hi, R, out = self.uoc_lo[:h], self.uoc_hi[:h], self.JRw[:h], self.JRn[:h]
        lo[:], hi[:] = a, b
        admissible_current_indices(self.U_full, W, float(self.P.r), lo, hi, self.source_max_W, float(self.P.surplus),
                                   core.empty_range(self.U_full.size), R)
        if self.current_stride > 1:
            R = _strided_range(R, self.current_stride, self.U.size)
        np.maximum(JR[:, 0], R[:, 0], out=out[:, 0])
        np.minimum(JR[:, 1], R[:, 1], out=out[:, 1])
        return out

    def _markov_rows(self, m0: int):
        """The expected exogenous rows of the H - 1 steps after a step in state m0 (the
        distribution p_t = p_{t-1} P from p_0 = e_m0, each row the p_t-weighted mean of the
        states' representative rows) and their control ranges; computed once per state."""
        got = self.memo.get(m0)
        if got is None:
            ch = self.chain
            p = np.zeros(ch.n_states)
            p[m0] = 1.0
            W = np.empty((max(self.H - 1, 0), self.Wrep.shape[1]))
            for t in range(W.shape[0]):
                p = np.bincount(ch.indices, weights=p[self.rows] * ch.probs, minlength=ch.n_states)
                W[t] = p @ self.Wrep
            got = self.memo[m0] = (W, self._ranges(W))
        return got

    # ------------------------------------------------------------------ the controller
    def reset(self, context: Context) -> None:
        if self.case is None:
            raise ConfigError(f"{self.name}: an MPC needs its case's DP problem: run controller.bind(case) first")
        if context.n_steps != self.N:
            raise ConfigError(f"{self.name}: bound to a case of {self.N} time steps, run on one of "
                              f"{context.n_steps}: bind it to that case")
        self.context = context
        self.step_times_s = np.full(self.N, np.nan)
        self.fallbacks = 0          # steps where the final band gave way to the terminal cost
        self.ecms_steps = 0         # steps where the horizon DP had no solution (ECMS of the step)

    def act(self, obs: Observation) -> float:
        import numba

        t0 = time.perf_counter()
        threads = numba.get_num_threads()
        if threads > 1 and self.one_block:   # one parallel task per stage: a second thread only waits
            numba.set_num_threads(1)
        try:
            u = self._act(obs)
        finally:
            if numba.get_num_threads() != threads:
                numba.set_num_threads(threads)
        self.step_times_s[obs.step] = time.perf_counter() - t0
        return u

    def _act(self, obs: Observation) -> float:
        k, x = obs.step, float(obs.soc)
        h = min(self.H, self.N - k)
        end = k + self.H >= self.N
        S, W, JR = self._horizon(k, h, obs)
        g0 = min(max(x - 0.5 * self.width, self.lo), self.hi - self.width)
        G0 = self.G0[:h + 1]
        G0[:] = g0
        nodes = g0 + self.d * np.arange(self.n)
        if self.narrow:
            JR = self._window_ranges(W, JR, g0)
        model = (S, self.U, W, self.nf)
        grid = (G0, self.d, self.n)
        store = (self.Jext[:h + 1], self.BL[:h + 1], self.BH[:h + 1])
        for use_band in ((True, False) if end else (False,)):
            if self._terminal(h, nodes, obs, use_band, k):
                _, bad = self.kern.backward(model, self.P, self.T, grid, store, core.BISECT_ITERS, JR, 0, h,
                                            numba.get_num_threads())
                if bad < 0:
                    X, J, _, fail = self.kern.forward(x, (S[:1], self.U, W[:1], self.nf), self.P, self.T,
                                                      (G0[:2], self.d, self.n),
                                                      (self.Jext[:2], self.BL[:2], self.BH[:2]), JR[:1])
                    if fail < 0:
                        return float(self.U[J[0]])
            if use_band:
                self.fallbacks += 1
        self.ecms_steps += 1
        s = self._s(k) if self.terminal is None else 0.0
        v = obs.stage_fuel_L / self.context.dt_s * self.rho + s * obs.ocv_V * obs.currents_A
        return float(obs.currents_A[int(np.argmin(v))])

    def _horizon(self, k: int, h: int, obs: Observation):
        """(S, W, JR) of the h stages from k: the case's own (preview) or the forecast's."""
        if self.forecast == "preview":
            return self.S[k:k + h], self.W[k:k + h], self.JR[k:k + h]
        W, JR = self.Wbuf[:h], self.JRbuf[:h]
        W[0], JR[0] = self.W[k], self.JR[k]       # the present, known
        if h > 1:
            if self.forecast == "constant_speed":
                i = min(int(round(float(obs.speed_mps) / SPEED_TABLE_STEP_MPS)), self.Wv.shape[0] - 1)
                W[1:], JR[1:] = self.Wv[i], self.JRv[i]
            else:
                Wm, JRm = self._markov_rows(self.chain.state_at(obs))
                W[1:], JR[1:] = Wm[:h - 1], JRm[:h - 1]
        return self.S[k:k + h], W, JR

    def _s(self, k: int) -> float:
        return float(self.s_per_step[k]) if self.s_per_step is not None else float(self.equivalence_factor)

    def _terminal(self, h: int, nodes: np.ndarray, obs: Observation, band: bool, k: int) -> bool:
        """Fill the cost-to-go of the horizon's last stage; False where the final band misses
        the horizon's grid."""
        J = self.Jext[h]
        if band:
            try:
                J[:], self.BL[h], self.BH[h] = core.terminal_cost(
                    SimpleNamespace(n_stages=0, terminal_weight=self.terminal_weight, x_final=self.x_final,
                                    x_final_tol=self.x_final_tol), core.StageGrids(self.G0[h:h + 1], self.d, self.n))
            except InfeasibleError:   # the band lies outside the window
                return False
            return True
        if self.terminal is not None:
            vals = np.asarray(self.terminal(nodes, obs), dtype=float)
            if vals.shape != nodes.shape:
                vals = np.broadcast_to(vals, nodes.shape)
        else:
            E = np.interp(nodes, self.E_soc, self.E_J)
            vals = self._s(k + h - 1) * (self.E_ref - E) / self.rho   # s(k) prices the SOC of stage k + 1
        J[:self.n] = np.where(np.isfinite(vals), vals, np.inf)
        J[self.n] = J[self.n - 1]
        self.BL[h], self.BH[h] = nodes[0], nodes[-1]
        return True

    # ------------------------------------------------------------------ what a run cost
    def timing(self) -> dict:
        """Per-step compute time of the last run: mean, median, 95th percentile and largest, s."""
        t = self.step_times_s[np.isfinite(self.step_times_s)]
        if t.size == 0:
            return {"step_mean_s": math.nan, "step_median_s": math.nan, "step_p95_s": math.nan, "step_max_s": math.nan}
        return {"step_mean_s": float(t.mean()), "step_median_s": float(np.median(t)),
                "step_p95_s": float(np.percentile(t, 95)), "step_max_s": float(t.max())}


def _strided_range(JR: np.ndarray, stride: int, nu: int) -> np.ndarray:
    """A control range (N, 2) of the full grid as indices of every ``stride``-th current: the
    strided currents inside each range (empty where none is)."""
    JR = np.asarray(JR, dtype=np.int64)
    if stride == 1:
        return np.ascontiguousarray(JR)
    out = np.empty_like(JR)
    out[:, 0] = -(-JR[:, 0] // stride)
    out[:, 1] = np.minimum(JR[:, 1] // stride, nu - 1)
    return np.ascontiguousarray(out)
