"""What identifies a scenario: its key (an output folder holds one scenario, ``hevdp.io.outdir``)
and a case's key (its id in a sweep, ``hevdp.runner``): hashes of the resolved scenario without
its cosmetic fields."""

from __future__ import annotations

import hashlib
import json

from .schema import Scenario, SizingConfig


def stable_hash(obj) -> str:
    """sha256 of ``obj`` as canonical JSON (sorted keys; other types by their ``str``)."""
    return hashlib.sha256(json.dumps(obj, sort_keys=True, default=str).encode()).hexdigest()


# Fields that do not change a result: the names and descriptions, where outputs go and which
# figures are drawn. Everything else of the resolved scenario defines it.
COSMETIC = {"name": True, "description": True, "output": True, "vehicle": {"name", "description"}}


# Renamed keys are hashed in their old spelling (section -> current name -> old name): a
# rename must not change the case ids and scenario keys of existing output folders, or their
# sweeps would no longer resume.
HASHED_AS = {("study", "sizing"): {new: old for old, new in SizingConfig.RENAMED.items()}}


def _old_spelling(dump: dict) -> dict:
    for section, names in HASHED_AS.items():
        node = dump
        for part in section:
            node = node.get(part) if isinstance(node, dict) else None
        if isinstance(node, dict):
            for new, old in names.items():
                if new in node:
                    node[old] = node.pop(new)
        sweep = dump.get("sweep")
        if isinstance(sweep, dict):   # dotted sweep keys, in either spelling
            for new, old in names.items():
                key, was = ".".join((*section, new)), ".".join((*section, old))
                if key in sweep:
                    sweep[was] = sweep.pop(key)
    return dump


def scenario_key(sc: Scenario) -> str:
    """What makes two scenarios "the same" for an output folder: the resolved scenario (its
    sweep block included) without the cosmetic fields. A ``--cycle`` restriction is not part of
    the scenario, so running more of its cycles into the folder keeps the key."""
    return stable_hash(_old_spelling(sc.model_dump(mode="json", exclude=COSMETIC)))[:16]


def case_key(sc: Scenario) -> dict:
    """The resolved case scenario without cosmetic fields and without its (expanded) sweep."""
    return _old_spelling(sc.model_dump(mode="json", exclude=COSMETIC | {"sweep": True}))
