"""numba's on-disk cache, safe when processes compile the same function at the same time.

numba writes a cache entry as: read the function's index, pick the first data file name the
index does not use, write the index, write the data file (``IndexDataCacheFile.save``; each
file replaced atomically, the sequence not). Two processes that compile two signatures of one
function at the same time both pick ``.1.nbc``: one index entry is lost, and the data file
left behind may hold the other signature's code under the index's key, code that a later
process loads for the wrong argument types. Test workers and sweep workers on a fresh clone do
just that with the package's own ``cache=True`` functions (the engine's kernels are compiled
under a lock of their own, ``hevdp.dp.codegen``).

``guard_saves`` makes each save hold an exclusive file lock beside the function's index
(``<index>.lock``), so a save reads the index the last save wrote. Reads need no lock: a save
never rewrites the data file of another key. ``hevdp.dp.codegen`` calls it at import: every
module with ``cache=True`` functions imports ``hevdp.dp`` first (its ``ModelSpec``, its core),
and so does a user's model. It patches numba once per process and does nothing on a numba
whose cache lacks ``IndexDataCacheFile.save``.
"""

from __future__ import annotations

_MARK = "_hevdp_locked"


def guard_saves() -> bool:
    """Lock numba's cache saves (see the module docstring); whether they are locked."""
    from filelock import FileLock
    from numba.core import caching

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
