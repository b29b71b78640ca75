"""CPU features for the kernels: 512-bit vectors on AVX-512 CPUs, fast gathers on AVX2 ones.

LLVM compiles for 256-bit vectors on most x86 CPUs that have 512-bit ones (its
``prefer-256-bit`` tuning: on early AVX-512 CPUs the wide units lowered the clock). The engine's
node loops are bound by their table gathers, and 512-bit gathers fetch twice the elements per
instruction: on the benchmark machine (an AVX-512 VM, ``BENCHMARKS.md``) the reference IDP took
2.46 instead of 2.89 s, the thermal case 31.5 instead of 33.7 s, the start/stop case 12.8
instead of 15.6 s, with the same results to the bit (no fastmath: the width changes how many
elements one instruction handles, not the arithmetic of any of them; the minima and sums of
integers do not depend on the order). Measured: ``docs/dev/notes.md``.

:func:`configure` (run when ``hevdp`` is imported, before anything is compiled) adds
``-prefer-256-bit`` to the CPU features numba compiles for when the host has AVX-512 (``avx512f``).
It leaves them alone when ``NUMBA_CPU_NAME`` or ``NUMBA_CPU_FEATURES`` is set (the user's own
choice, e.g. a cache shared by different machines) or with ``HEVDP_VECTOR_WIDTH=256`` (LLVM's
default, to compare). A process that compiled numba code before importing hevdp keeps the
width it compiled with (numba reads the features once); so does its kernel cache: each width
has cache entries of its own.

On a host with AVX2 and no AVX-512 it adds LLVM's ``+fast-gather`` tuning instead: LLVM's cost
model for AMD's Zen 1-3 treats gathers as slow, and without it the node loops (whose fuel-table
lookups are gathers) stay scalar. With it and the series model's 32-bit table index (chosen by
:func:`target_has_avx512dq`) they vectorise, 4 transitions per iteration, with the same results
to the bit (figures: ``BENCHMARKS.md``; ``docs/engine.md``). numba's cache keys its entries by
the CPU features, so a cache shared with a machine that picks other features keeps entries of
each.
"""

from __future__ import annotations

import os
import sys
import warnings

ENV = "HEVDP_VECTOR_WIDTH"
WIDE = "-prefer-256-bit"
FAST_GATHER = "+fast-gather"


def features(host: str, setting: str | None) -> str | None:
    """The CPU features numba should compile for, from the host's (LLVM's feature string,
    ``+avx512f,...``) and the ``HEVDP_VECTOR_WIDTH`` setting (unset, "512" or "256"); None: the
    host's own (numba's default). Any other setting is refused with a warning (and the default
    kept): it is read at import, where an exception would be a traceback."""
    if setting not in (None, "", "512", "256"):
        warnings.warn(f"{ENV}={setting!r} ignored: it must be 256 or 512", RuntimeWarning, stacklevel=3)
        setting = None
    flags = host.split(",")
    if "+avx512f" not in flags:
        return f"{host},{FAST_GATHER}" if "+avx2" in flags else None
    return None if setting == "256" else f"{host},{WIDE}"


def configure() -> None:
    """Set numba's CPU features for the engine's kernels (see the module docstring), in
    numba's config and in the environment (numba may re-read its config from there; sweep
    workers inherit it)."""
    if os.environ.get("NUMBA_CPU_NAME") or os.environ.get("NUMBA_CPU_FEATURES"):
        return
    import llvmlite.binding as ll   # not numba itself: it reads the environment when first imported

    config = sys.modules.get("numba.core.config")
    if config is not None and config.CPU_FEATURES is not None:
        return
    try:
        want = features(ll.get_host_cpu_features().flatten(), os.environ.get(ENV))
    except RuntimeError:      # LLVM cannot tell the host's features: numba's default
        return
    if want is not None:
        os.environ["NUMBA_CPU_FEATURES"] = want
        if config is not None:   # numba imported already
            config.CPU_FEATURES = want


def target_has_avx512dq() -> bool:
    """Whether the CPU numba compiles for in this process (its code generator's features, which
    key numba's cache) has AVX-512DQ, the vector conversions between double and 64-bit integers
    (``hevdp.vehicles.series.dp_model.INT32_INDEX``)."""
    from numba.core.registry import cpu_target

    return "+avx512dq" in cpu_target.target_context.codegen().magic_tuple()[2].split(",")
