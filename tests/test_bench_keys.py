"""A task's key changes with what its row depends on, so that `--resume` never keeps stale rows."""
import shutil

import pytest

from occnav.bench import config_hash, module_fingerprint
from occnav.perception import REGISTRY
from occnav.trial import TrialConfig


def test_modules_without_weights_keep_their_old_keys():
    assert module_fingerprint("none", None) is None
    assert module_fingerprint("oracle:recall=0.5,fp=0", None) is None
    cfg = TrialConfig()
    assert config_hash(cfg, None, None) == config_hash(cfg, None)


def test_a_retrained_checkpoint_changes_the_key(tmp_path):
    shipped = REGISTRY["occrwkv"].checkpoint
    a, b = tmp_path / "a.pt", tmp_path / "b.pt"
    shutil.copy(shipped, a)
    b.write_bytes(a.read_bytes() + b"\0")     # other weights, same name pattern
    fa, fb = module_fingerprint("occrwkv", str(a)), module_fingerprint("occrwkv", str(b))
    assert fa["weights"] != fb["weights"]
    cfg = TrialConfig()
    assert config_hash(cfg, str(a), fa) != config_hash(cfg, str(a), fb)
    # the shipped checkpoint carries its recorded fusion threshold into the key
    assert module_fingerprint("occrwkv", None)["threshold"] is not None


def test_rows_run_before_persistence_existed_keep_their_keys():
    """Session 5's `none` row of the default benchmark was keyed before `prediction_persistence`
    existed: the same config with persistence 1 gives its key, the new default another."""
    import dataclasses
    import json
    from pathlib import Path

    from occnav.bench import load_experiment

    root = Path(__file__).resolve().parents[1]
    rows = [json.loads(line) for line in open(root / "docs/results/table3_persistence1_trials.jsonl")]
    old = next(r for r in rows if r["perception"] == "none")
    trial = load_experiment(root / "experiments/table3.yaml").trial
    assert trial.prediction_persistence == 2
    # ... and before the stall recovery, the controller's path clock and the landing guard (off = as before)
    before = dataclasses.replace(trial, prediction_persistence=1, stall_recovery_s=None, track_max_lag_m=None,
                                 landing_guard_m=None)
    assert config_hash(before, None, None) == old["config_hash"]
    assert config_hash(trial, None, None) != old["config_hash"]


def test_the_input_a_network_gets_is_in_its_key(tmp_path):
    """auto gives a checkpoint trained on the accumulated input that input: its rows must not share
    a key with the same checkpoint forced onto the scan, while scan checkpoints keep auto == scan."""
    import dataclasses

    import occrwkv
    from occnav.mapping import MapConfig

    acc = tmp_path / "acc.pt"
    occrwkv.save_checkpoint(occrwkv.build("occrwkv", "tiny"), acc, input_mode="accumulated")
    fp = module_fingerprint("occrwkv", str(acc))
    assert fp["input_mode"] == "accumulated"
    auto, scan = TrialConfig(), dataclasses.replace(TrialConfig(), map=MapConfig(input_mode="scan"))
    assert config_hash(auto, str(acc), fp) != config_hash(scan, str(acc), fp)
    forced = dataclasses.replace(TrialConfig(), map=MapConfig(input_mode="accumulated"))
    assert config_hash(auto, str(acc), fp) == config_hash(forced, str(acc), fp)
    sco = module_fingerprint("sconet", None)          # the shipped SCONet: trained on scans
    assert "input_mode" not in sco
    assert config_hash(auto, None, sco) == config_hash(scan, None, sco)


def test_stall_recovery_is_in_the_key_only_when_on():
    import dataclasses

    off = TrialConfig(stall_recovery_s=None)
    assert config_hash(off, None, None) == config_hash(dataclasses.replace(off, stall_progress_m=2.0), None, None)
    on = dataclasses.replace(off, stall_recovery_s=30.0)
    assert config_hash(on, None, None) != config_hash(off, None, None)
    assert config_hash(on, None, None) != config_hash(dataclasses.replace(on, stall_progress_m=2.0), None, None)
    # when it ends (session 22): "start" keeps the keys of every row before it, "best" is a new key
    assert config_hash(dataclasses.replace(on, stall_recovery_until="start"), None, None) == config_hash(on, None, None)
    assert config_hash(dataclasses.replace(on, stall_recovery_until="best"), None, None) != config_hash(on, None, None)
    assert config_hash(dataclasses.replace(off, stall_recovery_until="best"), None, None) == config_hash(off, None, None)


def test_the_likely_obstacle_price_is_in_a_network_modules_key_only_when_on():
    import dataclasses

    fp = module_fingerprint("occrwkv", None)
    off = TrialConfig()
    on = dataclasses.replace(off, prediction_risk_min_confidence=0.4, prediction_risk_j_per_m=300.0)
    assert config_hash(on, None, fp) != config_hash(off, None, fp)
    assert config_hash(on, None, fp) != config_hash(dataclasses.replace(on, prediction_risk_j_per_m=1000.0), None, fp)
    assert config_hash(off, None, fp) == config_hash(dataclasses.replace(off, prediction_risk_j_per_m=5.0), None, fp)
    # none and the oracles have no probabilities: their rows are the same and keep their keys
    assert config_hash(on, None, None) == config_hash(off, None, None)
    # the shortcut condition (session 20): off keeps rule 12c's keys, on is a new key, and it
    # means nothing without the price
    ahead = dataclasses.replace(on, prediction_risk_hop_ahead=True)
    assert config_hash(ahead, None, fp) != config_hash(on, None, fp)
    assert config_hash(dataclasses.replace(off, prediction_risk_hop_ahead=True), None, fp) == config_hash(off, None, fp)
    assert config_hash(ahead, None, None) == config_hash(off, None, None)


@pytest.mark.parametrize("field, on, other", [("prediction_near_seen_voxels", 2.0, 3.0),        # session 20
                                               ("prediction_invalidate_within_s", 5.0, 3.0)])   # session 21
def test_a_gated_module_filter_is_in_a_network_modules_key_only_when_on(field, on, other):
    import dataclasses

    fp = module_fingerprint("occrwkv", None)
    off = TrialConfig()
    set_on = dataclasses.replace(off, **{field: on})
    assert config_hash(set_on, None, fp) != config_hash(off, None, fp)
    assert config_hash(set_on, None, fp) != config_hash(dataclasses.replace(off, **{field: other}), None, fp)
    assert config_hash(set_on, None, None) == config_hash(off, None, None)   # none and the oracles: unchanged
