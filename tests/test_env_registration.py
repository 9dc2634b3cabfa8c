"""`import occnav` is cheap (no pybullet, no torch) and the env is made by id in a fresh interpreter:
after `import occnav`, through gymnasium's `module:id` syntax, and through the package's
`gymnasium.envs` entry point (what a gymnasium plugin loader calls)."""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _python(code: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, timeout=120,
                          env={"OMP_NUM_THREADS": "1", "PATH": "/usr/bin:/bin", "PYTHONPATH": str(ROOT)})


def test_import_occnav_loads_neither_pybullet_nor_torch():
    r = _python("import occnav, sys; assert 'pybullet' not in sys.modules, 'pybullet'; "
                "assert 'torch' not in sys.modules, 'torch'")
    assert r.returncode == 0, r.stderr[-2000:]


def test_pybullet_banner_stays_silenced_when_imported_later():
    r = _python("import occnav, pybullet; pybullet.connect(pybullet.DIRECT)")
    assert r.returncode == 0, r.stderr[-2000:]
    assert "pybullet build time" not in r.stderr


_MAKE = """
import gymnasium
{prefix}
env = gymnasium.make({env_id!r}, world="wall-pillars:0")
obs, info = env.reset(seed=0)
assert env.unwrapped.spec_world.name == "wall-pillars-0", env.unwrapped.spec_world.name
assert obs["occupancy"].shape == (32, 32, 8)
env.close()
print("ok")
"""

_ENTRY_POINT = """
from importlib.metadata import entry_points
(ep,) = [e for e in entry_points(group="gymnasium.envs") if e.name == "occnav"]
ep.load()()
"""


@pytest.mark.parametrize("prefix,env_id", [
    ("import occnav", "occnav/AerialGroundNav-v0"),
    ("", "occnav:occnav/AerialGroundNav-v0"),           # gymnasium imports the module first
    (_ENTRY_POINT, "occnav/AerialGroundNav-v0"),         # the entry point registers it
], ids=["import", "module-prefix", "entry-point"])
def test_env_is_made_by_id_in_a_fresh_interpreter(prefix, env_id):
    r = _python(_MAKE.format(prefix=prefix, env_id=env_id))
    assert r.returncode == 0 and r.stdout.strip().endswith("ok"), r.stderr[-2000:]


def test_env_takes_family_seed_and_warns_on_a_bare_family():
    from occnav.env import AerialGroundNavEnv

    env = AerialGroundNavEnv(world="wall-pillars:3")
    env.reset(seed=0)
    first = env.spec_world
    env.reset(seed=1)
    assert env.spec_world == first and first.name == "wall-pillars-3"   # one fixed world
    env.close()
    with pytest.warns(DeprecationWarning, match="wall-pillars:SEED"):
        AerialGroundNavEnv(world="wall-pillars").close()
