"""The DP optimum of a causal case and the fair comparison of a controller with it
(docs/causal.md): fuel_corrected = fuel + F*(SOC_0) - F*(SOC_N), F*(x) the DP optimum to the
final SOC x (one full-grid DP pass per SOC_N, both terms alike), and the gap in %.

With a cache folder, the optimum and every F*(x) computed are stored there, keyed by the
resolved problem (every array and number of the DP problem, the solver settings, the model's
source and hevdp's version): a second benchmark of the same (vehicle, cycle, grid) reads them
instead of solving. The files are data only (``.npz`` read without pickles, ``.parquet``),
written atomically."""

from __future__ import annotations

import hashlib
import json
import zipfile
from pathlib import Path

import numpy as np

from ..errors import InfeasibleError
from ..io.text import atomic_path
from .case import CausalCase, engine_starts, source_power_signal_W
from .strategies import Simulation, battery_energy_J, dp_equivalence_factor

FIELDS = ("x", "control", "control_index", "stage_cost", "s_dp")
SCALARS = ("fuel_L", "runtime_s", "s_initial", "n_engine_starts")


def _digest(h, value) -> None:
    if isinstance(value, np.ndarray):
        a = np.ascontiguousarray(value)
        h.update(f"{a.dtype.str}{a.shape}".encode())
        h.update(a.tobytes())
    elif isinstance(value, tuple):   # NamedTuples of floats and arrays
        h.update(f"{type(value).__name__}{len(value)}".encode())
        for v in value:
            _digest(h, v)
    else:
        h.update(repr(value).encode())


def problem_key(case: CausalCase) -> str:
    """Hash of the resolved problem: its arrays and numbers, the solver settings, the source
    of the model's module and hevdp's version."""
    from importlib.util import find_spec

    from ..version import __version__

    p = case.problem
    h = hashlib.sha256()
    for v in (p.controls, np.asarray(p.shift), p.exo, p.params, p.tables, float(p.x0), tuple(map(float, p.x_bounds)),
              p.x_final, p.x_final_tol, p.terminal_weight, p.control_range, case.architecture.name, __version__,
              json.dumps(case.scenario.solver.model_dump(mode="json"), sort_keys=True)):
        _digest(h, v)
    spec = find_spec(p.model.cost.py_func.__module__)
    h.update(Path(spec.origin).read_bytes())
    return h.hexdigest()[:24]


class Optimum:
    """The DP optimum of a case (the scenario's solver settings: IDP or DP) and the SOC
    correction F*(SOC_0) - F*(SOC_N), both terms by one full-grid DP pass (the scenario's
    soc_step, the first IDP pass), so that their grid errors largely cancel.

    ``price``: also the DP's equivalence factor along the optimum (eq. 3.42, one more backward
    pass): ``s_dp`` per stage and ``s_initial``, the price of SOC_0 (the linear correction).
    ``cache``: a folder for the optimum and the corrections (None: memory only)."""

    def __init__(self, case: CausalCase, cache: Path | None = None, price: bool = True):
        self.case = case
        self.sc = case.scenario
        self.target = float(case.problem.x_final)
        self._at: dict[float, float] = {}
        self.result = None
        self.folder = None if cache is None else Path(cache) / problem_key(case)
        if self.folder is not None and self._load():
            return
        self.result = _solve(self.sc, case.problem)
        fin = self.result.final
        self.signals = case.evaluate(fin.x, fin.control)
        self.x, self.control, self.control_index = fin.x, fin.control, fin.control_index
        self.stage_cost = fin.stage_cost
        self.fuel_L = case.fuel_L(self.signals)
        self.runtime_s = self.result.runtime_s
        self.n_engine_starts = engine_starts(source_power_signal_W(self.signals))
        self.s_dp, self.s_initial = np.full(case.n_steps, np.nan), float("nan")
        if price:
            sdp = dp_equivalence_factor(case.problem, case.vehicle, fin.grids, fin.x)
            self.s_dp, self.s_initial = sdp["s"], float(sdp["s_initial"])
        if self.folder is not None:
            self._store()

    # ---- cache
    def _load(self) -> bool:
        import pandas as pd

        f = self.folder / "optimum.npz"
        if not f.is_file():
            return False
        try:
            with np.load(f, allow_pickle=False) as z:
                for name in FIELDS:
                    setattr(self, name, z[name])
                for name in SCALARS:
                    setattr(self, name, float(z[name]))
        except (OSError, ValueError, KeyError, zipfile.BadZipFile):   # damaged: solved again, rewritten
            return False
        if self.x.shape != (self.case.n_steps + 1,):
            return False
        self.n_engine_starts = int(self.n_engine_starts)
        self.signals = self.case.evaluate(self.x, self.control)
        c = self.folder / "corrections.parquet"
        if c.is_file():
            try:
                t = pd.read_parquet(c)
                self._at = dict(zip(t["soc_final"].astype(float), t["fuel_L"].astype(float)))
            except (OSError, ValueError, KeyError):
                self._at = {}
        return True

    def _store(self) -> None:
        arrays = {n: np.asarray(getattr(self, n)) for n in FIELDS} | {n: np.asarray(float(getattr(self, n)))
                                                                      for n in SCALARS}
        with atomic_path(self.folder / "optimum.npz") as tmp:
            _savez(tmp, arrays)

    def _store_corrections(self) -> None:
        import pandas as pd

        if self.folder is None:
            return
        t = pd.DataFrame({"soc_final": list(self._at), "fuel_L": list(self._at.values())})
        with atomic_path(self.folder / "corrections.parquet") as tmp:
            t.to_parquet(tmp, index=False)

    @property
    def cached(self) -> bool:
        """True when the optimum was read from the cache (not solved in this process)."""
        return self.result is None

    # ---- correction
    def _one_pass(self, soc_final: float) -> float:
        key = round(soc_final, 9)
        if key not in self._at:
            fin = _solve(self.sc, self.case.problem_to(soc_final), method="dp").final
            self._at[key] = self.case.fuel_L(self.case.evaluate(fin.x, fin.control))
            self._store_corrections()
        return self._at[key]

    def correction(self, soc_final: float) -> float:
        """F*(SOC_0) - F*(soc_final): the fuel the optimum needs to end at its target instead
        of soc_final (0 within the final band)."""
        if abs(soc_final - self.target) <= self.sc.solver.soc_final_tolerance:
            return 0.0
        return self._one_pass(self.target) - self._one_pass(soc_final)

    def linear_corrected(self, fuel_L: float, soc_final: float) -> float:
        """fuel - s(0) (E_BAT(SOC_N) - E_BAT(SOC_0)) / (rho H_LV): the linear correction with
        the DP's price of SOC_0 (eq. 3.42 at stage 0)."""
        from .case import fuel_power_per_L

        v = self.case.vehicle
        dE = float(np.diff(battery_energy_J(v, np.array([self.case.problem.x0, soc_final])))[0])
        return fuel_L - self.s_initial * dE / fuel_power_per_L(v)

    def row(self, sim: Simulation) -> tuple[dict, object]:
        """The gap-to-optimum columns of a controller's run, and its signals."""
        sig = self.case.evaluate(sim.x, sim.control)
        fuel = self.case.fuel_L(sig)
        soc_n = sim.soc_final
        method = "none (SOC_N within the DP's final band)"
        try:
            corrected = fuel + self.correction(soc_n)
            if abs(soc_n - self.target) > self.sc.solver.soc_final_tolerance:
                method = "dp: fuel + F*(SOC_0) - F*(SOC_N), one full-grid pass each"
        except InfeasibleError as exc:  # the DP to SOC_N failed on its grids: fall back, say so
            corrected = float("nan")
            method = f"dp failed ({str(exc).splitlines()[0]})"
        linear = self.linear_corrected(fuel, soc_n)
        if not np.isfinite(corrected):
            corrected, method = linear, method + "; linear correction used"
        duration = self.case.n_steps * self.case.dt_s
        return {"cycle": self.case.name, "fuel_L": fuel, "fuel_corrected_L": corrected,
                "gap_to_optimum_pct": 100.0 * (corrected - self.fuel_L) / self.fuel_L, "soc_final": soc_n,
                "n_engine_starts": engine_starts(source_power_signal_W(sig)), "runtime_s": sim.runtime_s,
                "real_time_factor": duration / max(sim.runtime_s, 1e-12), "correction_method": method,
                "fuel_corrected_linear_L": linear, "gap_linear_pct": 100.0 * (linear - self.fuel_L) / self.fuel_L}, sig


def _savez(tmp: Path, arrays: dict) -> None:
    with open(tmp, "wb") as fh:
        np.savez(fh, **arrays)


def _solve(sc, problem, method=None):
    from ..vehicles.case import run_solver

    return run_solver(sc, problem, method=method)
