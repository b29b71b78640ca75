"""The import graph of the ``hevdp`` package: every import between its modules, the imports
that run back up a layer, and the import circles.

    python tools/import_graph.py [SOURCE_ROOT]      # default: this checkout

Layers, top to bottom (``LAYERS``; the README's layout): the benchmarks, cli, report, the
public API (the package root, api), studies, runner, vehicles and causal, dp / models / plots,
config / io / cycles, the leaf modules. An import from a module to one of a higher layer is reported as upward; a circle is a strongly
connected set of modules (imports at the top of a module and inside functions alike). Used by
``tests/test_layout.py``.
"""

from __future__ import annotations

import ast
import sys
from pathlib import Path

# layer of each part of the package, top to bottom (higher number: higher layer); the leaf
# modules (errors, limits, resources, threads, vector_width, numba_cache) are below everything
LAYERS = {
    "benchmarks": 11, "hevdp.cli": 10, "hevdp.report": 9, "hevdp": 8, "hevdp.api": 8,
    "hevdp.studies": 7, "hevdp.runner": 6, "hevdp.vehicles": 5, "hevdp.causal": 5, "hevdp.realtime": 5,
    "hevdp.dp": 4, "hevdp.models": 4, "hevdp.plots": 4,
    "hevdp.config": 2, "hevdp.io": 2, "hevdp.cycles": 2,
    "hevdp.cycle_index": 2, "hevdp.cycle_listing": 2, "hevdp.cycle_definitions": 2,
}
LEAF = 1
EXACT = {"hevdp"}   # the package root is its own layer, not its modules'
# imports that close a circle and stay, with their reason: the engine's ``solve`` (dispatch by
# problem type, ``hevdp/dp/__init__.py``) is called by ``core.run`` and ``core.solve_idp`` from
# inside the functions; the package root imports ``core`` for its names
ALLOWED_BACK_EDGES = {("hevdp.dp.core", "hevdp.dp")}


def module_name(path: Path, root: Path) -> str:
    parts = list(path.relative_to(root).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _resolve(mod: str, is_pkg: bool, node: ast.ImportFrom) -> str:
    if node.level == 0:
        return node.module or ""
    base = mod.split(".") if is_pkg else mod.split(".")[:-1]
    base = base[:len(base) - (node.level - 1)]
    return ".".join(base + ([node.module] if node.module else []))


def imports_of(path: Path, root: Path, known: set[str]) -> set[str]:
    """The known modules that the module at ``path`` imports (``from pkg import mod`` counts as
    an import of ``pkg.mod`` when that is a module, else of ``pkg``). A script folder's module
    (``benchmarks/run.py``) imports a sibling by its bare name (``from run import ...``)."""
    mod = module_name(path, root)
    is_pkg = path.name == "__init__.py"
    folder = mod.split(".")[0]
    out: set[str] = set()

    def named(name: str) -> str | None:
        if name.split(".")[0] == "hevdp":
            return name
        sibling = f"{folder}.{name}"
        return sibling if folder != "hevdp" and _longest_known(sibling, known) not in ("", folder) else None

    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            for a in node.names:
                name = named(a.name)
                if name:
                    out.add(_longest_known(name, known))
        elif isinstance(node, ast.ImportFrom):
            target = _resolve(mod, is_pkg, node) if node.level else named(node.module or "")
            if not target or target.split(".")[0] not in {"hevdp", folder}:
                continue
            for a in node.names:
                full = f"{target}.{a.name}"
                out.add(full if full in known else _longest_known(target, known))
    out.discard(mod)
    return out


def _longest_known(name: str, known: set[str]) -> str:
    parts = name.split(".")
    while parts and ".".join(parts) not in known:
        parts.pop()
    return ".".join(parts)


def graph(root: Path, folders=("hevdp", "benchmarks")) -> dict[str, set[str]]:
    """Module -> the modules it imports, for the package ``root/hevdp`` and the scripts of
    ``root/benchmarks`` (which import the package and each other)."""
    files = sorted(f for d in folders for f in (root / d).rglob("*.py"))
    known = {module_name(f, root) for f in files}
    return {module_name(f, root): imports_of(f, root, known) for f in files}


def layer(mod: str) -> int:
    parts = mod.split(".")
    for n in range(len(parts), 0, -1):
        key = ".".join(parts[:n])
        if key in LAYERS and (key not in EXACT or n == len(parts)):
            return LAYERS[key]
    return LEAF


def upward(g: dict[str, set[str]]) -> list[tuple[str, str]]:
    """Imports from a module to one of a higher layer."""
    return sorted((a, b) for a, deps in g.items() for b in deps if layer(b) > layer(a))


def circles(g: dict[str, set[str]], allowed=None) -> list[list[str]]:
    """The strongly connected sets of more than one module (Tarjan), each sorted, without the
    imports of ``allowed`` (default ``ALLOWED_BACK_EDGES``; an empty set: every import)."""
    allowed = ALLOWED_BACK_EDGES if allowed is None else allowed
    g = {a: {b for b in deps if (a, b) not in allowed} for a, deps in g.items()}
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    out: list[list[str]] = []
    counter = [0]

    def visit(v: str) -> None:
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in g.get(v, ()):
            if w not in g:
                continue
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    sys.setrecursionlimit(10000)
    for v in sorted(g):
        if v not in index:
            visit(v)
    return sorted(out)


def main(argv: list[str]) -> int:
    root = Path(argv[0]) if argv else Path(__file__).resolve().parents[1]
    g = graph(root)
    up = upward(g)
    circ = circles(g, set())
    print(f"{sum(len(d) for d in g.values())} imports between {len(g)} modules of {root / 'hevdp'}")
    print(f"\nimports that run back up a layer: {len(up)}")
    for a, b in up:
        print(f"  {a} -> {b}")
    print(f"\nimport circles: {len(circ)}")
    for c in circ:
        print("  " + " <-> ".join(c))
    print("\nallowed (closing a circle on purpose, see ALLOWED_BACK_EDGES):")
    for a, b in sorted(ALLOWED_BACK_EDGES):
        print(f"  {a} -> {b}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
