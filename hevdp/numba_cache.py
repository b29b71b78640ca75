"""The package's own numba caches made safe: entries that no longer load are recompiled, and
saves of processes compiling at the same time do not overwrite each other.

**Entries that do not load.** numba unpickles a function's cache index
(``__pycache__/<file>.<function>-<line>.pyXY.nbi``) before it checks that the index belongs to
the current source file, so an index an older hevdp wrote that names a module since moved
(``hevdp.models.series_dp``) fails with the unpickling's ``ModuleNotFoundError`` inside numba
instead of being replaced. Each ``cache=True`` dispatcher of a module of the package gets a
cache (``RecoveringCache``) that, when loading an entry fails this way, removes that function's
index and data files, writes one warning line and reports "not cached": numba compiles the
function and saves a fresh entry. Other numba functions of the process keep numba's own cache.
The engine's generated kernel modules recover the same way on their own (``hevdp.dp.codegen``).

**Saves at the same time.** numba writes a cache entry as: read the function's index, pick the
first data file name the index does not use, write the index, write the data file
(``IndexDataCacheFile.save``; each file replaced atomically, the sequence not). Two processes
that compile two signatures of one function at the same time both pick ``.1.nbc``: one index
entry is lost, and the data file left behind may hold the other signature's code under the
index's key, code that a later process loads for the wrong argument types. Test workers and
sweep workers on a fresh clone do just that. Each save holds an exclusive file lock beside the
function's index (``<index>.lock``), so a save reads the index the last save wrote. Reads need
no lock: a save never rewrites the data file of another key. Nothing is locked on a numba whose
cache lacks ``IndexDataCacheFile.save``.

:func:`install` does both; ``hevdp.dp`` calls it before any of the package's numba functions is
defined (every module that defines one imports ``hevdp.dp`` first, and so does a user's model).
"""

from __future__ import annotations

import pickle
import sys
from pathlib import Path

from numba.core import caching, dispatcher

PACKAGE = __name__.split(".")[0]
# what unpickling an index or data file written by other code raises (a moved module or class,
# a truncated file, another layout of numba's own types)
STALE = (ImportError, AttributeError, EOFError, pickle.UnpicklingError, TypeError, ValueError, KeyError,
         IndexError, RuntimeError)


def ours(py_func) -> bool:
    """Whether ``py_func`` is defined in a module of the package."""
    mod = getattr(py_func, "__module__", None) or ""
    return mod == PACKAGE or mod.startswith(PACKAGE + ".")


def discard(cache: caching.Cache) -> int:
    """Remove the index and data files of the function of ``cache``; returns how many."""
    files = cache._cache_file
    index = Path(files._index_path)
    data = files._data_name_pattern.replace("{number:d}", "*")
    n = 0
    for f in [index, *index.parent.glob(data)]:
        try:
            f.unlink()
            n += 1
        except FileNotFoundError:
            pass
    return n


class RecoveringCache(caching.FunctionCache):
    """numba's per-function cache, recompiling when an entry does not load (module docstring)."""

    def load_overload(self, sig, target_context):
        try:
            return super().load_overload(sig, target_context)
        except STALE as exc:
            gone = discard(self)
            first = (str(exc).splitlines() or [""])[0][:80]
            sys.stderr.write(f"warning: numba cache of {self._name} in {self._cache_path} does not load "
                             f"({type(exc).__name__}: {first}): {gone} files discarded, recompiling\n")
            sys.stderr.flush()
            return None


_numba_enable_caching = dispatcher.Dispatcher.enable_caching


def _enable_caching(self) -> None:
    if ours(self.py_func):
        self._cache = RecoveringCache(self.py_func)
    else:
        _numba_enable_caching(self)


def install() -> None:
    """Give the package's ``cache=True`` functions defined from now on a ``RecoveringCache``,
    and lock numba's cache saves (module docstring)."""
    dispatcher.Dispatcher.enable_caching = _enable_caching
    guard_saves()


_MARK = "_hevdp_locked"


def guard_saves() -> bool:
    """Lock numba's cache saves (module docstring); whether they are locked."""
    from filelock import FileLock

    cls = getattr(caching, "IndexDataCacheFile", None)
    save = getattr(cls, "save", None)
    if save is None:
        return False
    if getattr(save, _MARK, False):
        return True

    def locked_save(self, key, data):
        path = getattr(self, "_index_path", None)
        lock = FileLock(f"{path}.lock", mode=0o600) if path else None
        try:
            if lock is not None:
                lock.acquire()
        except OSError:   # no lock file where numba can write its entry: save as numba does
            lock = None
        try:
            return save(self, key, data)
        finally:
            if lock is not None:
                lock.release()

    locked_save.__doc__ = save.__doc__
    setattr(locked_save, _MARK, True)
    cls.save = locked_save
    return True
