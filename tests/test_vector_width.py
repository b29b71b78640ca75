"""The vector width of the kernels (hevdp.vector_width): 512 bits on AVX-512 hosts."""

import functools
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


@functools.lru_cache(maxsize=None)
def _after_import(**env: str) -> tuple[str, str]:
    """numba's CPU features and the series model's INT32_INDEX in a fresh process with ``env``."""
    code = ("import hevdp, numba; from hevdp.vehicles.series import dp_model; "
            "print(numba.config.CPU_FEATURES, dp_model.INT32_INDEX)")
    e = {k: v for k, v in os.environ.items() if not k.startswith("NUMBA_CPU") and k != "HEVDP_VECTOR_WIDTH"}
    out = subprocess.run([sys.executable, "-c", code], env={**e, **env}, capture_output=True, text=True, check=True)
    feats, index = out.stdout.split()
    return feats, index


def test_the_users_own_numba_cpu_features_are_kept():
    import llvmlite.binding as ll

    assert _after_import(NUMBA_CPU_FEATURES="+avx2")[0] == "+avx2"
    host = ll.get_host_cpu_features().flatten()   # AVX-512: LLVM's default (None); AVX2: fast gathers
    assert _after_import(HEVDP_VECTOR_WIDTH="256")[0] == str(features(host, "256"))


def test_the_series_models_table_index_follows_the_compile_target():
    """int32 where the target has no AVX-512DQ (its double <-> int64 vector conversions), uint64 where it has."""
    import llvmlite.binding as ll

    assert _after_import(NUMBA_CPU_FEATURES="+avx2")[1] == "True"
    assert _after_import(NUMBA_CPU_FEATURES="+avx2,+avx512f,+avx512dq")[1] == "False"
    host_dq = "+avx512dq" in ll.get_host_cpu_features().flatten().split(",")
    assert _after_import(HEVDP_VECTOR_WIDTH="256")[1] == str(not host_dq)   # the host's own features
