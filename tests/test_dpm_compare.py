"""The DPM comparison of the benchmarks (benchmarks/dpm_compare.py): the problem it hands to
Octave is hevdp's, its Octave model is hevdp's stage cost, and DPM's code is not run from a
folder another user can write. The model test needs GNU Octave (not DPM)."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "benchmarks"))
import dpm_compare as dc  # noqa: E402
import numpy_reference as ref  # noqa: E402


@pytest.fixture(scope="module")
def prob():
    return dc.problem("braunschweig", 0)


def test_the_exported_problem_is_hevdps(prob, tmp_path):
    """The scalars in run_dpm.m's order, the tables and the demand to the last digit; the
    capacity read back from the SOC shift is the scenario's."""
    from hevdp.config.loader import load_scenario

    shape = dc.export(prob, tmp_path)
    s = np.loadtxt(tmp_path / "scalars.txt")
    names = list(dc.SCALARS) + ["capacity_Ah", "x_lo", "x_hi", "nx", "u_lo", "u_hi", "nu", "x0", "xf_lo", "xf_hi",
                                "my_inf"]
    v = dict(zip(names, s))
    assert s.size == len(names)
    assert all(v[k] == float(getattr(prob.params, k)) for k in dc.SCALARS)
    ls = load_scenario(str(ROOT / "configs" / "reference.yaml"))
    assert v["capacity_Ah"] == pytest.approx(ls.scenario.vehicle.battery.capacity_Ah, rel=1e-12)
    assert (v["nx"], v["nu"], v["u_lo"], v["u_hi"]) == (1001, 1201, -120.0, 480.0)
    assert (v["xf_lo"], v["xf_hi"]) == pytest.approx((0.85 - 2e-5, 0.85 + 2e-5), abs=1e-15)
    assert np.array_equal(np.loadtxt(tmp_path / "fuel.txt"), prob.tables.fuel)
    assert np.array_equal(np.loadtxt(tmp_path / "ocv.txt"), prob.tables.ocv)
    assert np.array_equal(np.loadtxt(tmp_path / "exo.txt"), np.asarray(prob.exo)[:, :2])
    assert shape["n_stages"] == prob.n_stages == 1740


def test_dpm_is_not_run_from_a_folder_others_can_write(tmp_path):
    with pytest.raises(SystemExit, match="give DPM's folder"):
        dc.dpm_file(None)
    with pytest.raises(SystemExit, match="no such file"):
        dc.dpm_file(str(tmp_path))
    (tmp_path / "dpm.m").write_text("function dpm\n")
    tmp_path.chmod(0o777)
    try:
        with pytest.raises(SystemExit, match="can be written by another user"):
            dc.dpm_file(str(tmp_path))
    finally:
        tmp_path.chmod(0o755)


def test_dpm_version_is_its_changelogs_last_entry():
    head = "function varargout = dpm(varargin)\n%DPM Dynamic Programming using Matrix operations version 1.1.1\n"
    log = "%   v.1.1.1 (11-Oc-2012) fixed error handling\n%   v.1.1.2 (19-Juni-2013) added licence agreement header\n"
    assert dc.dpm_version(head + log) == "1.1.2"
    assert dc.dpm_version(head) == "1.1.1"


@pytest.mark.skipif(shutil.which("octave-cli") is None, reason="GNU Octave is not installed")
def test_the_octave_model_is_hevdps_stage_cost(prob, tmp_path):
    """hevdp_series_bus.m against the NumPy transcription of soc_cost (itself tested against
    the numba model, test_numpy_reference.py) on random SOCs and currents of one stage, in
    both shapes DPM calls it with (a grid; a row, as its boundary lines do): the same
    infeasible pairs, the same fuel, the same next SOC."""
    dc.export(prob, tmp_path)
    rng = np.random.default_rng(5)
    x = rng.uniform(0.0, 1.0, 30)
    u = np.sort(rng.uniform(-150.0, 500.0, 50))
    k = int(np.argmax(np.asarray(prob.exo)[:, 0]))   # a stage with a high demand: every limit is met
    w = np.asarray(prob.exo)[k]
    np.savetxt(tmp_path / "x.txt", x, fmt="%.17g")
    np.savetxt(tmp_path / "u.txt", u, fmt="%.17g")
    code = (f"addpath('{ROOT / 'benchmarks' / 'dpm'}'); d = '{tmp_path}'; [par, v] = hevdp_problem(d);"
            "x = load(fullfile(d, 'x.txt')); u = load(fullfile(d, 'u.txt'));"
            f"inp.W{{1}} = {float(w[0])!r}; inp.W{{2}} = {float(w[1])!r}; inp.Ts = v.dt;"
            "[inp.X{1}, inp.U{1}] = ndgrid(x, u); [X, C, I] = hevdp_series_bus(inp, par);"
            "inp.X{1} = x(1) * ones(1, numel(u)); inp.U{1} = u'; [X1, C1, I1] = hevdp_series_bus(inp, par);"
            "printf('%.17g ', C{1}(:)); printf('\\n'); printf('%d ', I(:)); printf('\\n'); printf('%.17g ', X{1}(:));"
            "printf('\\n'); printf('%.17g ', C1{1}(:)); printf('\\n'); printf('%d ', I1(:)); printf('\\n');")
    r = subprocess.run(["octave-cli", "--norc", "--quiet", "--eval", code], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr[-2000:]
    lines = r.stdout.strip().splitlines()
    C, I, X, C1, I1 = (np.array(line.split(), dtype=float) for line in lines[-5:])
    shape = (x.size, u.size)
    C, I, X = (a.reshape(shape, order="F") for a in (C, I, X))
    P, T = prob.params, prob.tables
    want = ref.stage_cost(*ref.features(x, P, T), u, w, P, T)
    feasible = np.isfinite(want)
    assert 0 < feasible.sum() < feasible.size   # both kinds of pairs are checked
    assert np.array_equal(I == 0, feasible)
    assert np.allclose(C[feasible], want[feasible], rtol=1e-12, atol=0)
    S = -u * P.dt / (3600.0 * np.loadtxt(tmp_path / "scalars.txt")[11])
    assert np.allclose(X, x[:, None] + S[None, :], rtol=0, atol=1e-15)
    assert np.array_equal(I1 == 0, feasible[0]) and np.allclose(C1[feasible[0]], want[0][feasible[0]], rtol=1e-12, atol=0)
