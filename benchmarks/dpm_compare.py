"""hevdp's engine against DPM on the same problem, the same nodes and the same machine.

DPM (Sundstrom and Guzzella's generic dynamic programming function for MATLAB, version 1.1.2,
Mozilla Public License 2.0; ETH Zurich, Institute for Dynamic Systems and Control) runs in GNU
Octave; it is not part of hevdp: point ``--dpm`` (or ``HEVDP_DPM_DIR``) at the folder holding
its ``dpm.m``. The problem is the reference one of ``configs/reference.yaml`` (Braunschweig,
SOC 0.85 -> 0.85 +- 2e-5, -120..480 A): one full-grid pass at the thesis grid (dSOC 1e-3,
dI 0.5 A: 1001 SOC nodes, 1201 currents, 1740 stages) and the forward simulation from 0.85.

* DPM: ``benchmarks/dpm/hevdp_series_bus.m`` is the series model of
  ``hevdp.vehicles.series.dp_model`` (``soc_features``, ``soc_cost``) in Octave, on the same
  tables and parameters (written by this script from the problem hevdp builds);
  ``BoundaryMethod = 'Line'`` (DPM's boundary lines, as hevdp's, thesis 4.1.2), ``FixedGrid =
  1`` (the nodes of the grid), MyInf 1e4. Its time is that of the ``dpm(...)`` call, backward
  pass and forward simulation, measured inside Octave.
* hevdp: ``hevdp.dp.solve`` on ``StageGrids.full`` of the same nodes, backward and forward, in
  a fresh process per build (``native``, ``avx2``: ``benchmarks/run.py``'s builds) and thread
  count (``NUMBA_NUM_THREADS``), kernels loaded from the cache after a warm-up; best of
  ``--repeat`` runs.

Both print the fuel of their optimum; they differ where the two solvers differ (DPM's boundary
lines come from a model inversion with its own tolerance, the cost of an infeasible pair is
MyInf, not inf). Each side records the single-thread gauge of ``benchmarks/run.py``.

    .venv/bin/python benchmarks/dpm_compare.py --dpm ~/dpm            # both builds, 1 and 2 threads
    .venv/bin/python benchmarks/dpm_compare.py --dpm ~/dpm --stages 120 --builds native --threads 1

Results: a table and ``benchmarks/out/dpm.json``.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import re
import shutil
import stat
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
import run as bench  # noqa: E402  (the problem, the builds and the gauge of make bench)

OUT = HERE / "out" / "dpm.json"
DSOC = 1e-3
DI_A = 0.5
MY_INF = 1e4   # DPM's cost of an infeasible pair (its default), l
SCALARS = ("r", "egu_max", "fuel_inv_dp", "imax_dis", "imax_ch", "umin", "uocmax", "dt", "beta", "fuel_zero",
           "surplus")   # hevdp.vehicles.series.dp_model.SeriesParams, in run_dpm.m's order


def problem(cycle: str, stages: int | None):
    """The reference problem at dI 0.5 A, cut to its first ``stages`` stages (the final band
    kept where it is reachable, else a free final state: ``run.short_problem``)."""
    prob = bench.build_problem(cycle, DI_A)
    return prob if not stages or stages >= prob.n_stages else bench.short_problem(prob, stages)


def _trusted(path: Path) -> None:
    """DPM's code runs in Octave: refuse a file or folder another user can write."""
    for p in (path, path.parent):
        st = p.stat()
        if st.st_uid not in (0, os.getuid()) or st.st_mode & (stat.S_IWGRP | stat.S_IWOTH):
            raise SystemExit(f"{p} can be written by another user: DPM's code is not run from there "
                             f"(chmod go-w, or copy it into a folder of your own)")


def dpm_file(folder: str | None) -> Path:
    if not folder:
        raise SystemExit("give DPM's folder: --dpm DIR or HEVDP_DPM_DIR (the folder holding dpm.m, "
                         "DPM 1.1.2, ETH Zurich IDSC, MPL 2.0)")
    f = Path(folder).expanduser().resolve() / "dpm.m"
    if not f.is_file():
        raise SystemExit(f"{f}: no such file (--dpm is the folder holding DPM's dpm.m)")
    _trusted(f)
    if shutil.which("octave-cli") is None:
        raise SystemExit("octave-cli not found: install GNU Octave (Debian: apt-get install octave)")
    return f


def export(prob, folder: Path) -> dict:
    """The problem's tables, exogenous inputs and scalars as text files for run_dpm.m (every
    float with 17 significant digits: the same doubles in Octave)."""
    import numpy as np

    P, T = prob.params, prob.tables
    lo, hi = prob.x_bounds
    nx = int(round((hi - lo) / DSOC)) + 1
    U = np.asarray(prob.controls, dtype=float)
    step = np.diff(U)
    if not np.allclose(step, step[0], rtol=0, atol=1e-9):
        raise SystemExit("DPM needs a uniform current grid")
    S = np.asarray(prob.shift)[0]
    capacity_Ah = float(-U[-1] * P.dt / (3600.0 * S[-1]))   # S = -I dt / (3600 C), battery.soc_increment
    if prob.x_final is None:
        xf = (lo, hi)
    else:
        xf = (max(prob.x_final - prob.x_final_tol, lo), min(prob.x_final + prob.x_final_tol, hi))
    values = [float(getattr(P, k)) for k in SCALARS] + [capacity_Ah, lo, hi, nx, float(U[0]), float(U[-1]), U.size,
                                                         float(prob.x0), xf[0], xf[1], MY_INF]
    np.savetxt(folder / "scalars.txt", np.asarray(values), fmt="%.17g")
    np.savetxt(folder / "ocv.txt", np.asarray(T.ocv, dtype=float), fmt="%.17g")
    np.savetxt(folder / "fuel.txt", np.asarray(T.fuel, dtype=float), fmt="%.17g")
    np.savetxt(folder / "exo.txt", np.asarray(prob.exo, dtype=float)[:, :2], fmt="%.17g")
    return {"nx": nx, "nu": int(U.size), "n_stages": int(prob.n_stages), "final_band": list(xf)}


def run_dpm(args, f: Path) -> dict:
    prob = problem(args.cycle, args.stages)
    with tempfile.TemporaryDirectory(prefix="hevdp-dpm-") as tmp:   # private (0700)
        shape = export(prob, Path(tmp))
        code = f"addpath('{f.parent}'); addpath('{HERE / 'dpm'}'); run_dpm('{tmp}');"
        gauge = [bench.calibrate()]
        t = time.perf_counter()
        p = subprocess.run(["octave-cli", "--norc", "--quiet", "--no-history", "--eval", code],
                           capture_output=True, text=True, env={**os.environ, "OMP_NUM_THREADS": "1"})
        outer = time.perf_counter() - t
        gauge.append(bench.calibrate())
    if p.returncode != 0:
        raise SystemExit(f"DPM failed in Octave (exit {p.returncode}):\n{p.stderr[-3000:]}")
    res = json.loads(p.stdout.strip().splitlines()[-1])
    res.update(shape, process_wall_s=outer, calibration_s=gauge,
               dpm_sha256=hashlib.sha256(f.read_bytes()).hexdigest(),
               dpm_version=dpm_version(f.read_text(errors="replace")))
    return res


def dpm_version(source: str) -> str:
    """DPM's version: the last entry of its changelog (``v.1.1.2 (19-Juni-2013) ...``; the
    first line of 1.1.2 still says 1.1.1), else its first line's."""
    found = re.findall(r"^%\s*v\.(\d+\.\d+\.\d+)", source, flags=re.M)
    if found:
        return found[-1]
    m = re.search(r"version (\d+\.\d+\.\d+)", source)
    return m.group(1) if m else "unknown"


def worker_engine(args) -> dict:
    from hevdp.dp import StageGrids, solve

    prob = problem(args.cycle, args.stages)
    warm = bench.warm_up(prob)
    lo, hi = prob.x_bounds
    grids = StageGrids.full(lo, hi, DSOC, prob.n_stages)
    gauge = [bench.calibrate()]
    walls = []
    for _ in range(max(1, args.repeat)):
        t = time.perf_counter()
        sol = solve(prob, grids)
        walls.append(time.perf_counter() - t)
    gauge.append(bench.calibrate())
    import numba
    return {"wall_s": min(walls), "walls_s": walls, "fuel_l": float(sol.cost), "x_final": float(sol.x[-1]),
            "transitions": int(sol.transitions), "calibration_s": gauge, "warmup_s": warm,
            "threads": numba.get_num_threads(), "codegen": bench.codegen_identity(), "nx": grids.n}


def spawn_engine(args, build: str, threads: int) -> dict:
    cmd = [sys.executable, str(Path(__file__).resolve()), "--worker", "--cycle", args.cycle,
           "--repeat", str(args.repeat), "--stages", str(args.stages or 0)]
    env = bench.build_environ(build, os.environ, {"NUMBA_NUM_THREADS": str(threads), "HEVDP_THREADS": "fixed"})
    p = subprocess.run(cmd, cwd=bench.ROOT, capture_output=True, text=True, env=env)
    if p.returncode != 0:
        raise SystemExit(f"engine worker ({build}, {threads} threads) failed (exit {p.returncode}):\n{p.stderr[-3000:]}")
    return json.loads(p.stdout.strip().splitlines()[-1])


def table(dpm: dict, engine: dict) -> str:
    g_dpm = min(dpm["calibration_s"])
    rows = [("solver", "wall s", "gauge s", "s / gauge", "fuel l", "final SOC", "DPM / this")]
    rows.append((f"DPM {dpm['dpm_version']} (Octave {dpm['octave']})", f"{dpm['wall_s']:.2f}", f"{g_dpm:.3f}",
                 f"{dpm['wall_s'] / g_dpm:.0f}", f"{dpm['fuel_l']:.5f}", f"{dpm['x_final']:.6f}", "1"))
    for key, r in engine.items():
        g = min(r["calibration_s"])
        rows.append((f"hevdp {key}", f"{r['wall_s']:.3f}", f"{g:.3f}", f"{r['wall_s'] / g:.1f}", f"{r['fuel_l']:.5f}",
                     f"{r['x_final']:.6f}", f"{dpm['wall_s'] / r['wall_s']:.0f}x"))
    w = [max(len(x[i]) for x in rows) for i in range(len(rows[0]))]
    lines = ["  ".join(c.ljust(w[i]) for i, c in enumerate(x)) for x in rows]
    lines.insert(1, "  ".join("-" * x for x in w))
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--dpm", default=os.environ.get("HEVDP_DPM_DIR"), help="folder holding DPM's dpm.m")
    ap.add_argument("--cycle", default=bench.CYCLE)
    ap.add_argument("--stages", type=int, default=0, help="only the cycle's first N stages (default: all)")
    ap.add_argument("--builds", default=",".join(bench.BUILDS), type=bench.parse_builds)
    ap.add_argument("--threads", default="1,2", help="hevdp's kernel threads, comma list (default 1,2)")
    ap.add_argument("--repeat", type=int, default=3, help="hevdp's timed runs, best reported (default 3)")
    ap.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.worker:
        print(json.dumps(worker_engine(args)))
        return 0
    try:
        threads = sorted({int(x) for x in args.threads.split(",")})
    except ValueError:
        raise SystemExit(f"--threads {args.threads!r}: a comma list of thread counts, e.g. 1,2")
    f = dpm_file(args.dpm)
    engine = {}
    for build in args.builds:
        for n in threads:
            print(f"[dpm] hevdp, build {build}, {n} thread{'s' if n > 1 else ''} ...", flush=True)
            engine[f"{build}, {n} thread{'s' if n > 1 else ''}"] = spawn_engine(args, build, n)
    print("[dpm] DPM in Octave (minutes on the full cycle) ...", flush=True)
    dpm = run_dpm(args, f)
    print()
    print(table(dpm, engine))
    OUT.parent.mkdir(parents=True, exist_ok=True)
    doc = {"measured_at": time.strftime("%Y-%m-%dT%H:%M:%S"), "cycle": args.cycle, "stages": dpm["n_stages"],
           "machine": bench.machine(), "dpm": dpm, "hevdp": engine}
    tmp = OUT.with_name(f".{OUT.name}.tmp{os.getpid()}")
    tmp.write_text(json.dumps(doc, indent=1))
    os.replace(tmp, OUT)
    print(f"\nwritten: {OUT.relative_to(bench.ROOT)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
