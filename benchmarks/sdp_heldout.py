"""SDP on held-out bus cycles (docs/realtime.md, "SDP alone on the held-out bus cycles"): for every bus cycle, the policy
trained on the others, run on it through the causal simulator, gap to the DP optimum with the
causal study's SOC correction, training time, sweeps, policy size, time per step.

    .venv/bin/python benchmarks/sdp_heldout.py                       # shortest path, both modes
    .venv/bin/python benchmarks/sdp_heldout.py --variant discounted --cache results/sdp_optima

``--set key=value`` sets an ``SdpOptions`` field (numbers as numbers), e.g. ``--set soc_nodes=51``.
"""

from __future__ import annotations

import argparse
import ast
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
CYCLES = ("braunschweig", "manhattan", "orange_county")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--config", default=str(ROOT / "configs" / "causal.yaml"))
    ap.add_argument("--variant", default="shortest_path", choices=("shortest_path", "discounted"))
    ap.add_argument("--mode", action="append", choices=("lookahead", "table"), help="controller mode(s); default both")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="an SdpOptions field")
    ap.add_argument("--cache", default=None, help="a folder for the DP optima (causal.optimum)")
    args = ap.parse_args(argv)

    import hevdp
    from hevdp.causal.case import make_case
    from hevdp.causal.optimum import Optimum
    from hevdp.causal.simulator import simulate
    from hevdp.realtime.sdp import SdpOptions, train_sdp

    kw = {"variant": args.variant}
    for item in args.set:
        key, _, value = item.partition("=")
        try:
            kw[key] = ast.literal_eval(value)
        except (ValueError, SyntaxError):
            kw[key] = value
    opts = SdpOptions(**kw)
    ls = hevdp.load_scenario(args.config)
    cases = {c: make_case(ls.scenario, ls.base_dir, c) for c in CYCLES}
    optima = {c: Optimum(cases[c], cache=args.cache) for c in CYCLES}
    print(f"{opts}", flush=True)
    print("| tested on | mode | gap % | linear gap % | SOC_N | min SOC | training s | iteration s | sweeps | "
          "states | unseen steps | ms/step | MB |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    for test in CYCLES:
        train = [c for c in CYCLES if c != test]
        t = time.perf_counter()
        pol = train_sdp([cases[c] for c in train], options=opts, optima=[optima[c] for c in train])
        train_s = time.perf_counter() - t
        for mode in args.mode or ("lookahead", "table"):
            ctl = pol.controller(mode)
            head = f"| {test} | {mode} |"
            tail = (f"{train_s:.1f} | {pol.iteration_s:.1f} | {pol.iterations} + {pol.evaluation_sweeps} | "
                    f"{pol.n_states} |")
            try:
                sim = simulate(ctl, cases[test])
            except hevdp.InfeasibleError as exc:
                print(f"{head} infeasible: {str(exc).splitlines()[0][:90]} | | | | {tail} | | |", flush=True)
                continue
            row, _ = optima[test].row(sim)
            print(f"{head} {row['gap_to_optimum_pct']:.2f} | {row['gap_linear_pct']:.2f} | {row['soc_final']:.3f} | "
                  f"{sim.x.min():.3f} | {tail} {ctl.states_unseen} | {1e3 * sim.runtime_s / cases[test].n_steps:.2f} | "
                  f"{pol.nbytes / 1e6:.2f} |", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
