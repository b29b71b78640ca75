"""Speed and memory benchmarks of the shift DP engine (``make bench``; figures in BENCHMARKS.md).

    .venv/bin/python benchmarks/run.py            # all cases (the finest grid takes minutes)
    .venv/bin/python benchmarks/run.py --quick    # without the finest-grid case
    .venv/bin/python benchmarks/run.py --only idp --only numpy

Cases (Braunschweig, reference scenario configs/reference.yaml, SOC 0.85 -> 0.85):
  idp      IDP of Table 6.2 (dSOC 1e-3, dI 0.5 A, 5 passes, reduction 0.5)    target <= 10 s
  finest   one full-grid pass, dSOC 3.125e-5, dI 0.125 A                      target <= 600 s, < 4 GB
  startup  time-to-first-compute of a fresh process (import, build, 10-stage solve),
           numba cache warm (run twice, second reported)                      target < 2 s
  thermal  one case of configs/thermal.yaml (R(theta), COP 2): SOC x temperature (11 layers),
           current x cooling (3), the scenario's IDP passes                  target <= 60 s
  thermal_const  the same with the constant resistance (COP 2): the case with the most
           transitions of the study                                           target <= 60 s
  startstop one case of configs/start_stop.yaml with t_idle,min = 30 s (32 engine layers),
           the scenario's IDP passes                                          target <= 60 s
  family   the cost study's full-grid pass (configs/cost_optimal.yaml, 60 Ah) of its 8 betas as a
           family (hevdp.dp.first_pass_family) and one by one, alternating;
           every member compared                                             target < one by one
  numpy    plain NumPy reference (benchmarks/numpy_reference.py) vs the engine, one full-grid
           pass dSOC 1e-3, dI 0.5 A, soft terminal cost 1e4 (x_N - 0.85)^2 (--numpy-final free:
           free final state): times, rates, ratio, fuel difference
  general  the reference problem as a step function (benchmarks/bus_step.py) on the general
           kernel vs the shift engine, one full-grid pass dSOC 1e-3, dI 0.5 A: times, rates,
           fuel difference
  sdp      stochastic DP (hevdp.realtime.sdp) trained on Braunschweig + Manhattan
           (configs/causal.yaml's current grid, -120..480 A in 0.5 A; 101 SOC nodes; the default
           Markov bins and options): stage-cost table and iteration to the sup-norm tol  target <= 60 s
  mpc      DP-horizon MPC (hevdp.realtime.mpc) on configs/causal.yaml's grid (dI 0.5 A, the
           horizon's SOC window +-0.05 in 1e-3), the preview at H = 60 s and 300 s, the first
           MPC_STEPS time steps: per-step compute time                       target p95 < dt (1 s)
  compile  cold compile (an empty kernel cache of its own) of the docs/extending.md model on
           the compiled engine, and of the layered engine for a small two-state model
           (tests/toymodels2.py, the route a state-dependent model had before the general
           kernel): whole first solve in a fresh process, and the load average

Load: every timed case also runs beside 1 and 2 competing CPU-bound processes that
the benchmark starts and stops itself (``--load 1,2``, the default; ``--load none`` skips them);
the slowdown against idle is reported with its target (2 cores: at most 2.5x beside one, fair
share 2x; at most 4x beside two, fair share 3x). The IDP case also runs with
``HEVDP_THREADS=fixed`` (numba's fixed thread count, the behaviour before hevdp.threads), idle and
loaded, in the same run: the adaptive thread count must not be slower idle.

Timings on shared virtual machines scatter by up to several times between identical runs;
idp, family and the engine's full-grid pass are repeated (--repeat, default 3), best and median kept.

Builds (``--builds native,avx2``, the default): every case runs with the kernels compiled for
this CPU and with the kernels compiled for an AVX2 CPU without AVX-512 (``NUMBA_CPU_NAME=znver3``,
its own features and the ``+fast-gather`` tuning hevdp adds on such a host,
``HEVDP_VECTOR_WIDTH=256``), the two builds of a case one after the other. Each worker times a single-threaded gauge (``calibrate``) before and after its case; a last table gives
every case's time / gauge per build, the figure to compare across machines and loads.

Every case runs in a fresh subprocess (``--worker``) so that the peak RSS
(``resource.getrusage(RUSAGE_SELF).ru_maxrss``) is that case's own. Timings exclude JIT
compilation: each worker first solves a 10-stage problem (loads or builds the kernel cache).
Results: printed table and benchmarks/out/results.json (merged with earlier runs of other cases).

This module imports only the standard library at the top, so that the startup worker measures
a process that imports hevdp from scratch.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import subprocess
import sys
import time
from pathlib import Path
from statistics import median

ROOT = Path(__file__).resolve().parent.parent
OUT = ROOT / "benchmarks" / "out" / "results.json"
CONFIG = ROOT / "configs" / "reference.yaml"
CYCLE = "braunschweig"
SOC0 = SOC_F = 0.85
SOFT_WEIGHT = 1e4  # l per SOC^2: a final-SOC error of 1e-3 costs 0.01 l

CASES = ("idp", "finest", "startup", "numpy", "family", "thermal", "thermal_const", "startstop", "general", "sdp",
         "mpc", "compile")
SLOW = ("finest",)
LOADED = ("idp", "finest", "family", "thermal", "thermal_const", "startstop")   # timed cases run under load
LOAD_TARGETS = {1: 2.5, 2: 4.0}   # slowdown against idle beside n CPU-bound processes (2 cores)
IDLE_NOISE = 1.05                 # adaptive idle may be this much above fixed idle (timing noise)
TARGETS = {"idp": "<= 10 s", "finest": "<= 600 s, < 4 GB", "startup": "< 2 s", "numpy": "-",
           "family": "< one by one, identical",
           "thermal": "<= 60 s", "thermal_const": "<= 60 s", "startstop": "<= 60 s", "general": "same optimum",
           "sdp": "<= 60 s", "compile": "<= 60 s", "mpc": "p95 step < 1 s"}
SDP_TRAIN = ("braunschweig", "manhattan")
SDP_OPTIONS = {"soc_nodes": 101, "current_stride": 1}   # the defaults: shortest path, SOC window 0..1, 1201 currents
MPC_HORIZONS_S = (60, 300)
MPC_STEPS = 200


# --------------------------------------------------------------------------- problem building
def build_problem(cycle: str = CYCLE, di_A: float | None = None):
    """The reference problem on ``cycle`` with control step ``di_A`` (default: the scenario's)."""
    from hevdp.config.loader import load_scenario
    from hevdp.vehicles import build_bus, case_cycle
    from hevdp.vehicles.soc import control_grid, current_range
    from hevdp.vehicles.series.problems import build_soc_problem

    ls = load_scenario(str(CONFIG))
    sc = ls.scenario
    bus = build_bus(sc.vehicle, ls.base_dir)
    cc = case_cycle(bus, cycle, sc.cycle.dt_s)
    di = sc.solver.current_step_A if di_A is None else di_A
    U = control_grid(*current_range(sc, bus), di)
    return build_soc_problem(bus, cc.demand, U, SOC0, SOC_F, sc.solver.soc_final_tolerance, sc.cycle.dt_s)


def short_problem(prob, stages: int = 10):
    """The first ``stages`` stages of ``prob`` (final band kept; free final state if that
    is infeasible in so few stages)."""
    import dataclasses

    from hevdp.dp import StageGrids, solve
    from hevdp.errors import InfeasibleError

    free = prob.head(stages)   # every per-stage field cut, the control range function too
    p = dataclasses.replace(free, x_final=prob.x_final, terminal_weight=prob.terminal_weight)
    lo, hi = p.x_bounds
    try:
        solve(p, StageGrids.full(lo, hi, 1e-3, stages))
    except InfeasibleError:
        p = free
    return p


def warm_up(prob) -> float:
    """Solve a 10-stage cut of ``prob`` once: loads (or compiles) the kernels. Returns seconds."""
    from hevdp.dp import StageGrids, solve

    t = time.perf_counter()
    p = short_problem(prob)
    lo, hi = p.x_bounds
    solve(p, StageGrids.full(lo, hi, 1e-3, p.n_stages))
    return time.perf_counter() - t


def calibrate() -> float:
    """Seconds of a fixed single-threaded NumPy workload (sqrt + sum over 1e5 floats, 800 times;
    cache-resident, < 1 MB, so it does not raise the peak RSS): a gauge of how fast the
    (shared, virtual) machine runs right now."""
    import numpy as np

    a = np.linspace(1.0, 2.0, 100_000)
    t = time.perf_counter()
    for _ in range(800):
        float(np.sqrt(a).sum())
    return time.perf_counter() - t


def steal_s() -> float:
    """CPU time the hypervisor gave to others (``steal`` of /proc/stat, all CPUs, seconds).
    On a shared virtual machine a large steal during a timed run explains a slow run."""
    try:
        with open("/proc/stat") as f:
            fields = f.readline().split()
        return int(fields[8]) / os.sysconf("SC_CLK_TCK")
    except (OSError, IndexError, ValueError):
        return float("nan")


def engine_identity(prob) -> dict:
    """Which kernel build was measured: the engine is edited concurrently, and every change of
    the template or the model compiles a new kernel module (its name carries a source hash)."""
    import hashlib

    out = {}
    for rel in ("hevdp/dp/template_onestate.py", "hevdp/dp/template_common.py", "hevdp/dp/onestate.py",
                "hevdp/vehicles/series/dp_model.py"):
        try:
            out[rel] = hashlib.sha256((ROOT / rel).read_bytes()).hexdigest()[:12]
        except OSError:
            pass
    try:
        from hevdp.dp.onestate import kernels

        out["kernel_module"] = kernels(prob).__name__
    except Exception:  # private helper; identity is informative only
        pass
    return out


def rss_now_MB() -> float:
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024.0
    except OSError:
        pass
    return float("nan")


def peak_rss_MB() -> float:
    r = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss  # KiB on Linux
    return r / 1024.0 if sys.platform != "darwin" else r / 2**20


# --------------------------------------------------------------------------- builds
# Every case runs for each build (``--builds``, default both): the kernels as compiled for this
# CPU, and as compiled for an AVX2 CPU without AVX-512 (Zen 3; most users' machines: AMD before
# Zen 4, most Intel client CPUs). NUMBA_CPU_FEATURES "+fast-gather" makes LLVM take the named
# CPU's own features, not the host's, plus the tuning hevdp.vector_width adds on a host with AVX2
# and no AVX-512 (what hevdp compiles on a Zen 3); None removes a variable, so that "native" is
# what hevdp picks on this host whatever the caller's environment says. numba keys its cache
# index by CPU name and features (its codegen's magic tuple), so the builds share the kernel
# cache, each with entries of its own.
BUILDS = {
    "native": {"NUMBA_CPU_NAME": None, "NUMBA_CPU_FEATURES": None, "HEVDP_VECTOR_WIDTH": None},
    "avx2": {"NUMBA_CPU_NAME": "znver3", "NUMBA_CPU_FEATURES": "+fast-gather", "HEVDP_VECTOR_WIDTH": "256"},
}


def build_environ(build: str, base: dict, extra: dict | None = None) -> dict:
    """The environment of a worker of ``build``: ``base`` with the build's settings, then ``extra``."""
    env = dict(base)
    for k, v in BUILDS[build].items():
        if v is None:
            env.pop(k, None)
        else:
            env[k] = v
    env.update(extra or {})
    return env


def parse_builds(text: str) -> list[str]:
    names = [x.strip() for x in text.split(",") if x.strip()]
    bad = [x for x in names if x not in BUILDS]
    if bad or not names:
        raise SystemExit(f"--builds {text!r}: give a comma-separated list of {', '.join(BUILDS)}")
    return list(dict.fromkeys(names))


def codegen_identity() -> dict:
    """The CPU numba compiles for in this process (name, features), as its cache index keys it."""
    from numba.core.registry import cpu_target

    _, name, feats = cpu_target.target_context.codegen().magic_tuple()
    return {"cpu_name": name, "cpu_features": feats, "avx512f": "+avx512f" in feats.split(","),
            "HEVDP_VECTOR_WIDTH": os.environ.get("HEVDP_VECTOR_WIDTH")}


def worker_codegen(args) -> dict:
    import hevdp  # noqa: F401  (sets the vector width, as for every case)

    return codegen_identity()


# --------------------------------------------------------------------------- workers
def worker_idp(args) -> dict:
    from hevdp.dp import solve_idp

    prob = build_problem(args.cycle)
    warm = warm_up(prob)
    ident = engine_identity(prob)
    calib = [calibrate()]
    base = rss_now_MB()
    walls, passes, steal = [], [], []
    for _ in range(max(1, args.repeat)):
        st = steal_s()
        t = time.perf_counter()
        res = solve_idp(prob, 1e-3, 5, 0.5)
        walls.append(time.perf_counter() - t)
        steal.append(steal_s() - st)
        passes.append([s.runtime_s for s in res.iterations])
    calib.append(calibrate())
    changed = engine_identity(prob) != ident
    best = walls.index(min(walls))
    wall = walls[best]
    return {
        "wall_s": wall, "walls_s": walls, "median_wall_s": median(walls), "engine_runtime_s": res.runtime_s,
        "transitions": res.transitions, "transitions_per_s": res.transitions / wall,
        "per_pass_s": passes[best], "per_pass_all_s": passes, "steal_s": steal, "calibration_s": calib, "engine": ident,
        "engine_changed_during_run": changed,
        "fuel_l": res.final.cost, "n_states": res.final.grids.n, "n_controls": int(prob.controls.size),
        "n_stages": prob.n_stages, "warmup_s": warm, "rss_before_MB": base, "peak_rss_MB": peak_rss_MB(),
    }


def comparison_problem(prob, final: str):
    """The numpy-vs-engine problem: soft terminal cost (weight SOFT_WEIGHT l per SOC^2) or a
    free final state (the banded one is infeasible for the reference, see numpy_reference)."""
    import dataclasses

    if final == "soft":
        return dataclasses.replace(prob, terminal_weight=SOFT_WEIGHT)
    if final == "free":
        return dataclasses.replace(prob, x_final=None)
    return prob


def worker_full(args, dsoc: float, di: float, repeat: int = 1, final: str = "band") -> dict:
    from hevdp.dp import StageGrids, solve

    prob = comparison_problem(build_problem(args.cycle, di), final)
    warm = warm_up(prob)
    lo, hi = prob.x_bounds
    grids = StageGrids.full(lo, hi, dsoc, prob.n_stages)
    ident = engine_identity(prob)
    calib = [calibrate()]
    base = rss_now_MB()
    walls, steal = [], []
    for _ in range(max(1, repeat)):
        st = steal_s()
        t = time.perf_counter()
        sol = solve(prob, grids)
        walls.append(time.perf_counter() - t)
        steal.append(steal_s() - st)
    calib.append(calibrate())
    changed = engine_identity(prob) != ident
    wall = min(walls)
    return {
        "final_state": final, "calibration_s": calib, "engine": ident,
        "engine_changed_during_run": changed, "wall_s": wall, "walls_s": walls, "steal_s": steal, "median_wall_s": median(walls),
        "engine_runtime_s": sol.runtime_s, "transitions": sol.transitions,
        "transitions_per_s": sol.transitions / wall,
        "dense_pairs": prob.n_stages * grids.n * int(prob.controls.size),
        "fuel_l": sol.cost, "x_final": float(sol.x[-1]), "cost_to_go_x0": sol.cost_to_go_x0, "n_states": grids.n,
        "n_controls": int(prob.controls.size), "n_stages": prob.n_stages, "dsoc": grids.d, "di_A": di,
        "warmup_s": warm, "rss_before_MB": base, "peak_rss_MB": peak_rss_MB(),
    }


def worker_numpy(args) -> dict:
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from numpy_reference import solve_numpy

    prob = comparison_problem(build_problem(args.cycle, 0.5), args.numpy_final)
    calib = [calibrate()]
    base = rss_now_MB()
    st = steal_s()
    sol = solve_numpy(prob, 1e-3)
    st = steal_s() - st
    calib.append(calibrate())
    return {
        "final_state": args.numpy_final, "calibration_s": calib, "steal_s": [st], "wall_s": sol.runtime_s, "backward_s": sol.backward_s, "evaluated": sol.evaluated,
        "in_range": sol.in_range, "evaluated_per_s": sol.evaluated / sol.runtime_s,
        "in_range_per_s": sol.in_range / sol.runtime_s, "fuel_l": sol.cost,
        "cost_to_go_x0": sol.cost_to_go_x0, "n_states": sol.n_states, "n_controls": sol.n_controls,
        "n_stages": prob.n_stages, "x_final": float(sol.x[-1]),
        "rss_before_MB": base, "peak_rss_MB": peak_rss_MB(),
    }


def worker_startup(args) -> dict:
    """What a second hevdp process pays before its first result: import, build, 10-stage solve."""
    t0 = time.perf_counter()
    import hevdp  # noqa: F401
    from hevdp.dp import StageGrids, solve

    t1 = time.perf_counter()
    prob = build_problem(args.cycle)
    import dataclasses

    p = dataclasses.replace(prob.head(10), x_final=prob.x_final, terminal_weight=prob.terminal_weight)
    t2 = time.perf_counter()
    lo, hi = p.x_bounds
    sol = solve(p, StageGrids.full(lo, hi, 1e-3, p.n_stages))
    t3 = time.perf_counter()
    return {"import_s": t1 - t0, "build_s": t2 - t1, "solve_s": t3 - t2, "inner_s": t3 - t0,
            "fuel_l": sol.cost, "peak_rss_MB": peak_rss_MB()}


def family_problems(cycle: str = CYCLE, capacity_Ah: float = 60.0):
    """The cost study's problems of one (cycle, capacity), one per beta of
    ``configs/cost_optimal.yaml``, and its state step."""
    from hevdp.config.loader import load_scenario
    from hevdp.vehicles import case_setup
    from hevdp.vehicles.series.problems import case_problem
    from hevdp.runner.sweep import expand

    ls = load_scenario(ROOT / "configs" / "cost_optimal.yaml",
                       overrides=[f"cycle.name={cycle}", f"sweep.vehicle.battery.capacity_Ah=[{capacity_Ah}]"])
    probs = [case_problem(c.scenario, *case_setup(c.scenario, ls.base_dir)) for c in expand(ls)]
    return probs, ls.scenario.solver.soc_step


def worker_family(args) -> dict:
    """The full-grid pass of the cost study's betas (one cycle, 60 Ah) as a family
    (``hevdp.dp.first_pass_family``) and one by one, alternating; every member compared."""
    import numpy as np

    from hevdp.dp import StageGrids, first_pass_family, solve

    probs, dx = family_problems(args.cycle)
    t = time.perf_counter()
    cut = [short_problem(p) for p in probs]   # loads (or compiles) both kernels
    if first_pass_family(cut, dx) is None:
        raise RuntimeError("the 10-stage cut of the cost study's betas is no family")
    warm = time.perf_counter() - t
    lo, hi = probs[0].x_bounds
    grids = StageGrids.full(lo, hi, dx, probs[0].n_stages)
    calib = [calibrate()]
    walls, one_by_one, steal = [], [], []
    for _ in range(max(1, args.repeat)):
        st = steal_s()
        t = time.perf_counter()
        fam = first_pass_family(probs, dx)
        walls.append(time.perf_counter() - t)
        t = time.perf_counter()
        alone = [solve(p, grids) for p in probs]
        one_by_one.append(time.perf_counter() - t)
        steal.append(steal_s() - st)
    calib.append(calibrate())
    same = fam is not None and all(a.cost == b.cost and np.array_equal(a.x, b.x) and a.transitions == b.transitions
                                   for a, b in zip(fam, alone))
    n = sum(s.transitions for s in alone)
    return {"wall_s": min(walls), "walls_s": walls, "median_wall_s": median(walls), "one_by_one_s": min(one_by_one),
            "one_by_one_walls_s": one_by_one, "speedup": min(one_by_one) / min(walls), "members": len(probs),
            "identical": bool(same), "transitions": n, "transitions_per_s": n / min(walls),
            "fuel_l": alone[0].cost, "steal_s": steal, "calibration_s": calib, "warmup_s": warm,
            "peak_rss_MB": peak_rss_MB()}


def worker_study(args, config: str, overrides: list[str]) -> dict:
    """One case of a two-state study through the study's own case function; the kernels are
    compiled (or loaded) first by the same case on a coarse grid."""
    from hevdp.config.loader import load_scenario
    from hevdp.studies.start_stop import startstop_case
    from hevdp.runner.sweep import expand
    from hevdp.studies.thermal import thermal_case

    fn = thermal_case if "thermal" in config else startstop_case
    sets = [f"cycle.name={args.cycle}", *overrides]
    coarse = ["solver.soc_step=0.05", "solver.current_step_A=20", "solver.iterations=1"]
    lsc = load_scenario(ROOT / config, overrides=sets + coarse)
    from hevdp.errors import InfeasibleError
    t = time.perf_counter()
    try:   # only to compile or load the kernels: a coarse grid may well be infeasible
        fn(expand(lsc)[0], lsc.base_dir)
    except InfeasibleError:
        pass
    warm = time.perf_counter() - t
    ls = load_scenario(ROOT / config, overrides=sets)
    case = expand(ls)[0]
    calib = [calibrate()]
    st = steal_s()
    t = time.perf_counter()
    row, _ = fn(case, ls.base_dir)
    wall = time.perf_counter() - t
    calib.append(calibrate())
    return {"wall_s": wall, "engine_runtime_s": row["runtime_s"], "transitions": row["transitions"],
            "bounds": row.get("bounds", 0),
            "transitions_per_s": row["transitions"] / row["runtime_s"], "fuel_l": row["fuel_L"],
            "iterations": row["iterations"], "n_states": row["n_states"], "n_layers": row["n_layers"],
            "steal_s": [steal_s() - st], "calibration_s": calib, "warmup_s": warm, "overrides": sets,
            "peak_rss_MB": peak_rss_MB()}


def worker_general(args) -> dict:
    """One full-grid pass (dSOC 1e-3, dI 0.5 A) of the reference problem on the shift engine
    and, written as a step function, on the general kernel (both warm: a 10-stage cut first)."""
    import dataclasses

    from hevdp.config.loader import load_scenario
    from hevdp.dp import StageGrids, solve
    from hevdp.vehicles import build_bus

    sys.path.insert(0, str(Path(__file__).resolve().parent))
    import bus_step

    ls = load_scenario(str(CONFIG))
    bus = build_bus(ls.scenario.vehicle, ls.base_dir)
    prob = build_problem(args.cycle, 0.5)
    step = bus_step.step_problem(prob, bus, ls.scenario.cycle.dt_s)
    warm = warm_up(prob)
    cut = short_problem(prob)
    lo, hi = prob.x_bounds
    t = time.perf_counter()
    solve(dataclasses.replace(step, exo=cut.exo, x_final=cut.x_final), StageGrids.full(lo, hi, 1e-3, cut.n_stages))
    warm_general = time.perf_counter() - t
    grids = StageGrids.full(lo, hi, 1e-3, prob.n_stages)
    out = {"warmup_s": warm, "warmup_general_s": warm_general, "load_before": os.getloadavg(),
           "calibration_s": [calibrate()], "n_states": grids.n, "n_controls": int(prob.controls.size),
           "n_stages": prob.n_stages}
    for key, p, repeat in (("shift", prob, max(1, args.repeat)), ("general", step, 1)):
        walls = []
        for _ in range(repeat):
            t = time.perf_counter()
            sol = solve(p, grids)
            walls.append(time.perf_counter() - t)
        out[key] = {"wall_s": min(walls), "walls_s": walls, "transitions": sol.transitions,
                    "transitions_per_s": sol.transitions / min(walls), "fuel_l": sol.cost}
    out["load_after"] = os.getloadavg()
    out["wall_s"] = out["general"]["wall_s"]
    out["fuel_l"] = out["general"]["fuel_l"]
    out["fuel_diff_rel"] = (out["general"]["fuel_l"] - out["shift"]["fuel_l"]) / out["shift"]["fuel_l"]
    out["ratio"] = out["general"]["wall_s"] / out["shift"]["wall_s"]
    out["peak_rss_MB"] = peak_rss_MB()
    return out


COLD_HEV = """
import re, sys, time
t0 = time.perf_counter()
text = open(sys.argv[1]).read()
blocks = re.findall(r"```python\\n(.*?)```", text, re.S)
open(sys.argv[2] + "/hev_model.py", "w").write(next(b for b in blocks if b.startswith("# hev_model.py")))
sys.path.insert(0, sys.argv[2])
ns = {"__name__": "cold_compile"}
exec(next(b for b in blocks if "problem = StepProblem(step=hev_step" in b), ns)
t1 = time.perf_counter()
sol = ns["solve"](ns["problem"].compiled(), ns["grids"])
print(time.perf_counter() - t1, t1 - t0, sol.cost)
"""

COLD_LAYERED = """
import sys, time
sys.path.insert(0, sys.argv[2])
t0 = time.perf_counter()
import numpy as np
from hevdp.dp import LayeredProblem, LayerGrid, StageGrids, solve
import toymodels2 as toy2
N = 3
U = np.array([-1.0, 0.0, 1.0])
p = LayeredProblem(model=toy2.MODEL, controls=U, controls2=np.array([0.0, 1.0]), shift=np.tile(-U / 16, (N, 1)),
                   params=toy2.params(), tables=np.zeros(1), layers=LayerGrid.between(0.0, 2.0, 1.0),
                   y_bounds=(0.0, 2.0), y0=0.0, exo=np.zeros((N, 1)), x0=0.5, x_bounds=(0.0, 1.0), x_final=None)
t1 = time.perf_counter()
sol = solve(p, StageGrids.full(0.0, 1.0, 1 / 16, N))
print(time.perf_counter() - t1, t1 - t0, sol.cost)
"""


def worker_compile(args) -> dict:
    """Cold first solves in fresh processes, each with an empty kernel cache of its own (the
    generated kernel modules and numba's cache of them; the model's own functions are compiled
    with the kernels)."""
    import tempfile

    out = {"load_before": os.getloadavg(), "calibration_s": [calibrate()]}
    for key, script, where in (("extending_model", COLD_HEV, ROOT / "docs" / "extending.md"),
                               ("layered_toy", COLD_LAYERED, ROOT / "tests")):
        with tempfile.TemporaryDirectory() as tmp:
            env = {**os.environ, "HEVDP_CACHE_DIR": str(Path(tmp) / "cache")}
            t = time.perf_counter()
            p = subprocess.run([sys.executable, "-c", script, str(where), tmp if key == "extending_model" else str(where)],
                               capture_output=True, text=True, env=env, cwd=tmp)
            wall = time.perf_counter() - t
            if p.returncode != 0:
                raise RuntimeError(f"cold compile {key} failed:\n{p.stderr[-3000:]}")
            solve_s, setup_s, cost = map(float, p.stdout.strip().splitlines()[-1].split())
            modules = list((Path(tmp) / "cache" / "kernels").glob("*.py"))
            out[key] = {"process_wall_s": wall, "first_solve_s": solve_s, "setup_s": setup_s, "cost": cost,
                        "kernel_module_lines": sum(len(m.read_text().splitlines()) for m in modules),
                        "announced": [ln for ln in p.stderr.splitlines() if ln.startswith("compil")]}
    out["load_after"] = os.getloadavg()
    out["wall_s"] = out["extending_model"]["first_solve_s"]
    out["fuel_l"] = float("nan")
    return out


def worker_sdp(args) -> dict:
    """SDP training on the causal scenario's grid: the stage-cost table and value iteration
    (kernels loaded first on a tiny problem, outside the timing)."""
    import numpy as np

    from hevdp.causal.case import make_case
    from hevdp.causal.optimum import Optimum
    from hevdp.causal.simulator import Stepper
    from hevdp.config.loader import load_scenario
    from hevdp.realtime import sdp

    ls = load_scenario(str(ROOT / "configs" / "causal.yaml"))
    cases = [make_case(ls.scenario, ls.base_dir, c) for c in SDP_TRAIN]
    optima = [Optimum(c) for c in cases]   # the charge-balance price s(0), outside the timing
    t = time.perf_counter()
    Stepper(cases[0])                      # loads the stage kernel
    V, pol, EV = np.zeros((1, 3)), np.zeros((1, 3), dtype=np.int64), np.zeros((1, 7))
    zero = np.zeros(1, dtype=np.int64)
    csr = (np.array([0, 1], dtype=np.int64), zero, np.ones(1))
    sdp.expectation(*csr, zero, np.zeros(1), *csr, V, np.ones(1), np.zeros(1), np.zeros(3), 2, np.zeros((1, 3)), EV)
    sdp.bellman(np.zeros((1, 1, 3)), EV, zero, np.zeros(1), zero, zero, 2, 1.0, V, pol)
    sdp.evaluate(np.zeros((1, 1, 3)), EV, zero, np.zeros(1), 2, 1.0, pol, V)
    warm = time.perf_counter() - t
    opts = sdp.SdpOptions(**SDP_OPTIONS)
    calib = [calibrate()]
    st = steal_s()
    load = os.getloadavg()
    t = time.perf_counter()
    p = sdp.train_sdp(cases, options=opts, optima=optima)
    wall = time.perf_counter() - t
    calib.append(calibrate())
    return {"wall_s": wall, "iteration_s": p.iteration_s, "table_s": p.training_s - p.iteration_s,
            "iterations": p.iterations, "evaluation_sweeps": p.evaluation_sweeps,
            "n_states": p.n_states, "n_soc": int(p.soc_grid.size), "n_controls": int(p.controls_A.size),
            "converged": p.converged, "change": p.change, "options": dict(SDP_OPTIONS),
            "steal_s": [steal_s() - st], "calibration_s": calib, "warmup_s": warm, "load_before": load,
            "load_after": os.getloadavg(), "fuel_l": float("nan"), "peak_rss_MB": peak_rss_MB()}
def worker_mpc(args) -> dict:
    import numpy as np

    import hevdp
    from hevdp.causal.case import make_case
    from hevdp.causal.simulator import Stepper
    from hevdp.realtime.mpc import MpcController

    ls = hevdp.load_scenario(str(ROOT / "configs" / "causal.yaml"))
    case = make_case(ls.scenario, ls.base_dir, args.cycle)
    calib = [calibrate()]
    out = {"horizons": {}}
    for H in MPC_HORIZONS_S:
        mpc = MpcController(H, "preview", equivalence_factor=2.5).bind(case)
        mpc.reset(case.context())
        st = Stepper(case, mpc.name)
        for _ in range(min(MPC_STEPS, case.n_steps) + 1):   # the first step loads the kernels: not counted
            st.apply(0, mpc.act(st.observe()))
        t = mpc.step_times_s[1:st.k]
        out["horizons"][str(H)] = {"steps": int(t.size), "soc_nodes": mpc.n, "mean_s": float(t.mean()),
                                   "median_s": float(np.median(t)), "p95_s": float(np.percentile(t, 95)),
                                   "max_s": float(t.max()), "total_s": float(t.sum())}
    calib.append(calibrate())
    h = out["horizons"]
    out.update(wall_s=sum(v["total_s"] for v in h.values()), calibration_s=calib, fuel_l=float("nan"),
               p95_max_s=max(v["p95_s"] for v in h.values()), dt_s=case.dt_s, load=os.getloadavg(),
               peak_rss_MB=peak_rss_MB())
    return out


WORKERS = {
    "mpc": worker_mpc,
    "thermal": lambda a: worker_study(a, "configs/thermal.yaml", [
        "sweep.study.thermal.resistance_model=[temperature]", "sweep.study.thermal.cop=[2]"]),
    "thermal_const": lambda a: worker_study(a, "configs/thermal.yaml", [
        "sweep.study.thermal.resistance_model=[constant]", "sweep.study.thermal.cop=[2]"]),
    "startstop": lambda a: worker_study(a, "configs/start_stop.yaml", ["sweep.study.start_stop.t_idle_min_s=[30]"]),
    "idp": worker_idp,
    "family": worker_family,
    "finest": lambda a: worker_full(a, 3.125e-5, 0.125),
    "numba_full": lambda a: worker_full(a, 1e-3, 0.5, a.repeat, a.numpy_final),
    "numpy_ref": worker_numpy,
    "startup": worker_startup,
    "codegen": worker_codegen,
    "general": worker_general,
    "sdp": worker_sdp,
    "compile": worker_compile,
}


# --------------------------------------------------------------------------- parent
def spawn(name: str, args, env: dict | None = None) -> dict:
    cmd = [sys.executable, str(Path(__file__).resolve()), "--worker", name, "--cycle", args.cycle,
           "--repeat", str(args.repeat), "--numpy-final", args.numpy_final]
    t = time.perf_counter()
    env = build_environ(getattr(args, "build", "native"), os.environ, env)
    p = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, env=env)
    outer = time.perf_counter() - t
    if p.returncode != 0:
        raise RuntimeError(f"worker {name} failed (exit {p.returncode}):\n{p.stderr[-3000:]}")
    res = json.loads(p.stdout.strip().splitlines()[-1])
    res["process_wall_s"] = outer
    return res


class Burners:
    """``n`` CPU-bound processes (a Python busy loop each) for the duration of a ``with`` block."""

    def __init__(self, n: int):
        self.n = n
        self.procs: list[subprocess.Popen] = []

    def __enter__(self):
        self.procs = [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(self.n)]
        time.sleep(0.5)   # let them be scheduled before the worker starts
        return self

    def __exit__(self, *exc):
        for p in self.procs:
            p.kill()
        for p in self.procs:
            p.wait()


def run_loaded(name: str, args, idle: dict, env: dict | None = None, repeat: int | None = None) -> dict:
    """The case beside 1, 2, ... competing processes: wall time and slowdown against ``idle``
    (``repeat``: timed repetitions if not the command line's)."""
    if repeat is not None:
        args = argparse.Namespace(**{**vars(args), "repeat": repeat})
    out = {}
    for n in args.load:
        print(f"[bench] {name} beside {n} CPU-bound process{'es' if n > 1 else ''}"
              f"{' (threads fixed)' if env else ''} ...", flush=True)
        with Burners(n):
            r = spawn(name, args, env)
        out[str(n)] = {"wall_s": r["wall_s"], "median_wall_s": r.get("median_wall_s", r["wall_s"]),
                       "walls_s": r.get("walls_s", [r["wall_s"]]), "fuel_l": r["fuel_l"],
                       "slowdown": r["wall_s"] / idle["wall_s"]}
    return out


def case_startup(args) -> dict:
    runs = [spawn("startup", args) for _ in range(2)]
    r = dict(runs[1])
    r["wall_s"] = r["process_wall_s"]
    r["first_process_wall_s"] = runs[0]["process_wall_s"]
    return r


def case_numpy(args) -> dict:
    eng = spawn("numba_full", args)
    ref = spawn("numpy_ref", args)
    return {
        "numba": eng, "numpy": ref,
        "speedup": ref["wall_s"] / eng["wall_s"],
        "fuel_diff_l": ref["fuel_l"] - eng["fuel_l"],
        "fuel_diff_rel": (ref["fuel_l"] - eng["fuel_l"]) / eng["fuel_l"],
    }


def machine() -> dict:
    info = {"python": platform.python_version(), "platform": platform.platform(),
            "nproc": os.cpu_count(), "NUMBA_NUM_THREADS_env": os.environ.get("NUMBA_NUM_THREADS")}
    try:
        for line in subprocess.run(["lscpu"], capture_output=True, text=True).stdout.splitlines():
            k, _, v = line.partition(":")
            if k.strip() in ("Model name", "CPU(s)", "Core(s) per socket", "Socket(s)", "Thread(s) per core"):
                info[k.strip()] = v.strip()
    except OSError:
        pass
    try:
        info["nproc"] = int(subprocess.run(["nproc"], capture_output=True, text=True).stdout)
    except (OSError, ValueError):
        pass
    import numba
    import numpy

    info.update(numba=numba.__version__, numpy=numpy.__version__,
                numba_threads=numba.config.NUMBA_NUM_THREADS)
    return info


def fmt_rate(x):
    return f"{x:.3g}" if x == x else "-"


def table(results: dict) -> str:
    rows = [("case", "wall s", "transitions", "trans/s", "peak RSS MB", "target", "result")]
    def ok(flag):
        return "PASS" if flag else "FAIL"
    if "idp" in results:
        r = results["idp"]
        rows.append(("idp (5 passes, dSOC 1e-3, dI 0.5 A)", f"{r['wall_s']:.2f} (med {r['median_wall_s']:.2f})", f"{r['transitions']:.3g}",
                     fmt_rate(r["transitions_per_s"]), f"{r['peak_rss_MB']:.0f}", TARGETS["idp"], ok(r["wall_s"] <= 10)))
    if "finest" in results:
        r = results["finest"]
        rows.append(("finest (dSOC 3.125e-5, dI 0.125 A)", f"{r['wall_s']:.1f}", f"{r['transitions']:.3g}",
                     fmt_rate(r["transitions_per_s"]), f"{r['peak_rss_MB']:.0f}", TARGETS["finest"],
                     ok(r["wall_s"] <= 600 and r["peak_rss_MB"] < 4096)))
    if "startup" in results:
        r = results["startup"]
        rows.append(("startup (2nd process, 10 stages)", f"{r['wall_s']:.2f}", "-", "-", f"{r['peak_rss_MB']:.0f}",
                     TARGETS["startup"], ok(r["wall_s"] < 2)))
    if "numpy" in results:
        e, n = results["numpy"]["numba"], results["numpy"]["numpy"]
        rows.append((f"engine, full grid 1e-3 / 0.5 A, {e['final_state']}", f"{e['wall_s']:.2f} (med {e['median_wall_s']:.2f})", f"{e['transitions']:.3g}",
                     fmt_rate(e["transitions_per_s"]), f"{e['peak_rss_MB']:.0f}", "-", "-"))
        rows.append((f"numpy ref, same ({n['final_state']}; all pairs)", f"{n['wall_s']:.2f}", f"{n['evaluated']:.3g}",
                     fmt_rate(n["evaluated_per_s"]), f"{n['peak_rss_MB']:.0f}", "-", "-"))
    if "family" in results:
        r = results["family"]
        rows.append((f"cost study's first pass, {r['members']} betas as a family (60 Ah; one by one {r['one_by_one_s']:.2f} s)",
                     f"{r['wall_s']:.2f} (med {r['median_wall_s']:.2f})", f"{r['transitions']:.3g}",
                     fmt_rate(r["transitions_per_s"]), f"{r['peak_rss_MB']:.0f}", TARGETS["family"],
                     ok(r["identical"] and r["wall_s"] < r["one_by_one_s"])))
    for key, label in (("thermal", "thermal case (R(theta), COP 2)"), ("thermal_const", "thermal case (constant R, COP 2)"),
                       ("startstop", "start/stop case, t_idle,min 30 s")):
        if key in results:
            r = results[key]
            rows.append((f"{label}, {r['iterations']} IDP passes, {r['n_layers']} layers", f"{r['wall_s']:.1f}",
                         f"{r['transitions']:.3g}", fmt_rate(r["transitions_per_s"]), f"{r['peak_rss_MB']:.0f}",
                         TARGETS[key], ok(r["wall_s"] <= 60)))
    if "general" in results:
        r = results["general"]
        for key in ("shift", "general"):
            g = r[key]
            rows.append((f"{key} engine, reference problem, full grid 1e-3 / 0.5 A", f"{g['wall_s']:.2f}",
                         f"{g['transitions']:.3g}", fmt_rate(g["transitions_per_s"]), f"{r['peak_rss_MB']:.0f}",
                         TARGETS["general"] if key == "general" else "-",
                         ok(abs(r["fuel_diff_rel"]) < 1e-9) if key == "general" else "-"))
    if "sdp" in results:
        r = results["sdp"]
        rows.append((f"sdp: {r['n_states']} Markov states x {r['n_soc']} SOC x {r['n_controls']} currents, "
                     f"{r['iterations']} Bellman + {r['evaluation_sweeps']} policy sweeps in {r['iteration_s']:.1f} s, "
                     f"table {r['table_s']:.1f} s",
                     f"{r['wall_s']:.1f}", "-", "-", f"{r['peak_rss_MB']:.0f}", TARGETS["sdp"],
                     ok(r["wall_s"] <= 60 and r["converged"])))
    if "mpc" in results:
        r = results["mpc"]
        for H, g in r["horizons"].items():
            rows.append((f"mpc step, preview H = {H} s ({g['soc_nodes']} SOC nodes), median / p95 ms",
                         f"{1e3 * g['median_s']:.1f} / {1e3 * g['p95_s']:.1f}", "-", "-", f"{r['peak_rss_MB']:.0f}",
                         TARGETS["mpc"], ok(g["p95_s"] < r["dt_s"])))
    if "compile" in results:
        r = results["compile"]
        for key, label in (("extending_model", "cold compile + solve, extending.md model (general kernel)"),
                           ("layered_toy", "cold compile + solve, layered engine, 2-state toy")):
            g = r[key]
            rows.append((label, f"{g['first_solve_s']:.1f}", "-", "-", "-",
                         TARGETS["compile"] if key == "extending_model" else "-",
                         ok(g["first_solve_s"] <= 60) if key == "extending_model" else "-"))
    w = [max(len(r[i]) for r in rows) for i in range(len(rows[0]))]
    lines = ["  ".join(c.ljust(w[i]) for i, c in enumerate(r)) for r in rows]
    lines.insert(1, "  ".join("-" * x for x in w))
    out = "\n".join(lines)
    if "general" in results:
        r = results["general"]
        out += (f"\ngeneral/shift time ratio {r['ratio']:.1f}x; fuel diff {r['fuel_diff_rel']:+.2e} (relative); "
                f"load average {r['load_before'][0]:.1f} before, {r['load_after'][0]:.1f} after")
    if "compile" in results:
        r = results["compile"]
        out += (f"\ncompile: load average {r['load_before'][0]:.1f} before, {r['load_after'][0]:.1f} after; kernel "
                f"module lines: extending model {r['extending_model']['kernel_module_lines']}, layered "
                f"{r['layered_toy']['kernel_module_lines']}")
    if "numpy" in results:
        r = results["numpy"]
        out += (f"\nnumpy/engine time ratio {r['speedup']:.1f}x; fuel engine {r['numba']['fuel_l']:.5f} l, "
                f"numpy {r['numpy']['fuel_l']:.5f} l, diff {r['fuel_diff_l']:+.5f} l ({100 * r['fuel_diff_rel']:+.3f} %)"
                f"; numpy in-range pairs {r['numpy']['in_range']:.3g} ({fmt_rate(r['numpy']['in_range_per_s'])}/s)")
    if "startup" in results:
        r = results["startup"]
        out += (f"\nstartup: first process {r['first_process_wall_s']:.2f} s; second: import {r['import_s']:.2f} s, "
                f"build {r['build_s']:.2f} s, solve {r['solve_s']:.2f} s (+ interpreter start)")
    cal = [f"{k} {min(v.get('calibration_s', [float('nan')])):.2f}" for k, v in results.items() if "calibration_s" in v]
    if "numpy" in results:
        cal += [f"numpy/{k} {min(results['numpy'][k]['calibration_s']):.2f}" for k in ("numba", "numpy")]
    if cal:
        out += "\ncalibration (s, lower = faster machine): " + ", ".join(cal)
    if "idp" in results:
        r = results["idp"]
        out += "\nidp passes (best run): " + ", ".join(f"{x:.2f}" for x in r["per_pass_s"]) + f" s; fuel {r['fuel_l']:.5f} l"
        out += "\nidp runs: " + ", ".join(f"{w:.1f} s (steal {st:.1f} s)" for w, st in zip(r["walls_s"], r["steal_s"]))
    return out


def load_table(results: dict) -> str:
    """Idle and loaded wall times per case with the slowdown targets."""
    loads = sorted({int(n) for r in results.values() for n in r.get("load", {})})
    if not loads:
        return ""
    head = ["case", "idle s"] + [f"beside {n}: s (x idle, target)" for n in loads] + ["result"]
    rows = [head]

    def row(label, idle, load, extra_ok=True):
        cells, good = [label, f"{idle['wall_s']:.2f}"], extra_ok
        for n in loads:
            r = load.get(str(n))
            if r is None:
                cells.append("-")
                continue
            t = LOAD_TARGETS.get(n)
            cells.append(f"{r['wall_s']:.2f} ({r['slowdown']:.2f}x, <= {t:g}x)" if t else f"{r['wall_s']:.2f} ({r['slowdown']:.2f}x)")
            good = good and (t is None or r["slowdown"] <= t)
        cells.append("PASS" if good else "FAIL")
        rows.append(cells)

    for key in LOADED:
        r = results.get(key)
        if r and r.get("load"):
            fixed = r.get("fixed")
            idle_ok = fixed is None or r["wall_s"] <= IDLE_NOISE * fixed["wall_s"]
            row(key, r, r["load"], idle_ok)
            if fixed:
                rows.append([f"{key}, threads fixed (before)", f"{fixed['wall_s']:.2f}"] +
                            [f"{fixed['load'][str(n)]['wall_s']:.2f} ({fixed['load'][str(n)]['slowdown']:.2f}x)"
                             if str(n) in fixed.get("load", {}) else "-" for n in loads] +
                            [f"idle adaptive/fixed {r['wall_s'] / fixed['wall_s']:.2f}"])
    w = [max(len(x[i]) for x in rows) for i in range(len(head))]
    lines = ["  ".join(c.ljust(w[i]) for i, c in enumerate(x)) for x in rows]
    lines.insert(1, "  ".join("-" * x for x in w))
    return "\n".join(lines)


def gauged(results: dict) -> dict:
    """Per case of one build (in CASES order; the numpy case: the engine's full-grid pass):
    (wall s, the worker's gauge s: the best of its ``calibrate`` runs, NaN for a case without)."""
    out = {}
    for key in CASES:
        r = results.get(key)
        if r is None:
            continue
        label = key
        if key == "numpy":
            r, label = r["numba"], "engine, full grid 1e-3 / 0.5 A"
        gauge = min(r["calibration_s"]) if r.get("calibration_s") else float("nan")
        out[label] = (r["wall_s"], gauge)
    return out


def describe_build(build: str) -> str:
    return ", ".join(f"{k}={v!r}" for k, v in BUILDS[build].items() if v is not None)


def gauge_table(by_build: dict) -> str:
    """Wall time and time / gauge of every case for each build (a gauge measured in the same
    worker: the figure to compare across machines), and the builds' ratio."""
    per = {b: gauged(r) for b, r in by_build.items()}
    labels = list(dict.fromkeys(lab for g in per.values() for lab in g))
    builds = list(per)
    head = ["case"] + [f"{b} {c}" for b in builds for c in ("s", "gauge s", "s/gauge")]
    ratio = "avx2" in per and "native" in per
    if ratio:
        head.append("avx2/native (s/gauge)")
    rows = [head]
    for lab in labels:
        cells = [lab]
        norm = {}
        for b in builds:
            wall, gauge = per[b].get(lab, (float("nan"), float("nan")))
            norm[b] = wall / gauge
            cells += [f"{wall:.2f}" if wall == wall else "-", f"{gauge:.3f}" if gauge == gauge else "-",
                      f"{norm[b]:.1f}" if norm[b] == norm[b] else "-"]
        if ratio:
            x = norm["avx2"] / norm["native"]
            cells.append(f"{x:.2f}" if x == x else "-")
        rows.append(cells)
    w = [max(len(x[i]) for x in rows) for i in range(len(head))]
    lines = ["  ".join(c.ljust(w[i]) for i, c in enumerate(x)) for x in rows]
    lines.insert(1, "  ".join("-" * x for x in w))
    return "\n".join(lines)


def parse_loads(text: str) -> list[int]:
    if text.strip().lower() in ("", "none", "0"):
        return []
    try:
        loads = sorted({int(x) for x in text.split(",")})
    except ValueError:
        raise SystemExit(f"--load {text!r}: give a comma-separated list of process counts, e.g. 1,2, or none")
    if any(n < 1 or n > 16 for n in loads):
        raise SystemExit(f"--load {text!r}: process counts must be between 1 and 16")
    return loads


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="skip the slow cases (finest grid)")
    ap.add_argument("--only", action="append", choices=CASES, metavar="NAME",
                    help=f"run only this case (repeatable): {', '.join(CASES)}")
    ap.add_argument("--cycle", default=CYCLE, help="cycle name (default braunschweig)")
    ap.add_argument("--repeat", type=int, default=3,
                    help="idp and the engine's full-grid pass: timed repetitions, best reported (default 3)")
    ap.add_argument("--numpy-final", choices=("soft", "free"), default="soft",
                    help=f"final state of the numpy comparison: soft cost {SOFT_WEIGHT:g}*(x-0.85)^2 or free")
    ap.add_argument("--load", default="1,2", type=parse_loads,
                    help="also run each timed case beside this many CPU-bound processes (comma list; "
                         "default 1,2; none: idle only)")
    ap.add_argument("--builds", default=",".join(BUILDS), type=parse_builds,
                    help="the kernel builds to run every case with (comma list of "
                         f"{', '.join(BUILDS)}; default all): native = compiled for this CPU, "
                         "avx2 = for a Zen 3 CPU (AVX2, no AVX-512)")
    ap.add_argument("--worker", choices=sorted(WORKERS), help=argparse.SUPPRESS)
    args = ap.parse_args(argv)

    if args.worker:
        res = WORKERS[args.worker](args)
        res.setdefault("codegen", codegen_identity())
        print(json.dumps(res))
        return 0

    names = list(args.only) if args.only else [c for c in CASES if not (args.quick and c in SLOW)]
    by_build = {b: {} for b in args.builds}
    for name in CASES:   # the builds of a case one after the other: compared in one window
        if name not in names:
            continue
        for build in args.builds:
            print(f"[bench] build {build}:", flush=True)
            by_build[build].update(run_cases([name], argparse.Namespace(**{**vars(args), "build": build})))
    for build, results in by_build.items():
        print(f"\nbuild {build}" + (f" ({describe_build(build)})" if describe_build(build) else ""))
        print(table(results))
        if args.load:
            print()
            print(load_table(results))
        for k, v in results.items():
            for sub in ([v] if k != "numpy" else [v["numba"], v["numpy"]]):
                if sub.get("engine_changed_during_run"):
                    print(f"WARNING: {build} {k}: the engine sources changed during the run (new kernel compiled); rerun")
    print()
    print(gauge_table(by_build))

    old = {}
    if OUT.exists():
        try:
            old = json.loads(OUT.read_text())
        except ValueError:
            old = {}
    builds = old.get("builds", {})
    stamp = time.strftime("%Y-%m-%dT%H:%M:%S")
    for build, results in by_build.items():
        cases = builds.get(build, {}).get("cases", {})
        for k, v in results.items():
            v["measured_at"] = stamp
            cases[k] = v
        builds[build] = {"env": BUILDS[build], "cases": cases}
    data = {"machine": machine(), "command": " ".join([Path(sys.executable).name, *sys.argv]),
            "cycle": args.cycle, "builds": builds}
    OUT.parent.mkdir(parents=True, exist_ok=True)
    OUT.write_text(json.dumps(data, indent=2))
    print(f"\nwrote {OUT.relative_to(ROOT)}")
    return 0


def run_cases(names: list[str], args) -> dict:
    """The cases ``names`` (idle, then under load) for the build ``args.build``."""
    results = {}
    for name in CASES:
        if name not in names:
            continue
        print(f"[bench] {name} ...", flush=True)
        if name == "startup":
            results[name] = case_startup(args)
        elif name == "numpy":
            results[name] = case_numpy(args)
        else:
            results[name] = spawn(name, args)
        if args.load and name in LOADED:
            results[name]["load"] = run_loaded(name, args, results[name])
            if name == "idp":   # the threading before hevdp.threads, in the same run
                print("[bench] idp, threads fixed ...", flush=True)
                fixed = spawn(name, args, {"HEVDP_THREADS": "fixed"})
                fixed["load"] = run_loaded(name, args, fixed, {"HEVDP_THREADS": "fixed"}, repeat=1)
                results[name]["fixed"] = fixed
    return results


if __name__ == "__main__":
    sys.exit(main())
