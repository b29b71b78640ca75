"""The package's own numba caches (hevdp.numba_cache): cache=True functions recompile when their
entry does not load (an index an older hevdp wrote names a module since moved, and numba unpickles
it before checking it belongs to the current source), and saves wait for a file lock (two processes
that compile two signatures of one function at the same time, test or sweep workers on a fresh
clone, would otherwise both write data file 1, and the index could name the other's code)."""

from __future__ import annotations

import importlib
import json
import os
import re
import subprocess
import sys
import threading
from pathlib import Path

import pytest
from numba import njit
from numba.core.caching import FunctionCache, NullCache
from numba.core.dispatcher import Dispatcher

import hevdp
from hevdp import numba_cache

# In a fresh process (its own NUMBA_CACHE_DIR): plant an index that names the module
# hevdp.models.series_dp (gone), then call a package function that must load from that cache.
CHILD = r"""
import json, os, pickle, sys, types
import numba
import numpy as np
from hevdp.vehicles import soc

f = soc.admissible_current_indices
index = f._cache._cache_file._index_path
os.makedirs(os.path.dirname(index), exist_ok=True)
moved = types.ModuleType("hevdp.models.series_dp")

class SeriesParams:
    pass

SeriesParams.__module__ = moved.__name__
moved.SeriesParams = SeriesParams
sys.modules[moved.__name__] = moved
stale = pickle.dumps((("stamp",), {((SeriesParams,), "magic"): "old.1.nbc"}))
del sys.modules[moved.__name__]
with open(index, "wb") as fh:
    pickle.dump(numba.__version__, fh)
    fh.write(stale)

U = np.linspace(-200.0, 200.0, 9)
W = np.array([[2e4, 3e4], [-1e5, -9e4], [5e5, 6e5]])
lo, hi = np.full(3, 600.0), np.full(3, 650.0)
args = (U, W, 0.05, lo, hi, 1.5e5, 0.0, (5, 4))
JR, JRpy = np.zeros((3, 2), np.int64), np.zeros((3, 2), np.int64)
f(*args, JR)
f.py_func(*args, JRpy)
print(json.dumps({"JR": JR.tolist(), "python": JRpy.tolist(), "entries": len(f._cache._cache_file._load_index())}))
"""


def test_a_stale_index_naming_a_moved_module_is_recompiled(tmp_path):
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path)}
    out = subprocess.run([sys.executable, "-c", CHILD], env=env, capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr[-2000:]
    res = json.loads(out.stdout.splitlines()[-1])
    assert res["JR"] == res["python"]                          # the compiled function, right
    assert res["JR"][2] == [5, 4] and res["JR"][0][0] < res["JR"][0][1]   # an empty range, a served stage
    assert res["entries"] == 1                                 # a fresh index, holding the new entry
    assert "ModuleNotFoundError" in out.stderr and "recompiling" in out.stderr


CACHED = re.compile(r"^@(numba\.)?n?jit\([^)]*cache=True", re.M)


def _modules_with_cached_functions() -> list[str]:
    """Every module of the package whose source asks for numba's cache (the kernel templates are
    no modules: hevdp.dp.codegen binds them)."""
    root = Path(hevdp.__file__).resolve().parent
    return sorted(".".join(("hevdp", *f.relative_to(root).with_suffix("").parts))
                  for f in root.rglob("*.py") if not f.name.startswith("template_") and CACHED.search(f.read_text()))


@pytest.mark.parametrize("name", _modules_with_cached_functions())
def test_every_cached_function_of_the_package_recovers(name):
    module = importlib.import_module(name)
    cached = [f for f in vars(module).values() if isinstance(f, Dispatcher) and f.py_func.__module__ == name
              and not isinstance(f._cache, NullCache)]
    assert cached and all(isinstance(f._cache, numba_cache.RecoveringCache) for f in cached)


def _plus_one(x):
    return x + 1


def test_other_numba_functions_keep_numbas_cache():
    assert type(njit(cache=True)(_plus_one)._cache) is FunctionCache

HOLD = "import sys, filelock; l = filelock.FileLock(sys.argv[1]); l.acquire(); print('held', flush=True); sys.stdin.read()"


def test_a_save_waits_for_the_lock_another_process_holds(tmp_path):
    import hevdp.dp  # noqa: F401  (installs the guard)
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

