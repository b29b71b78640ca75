"""Figures (PNG, and PDF/SVG beside it). matplotlib runs headless (Agg); ``style`` sets the
common look on import."""

import matplotlib

matplotlib.use("Agg")

from . import style  # noqa: E402,F401  (applies the rcParams)
