"""`--device` for the perception of `occnav trial` and `occnav bench`: CPU by default, `auto` falls
back to the CPU without a GPU, an unavailable GPU is one error line before any trial, and only a
device other than the CPU enters a network trial's key (older rows stay valid for `--resume`)."""
import json

import pytest
import torch
import yaml

from occnav.bench import Experiment, config_hash, make_tasks, module_fingerprint, run_task
from occnav.cli import main
from occnav.trial import TrialConfig

# test_trial's tiny trial, cut short: only where perception runs is under test
SHORT = {"lidar_h_res": 120, "lidar_rate_hz": 5.0, "time_limit_s": 3.0, "planner_iterations": 200}
EMPTY = """name: small-empty
bounds: [-4, -3, 4, 3]
start: [-3.0, 0.0]
goal: [3.0, 0.0]
objects: []
"""
CUDA_ERROR = "error: --device: 'cuda' requested but CUDA is not available (use cpu or auto)"


@pytest.fixture()
def no_gpu(monkeypatch):
    """The machine without a GPU, also where the tests run on one."""
    monkeypatch.setattr(torch.cuda, "is_available", lambda: False)


@pytest.fixture()
def files(tmp_path):
    import occrwkv

    (tmp_path / "empty.yaml").write_text(EMPTY)
    (tmp_path / "short.yaml").write_text(yaml.safe_dump({"trial": SHORT}))
    # random weights on the tiny grid: only the plumbing is under test
    occrwkv.save_checkpoint(occrwkv.build("sconet", "tiny"), tmp_path / "sconet_tiny.pt")
    return tmp_path


def test_auto_without_a_gpu_runs_on_the_cpu_and_the_row_says_so(files, no_gpu):
    out = files / "t"
    rc = main(["trial", "--world", str(files / "empty.yaml"), "--perception", "sconet",
               "--checkpoint", str(files / "sconet_tiny.pt"), "--config", str(files / "short.yaml"),
               "--device", "auto", "--out", str(out)])
    assert rc in (0, 1)  # 3 sim s rarely reach the goal: the row is what counts
    row = json.loads((out / "metrics.json").read_text())
    assert row["perception_device"] == "cpu" and row["perception_calls"] >= 1


@pytest.mark.parametrize("command", [
    ["trial", "--world", "WORLD", "--perception", "none"],
    ["bench", "--worlds", "WORLD", "--perception", "none", "--workers", "0", "--no-progress"],
])
def test_cuda_without_a_gpu_is_one_line_before_any_trial(files, no_gpu, capsys, command):
    out = files / "out"
    argv = [str(files / "empty.yaml") if a == "WORLD" else a for a in command]
    rc = main(argv + ["--device", "cuda", "--out", str(out)])
    err = capsys.readouterr().err
    assert rc == 2 and err == f"occnav {command[0]}: {CUDA_ERROR}\n"
    assert not out.exists()  # nothing started, nothing written


def test_a_network_module_on_an_unavailable_gpu_is_a_device_error(files, no_gpu):
    from occnav.perception import make_module
    from occrwkv.device import DeviceError

    with pytest.raises(DeviceError, match="CUDA is not available"):
        make_module("sconet", str(files / "sconet_tiny.pt"), device="cuda")
    assert make_module("sconet", str(files / "sconet_tiny.pt")).device == "cpu"
    assert make_module("oracle", device="cuda").name == "oracle"  # takes no device: nothing asked of CUDA


def test_only_a_device_other_than_cpu_enters_a_network_trials_key(files):
    ckpt = str(files / "sconet_tiny.pt")
    exp = Experiment(name="t", worlds=(str(files / "empty.yaml"),), perception=("none", "sconet", "oracle"),
                     checkpoints=(("sconet", ckpt),), trial=TrialConfig(**SHORT))
    cpu = {t["perception"]: t for t in make_tasks(exp)}
    assert cpu == {t["perception"]: t for t in make_tasks(exp, "cpu")}
    # the key as it was before devices existed: `--resume` over older rows keeps them
    assert cpu["sconet"]["config_hash"] == config_hash(exp.trial, ckpt, module_fingerprint("sconet", ckpt))
    assert cpu["none"]["config_hash"] == config_hash(exp.trial, None)
    gpu = {t["perception"]: t for t in make_tasks(exp, "cuda")}
    assert gpu["sconet"]["key"] != cpu["sconet"]["key"] and gpu["sconet"]["device"] == "cuda"
    assert gpu["sconet"]["key"] != {t["perception"]: t for t in make_tasks(exp, "cuda:1")}["sconet"]["key"]
    for name in ("none", "oracle"):  # they run on the CPU whatever is asked: the same rows
        assert gpu[name]["key"] == cpu[name]["key"] and gpu[name]["device"] == "cpu"


def test_a_gpu_task_on_a_machine_without_one_is_an_error_row_naming_the_device(files, no_gpu):
    exp = Experiment(name="t", worlds=(str(files / "empty.yaml"),), perception=("sconet",),
                     checkpoints=(("sconet", str(files / "sconet_tiny.pt")),), trial=TrialConfig(**SHORT))
    row = run_task(make_tasks(exp, "cuda")[0])
    assert row["status"] == "error" and row["error_kind"] == "trial" and "CUDA is not available" in row["error"]
    assert row["perception_device"] == "cuda"
