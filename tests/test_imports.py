"""Package boundaries: planners/ runs without torch or occnav, occrwkv/ without the simulator stack.

Each package is imported module by module in a fresh interpreter, so that nothing another test
imported earlier hides a dependency that one of its modules pulls in."""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

_PROBE = """
import importlib, json, pkgutil, sys
pkg = importlib.import_module(sys.argv[1])
names = [pkg.__name__] + sorted(m.name for m in pkgutil.walk_packages(pkg.__path__, pkg.__name__ + "."))
for name in names:
    importlib.import_module(name)
print(json.dumps({"modules": names, "loaded": sorted({m.split(".")[0] for m in sys.modules})}))
"""


def _import_all(package: str) -> tuple[list[str], set[str]]:
    r = subprocess.run([sys.executable, "-c", _PROBE, package], capture_output=True, text=True, cwd=ROOT,
                       timeout=120, env={"OMP_NUM_THREADS": "1", "PATH": "/usr/bin:/bin", "PYTHONPATH": str(ROOT)})
    assert r.returncode == 0, r.stderr[-2000:]
    doc = json.loads(r.stdout.strip().splitlines()[-1])
    return doc["modules"], set(doc["loaded"])


@pytest.mark.parametrize("package,forbidden,some_module", [
    ("planners", {"torch", "occnav", "occrwkv"}, "planners.search"),
    ("occrwkv", {"occnav", "planners", "pybullet", "ompl"}, "occrwkv.models.occrwkv"),
])
def test_package_imports_none_of_the_forbidden(package, forbidden, some_module):
    modules, loaded = _import_all(package)
    assert some_module in modules  # the walk really reached the submodules
    assert not (loaded & forbidden), f"{package} pulled in {sorted(loaded & forbidden)}"
