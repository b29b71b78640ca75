"""Feasibility and fuel of the S2 sizing DP over a list of M_max (M_cont = M_max / c_ov) at a
fixed supercap capacitance: is feasibility monotone in M_max? Prints per size the outcome, the
fuel, the SOC and terminal-voltage range and, when infeasible, the DP's reason (stage, limit).
CAPACITANCE_F may be a comma-separated list (each size at each capacitance: the capacitance
search's predicate). BEFORE=1 in the environment: the configured final SOC band as it was
before the band held a current step (sizing_motors.final_band). Usage: sc_scan.py CONFIG CYCLE VOLTAGE_DEP CAPACITANCE_F M1 M2 ... [-- k=v ...]"""
import os, sys, time
import numpy as np
from hevdp.config.loader import load_scenario, apply_overrides
from hevdp.errors import InfeasibleError
from hevdp.studies import sizing_motors as sm

args = sys.argv[1:]
extra = args[args.index("--") + 1:] if "--" in args else []
args = args[:args.index("--")] if "--" in args else args
cfg, cyc, vd, caps = args[0], args[1], args[2] == "1", [float(c) for c in args[3].split(",")]
sizes = [float(a) for a in args[4:]]
ls = load_scenario(cfg, extra)
base = apply_overrides(ls.scenario, {"cycle.name": [cyc], "study.motors.voltage_dependent": vd})
c_ov = base.study.motors.overload_factor
why = {}
_solve = sm.solve_case


def solve_case(*a, **k):   # keep the DP's reason of an infeasible size
    try:
        return _solve(*a, **k)
    except InfeasibleError as e:
        why["last"] = str(e)
        raise


sm.solve_case = solve_case
if os.environ.get("BEFORE") == "1":
    sm.final_band = lambda sc, bus: sc.solver.soc_final_tolerance
t0 = time.time()
for cap, m in [(c, m) for c in caps for m in sizes]:
    why.clear()
    sc = apply_overrides(base, {"vehicle.supercap.capacitance_F": cap})
    r = sm.solve_sized(sc, ls.base_dir, m, m / c_ov)
    if r is None:
        print(f"C={cap:6.2f} F M={m:7.1f} infeasible  {why.get('last', '(traction demand or envelope check)')[:1200]}", flush=True)
        continue
    s = r.signals
    u = s.battery_voltage_V
    print(f"C={cap:6.2f} F M={m:7.1f} ok  fuel {r.fuel_L:.4f} l  SOC {s.soc.min():.3f}-{s.soc.max():.3f}  "
          f"U_term {u.min():.1f}-{u.max():.1f} V  I_rms {np.sqrt(np.mean(s.battery_current_A ** 2)):.1f} A  "
          f"({time.time() - t0:.0f} s)", flush=True)
