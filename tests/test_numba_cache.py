"""numba's cache saves under a file lock (hevdp.numba_cache): two processes that compile two
signatures of one ``cache=True`` function at the same time (test or sweep workers on a fresh
clone) would otherwise both write data file 1, and the index could name the other's code."""

from __future__ import annotations

import subprocess
import sys
import threading

HOLD = "import sys, filelock; l = filelock.FileLock(sys.argv[1]); l.acquire(); print('held', flush=True); sys.stdin.read()"


def test_a_save_waits_for_the_lock_another_process_holds(tmp_path):
    import hevdp.dp.codegen  # noqa: F401  (installs the guard)
    from numba.core import caching

    f = caching.IndexDataCacheFile(str(tmp_path), "mod.f-1.py311", ("stamp", 1))
    holder = subprocess.Popen([sys.executable, "-c", HOLD, f"{f._index_path}.lock"], stdin=subprocess.PIPE,
                              stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "held"
        saver = threading.Thread(target=f.save, args=(("sig", "cpu"), {"code": 1}))
        saver.start()
        saver.join(1.0)
        assert saver.is_alive() and not (tmp_path / "mod.f-1.py311.nbi").exists()   # waiting for the lock
        holder.stdin.close()
        holder.wait(timeout=60)
        saver.join(60)
    finally:
        holder.kill()
    assert not saver.is_alive()
    assert f.load(("sig", "cpu")) == {"code": 1}

