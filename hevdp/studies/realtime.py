"""Real-time strategies from the optimum, trained on some bus cycles and tested on another
(docs/realtime.md): stochastic DP (discounted and shortest-path, thesis 4.2 eqs. 4.9-4.11), DP
over a receding horizon (3.3.2) with perfect preview and with a causal forecast, a look-up
table fitted to DP optima (3.3.3) and the adaptive ECMS (eq. 3.43-3.44) as the baseline.

One case per test cycle (``cycle.name``). Leave-one-out (``study.realtime.split``): the
training set of a case is every cycle of ``study.realtime.train_cycles`` (null: of
``cycle.name``) but the test cycle; ``fixed``: ``train_cycles`` as given, none of them a test
cycle. Every strategy is a controller of the causal interface, simulated on the test cycle's
DP problem and compared with its DP optimum by the causal study's SOC-corrected gap
(``hevdp.causal.optimum.Optimum.row``). Training data never includes the test cycle.
"""

from __future__ import annotations

import time
from functools import partial
from pathlib import Path

import numpy as np
import pandas as pd

from ..causal import controller as ctl
from ..causal import strategies as cs
from ..causal.case import CausalCase, case_of
from ..causal.optimum import Optimum
from ..causal.simulator import simulate
from ..config.loader import LoadedScenario
from ..config.schema import Scenario
from ..cycles import find_cycle, resolve_cycles
from ..errors import ConfigError, CycleError, InfeasibleError
from ..runner.cases import Case, NAN_MEANS_UNDEFINED
from ..runner.sweep import run_sweep
from ..vehicles import architecture_of, case_cycle, case_setup
from .tail import cell, finish, finished_traces

SUMMARY_COLUMNS = ["architecture", "cycle", "strategy", "horizon_s", "forecast", "fuel_L", "fuel_corrected_L",
                   "gap_to_optimum_pct", "soc_final", "training_s", "policy_bytes", "step_time_mean_s",
                   "step_time_max_s", "train_cycles", "feasible", "reason"]
POLICY_DIR = "policies"     # under the output folder: each test cycle's trained policies


def _same_cycle(a: str, b: str) -> bool:
    """Whether two cycle names (or paths, or aliases) name one file."""
    try:
        return find_cycle(a).resolve() == find_cycle(b).resolve()
    except CycleError:   # a name not found is compared as text (resolve_cycles reports it first)
        return a == b


def training_set(test: str, pool: list[str], split: str, where: str = "") -> list[str]:
    """The training cycles of test cycle ``test``: leave-one-out the pool without the test
    cycle, fixed the pool, which must not hold it. ``ConfigError`` (exit 2) naming
    ``study.realtime.train_cycles`` for a test cycle among the training cycles (fixed) or an
    empty training set."""
    key = f"{where}study.realtime.train_cycles"
    if split == "fixed":
        bad = [t for t in pool if _same_cycle(t, test)]
        if bad:
            raise ConfigError(f"{key}: the test cycle {test} is among the training cycles ({', '.join(pool)}): a "
                              f"strategy must be judged on a cycle it was not trained on")
        return list(pool)
    train = [t for t in pool if not _same_cycle(t, test)]
    if not train:
        raise ConfigError(f"{key}: the training set of test cycle {test} is empty (leave-one-out trains on the "
                          f"other cycles of {', '.join(pool) or 'cycle.name'}): give two or more cycles")
    return train


# --------------------------------------------------------------------------- training
class Trained:
    """What a case's strategies are trained on (all of it from the training cycles alone)."""

    def __init__(self, sc: Scenario, cases: list[CausalCase], cache: Path | None):
        self.sc, self.cases, self.cache = sc, cases, cache
        self.names = [c.name for c in cases]
        self._s0 = None
        self._optima = None
        self._chain = None
        self.sdp: dict[str, object] = {}     # variant -> SdpPolicy
        self._sdp_s: dict[str, float] = {}
        self.chain_s = 0.0

    def s0(self) -> tuple[float, float]:
        """(s_0, seconds): the mean of the training cycles' constant-s ECMS optima (SOC_N = SOC_0)."""
        if self._s0 is None:
            e = self.sc.study.realtime.ecms
            t0 = time.perf_counter()
            s = []
            for c in self.cases:
                sim = cs.ecms_const(None, None, float(c.problem.x_final), e.s_min, e.s_max, e.soc_tolerance,
                                    e.max_iterations, run=lambda ctrl, c=c: simulate(ctrl, c))
                s.append(float(sim.info["s"]))
            self._s0 = (float(np.mean(s)), time.perf_counter() - t0)
        return self._s0

    def optima(self) -> tuple[list[Optimum], float]:
        """The training cycles' DP optima and the seconds they took to solve (also when cached)."""
        if self._optima is None:
            opts = [Optimum(c, cache=self.cache) for c in self.cases]
            self._optima = (opts, float(sum(o.runtime_s for o in opts)))
        return self._optima

    def chain(self):
        """The Markov chain of the training cycles (``chain_s``: the seconds its fit took)."""
        if self._chain is None:
            from ..realtime.markov import MarkovChain
            t0 = time.perf_counter()
            self._chain = MarkovChain.fit(self.cases, markov_spec(self.sc))
            self.chain_s = time.perf_counter() - t0
        return self._chain

    def sdp_policy(self, variant: str):
        """(the SDP policy of ``variant``, seconds to train it: the chain's fit, the value
        iteration and, for a shortest path priced by the DP, the training cycles' optima)."""
        if variant not in self.sdp:
            from ..realtime.sdp import train_sdp
            options = sdp_options(self.sc, variant)
            chain = self.chain()
            optima, dp_s = (self.optima() if variant == "shortest_path" and options.terminal_s is None
                            else (None, 0.0))
            p = train_sdp(self.cases, options=options, chain=chain, optima=optima)
            self.sdp[variant] = p
            self._sdp_s[variant] = self.chain_s + float(p.training_s) + dp_s
        return self.sdp[variant], self._sdp_s[variant]


def markov_spec(sc: Scenario):
    """The chain's bins of ``study.realtime.markov`` (keys left null: ``MarkovSpec``'s defaults)."""
    from ..realtime.markov import MarkovSpec
    m = sc.study.realtime.markov
    kw = {"key": "study.realtime.markov"}
    if m.speed_edges_mps is not None:
        kw["speed_edges_mps"] = tuple(m.speed_edges_mps)
    if m.demand_edges_kW is not None:
        kw["demand_edges_W"] = tuple(v * 1e3 for v in m.demand_edges_kW)
    if m.smoothing is not None:
        kw["smoothing"] = m.smoothing
    return MarkovSpec(**kw)


SDP_VARIANTS = {"discounted": "sdp", "shortest_path": "shortest_path"}   # variant -> its block of study.realtime


def sdp_options(sc: Scenario, variant: str):
    """``SdpOptions`` of ``study.realtime.sdp`` or ``.shortest_path`` (keys left null: its defaults)."""
    from ..realtime.sdp import SdpOptions
    block = SDP_VARIANTS[variant]
    o = getattr(sc.study.realtime, block)
    kw = {k: v for k, v in o.model_dump().items() if v is not None}
    return SdpOptions(variant=variant, key=f"study.realtime.{block}", **kw)


# --------------------------------------------------------------------------- strategies
def _strategies(sc: Scenario, tr: Trained, case: CausalCase):
    """(label, horizon_s, forecast, make) per strategy: ``make()`` -> (controller, training_s,
    policy_bytes); forecast: the MPC's ("preview", "constant_speed", "markov"), else ""."""
    cfg = sc.study.realtime
    out = []

    def sdp(variant):
        p, secs = tr.sdp_policy(variant)
        return p.controller(), secs, int(p.nbytes)

    def rules():
        from ..realtime.rules import fit_rules
        r = cfg.rules
        kw = {k: v for k, v in (("soc_step", r.soc_step), ("speed_step_mps", r.speed_step_mps),
                                ("demand_step_W", None if r.demand_step_kW is None else r.demand_step_kW * 1e3))
              if v is not None}
        opts, dp_s = tr.optima()
        table = fit_rules(tr.cases, optima=opts, where="study.realtime.rules.", **kw)
        return table.controller(), dp_s + float(table.training_s), int(table.nbytes)

    def aecms():
        a = cfg.aecms
        s0, secs = tr.s0()
        return ctl.AECMS(s0, a.soc_ref, a.soc_min, a.n_soc, a.soc_tol), secs, 5 * 8

    def mpc(forecast, horizon):
        from ..realtime.mpc import MpcController
        m = cfg.mpc
        kw = {k: v for k, v in (("soc_step", m.soc_step), ("soc_window", m.soc_window),
                                ("current_stride", m.current_stride)) if v is not None}
        if m.terminal == "sdp":
            p, secs = tr.sdp_policy("discounted")
            kw["terminal"], nbytes = partial(_sdp_terminal, p), int(p.nbytes)
        else:
            (s0, secs), nbytes = tr.s0(), 8
            kw["equivalence_factor"] = s0
        if forecast == "markov":
            kw["chain"], kw["chain_cases"] = tr.chain(), tr.cases
        c = MpcController(horizon, forecast=forecast, where="study.realtime.mpc.", **kw).bind(case)
        return c, secs, nbytes

    for name in cfg.strategies:
        if name == "sdp":
            out.append(("sdp", np.nan, "", lambda: sdp("discounted")))
        elif name == "sdp_shortest_path":
            out.append(("sdp_shortest_path", np.nan, "", lambda: sdp("shortest_path")))
        elif name == "rules":
            out.append(("rules", np.nan, "", rules))
        elif name == "aecms":
            out.append(("aecms", np.nan, "", aecms))
        elif name == "mpc_preview":
            for h in cfg.mpc.preview_horizons_s or cfg.mpc.horizons_s:
                out.append((f"mpc_preview:{h:g}s", float(h), "preview", partial(mpc, "preview", float(h))))
        elif name == "mpc_forecast":
            for f in cfg.mpc.forecasts:
                for h in cfg.mpc.horizons_s:
                    out.append((f"mpc_{f}:{h:g}s", float(h), f, partial(mpc, f, float(h))))
    return out


def _sdp_terminal(policy, soc_nodes, obs):
    """The discounted SDP's cost-to-go J(x, m) at the horizon's SOC nodes, m the present Markov
    state (MPC's terminal cost, l)."""
    return np.interp(soc_nodes, policy.soc_grid, policy.J[policy.chain.state_at(obs)])


def _step_times(controller, sim, n: int) -> tuple[float, float]:
    """(mean, max) compute time per step, s: the controller's own record where it keeps one
    (``step_times_s``), else the run's wall time over its steps (max = mean)."""
    rec = getattr(controller, "step_times_s", None)
    a = np.asarray(rec if rec is not None else [], dtype=float)
    a = a[np.isfinite(a)]
    if a.size:
        return float(a.mean()), float(a.max())
    m = sim.runtime_s / max(n, 1)
    return m, m


def realtime_case(sc: Scenario, base_dir: Path, pool: list[str], split: str, cache: Path | None,
                  policy_dir: Path | None = None, progress=lambda m: None) -> tuple[list[dict], pd.DataFrame]:
    """One test cycle: its DP optimum, every strategy trained on the training set and run on
    it. Returns (one row per strategy, the trajectory with each strategy's SOC)."""
    bus, cc = case_setup(sc, base_dir)
    arch = architecture_of(sc.vehicle)
    case = case_of(sc, arch, bus, cc)
    train = training_set(sc.cycle.names[0], pool, split)
    tcases = [case_of(sc, arch, bus, case_cycle(bus, t, sc.cycle.dt_s, sc.cycle.repetitions)) for t in train]
    if any(c.name == cc.name for c in tcases):   # another file of the same name: still the test cycle
        raise ConfigError(f"study.realtime.train_cycles: a training cycle is named {cc.name}, as the test cycle")
    tr = Trained(sc, tcases, cache)
    opt = Optimum(case, cache=cache)   # with the DP price s(0): the linear correction where the DP one fails
    progress(f"{cc.name}: DP optimum {opt.fuel_L:.4f} l")
    names = ",".join(tr.names)
    base = {"architecture": arch.name, "cycle": cc.name}
    rows = [base | {"strategy": "dp_optimum", "horizon_s": np.nan, "forecast": "", "fuel_L": opt.fuel_L,
                    "fuel_corrected_L": opt.fuel_L, "gap_to_optimum_pct": 0.0, "soc_final": float(opt.x[-1]),
                    "training_s": np.nan, "policy_bytes": 0, "step_time_mean_s": np.nan, "step_time_max_s": np.nan,
                    "train_cycles": "", "feasible": True, "reason": "", "causal": False,
                    "correction_method": "", "runtime_s": opt.runtime_s}]
    traj = case.trajectory(opt.signals)
    for label, horizon, forecast, make in _strategies(sc, tr, case):
        head = base | {"strategy": label, "horizon_s": horizon, "forecast": forecast, "train_cycles": names,
                       "causal": forecast != "preview"}
        try:
            controller, train_s, nbytes = make()
            controller.name = label
            sim = simulate(controller, case)
        except InfeasibleError as exc:
            nan = float("nan")
            rows.append(head | {"fuel_L": nan, "fuel_corrected_L": nan, "gap_to_optimum_pct": nan, "soc_final": nan,
                                "training_s": nan, "policy_bytes": 0, "step_time_mean_s": nan,
                                "step_time_max_s": nan, "feasible": False, "reason": str(exc).splitlines()[0],
                                "correction_method": "", "runtime_s": nan})
            continue
        gap, _ = opt.row(sim)
        mean, peak = _step_times(controller, sim, case.n_steps)
        rows.append(head | {k: gap[k] for k in ("fuel_L", "fuel_corrected_L", "gap_to_optimum_pct", "soc_final",
                                                "correction_method", "runtime_s")}
                    | {"training_s": train_s, "policy_bytes": nbytes, "step_time_mean_s": mean,
                       "step_time_max_s": peak, "feasible": True, "reason": ""})
        traj[f"soc_{label}"] = sim.x[:-1]
        progress(f"{cc.name}: {label} gap {gap['gap_to_optimum_pct']:.2f} %")
    if policy_dir is not None:
        for variant, p in tr.sdp.items():
            p.save(Path(policy_dir) / cc.name / f"sdp_{variant}.npz")
    traj.attrs[NAN_MEANS_UNDEFINED] = []
    return rows, traj


def realtime_case_rows(case: Case, base_dir: Path, pool: tuple[str, ...] = (), split: str = "leave_one_out",
                       out: str | None = None) -> tuple[list[dict], pd.DataFrame]:
    """The sweep's case function."""
    o = None if out is None else Path(out)
    return realtime_case(case.scenario, Path(base_dir), list(pool), split, None if o is None else o / "optimum",
                         None if o is None else o / POLICY_DIR)


def _pool(ls: LoadedScenario, warn) -> list[str]:
    """The training pool: ``study.realtime.train_cycles`` (null: ``cycle.name``), resolved."""
    sc = ls.scenario
    train = sc.study.realtime.train_cycles
    if train is None:
        return resolve_cycles(sc, None, warn)
    return resolve_cycles(sc.model_copy(update={"cycle": sc.cycle.model_copy(update={"name": list(train)}),
                                                "sweep": {}}), None, warn)


def run_realtime(ls: LoadedScenario, out: Path, only, progress, warn=print, jobs: int | None = None) -> pd.DataFrame:
    """Every test cycle through ``run_sweep`` (parallel workers, each case written at once, an
    interrupted run resumes). The training sets are checked before anything is solved."""
    sc = ls.scenario
    cfg = sc.study.realtime
    if sc.study.soc_final is None:
        raise ConfigError(f"{ls.path}: study.soc_final: the realtime study needs a final SOC (the optimum's target)")
    where = f"{ls.path}: "
    try:                                          # bad options: exit 2 before anything is solved
        markov_spec(sc)
        for variant in SDP_VARIANTS:   # both: MPC's terminal may be the discounted SDP's cost-to-go
            sdp_options(sc, variant)
    except ConfigError as exc:
        raise ConfigError(where + str(exc)) from None
    pool = _pool(ls, warn)
    for test in resolve_cycles(sc, only, warn):
        training_set(test, pool, cfg.split, where)
    if cfg.train_cycles is None:   # the pool in each case's scenario: its fingerprint covers what it trains on
        ls = LoadedScenario(sc.model_copy(update={"study": sc.study.model_copy(update={
            "realtime": cfg.model_copy(update={"train_cycles": list(pool)})})}), ls.path, ls.base_dir)
    out = Path(out)
    fn = partial(realtime_case_rows, pool=tuple(pool), split=cfg.split, out=str(out))
    cases, summary, failures = run_sweep(ls, fn, out, only, jobs, progress, warn)
    summary = _frame(summary)

    def files() -> dict[str, str]:
        text = realtime_tables(summary)
        return {"tables/realtime.md": text, "answer.md": text}

    def plots() -> None:
        from ..plots import realtime as rplots
        rplots.realtime_figures(summary, finished_traces(cases, summary, out), _policy_maps(summary, out), out / "plots")

    progress("done", 1.0)
    return finish(ls, out, cases, summary, failures, files=files, plots=plots)


def _policy_maps(summary: pd.DataFrame, out: Path, n_speeds: int = 3) -> dict[tuple[str, str], dict]:
    """Per (held-out cycle, SDP strategy) with a stored policy: the heat maps' arrays
    (``plots.realtime.policy_heatmaps``, from ``SdpPolicy.policy_map``) at the ``n_speeds``
    most visited moving speed bins, over the demand bins the training visited."""
    from ..realtime.sdp import SdpPolicy

    maps = {}
    for cycle, variant in [(c, v) for c in dict.fromkeys(summary["cycle"]) for v in SDP_VARIANTS]:
        f = out / POLICY_DIR / str(cycle) / f"sdp_{variant}.npz"
        if not f.is_file():
            continue
        p = SdpPolicy.load(f)
        spec = p.chain.spec
        sb, db = np.divmod(p.chain.cells, spec.n_demand)
        visits = np.bincount(sb, weights=p.chain.visits, minlength=spec.n_speed)
        moving = [b for b in np.argsort(-visits) if b > 0 and visits[b] > 0] or [int(np.argmax(visits))]
        speeds = sorted(moving[:n_speeds])
        centres = _centres(spec.speed_edges_mps)
        dlo, dhi = int(db.min()), int(db.max())
        grid = np.stack([p.policy_map(centres[b])[2][dlo:dhi + 1].T for b in speeds])   # speed x SOC x demand
        label = "sdp" if variant == "discounted" else "sdp_shortest_path"
        maps[(str(cycle), label)] = {"soc": p.soc_grid, "demand_kW": _centres(spec.demand_edges_W)[dlo:dhi + 1] / 1e3,
                            "current_A": grid, "speed_labels": [_speed_label(spec.speed_edges_mps, b) for b in speeds]}
    return maps


def _centres(edges) -> np.ndarray:
    """Centres of the bins of inner ``edges`` (the open outer bins: half a mean width outside)."""
    e = np.asarray(edges, dtype=float)
    w = float(np.mean(np.diff(e))) if e.size > 1 else 1.0
    return np.concatenate([[e[0] - w / 2], (e[:-1] + e[1:]) / 2 if e.size > 1 else [], [e[-1] + w / 2]])


def _speed_label(edges, b: int) -> str:
    e = [v * 3.6 for v in edges]
    if b == 0:
        return f"v < {e[0]:.0f} km/h"
    if b == len(e):
        return f"v >= {e[-1]:.0f} km/h"
    return f"{e[b - 1]:.0f} <= v < {e[b]:.0f} km/h"


# --------------------------------------------------------------------------- tables
def realtime_tables(summary: pd.DataFrame) -> str:
    """The leave-one-out table (one row per test cycle and strategy) and the gaps as a matrix."""
    lines = ["# Real-time strategies against the DP optimum: trained on the other cycles, tested on one", "",
             "gap: SOC-corrected fuel above the test cycle's DP optimum, fuel + F*(SOC_0) - F*(SOC_N) "
             "(docs/causal.md); training: seconds to train on the training cycles (rules: with their DP optima; "
             "A-ECMS: the ECMS bisections for s_0); policy: bytes stored; per step: compute time of one decision "
             "(mean / max). mpc_preview knows the test cycle's next H s (an upper bound, not causal).", "",
             "| test cycle | strategy | trained on | gap (%) | fuel (l) | corrected (l) | SOC_N | training (s) | "
             "policy (B) | per step mean (ms) | per step max (ms) |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]
    for _, r in summary.iterrows():
        if not r["feasible"]:
            lines.append(f"| {r['cycle']} | {r['strategy']} | {r['train_cycles']} | infeasible: {r['reason']} "
                         f"| | | | | | | |")
            continue
        lines.append(f"| {r['cycle']} | {r['strategy']} | {r['train_cycles']} | {r['gap_to_optimum_pct']:.2f} | "
                     f"{r['fuel_L']:.4f} | {r['fuel_corrected_L']:.4f} | {r['soc_final']:.4f} | "
                     f"{cell(r['training_s'], '.2f')} | {int(r['policy_bytes'])} | "
                     f"{cell(1e3 * r['step_time_mean_s'], '.3f')} | {cell(1e3 * r['step_time_max_s'], '.3f')} |")
    ok = summary[summary["feasible"] & (summary["strategy"] != "dp_optimum")]
    if not ok.empty:
        piv = ok.pivot_table(index="strategy", columns="cycle", values="gap_to_optimum_pct", aggfunc="first")
        piv = piv.reindex([s for s in dict.fromkeys(ok["strategy"])])
        lines += ["", "## Gap to the optimum (%) per held-out cycle", "",
                  "| strategy | " + " | ".join(piv.columns) + " | mean |", "|---|" + "---|" * (len(piv.columns) + 1)]
        for s, r in piv.iterrows():
            lines.append(f"| {s} | " + " | ".join(cell(v, ".2f") for v in r) + f" | {cell(float(np.nanmean(r)), '.2f')} |")
    return "\n".join(lines) + "\n"


def _frame(df: pd.DataFrame) -> pd.DataFrame:
    if df.empty:
        return df
    lead = [c for c in SUMMARY_COLUMNS if c in df.columns]
    return df[lead + [c for c in df.columns if c not in lead]]
