"""Import circles, read statically from the source with `ast` (no module is imported).

Every `import` and `from ... import` counts, at module level or inside a function (a lazy import
closes a circle just as well, only later); relative imports are resolved, and
`from package import name` is an edge to `package.name` when that is a module, else to
`package`. An import names its target only: the parent packages Python also runs are not
edges. A package's `__init__` importing modules inside its own package (to re-export them) is
not a circle; any other cycle A -> B -> ... -> A among distinct occnav modules is.

`tests/test_imports.py` checks the package boundaries at run time (what importing every module
loads); the boundary test here reads the imports inside functions as well, which that probe
never executes.
"""
from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

# Known circles in code outside the dataset / robot refactor, each a strongly connected set of
# modules; they are to be broken (issue 10) and this list then emptied. A circle not listed
# fails the test, and an entry that no longer matches a circle fails `test_allow_list_is_current`.
ALLOWED_CYCLES: tuple[frozenset[str], ...] = (
)


def _module_name(path: Path) -> tuple[str, bool]:
    """(dotted name, is a package `__init__`)."""
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        return ".".join(parts[:-1]), True
    return ".".join(parts), False


def _modules(package: str) -> dict[str, tuple[Path, bool]]:
    out = {}
    for path in sorted((ROOT / package).rglob("*.py")):
        name, is_pkg = _module_name(path)
        out[name] = (path, is_pkg)
    return out


def _imported(name: str, is_pkg: bool, tree: ast.AST, known) -> set[str]:
    """Every module `tree` imports (anywhere in it), by dotted name; `known` tells modules apart
    from names defined in a module (None: keep every target as written)."""
    here = name if is_pkg else name.rpartition(".")[0]   # the package relative imports start from
    targets: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            targets.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base_parts = here.split(".")
                base_parts = base_parts[:len(base_parts) - (node.level - 1)]
                base = ".".join(base_parts + ([node.module] if node.module else []))
            else:
                base = node.module or ""
            for a in node.names:
                sub = f"{base}.{a.name}"
                targets.add(sub if known is not None and sub in known else base)
    return targets


def _graph(package: str = "occnav") -> dict[str, set[str]]:
    mods = _modules(package)
    graph: dict[str, set[str]] = {}
    for name, (path, is_pkg) in mods.items():
        tree = ast.parse(path.read_text(), filename=str(path))
        edges = set()
        for target in _imported(name, is_pkg, tree, mods):
            while target and target not in mods:   # `import a.b.c` of a non-module c: its module
                target = target.rpartition(".")[0]
            if not target or target == name:
                continue
            if is_pkg and target.startswith(name + "."):   # a package re-exporting its own modules
                continue
            edges.add(target)
        graph[name] = edges
    return graph


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """One cycle (A, B, ..., A) per strongly connected set of more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    sccs: list[set[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            scc = set()
            while True:
                w = stack.pop()
                on_stack.discard(w)
                scc.add(w)
                if w == v:
                    break
            if len(scc) > 1:
                sccs.append(scc)

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return [_cycle_in(graph, scc) for scc in sccs]


def _cycle_in(graph: dict[str, set[str]], scc: set[str]) -> list[str]:
    """A shortest cycle through the first module of `scc` (breadth-first inside it)."""
    start = min(scc)
    prev: dict[str, str] = {}
    frontier = [start]
    while frontier:
        nxt = []
        for v in frontier:
            for w in sorted(graph[v] & scc):
                if w == start:
                    path = [v]
                    while path[-1] != start:
                        path.append(prev[path[-1]])
                    return list(reversed(path)) + [start]
                if w not in prev:
                    prev[w] = v
                    nxt.append(w)
        frontier = nxt
    raise AssertionError(f"no cycle through {start} in {sorted(scc)}")


def _fmt(cycle: list[str]) -> str:
    return " -> ".join(cycle)


def test_the_parser_sees_the_imports_it_should():
    graph = _graph()
    # module-level, `from package import submodule`, and an import inside a function
    assert "occnav.errors" in graph["occnav.robot.config"]
    assert "occnav.lidar" in graph["occnav.dataset.frames"]          # `from occnav import lidar as L`
    assert "occnav.world.connectivity" in graph["occnav.dataset.routes"]   # inside route_map
    assert "occnav.dataset.config" not in graph["occnav.dataset"]    # __init__ re-exports are no edge
    assert _cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c", "a"]]


def test_no_import_circles_inside_occnav():
    found = [c for c in _cycles(_graph()) if frozenset(c) not in ALLOWED_CYCLES]
    assert not found, "import circles: " + "; ".join(_fmt(c) for c in found)


def test_allow_list_is_current():
    current = {frozenset(c) for c in _cycles(_graph())}
    stale = [sorted(s) for s in ALLOWED_CYCLES if s not in current]
    assert not stale, f"ALLOWED_CYCLES entries no longer a circle (remove them): {stale}"


def test_planners_and_occrwkv_import_neither_occnav_nor_each_other():
    forbidden = {"planners": {"occnav", "occrwkv"}, "occrwkv": {"occnav", "planners"}}
    bad = []
    for package, names in forbidden.items():
        for name, (path, is_pkg) in _modules(package).items():
            tree = ast.parse(path.read_text(), filename=str(path))
            for target in _imported(name, is_pkg, tree, None):
                if target.split(".")[0] in names:
                    bad.append(f"{path.relative_to(ROOT)} imports {target}")
    assert not bad, "\n".join(bad)
