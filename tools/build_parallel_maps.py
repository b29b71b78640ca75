#!/usr/bin/env python
"""Build the engine map of the parallel-hybrid bus (``hevdp/models/data/engine_fuel_map.csv``,
``engine_max_torque.csv``) from the public ADVISOR raw data in ``hevdp/models/data/raw``.

The engine is ADVISOR's FC_CI205 (Detroit Diesel Series 50, 8.5 l, 205 kW, a transit-bus
engine), read and extended exactly as for the series bus's EGU (``tools/build_maps.py``,
class ``Engine``: ADVISOR's 650 rpm idle row, Willans-line extension to 0 Nm and to the
max-torque curve). The tables are at the source size (205 kW); the vehicle scales them to its
engine power by ADVISOR's ``fc_trq_scale`` rule at run time (docs/maps.md, section 5).

Usage::

    python tools/build_parallel_maps.py
"""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from build_maps import ADVISOR_COMMIT, ADVISOR_REPO, DATA, RPM, Engine, write_csv  # noqa: E402

SOURCE = [
    f"Source data: {ADVISOR_REPO}, data/fuel_converter/FC_CI205.m, commit {ADVISOR_COMMIT}",
    "  'Detroit Diesel Corp. Series 50 8.5 (205kW) Diesel Engine' (transit-bus engine); the file marks itself public",
    "  (fc_proprietary=0, 'non-proprietary'); no licence file in the repository. Raw values in hevdp/models/data/raw/advisor_FC_CI205_*.csv. Built by tools/build_parallel_maps.py.",
]


def main() -> None:
    eng = Engine()
    rows = [(n, t, f) for i, n in enumerate(eng.spd) for j, (t, f) in enumerate(zip(eng.trq, eng.fuel[i]))]
    write_csv(DATA / "engine_fuel_map.csv", [
        "Diesel engine fuel-rate map at the SOURCE size (205.1 kW): parallel-hybrid bus engine (docs/maps.md, section 5).",
        *SOURCE,
        "  Steps (as tools/build_maps.py Engine): fuel g/s = BSFC * P / 3600; ADVISOR's 650 rpm idle row = 1.05 x the BSFC",
        "  of the 1200 rpm row; Willans-line extension (fuel linear in torque per speed) to 0 Nm and to the max torque.",
        "  Scaling (ADVISOR fc_trq_scale): an engine of P_max = s * 205.1 kW has torque axis and fuel rate x s, speeds unchanged.",
        "Columns: speed_rpm (rpm), torque_Nm (N*m, crankshaft), fuel_g_per_s (g/s).",
    ], ["speed_rpm", "torque_Nm", "fuel_g_per_s"], rows, ["{:.0f}", "{:.3f}", "{:.5f}"])
    n = eng.env_n
    write_csv(DATA / "engine_max_torque.csv", [
        "Diesel engine full-load torque at the SOURCE size (205.1 kW), same engine and scaling as engine_fuel_map.csv.",
        *SOURCE,
        "  ADVISOR fc_max_trq = hp * 745.7 / omega (raw data hp vs speed; the 650 rpm idle point added by ADVISOR).",
        "  Between the points the POWER is interpolated linearly in speed (as tools/build_maps.py Engine.tmax).",
        "Columns: speed_rpm (rpm), max_torque_Nm (N*m).",
    ], ["speed_rpm", "max_torque_Nm"], zip(n, eng.env_t), ["{:.0f}", "{:.3f}"])
    p = eng.env_t * n * RPM
    print(f"engine: {eng.spd.size} x {eng.trq.size} map, P_max {p.max() / 1e3:.2f} kW, "
          f"min BSFC {eng.bsfc_min:.1f} g/kWh, fuel at 650 rpm / 0 Nm {eng.f0[0]:.4f} g/s")


if __name__ == "__main__":
    main()
