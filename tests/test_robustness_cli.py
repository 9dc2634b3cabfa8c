"""Issue 12, the other tools: outputs and numbers checked before the work, `occnav score`
refusing partial or out-of-range predictions, and the env refusing non-finite actions."""
from __future__ import annotations

import numpy as np
import pytest

import occnav.trial
from occnav.cli import main
from occrwkv.data import io

EMPTY = "name: small-empty\nbounds: [-4, -3, 4, 3]\nstart: [-3.0, 0.0]\ngoal: [3.0, 0.0]\nobjects: []\n"


@pytest.fixture()
def world(tmp_path):
    path = tmp_path / "empty.yaml"
    path.write_text(EMPTY)
    return str(path)


@pytest.fixture()
def no_simulation(monkeypatch):
    """Any of these errors must come before the simulation starts."""
    def fail(*a, **kw):
        raise AssertionError("the simulation started")

    monkeypatch.setattr(occnav.trial, "simulate", fail)


@pytest.mark.parametrize("extra,words", [
    (["--seed", "-1"], "--seed: must be >= 0"),
    (["--perception", "oracle", "--checkpoint", "x.pt"], "perception 'oracle' has no checkpoint"),
    (["--perception", "none", "--checkpoint", "x.pt"], "perception 'none' has no checkpoint"),
    (["--set", "trial.prediction_risk_min_confidence=2"], "--set: trial.prediction_risk_min_confidence: must be in (0, 1)"),
    (["--set", "trial.nope=1"], "--set: trial.nope: unknown field"),
])
def test_trial_bad_numbers_and_checkpoints_fail_up_front(world, tmp_path, capsys, no_simulation, extra, words):
    rc = main(["trial", "--world", world, "--out", str(tmp_path / "t"), *extra])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and "\n" not in err and words in err, err


def test_trial_out_naming_a_file_fails_before_the_simulation(world, tmp_path, capsys, no_simulation):
    existing = tmp_path / "metrics.json"
    existing.write_text("{}")
    for out, words in ((existing, "exists and is not a directory"), (existing / "sub", "is a file")):
        rc = main(["trial", "--world", world, "--out", str(out)])
        err = capsys.readouterr().err.strip()
        assert rc == 2 and "\n" not in err and words in err and "--out" in err, err
    assert existing.read_text() == "{}"


def test_plan_negative_seed_and_bad_out_fail_before_planning(world, tmp_path, capsys, monkeypatch):
    import planners

    monkeypatch.setattr(planners, "plan", lambda *a, **kw: pytest.fail("planning started"))
    assert main(["plan", world, "--seed", "-1"]) == 2
    assert "--seed: must be >= 0" in capsys.readouterr().err
    blocker = tmp_path / "file"
    blocker.write_text("x")
    assert main(["plan", world, "--out", str(blocker / "r.json")]) == 2
    assert main(["plan", world, "--plot", str(tmp_path)]) == 2  # a folder, not a PNG name
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 2 and "--out" in err[0] and "--plot: is a directory" in err[1]


DIMS = (4, 4, 4)


def _frames(data, pred, n=4, skip=(), pred_value=10):
    for f in range(n):
        io.write_voxel_labels(io.frame_path(data, "08", "voxels", f, ".label"), np.full(DIMS, 10, np.uint16))
        io.write_voxel_bits(io.frame_path(data, "08", "voxels", f, ".invalid"), np.zeros(DIMS, bool))
        if f not in skip:
            io.write_voxel_labels(io.frame_path(pred, "08", "predictions", f, ".label"),
                                  np.full(DIMS, pred_value, np.uint16))


def _score(data, pred):
    return main(["score", "--dataset", str(data), "--predictions", str(pred), "--dims", "4", "4", "4"])


def test_score_stops_at_the_first_missing_prediction(tmp_path, capsys):
    data, pred = tmp_path / "data", tmp_path / "pred"
    _frames(data, pred, skip=(1, 3))
    assert _score(data, pred) == 2  # was: 2 of 4 frames scored, exit 0
    last = capsys.readouterr().err.strip().splitlines()[-1]
    assert last.startswith("occnav score: error:") and "predictions/000001.label" in last
    assert "missing prediction (2 of 4 labelled frames" in last
    _frames(data, pred)
    assert _score(data, pred) == 0 and "4 frames" in capsys.readouterr().out


@pytest.mark.parametrize("value", [300, 9])  # 9: a learning id (road) written as if it were raw
def test_score_refuses_ids_that_are_no_semantickitti_label(tmp_path, capsys, value):
    data, pred = tmp_path / "data", tmp_path / "pred"
    _frames(data, pred, n=1, pred_value=value)
    assert _score(data, pred) == 2
    last = capsys.readouterr().err.strip().splitlines()[-1]
    assert "000000.label" in last and f"e.g. {value} in 64 voxels" in last and "learning_to_raw" in last


def test_env_refuses_non_finite_actions_and_still_clips_finite_ones():
    from occnav.env import AerialGroundNavEnv
    from occnav.world.spec import WorldSpec

    env = AerialGroundNavEnv(world=WorldSpec(name="e", bounds=(-6, -6, 6, 6), start=(-4.0, 0.0), goal=(4.0, 0.0)))
    try:
        env.reset(seed=0)
        for bad in (np.nan, np.inf, -np.inf):
            a = np.zeros(5, np.float32)
            a[0] = bad
            with pytest.raises(ValueError, match="action must be finite"):
                env.step(a)
        obs, *_ = env.step(np.array([5.0, 0, 0, 0, -1], np.float32))  # out of range: clipped, not refused
        assert np.all(np.isfinite(obs["state"])) and np.all(np.isfinite(env.robot.state.position))
    finally:
        env.close()


def test_score_json_into_a_file_path_fails_before_scoring(tmp_path, capsys):
    data, pred = tmp_path / "data", tmp_path / "pred"
    _frames(data, pred, n=1)
    blocker = tmp_path / "file"
    blocker.write_text("x")
    rc = main(["score", "--dataset", str(data), "--predictions", str(pred), "--dims", "4", "4", "4",
               "--json", str(blocker / "s.json")])
    captured = capsys.readouterr()
    assert rc == 2 and "--json" in captured.err and "frames" not in captured.out


def test_eval_records_a_threshold_only_when_asked_and_only_for_a_shipped_checkpoint(tmp_path, capsys):
    import shutil

    from occnav.perception import SHIPPED_CHECKPOINTS

    data = tmp_path / "data"
    data.mkdir()
    assert main(["eval", "--model", "occrwkv", "--data", str(data), "--record"]) == 2
    assert "--record: records what --choose-threshold chose" in capsys.readouterr().err
    copy = tmp_path / "mine.pt"
    shutil.copy(SHIPPED_CHECKPOINTS["occrwkv"], copy)
    assert main(["eval", "--model", "occrwkv", "--checkpoint", str(copy), "--data", str(data),
                 "--choose-threshold", "--record"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "mine.pt" in err[0] and "only a shipped checkpoint" in err[0]
