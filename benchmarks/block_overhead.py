"""Cost of running the one-state backward pass in blocks of stages (hevdp/dp/blocks.py): the
fixed cost of one kernel call (an empty stage range, best of 5 x 200 calls) times the number of
blocks of a reference pass (Braunschweig, dSOC 1e-3, 0.5 A controls), as a share of the pass.
Robust on a busy machine, unlike an A/B of wall times.

    .venv/bin/python benchmarks/block_overhead.py
"""
import time, sys
import numba
import numpy as np
sys.path.insert(0, str(__import__("pathlib").Path(__file__).resolve().parents[1] / "tests"))
from conftest import cycle_file
from hevdp import cycles as cyc
from hevdp.config.loader import load_vehicle
from hevdp.dp import blocks, core, onestate
from hevdp.models.vehicle import stage_kinematics
from hevdp.vehicles import build_bus
from hevdp.vehicles.series.powertrain import traction_demand
from hevdp.vehicles.series.problems import build_soc_problem
from hevdp.vehicles.soc import control_grid

v, base = load_vehicle(); bus = build_bus(v, base)
c = cyc.load_cycle(str(cycle_file("braunschweig")), dt_s=1.0)
dem = traction_demand(bus, stage_kinematics(c.speed_mps, c.grade_percent, c.dt_s))
prob = build_soc_problem(bus, dem, control_grid(-120, 480, 0.5), 0.85, 0.85, 2e-5, 1.0, soc_bounds=(0.4, 0.9))
grids = core.StageGrids.full(0.4, 0.9, 1e-3, prob.n_stages)
calls = []
orig = blocks.backward_in_blocks
def counting(n, run):
    def r(lo, hi):
        calls.append((lo, hi)); return run(lo, hi)
    return orig(n, r)
onestate.backward_in_blocks = counting
onestate.backward_pass(prob, grids)  # warm (kernel load)
calls.clear()
t = time.perf_counter(); J, BL, BH, tr, bad = onestate.backward_pass(prob, grids); tp = time.perf_counter() - t
nblocks = len(calls)
k = onestate.kernels(prob)
model, P, T = core.kernel_model(prob)
JR = np.zeros((prob.n_stages, 2), dtype=np.int64); JR[:, 1] = model[1].shape[0] - 1
grid = grids.kernel_grid()
best = 1e9
for rep in range(5):
    t = time.perf_counter()
    for _ in range(200):
        k.backward(model, P, T, grid, (J, BL, BH), core.BISECT_ITERS, JR, 5, 5, numba.get_num_threads())
    best = min(best, (time.perf_counter() - t) / 200)
print(f"pass {tp:.2f} s wall, {nblocks} blocks; one empty call {best*1e6:.1f} us; overhead {nblocks*best/tp*100:.4f} % of the pass")
