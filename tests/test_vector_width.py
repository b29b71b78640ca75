"""The vector width of the kernels (hevdp.vector_width): 512 bits on AVX-512 hosts."""

import os
import subprocess
import sys

import pytest

from hevdp.vector_width import FAST_GATHER, WIDE, features

AVX512 = "+64bit,+avx,+avx2,+avx512f,+avx512dq,+fma"
AVX2 = "+64bit,+avx,+avx2,-avx512f,+fma"


def test_wide_vectors_only_where_the_host_has_them():
    assert features(AVX512, None) == f"{AVX512},{WIDE}"
    assert features(AVX512, "512") == f"{AVX512},{WIDE}"
    assert features(AVX512, "256") is None                                  # LLVM's default, by request


def test_fast_gathers_where_the_host_has_avx2_and_no_avx512():
    for setting in (None, "512", "256"):                # nothing to widen: the gather tuning only
        assert features(AVX2, setting) == f"{AVX2},{FAST_GATHER}"
    assert features("+64bit,+sse4.2,-avx2,-avx512f", None) is None           # no AVX2: no gathers


def test_a_bad_setting_warns_and_keeps_the_default():
    with pytest.warns(RuntimeWarning, match="HEVDP_VECTOR_WIDTH='wide' ignored"):
        assert features(AVX512, "wide") == f"{AVX512},{WIDE}"


def _features_after_import(env: dict) -> str:
    code = "import hevdp, numba; print(numba.config.CPU_FEATURES)"
    e = {k: v for k, v in os.environ.items() if not k.startswith("NUMBA_CPU") and k != "HEVDP_VECTOR_WIDTH"}
    out = subprocess.run([sys.executable, "-c", code], env={**e, **env}, capture_output=True, text=True, check=True)
    return out.stdout.strip()


def test_the_users_own_numba_cpu_features_are_kept():
    assert _features_after_import({"NUMBA_CPU_FEATURES": "+avx2"}) == "+avx2"
    assert _features_after_import({"HEVDP_VECTOR_WIDTH": "256"}) == "None"


def _index_after_import(env: dict) -> str:
    code = "import hevdp; from hevdp.vehicles.series import dp_model; print(dp_model.INT32_INDEX)"
    e = {k: v for k, v in os.environ.items() if not k.startswith("NUMBA_CPU") and k != "HEVDP_VECTOR_WIDTH"}
    out = subprocess.run([sys.executable, "-c", code], env={**e, **env}, capture_output=True, text=True, check=True)
    return out.stdout.strip()


def test_the_series_models_table_index_follows_the_compile_target():
    """int32 where the target has no AVX-512DQ (its double <-> int64 vector conversions), uint64 where it has."""
    import llvmlite.binding as ll

    assert _index_after_import({"NUMBA_CPU_NAME": "znver3", "NUMBA_CPU_FEATURES": FAST_GATHER}) == "True"
    host_dq = "+avx512dq" in ll.get_host_cpu_features().flatten().split(",")
    assert _index_after_import({}) == str(not host_dq)
    assert _index_after_import({"NUMBA_CPU_FEATURES": "+avx2,+avx512f,+avx512dq"}) == "False"
