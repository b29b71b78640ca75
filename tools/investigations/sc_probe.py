"""S2 bisection only (M_cont = M_max / 1.5), for a sizing config and cycle; prints M_max, the
SOC range and fuel at it. Usage: sc_probe.py CONFIG CYCLE VOLTAGE_DEP [--set k=v ...]"""
import sys, time, numpy as np
from hevdp.config.loader import load_scenario, apply_overrides
from hevdp.studies import sizing_motors as sm
cfg, cyc, vd = sys.argv[1], sys.argv[2], sys.argv[3] == "1"
tol = float(sys.argv[4]) if len(sys.argv) > 4 else 2.0
extra = sys.argv[5:]
ls = load_scenario(cfg, extra)
sc = apply_overrides(ls.scenario, {"cycle.name": [cyc], "study.motors.voltage_dependent": vd})
t0 = time.time(); memo = {}
def ok(m):
    r = sm.solve_sized(sc, ls.base_dir, m, m / 1.5); memo[m] = r
    print(f"  M={m:.1f}: {'ok' if r is not None else 'infeasible'} ({time.time()-t0:.0f} s)", flush=True)
    return r is not None
lo, hi = float(__import__("os").environ.get("LO", "300")), float(__import__("os").environ.get("HI", "1000"))
assert ok(hi)
m, _ = sm._bisect(ok, lo, hi, tol)
r = memo[m]
s = r.signals
print(f"{cfg} {cyc} voltage_dependent={vd}: M_max={m:.1f} Nm, SOC {s.soc.min():.3f}-{s.soc.max():.3f}, "
      f"U_term {s.battery_voltage_V.min():.0f}-{s.battery_voltage_V.max():.0f} V, fuel {r.fuel_L:.3f} l, "
      f"I_rms {np.sqrt(np.mean(s.battery_current_A**2)):.1f} A, {time.time()-t0:.0f} s")
