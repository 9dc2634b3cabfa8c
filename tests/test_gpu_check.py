"""The prepared GPU script runs end to end on the CPU on the tiny config, so it cannot rot."""
import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_gpu_check_runs_on_the_cpu_with_the_tiny_config(tmp_path):
    out = tmp_path / "gpu.json"
    r = subprocess.run([sys.executable, str(ROOT / "experiments/perf/gpu_check.py"), "--device", "auto",
                        "--config", "tiny", "--runs", "2", "--json", str(out)],
                       capture_output=True, text=True, timeout=600, env={"OMP_NUM_THREADS": "1", "PATH": ""})
    assert r.returncode == 0, r.stderr[-2000:]
    res = json.loads(out.read_text())
    assert res["paper"]["fps"] > 0 and res["train"]["loss_finite"]
    assert [n["model"] for n in res["nav"]] == ["occrwkv", "sconet"]
    assert "FPS" in r.stdout and "sparse conv" in r.stdout
    sparse = res["sparse"]
    if sparse["spconv"]:          # the test extra installs spconv's CPU build: both backends agree
        assert sparse["max_abs_prob_diff"] < 1e-4 and sparse["labels_equal_fraction"] > 0.999
