"""hevdp from Python, notebook style: load the reference scenario, solve one case, run a small
capacity sweep in memory, write a study to a folder and read it back.

    python examples/quickstart.py            # a coarse grid: a few seconds once the kernels are compiled

The grids here are coarse for a quick look; the reference settings (configs/reference.yaml:
dSOC = 1e-3, dI = 0.5 A, 5 IDP passes) give the thesis's figures.
"""

import tempfile

import hevdp

COARSE = {"solver.soc_step": 0.02, "solver.current_step_A": 20, "solver.iterations": 2}

# 1. a scenario: the bundled reference study on Manhattan, with a 60 Ah battery
sc = hevdp.load_scenario("reference", {"cycle.name": "manhattan", "vehicle.battery.capacity_Ah": 60, **COARSE})
print(sc.scenario.vehicle.battery.capacity_Ah, "Ah,", sc.scenario.vehicle.egu.max_power_kW, "kW")

# 2. one case in memory: fuel, the trajectory (one row per time step) and the IDP passes
sol = hevdp.solve(sc, on_pass=lambda k, n, cost: print(f"IDP pass {k}/{n}: {cost:.4f} l"))
print(f"{sol.cycle}: {sol.fuel_L:.3f} l, final SOC {sol.summary['soc_final']:.4f}")
print(sol.trajectory[["time_s", "speed_kmh", "soc", "battery_current_A", "egu_power_kW"]].describe().T)
print(sol.passes)

# 3. a capacity sweep, all in memory (no folder, no figures)
sweep = hevdp.load_scenario(sc, {"sweep": {"vehicle.battery.capacity_Ah": [40, 80]}})
res = hevdp.run(sweep, jobs=1)
print(res.summary[["param.vehicle.battery.capacity_Ah", "fuel_L", "n_controls"]])
soc = res.all_trajectories().groupby("case_id")["soc"].agg(["min", "max"])
print(soc)

# 4. the study written to a folder (summary.parquet, cases/, plots/) and read back
with tempfile.TemporaryDirectory() as out:
    hevdp.run(sc, out, jobs=1)
    back = hevdp.load_results(out)
    print(back.summary[["cycle", "fuel_L"]], back.trajectory(cycle="manhattan").shape)
    assert abs(back.summary["fuel_L"].iloc[0] - sol.fuel_L) < 1e-12
