"""The backward recursion in blocks of stages, so that an interrupt is seen while it runs.

A numba kernel holds the interpreter for as long as it runs: a Ctrl-C raised during one call
of a whole backward pass waits until the pass ends (a minute on a fine grid). The engines
therefore call their ``backward`` kernel for blocks of stages, from the last stage down; between
two blocks Python's SIGINT handler runs and raises ``KeyboardInterrupt``. The block length
adapts to the measured time per stage so that a block takes about ``BLOCK_S`` seconds: the
extra calls cost well under 0.1 % of a pass, and the result is bit for bit that of one call
(the kernel does the same stages in the same order).

Before each block the numba thread count is set from the cores the other processes leave
free (:func:`hevdp.threads.adapt`): on a busy machine spinning threads would otherwise wait for
each other at every stage.
"""

from __future__ import annotations

import time
from contextvars import ContextVar
from typing import Callable

from .. import threads

BLOCK_S = 0.25     # target wall time of one block of stages
FIRST_BLOCK = 4    # stages of the first block (which may include the kernel's compilation)

# Called after every block as ``hook(stages_done, n_stages)`` when set (progress of a long pass).
STAGE_PROGRESS: ContextVar[Callable[[int, int], None] | None] = ContextVar("hevdp_stage_progress", default=None)


def backward_in_blocks(n_stages: int, run: Callable[[int, int], tuple]) -> tuple:
    """``run(k_lo, k_hi)`` does the stages k_hi - 1 down to k_lo and returns a tuple of counts
    followed by the first infeasible stage (or -1). Returns the summed counts and the first
    infeasible stage (the recursion stops there), like one call over all stages."""
    k_hi = n_stages
    size = FIRST_BLOCK
    hook = STAGE_PROGRESS.get()
    totals: list | None = None
    bad = -1
    with threads.adapting():
        while k_hi > 0:
            k_lo = max(0, k_hi - size)
            threads.adapt()
            t0 = time.perf_counter()
            *counts, bad = run(k_lo, k_hi)
            per_stage = (time.perf_counter() - t0) / (k_hi - k_lo)
            totals = counts if totals is None else [a + b for a, b in zip(totals, counts)]
            if bad >= 0:
                break
            if hook is not None:
                hook(n_stages - k_lo, n_stages)
            k_hi = k_lo
            size = max(1, min(4 * size, int(BLOCK_S / max(per_stage, 1e-9))))
    if totals is None:  # no stage at all
        return (*run(0, 0)[:-1], -1)
    return (*totals, bad)
