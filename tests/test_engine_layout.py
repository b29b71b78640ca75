"""Issue 13's rule for the engine package: at most 12 positional arguments per function."""

from __future__ import annotations

import ast
from pathlib import Path

DP = Path(__file__).resolve().parent.parent / "hevdp" / "dp"
MAX_POSITIONAL = 12


def test_no_function_in_the_engine_takes_more_than_12_positional_arguments():
    offenders = []
    for path in sorted(DP.glob("*.py")):
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                n = len(node.args.posonlyargs) + len(node.args.args)
                if n > MAX_POSITIONAL:
                    offenders.append(f"{path.name}:{node.lineno} {node.name} ({n})")
    assert not offenders, offenders
    assert len(list(DP.glob("template_*.py"))) >= 2   # premise: the kernel templates are read
