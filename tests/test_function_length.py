"""No function in the trial loop, the dataset package or the benchmark is longer than a screen.

Length = end_lineno - lineno + 1 of the `def` (docstring and comments included, decorators not),
read with `ast`; methods and nested functions count on their own (a nested function's lines also
count towards the function around it)."""
from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
MAX_LINES = 80
CHECKED = ("occnav/trial", "occnav/dataset", "occnav/bench.py")

# Known exceptions, "path::qualified name": to be split (issue 10) and then removed from here.
ALLOWED_LONG: set[str] = set()   # none: add "path::function" here only with a reason


def _files() -> list[Path]:
    out = []
    for entry in CHECKED:
        path = ROOT / entry
        out.extend(sorted(path.rglob("*.py")) if path.is_dir() else [path])
    return out


def _functions(path: Path):
    """(qualified name, lines) of every function and method in the file."""
    def walk(node, prefix):
        for child in ast.iter_child_nodes(node):
            if isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef)):
                yield prefix + child.name, child.end_lineno - child.lineno + 1
                yield from walk(child, f"{prefix}{child.name}.")
            elif isinstance(child, ast.ClassDef):
                yield from walk(child, f"{prefix}{child.name}.")
            else:
                yield from walk(child, prefix)

    yield from walk(ast.parse(path.read_text(), filename=str(path)), "")


def _long() -> dict[str, int]:
    out = {}
    for path in _files():
        rel = path.relative_to(ROOT).as_posix()
        for name, n in _functions(path):
            if n > MAX_LINES:
                out[f"{rel}::{name}"] = n
    return out


def test_the_checked_code_is_there():
    files = {p.relative_to(ROOT).as_posix() for p in _files()}
    assert {"occnav/bench.py", "occnav/dataset/generate.py"} <= files
    assert any(f.startswith("occnav/trial/") for f in files)


def test_no_function_is_longer_than_80_lines():
    long = {k: n for k, n in _long().items() if k not in ALLOWED_LONG}
    assert not long, "longer than {} lines: {}".format(
        MAX_LINES, ", ".join(f"{k} ({n})" for k, n in sorted(long.items())))


def test_allow_list_is_current():
    stale = sorted(ALLOWED_LONG - set(_long()))
    assert not stale, f"ALLOWED_LONG entries now short enough or gone (remove them): {stale}"
