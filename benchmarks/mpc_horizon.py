"""Gap to the DP optimum and per-step compute time of DP-horizon MPC against its horizon, and
of the rules extracted from DP optima, on the bus cycles (docs/realtime.md).

    .venv/bin/python benchmarks/mpc_horizon.py                       # the three thesis cycles
    .venv/bin/python benchmarks/mpc_horizon.py --horizons 10 60 --cycles braunschweig
    .venv/bin/python benchmarks/mpc_horizon.py --strategies mpc_markov --horizons 10 60 120

Scenario configs/causal.yaml (series bus, SOC 0.85 -> 0.85, -120..480 A in 0.5 A; the optimum
by its IDP). Per test cycle:

* ``mpc_preview_dp_price``: the cycle as the forecast (the upper bound of any forecast) and the
  terminal cost at the DP's own price of battery energy at the horizon's end (s(k + H) of eq.
  3.42 along the test cycle's optimum): a-causal twice over, the ideal MPC;
* ``mpc_preview``: the cycle as the forecast, the terminal cost at a constant s trained on the
  other cycles (the mean of their optima's s(0), ``Optimum.s_initial``);
* ``mpc_constant_speed``: the present speed held over the horizon, the same trained s (causal);
* ``mpc_markov``: the expected demand of the Markov chain of (speed, demand power) fitted on
  the other cycles (``hevdp.realtime.markov``, its default bins), the same trained s (causal);
* ``ecms``: ECMS with the same trained s (the horizon-free reference: with a
  linear terminal price and no binding SOC limit the horizon DP decouples into ECMS steps);
* ``dp_rules``: the rule table fitted to the other cycles' optima (leave one out).

Gap: SOC-corrected as the causal study's (``Optimum.row``). Per-step time: the MPC's ``act``,
wall time, on whatever load the machine has (printed with the load average). Results are kept
in ``--out`` (JSON, one entry per run, resumed: a run already there is not repeated) and
printed as a Markdown table.
"""

from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
MPC_KINDS = ("mpc_preview_dp_price", "mpc_preview", "mpc_constant_speed", "mpc_markov")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cycles", nargs="+", default=["braunschweig", "manhattan", "orange_county"])
    ap.add_argument("--horizons", nargs="+", type=float, default=[10, 30, 60, 120, 300])
    ap.add_argument("--strategies", nargs="+", default=list(MPC_KINDS), choices=MPC_KINDS)
    ap.add_argument("--soc-window", type=float, default=0.05)
    ap.add_argument("--current-stride", type=int, default=1)
    ap.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "out" / "mpc_horizon.json")
    ap.add_argument("--table", action="store_true", help="only print the table of the runs in --out")
    args = ap.parse_args(argv)
    if args.table:
        print(pivot(json.loads(args.out.read_text())))
        return 0

    import numpy as np

    import hevdp
    from hevdp.causal import ECMS
    from hevdp.causal.case import make_case
    from hevdp.causal.optimum import Optimum
    from hevdp.causal.simulator import simulate
    from hevdp.realtime.mpc import MpcController
    from hevdp.realtime.rules import fit_rules

    ls = hevdp.load_scenario(ROOT / "configs" / "causal.yaml")
    cache = args.out.parent / "optimum"
    cases, optima = {}, {}
    for name in args.cycles:
        cases[name] = make_case(ls.scenario, ls.base_dir, name, next(iter(cases.values())).vehicle if cases else None)
        optima[name] = Optimum(cases[name], cache=cache)
    done = json.loads(args.out.read_text()) if args.out.is_file() else []
    seen = {(r["cycle"], r["strategy"], r["horizon_s"]) for r in done}

    def record(row):
        done.append(row)
        args.out.parent.mkdir(parents=True, exist_ok=True)
        tmp = args.out.with_suffix(".tmp")
        tmp.write_text(json.dumps(done, indent=1))
        os.replace(tmp, args.out)
        print(f"{row['cycle']:>14} {row['strategy']:>20} H={row['horizon_s']:>5g} gap {row['gap_pct']:6.2f} % "
              f"SOC_N {row['soc_final']:.4f} step {1e3 * row['step_mean_s']:.2f} ms (p95 "
              f"{1e3 * row['step_p95_s']:.2f}) run {row['run_s']:.0f} s load {row['load']:.1f}", flush=True)

    def run(name, strategy, horizon, controller, extra=None):
        if (name, strategy, horizon) in seen:
            return
        case, opt = cases[name], optima[name]
        load = os.getloadavg()[0]
        t0 = time.perf_counter()
        sim = simulate(controller, case)
        wall = time.perf_counter() - t0
        gap = opt.row(sim)[0]
        timing = controller.timing() if hasattr(controller, "timing") else {
            "step_mean_s": wall / case.n_steps, "step_median_s": float("nan"), "step_p95_s": float("nan"),
            "step_max_s": float("nan")}
        record({"cycle": name, "strategy": strategy, "horizon_s": horizon, "gap_pct": gap["gap_to_optimum_pct"],
                "soc_final": gap["soc_final"], "fuel_L": gap["fuel_L"], "fuel_corrected_L": gap["fuel_corrected_L"],
                "optimum_fuel_L": opt.fuel_L, "run_s": wall, "load": (load + os.getloadavg()[0]) / 2,
                "soc_window": args.soc_window, "current_stride": args.current_stride, **timing,
                **((extra() if callable(extra) else extra) or {})})

    trained, fitted = {}, {}

    def chains(name, others):
        """The Markov chain of the other cycles (the SDP's default bins), fitted once."""
        from hevdp.realtime.markov import MarkovChain

        if name not in fitted:
            fitted[name] = MarkovChain.fit(others)
        return fitted[name]
    for name in args.cycles:
        others = [c for c in args.cycles if c != name]
        trained[name] = float(np.mean([optima[c].s_initial for c in others])) if others else optima[name].s_initial
        if others:
            t0 = time.perf_counter()
            table = fit_rules([cases[c] for c in others], [optima[c] for c in others])
            run(name, "dp_rules", 0.0, table.controller(), {"training_s": time.perf_counter() - t0,
                                                            "policy_bytes": table.nbytes})
        run(name, "ecms", 0.0, ECMS(trained[name]), {"s": trained[name]})
    for H in args.horizons:          # the short horizons of every cycle first
        for name in args.cycles:
            s_dp = optima[name].s_dp
            for label, forecast, s in (("mpc_preview_dp_price", "preview", s_dp),
                                       ("mpc_preview", "preview", trained[name]),
                                       ("mpc_constant_speed", "constant_speed", trained[name]),
                                       ("mpc_markov", "markov", trained[name])):
                if label not in args.strategies:
                    continue
                others = [cases[c] for c in args.cycles if c != name]
                chain = {} if forecast != "markov" else {"chain": chains(name, others), "chain_cases": others}
                mpc = MpcController(H, forecast, equivalence_factor=s, soc_window=args.soc_window,
                                    current_stride=args.current_stride, **chain).bind(cases[name])
                run(name, label, H, mpc, lambda m=mpc, s=s: {
                    "s": float(np.nanmean(s)), "soc_nodes": m.n, "fallbacks": m.fallbacks, "ecms_steps": m.ecms_steps})
    print()
    print(pivot(done))
    return 0


def pivot(rows) -> str:
    """Markdown: per cycle and strategy the gap (%) and the mean per-step time (ms) at each
    horizon; the horizon-free strategies (ECMS, rules) in the first column."""
    hs = sorted({r["horizon_s"] for r in rows if r["horizon_s"] > 0})
    head = "| cycle | strategy | " + " | ".join(["no horizon"] + [f"H = {h:g} s" for h in hs]) + " |"
    lines = [head, "|" + "---|" * (3 + len(hs))]
    order = ["ecms", "dp_rules", *MPC_KINDS]
    for cyc in sorted({r["cycle"] for r in rows}):
        for strat in order + sorted({r["strategy"] for r in rows} - set(order)):
            got = {r["horizon_s"]: r for r in rows if r["cycle"] == cyc and r["strategy"] == strat}
            if not got:
                continue

            def cell(r):
                if r is None:
                    return "-"
                return f"{r['gap_pct']:.2f} % ({1e3 * r['step_mean_s']:.1f} ms, SOC_N {r['soc_final']:.3f})"
            lines.append(f"| {cyc} | {strat} | " + " | ".join([cell(got.get(0.0))] + [cell(got.get(h)) for h in hs])
                         + " |")
    return "\n".join(lines)


if __name__ == "__main__":
    raise SystemExit(main())
