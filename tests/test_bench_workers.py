"""The benchmark workers' short problems (``benchmarks/run.py``): every worker first solves a
10-stage cut of its problem, so a cut that misses a per-stage field breaks ``make bench``
before it measures anything (found: the cut dropped the one-state problem's window range
function, added later, and every one-state case failed). And the builds (``--builds``): each
worker gets the environment of its build, so that the AVX2 build really compiles for a CPU
without AVX-512 whatever the caller's environment holds; the gauge table reports time / gauge
per build."""

from __future__ import annotations

import argparse

import numpy as np
import pytest

from hevdp.vector_width import FAST_GATHER


def test_short_problem_solves_with_the_final_band(bench):
    from hevdp.dp import StageGrids, solve

    prob = bench.build_problem()
    p = bench.short_problem(prob, stages=10)
    assert p.n_stages == 10 and p.shift.shape[0] == 10 and p.exo.shape[0] == 10
    lo, hi = p.x_bounds
    sol = solve(p, StageGrids.full(lo, hi, 1e-3, p.n_stages))
    assert np.isfinite(sol.cost) and sol.x.shape == (11,)
    assert bench.warm_up(prob) > 0.0


def test_startup_worker_runs(bench):
    res = bench.worker_startup(argparse.Namespace(cycle=bench.CYCLE))
    assert np.isfinite(res["fuel_l"]) and res["fuel_l"] > 0.0
    assert res["inner_s"] >= res["solve_s"] > 0.0


def test_family_problems_are_a_family_and_so_is_their_cut(bench):
    """The family worker's problems (the cost study's betas) and their 10-stage warm-up cut
    share their first pass; a cut that lost the family would fail before measuring."""
    from hevdp.dp import first_pass_family
    from hevdp.dp.onestate import family_of

    probs, dx = bench.family_problems()
    assert len(probs) == 8 and family_of(probs)
    assert first_pass_family([bench.short_problem(p) for p in probs], dx) is not None


def test_build_environ_sets_and_clears_the_cpu_settings(bench):
    caller = {"PATH": "/bin", "NUMBA_CPU_NAME": "skylake", "NUMBA_CPU_FEATURES": "+avx2",
              "HEVDP_VECTOR_WIDTH": "512"}
    native = bench.build_environ("native", caller, {"HEVDP_THREADS": "fixed"})
    assert native == {"PATH": "/bin", "HEVDP_THREADS": "fixed"}
    avx2 = bench.build_environ("avx2", caller)
    assert avx2["NUMBA_CPU_NAME"] == "znver3" and avx2["NUMBA_CPU_FEATURES"] == FAST_GATHER
    assert avx2["HEVDP_VECTOR_WIDTH"] == "256" and avx2["PATH"] == "/bin"
    assert caller["NUMBA_CPU_NAME"] == "skylake"   # the caller's own is left alone


def test_parse_builds(bench):
    assert bench.parse_builds("native,avx2") == ["native", "avx2"]
    assert bench.parse_builds(" avx2 ,avx2") == ["avx2"]
    for bad in ("", "avx512", "native,sse"):
        with pytest.raises(SystemExit, match="--builds"):
            bench.parse_builds(bad)


@pytest.mark.parametrize("build", ["native", "avx2"])
def test_worker_compiles_for_its_build(bench, build, monkeypatch):
    """A worker spawned for a build reports the CPU its numba compiles for (its cache key)."""
    import llvmlite.binding as ll

    monkeypatch.setenv("NUMBA_CPU_NAME", "generic")   # the caller's setting must not leak in
    args = argparse.Namespace(cycle=bench.CYCLE, repeat=1, numpy_final="soft", build=build)
    ident = bench.spawn("codegen", args)
    if build == "avx2":
        assert ident["cpu_name"] == "znver3" and ident["cpu_features"] == FAST_GATHER   # as hevdp on a Zen 3
        assert ident["HEVDP_VECTOR_WIDTH"] == "256"
    else:
        assert ident["cpu_name"] == ll.get_host_cpu_name()
        host = ll.get_host_cpu_features().flatten()
        assert ident["avx512f"] == ("+avx512f" in host.split(","))


def test_gauge_table_has_time_and_time_per_gauge_for_each_build(bench):
    def idp(wall, gauges):
        return {"idp": {"wall_s": wall, "calibration_s": gauges},
                "numpy": {"numba": {"wall_s": wall / 4, "calibration_s": gauges}, "numpy": {}}}

    out = bench.gauge_table({"native": idp(2.0, [0.12, 0.1]), "avx2": idp(6.0, [0.1, 0.15])})
    head, _, row, full = out.splitlines()
    cols = head.split()
    assert cols[:4] == ["case", "native", "s", "native"] and "avx2/native" in head
    assert row.split() == ["idp", "2.00", "0.100", "20.0", "6.00", "0.100", "60.0", "3.00"]
    assert full.split()[-7:] == ["0.50", "0.100", "5.0", "1.50", "0.100", "15.0", "3.00"]
    one = bench.gauge_table({"avx2": idp(6.0, [0.1])})
    assert "avx2/native" not in one and "native" not in one
