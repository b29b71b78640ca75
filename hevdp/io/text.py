"""Atomic output: a temporary file beside the target, then a rename onto it."""

from __future__ import annotations

import os
import tempfile
from contextlib import contextmanager
from pathlib import Path


def _read_umask() -> int:
    """The process's umask (read once, at import: setting it to read it back is not
    thread-safe)."""
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


_UMASK = _read_umask()


@contextmanager
def atomic_path(target: Path):
    """A temporary path beside ``target`` to write the whole file to; on a clean exit it gets
    the permissions of any file the process creates (0666 less the umask, not mkstemp's 0600)
    and is renamed onto ``target``, so readers see either the old file or the whole new one;
    on an error it is removed."""
    target = Path(target)
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=target.parent, prefix=f".{target.stem}.", suffix=".tmp")
    os.close(fd)
    try:
        yield Path(tmp)
        os.chmod(tmp, 0o666 & ~_UMASK)
        os.replace(tmp, target)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def write_text_atomic(target: Path, text: str) -> Path:
    """Write ``text`` atomically (``atomic_path``)."""
    with atomic_path(target) as tmp:
        with open(tmp, "w", encoding="utf-8", newline="\n") as f:
            f.write(text)
    return Path(target)


def write_text_exclusive(target: Path, text: str) -> bool:
    """Create ``target`` holding ``text`` in one atomic step, unless it exists: False then.
    Of runs that race for the same file, exactly one gets True, and a reader never sees it
    half-written (a hard link of a complete temporary file; where the file system has no hard
    links, an exclusive create)."""
    target = Path(target)
    fd, tmp = tempfile.mkstemp(dir=target.parent, prefix=f".{target.stem}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "w", encoding="utf-8", newline="\n") as f:
            f.write(text)
            os.fchmod(f.fileno(), 0o666 & ~_UMASK)   # as every other output file, not mkstemp's 0600
        try:
            os.link(tmp, target)
            return True
        except FileExistsError:
            return False
        except OSError:   # no hard links here (FAT, some network file systems)
            try:
                with open(target, "x", encoding="utf-8", newline="\n") as f:
                    f.write(text)
                return True
            except FileExistsError:
                return False
    finally:
        Path(tmp).unlink(missing_ok=True)
