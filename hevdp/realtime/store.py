"""A trained strategy as a file: arrays in an ``.npz`` (read with ``allow_pickle=False``: data
only, never code) and its metadata (grids, training cycles, options) as one JSON string in it,
written atomically (``hevdp.io.text.atomic_path``)."""

from __future__ import annotations

import json
import zipfile
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..io.text import atomic_path

META = "__meta__"


def save_npz(path, arrays: dict, meta: dict, kind: str) -> Path:
    """Write ``arrays`` and ``meta`` (JSON-able; ``kind`` names the artefact) to ``path``."""
    path = Path(path)
    text = json.dumps({"kind": kind, **meta}, sort_keys=True)
    with atomic_path(path) as tmp, open(tmp, "wb") as fh:
        np.savez(fh, **{k: np.asarray(v) for k, v in arrays.items()}, **{META: np.array(text)})
    return path


def load_npz(path, kind: str, names) -> tuple[dict, dict]:
    """(arrays, meta) of an artefact written by ``save_npz``: ``InputError`` (exit 2) naming
    the file for a missing, damaged or foreign one."""
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: no such {kind} file")
    try:
        with np.load(path, allow_pickle=False) as z:
            meta = json.loads(str(z[META][()]))
            if meta.get("kind") != kind:
                raise InputError(f"{path}: not a {kind} file (it holds a {meta.get('kind')!r})")
            arrays = {n: z[n] for n in names}
    except InputError:
        raise
    except KeyError as exc:
        raise InputError(f"{path}: not a {kind} file or damaged (no entry {exc})") from None
    except (OSError, ValueError, EOFError, zipfile.BadZipFile, json.JSONDecodeError) as exc:
        raise InputError(f"{path}: a damaged {kind} file ({type(exc).__name__}: {exc}); train it again") from None
    return arrays, meta
