from __future__ import annotations

import os
from pathlib import Path

import matplotlib.pyplot as plt

from . import style


def save(fig, path: Path) -> Path:
    """Save atomically in every format of ``style.formats()`` (``x.png``, ``x.pdf``, ...) and
    close; returns the PNG's path."""
    path = Path(path).with_suffix(".png")
    path.parent.mkdir(parents=True, exist_ok=True)
    for fmt in style.formats():
        dest = path.with_suffix(f".{fmt}")
        tmp = dest.with_name(f".{dest.stem}.tmp{os.getpid()}.{fmt}")
        fig.savefig(tmp, format=fmt, dpi=style.DPI)
        os.replace(tmp, dest)
    plt.close(fig)
    return path
