from __future__ import annotations

import os
from pathlib import Path

from . import style


def save(fig, path: Path) -> Path:
    """Save atomically in every format of ``style.formats()`` (``x.png``, ``x.pdf``, ...), in
    the common style; returns the PNG's path. A figure of ``style.subplots`` is not known to
    pyplot: nothing to close."""
    path = Path(path).with_suffix(".png")
    path.parent.mkdir(parents=True, exist_ok=True)
    with style.context():
        for fmt in style.formats():
            dest = path.with_suffix(f".{fmt}")
            tmp = dest.with_name(f".{dest.stem}.tmp{os.getpid()}.{fmt}")
            try:
                fig.savefig(tmp, format=fmt, dpi=style.DPI)
                os.replace(tmp, dest)
            except BaseException:   # a full disk or Ctrl-C: no half-written temporary file stays
                tmp.unlink(missing_ok=True)
                raise
    return path
