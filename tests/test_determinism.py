"""A trial's row is the same under load and on a CPU without AVX-512 (numpy's other kernels).

Each trial runs in a fresh interpreter, as a benchmark worker does: once as it is, once with
numpy's AVX-512 paths switched off (the kernels an AVX2-only CPU takes), and once with a
process spinning on every core beside it (a loaded machine: the planner's wall-clock safety
net must not decide anything)."""
import json
import os
import subprocess
import sys
import time

import pytest

WORLD = """name: occluded-block
bounds: [-5, -4, 5, 4]
start: [-4.0, 0.0]
goal: [4.0, 0.5]
objects:
  - {shape: box, class: building, center: [-1.0, 0.0, 1.5], size: [0.4, 3.0, 3.0]}
  - {shape: box, class: car, center: [1.5, 0.8, 0.4], size: [1.0, 1.6, 0.8]}
  - {shape: cylinder, class: pole, center: [2.5, -1.2, 1.0], radius: 0.2, height: 2.0}
"""
RUN = """
import json, sys
from occnav.trial import TrialConfig, run_trial
cfg = TrialConfig(lidar_h_res=180, lidar_rate_hz=5.0, time_limit_s=40.0, planner_iterations=300)
rows = [run_trial(sys.argv[1], m, 3, cfg) for m in ("none", "oracle:recall=0.7,fp=0.01")]
keys = ("status", "movement_time_s", "energy_j", "path_length_m", "replans", "trajectory")
print(json.dumps([{k: r[k] for k in keys} for r in rows]))
"""
HOG = "import time\nt = time.time() + 120\nwhile time.time() < t: pass\n"


def _rows(world, **env):
    out = subprocess.run([sys.executable, "-c", RUN, str(world)], capture_output=True, text=True, timeout=600,
                         env={**os.environ, "OMP_NUM_THREADS": "1", **env})
    assert out.returncode == 0, out.stderr[-2000:]
    return json.loads(out.stdout.strip().splitlines()[-1])


@pytest.fixture(scope="module")
def world(tmp_path_factory):
    path = tmp_path_factory.mktemp("det") / "occluded.yaml"
    path.write_text(WORLD)
    return path


@pytest.fixture(scope="module")
def reference(world):
    return _rows(world)


def test_rows_are_the_same_without_avx512_kernels(world, reference):
    assert _rows(world, NPY_DISABLE_CPU_FEATURES="X86_V4 AVX512_ICL AVX512_SPR") == reference


def test_rows_are_the_same_on_a_loaded_machine(world, reference):
    hogs = [subprocess.Popen([sys.executable, "-c", HOG]) for _ in range(os.cpu_count() or 2)]
    try:
        time.sleep(0.2)
        assert _rows(world) == reference
    finally:
        for h in hogs:
            h.kill()
            h.wait()
