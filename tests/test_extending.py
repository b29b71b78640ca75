"""docs/extending.md works as written: its python code blocks run in order (the one that starts
with ``# tank_model.py`` saved as that module), and the last one compares the DP optimum with
brute-force enumeration."""

from __future__ import annotations

import re
import sys
from pathlib import Path

DOC = Path(__file__).resolve().parents[1] / "docs" / "extending.md"


def code_blocks() -> list[str]:
    return re.findall(r"```python\n(.*?)```", DOC.read_text(), re.S)


def test_extending_walkthrough_runs_and_matches_brute_force(tmp_path, monkeypatch):
    blocks = code_blocks()
    modules = [b for b in blocks if b.startswith("# tank_model.py")]
    assert len(modules) == 1 and len(blocks) >= 4
    (tmp_path / "tank_model.py").write_text(modules[0])
    monkeypatch.syspath_prepend(str(tmp_path))
    ns: dict = {"__name__": "extending_doc"}
    try:
        for block in blocks:
            if block is not modules[0]:
                exec(compile(block, str(DOC), "exec"), ns)
    finally:
        sys.modules.pop("tank_model", None)
    # the brute-force block ran its asserts; the optimum is not a trivial one
    assert ns["best"] > 0
    assert len(set(ns["sol"].control_index)) > 1
