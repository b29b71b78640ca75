"""Short reprs of the API's result objects for a console and a notebook (``_repr_html_``):
what tells one result from another (scenario, study, vehicle, cycles, the headline numbers),
never the pydantic dump of the whole scenario."""

from __future__ import annotations

import html
import reprlib

MAX_CHARS = 300
_SHORT = reprlib.Repr()
_SHORT.maxlist, _SHORT.maxstring, _SHORT.maxother = 4, 60, 60


def short(value) -> str:
    return _SHORT.repr(value)


def describe(kind: str, fields: dict) -> str:
    """``Kind(key=value, ...)``, cut to MAX_CHARS."""
    text = f"{kind}({', '.join(f'{k}={short(v)}' for k, v in fields.items())})"
    return text if len(text) <= MAX_CHARS else text[: MAX_CHARS - 4] + "...)"


def html_table(kind: str, fields: dict, frame=None, rows: int = 10) -> str:
    """A notebook's view: the fields as a two-column table, then the head of ``frame``."""
    body = "".join(f"<tr><th style='text-align:left'>{html.escape(str(k))}</th><td style='text-align:left'>"
                   f"{html.escape(str(v))}</td></tr>" for k, v in fields.items())
    out = f"<div><strong>{html.escape(kind)}</strong><table>{body}</table>"
    if frame is not None:
        out += frame.head(rows).to_html(max_cols=12, float_format=lambda v: f"{v:.5g}")
    return out + "</div>"


def scenario_fields(sc) -> dict:
    """The few fields of a scenario that tell it apart."""
    fields = {"name": sc.name, "study": sc.study.kind, "vehicle": f"{sc.vehicle.architecture}: {sc.vehicle.name}",
              "cycles": sc.cycle_names}
    if sc.sweep:
        fields["sweep"] = {k: len(v) for k, v in sc.sweep.items()}
    return fields
