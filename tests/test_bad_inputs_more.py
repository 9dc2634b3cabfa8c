"""Issue 12, the defects the last `experiments/robustness/bad_inputs.py` run left: each bad input
is one line naming the file or flag and the field, exit 2, no traceback, before any work starts,
and nothing already written is lost. No test here runs a trial, a plan or an evaluation."""
from __future__ import annotations

import json

import pytest

import occnav.bench
import occnav.trial
from occnav.cli import main

WORLD = ("name: small\nbounds: [-4, -3, 4, 3]\nstart: [-3.0, 0.0]\ngoal: [3.0, 0.0]\nobjects:\n"
         "  - {shape: box, class: building, center: [0.0, 2.0, 0.5], size: [0.5, 0.5, 1.0]}\n")
TINY_TRIAL = "{lidar_h_res: 90, lidar_rate_hz: 5.0, time_limit_s: 8.0, planner_iterations: 150}"


def one_line(capsys) -> str:
    """The one line on stderr (argparse's usage lines aside); fails on more, or on a traceback."""
    err = capsys.readouterr().err
    lines = [l for l in err.strip().splitlines() if l.strip() and not l.startswith(("usage:", " "))]
    assert len(lines) == 1 and "Traceback" not in err, err
    return lines[0]


def fails(capsys, argv) -> str:
    """`occnav ARGV` exits 2 with one line (a library error or an argparse one); that line."""
    try:
        rc = main(argv)
    except SystemExit as exit_:  # argparse
        rc = exit_.code
    assert rc == 2
    return one_line(capsys)


@pytest.fixture()
def world(tmp_path):
    path = tmp_path / "small.yaml"
    path.write_text(WORLD)
    return str(path)


@pytest.fixture()
def experiment(tmp_path, world):
    path = tmp_path / "exp.yaml"
    path.write_text(f"name: tiny\nworlds:\n  files: [{world}]\nperception: [none]\ntrials_per_world: 1\n"
                    f"seed: 0\ntrial: {TINY_TRIAL}\n")
    return str(path)


@pytest.fixture()
def no_work(monkeypatch):
    """Any of these errors must come before a trial or a plan starts."""
    def fail(*a, **kw):
        raise AssertionError("the work started")

    monkeypatch.setattr(occnav.trial, "simulate", fail)
    monkeypatch.setattr(occnav.bench, "run_task", fail)
    import planners

    monkeypatch.setattr(planners, "plan", fail)


# ---- world generate --name '' (a world file that would not load again) --------------------------
def test_generate_empty_name_is_refused_and_writes_nothing(tmp_path, capsys):
    out = tmp_path / "g.yaml"
    line = fails(capsys, ["world", "generate", "urban", "--seed", "0", "--out", str(out), "--name", ""])
    assert "--name: must be a non-empty world name" in line and not out.exists()


# ---- plan --time-budget nan / --iterations 0 ----------------------------------------------------
@pytest.mark.parametrize("flag,value,words", [
    ("--time-budget", "nan", "must be a finite number of seconds > 0"),
    ("--time-budget", "inf", "must be a finite number of seconds > 0"),
    ("--time-budget", "0", "must be a finite number of seconds > 0"),
    ("--time-budget", "-5", "must be a finite number of seconds > 0"),
    ("--iterations", "0", "must be >= 1"),
    ("--iterations", "-10", "must be >= 1"),
])
def test_plan_impossible_budgets_are_refused_before_planning(world, capsys, no_work, flag, value, words):
    line = fails(capsys, ["plan", world, flag, value])
    assert f"argument {flag}: {words}" in line, line


# ---- trial configs: duplicate keys (the one YAML loader), lidar_h_res: 0 -------------------------
@pytest.mark.parametrize("text,words", [
    ("lidar_h_res: 90\ntime_limit_s: 8.0\ntime_limit_s: 500.0\n", "time_limit_s: duplicate key at line 3"),
    ("{lidar_h_res: 0, time_limit_s: 8.0}\n", "trial.lidar_h_res: must be >= 1"),
    ("{lidar_h_res: 90, planner_iterations: 0}\n", "trial.planner_iterations: must be >= 1"),
    ("{lidar_h_res: 90, lidar_range_m: 0.0}\n", "trial.lidar_range_m: must be > 0"),
    ("{lidar_h_res: 90, time_limit_s: [8.0\n", "malformed YAML at line 2"),
])
def test_trial_config_duplicates_and_zero_overrides_fail_before_the_simulation(world, tmp_path, capsys, no_work,
                                                                                text, words):
    cfg = tmp_path / "cfg.yaml"
    cfg.write_text(text)
    line = fails(capsys, ["trial", "--world", world, "--out", str(tmp_path / "t"), "--config", str(cfg)])
    assert str(cfg) in line and words in line, line


def test_every_yaml_file_refuses_a_duplicate_key(tmp_path):
    from occnav.errors import ConfigError
    from occnav.trial import TrialConfig
    from occrwkv.configio import read_yaml
    from occrwkv.errors import OccRWKVError
    from occrwkv.train import TrainConfig, TrainConfigError

    f = tmp_path / "d.yaml"
    f.write_text("map: {prediction_policy: a, prediction_policy: b}\n")   # nested
    with pytest.raises(OccRWKVError, match=r"prediction_policy: duplicate key at line 1"):
        read_yaml(f)
    with pytest.raises(ConfigError, match=r"d.yaml: prediction_policy: duplicate key"):
        TrialConfig.from_yaml(f)
    f.write_text("epochs: 1\nlr: 0.1\nlr: 0.2\n")
    with pytest.raises(TrainConfigError, match=r"d.yaml: lr: duplicate key at line 3"):
        TrainConfig.from_yaml(f)
    f.write_text("base: &b {epochs: 1}\n<<: *b\nlr: 0.1\n")  # a merge key is no duplicate
    assert read_yaml(f)["lr"] == 0.1


# ---- bench: checkpoints no trial reads, --perception empty or twice, --trials 10**12 ------------
@pytest.mark.parametrize("extra,words", [
    (["--checkpoint", "occrwkv=x.pt", "--perception", "none"],
     "--checkpoint: 'occrwkv' is not among the modules this sweep runs (none)"),
    (["--checkpoint", "telepathy=x.pt"], "--checkpoint: 'telepathy' is not a perception module"),
    (["--perception", ""], "--perception: no perception module given"),
    (["--perception", "none,none"], "--perception: 'none' given twice"),
    (["--perception", "none,,oracle"], "--perception: an empty module name"),
    (["--trials", str(10 ** 12), "--workers", "1"], "--trials: at most 10000 trials per world"),
    (["--set", "trial.no_such=1"], "--set: trial.no_such: unknown field"),
    (["--set", "lidar_h_res=5"], "--set: expected trial.FIELD=VALUE, got 'lidar_h_res=5'"),
    (["--set", "trial.lidar_h_res=0"], "--set: trial.lidar_h_res: must be >= 1"),
    (["--set", "trial.lidar.x=1"], "--set: trial.lidar.x: trial.lidar is not a mapping of fields"),
])
def test_bench_bad_flags_fail_up_front(experiment, tmp_path, capsys, no_work, extra, words):
    out = tmp_path / "o"
    line = fails(capsys, ["bench", experiment, "--out", str(out), "--no-plots", "--no-progress", *extra])
    assert words in line, line
    assert not out.exists()


def test_bench_set_changes_one_trial_setting_and_keeps_the_rest():
    from occnav.bench import load_experiment, override_trial

    trial = load_experiment().trial
    new = override_trial(trial, ["trial.prediction_risk_min_confidence=0.4", "trial.prediction_risk_j_per_m=400",
                                 "trial.map.carve_stride=1"])
    assert (new.prediction_risk_min_confidence, new.prediction_risk_j_per_m, new.map.carve_stride) == (0.4, 400, 1)
    assert new.lidar_h_res == trial.lidar_h_res and new.map.prediction_policy == trial.map.prediction_policy
    assert override_trial(trial, ["trial.landing_guard_m=null"]).landing_guard_m is None


@pytest.mark.parametrize("text,words", [
    ("name: [x\n", "malformed YAML at line 2, column 1"),
    ("worlds: [a.yaml]\nperception: [none, none]\n", "perception: 'none' given twice"),
    ("worlds: [a.yaml]\ntrials_per_world: 1000000\n", "trials_per_world: at most 10000"),
    (f"worlds: [a.yaml]\ntrial: {{lidar_h_res: 0}}\n", "trial.lidar_h_res: must be >= 1"),
])
def test_bad_experiment_files_are_one_line(tmp_path, capsys, no_work, text, words):
    f = tmp_path / "e.yaml"
    f.write_text(text)
    line = fails(capsys, ["bench", str(f), "--out", str(tmp_path / "o"), "--no-plots", "--no-progress"])
    assert line.startswith(f"occnav bench: error: {f}: ") and words in line, line


def test_a_checkpoint_no_trial_reads_is_an_error_unless_the_flag_replaced_the_modules(tmp_path, world, capsys,
                                                                                       no_work):
    from occnav.bench import check_perception, load_experiment
    from occnav.errors import ConfigError

    f = tmp_path / "e.yaml"
    f.write_text(f"worlds: [{world}]\nperception: [none]\ncheckpoints: {{occrwvk: x.pt}}\n")  # a typo
    with pytest.raises(ConfigError, match="checkpoints: 'occrwvk' is an unknown module"):
        check_perception(load_experiment(f))
    # the file's checkpoint of a module that --perception leaves out is dropped: the sweep starts
    f.write_text(f"worlds: [{world}]\nperception: [none, occrwkv]\ncheckpoints: {{occrwkv: x.pt}}\n")
    main(["bench", str(f), "--perception", "none", "--out", str(tmp_path / "o"), "--workers", "0",
          "--no-plots", "--no-progress"])
    rows = [json.loads(l) for l in (tmp_path / "o" / "trials.jsonl").read_text().splitlines()]
    assert [(r["perception"], r["checkpoint"]) for r in rows] == [("none", None)]
    assert "the work started" in rows[0]["error"]  # (no_work's stand-in for the trial)


def test_bench_with_a_folder_for_trials_jsonl_is_one_line_and_keeps_it(experiment, tmp_path, capsys, no_work):
    out = tmp_path / "o"
    (out / "trials.jsonl").mkdir(parents=True)
    for resume in (["--resume"], []):
        line = fails(capsys, ["bench", experiment, "--out", str(out), "--no-plots", "--no-progress",
                              "--workers", "0", *resume])
        assert f"{out / 'trials.jsonl'}: exists and is not a regular file" in line, line
        assert (out / "trials.jsonl").is_dir() and not list(out.glob("*.bak"))


# ---- rows without the fields every row has: bench --resume and report --------------------------
def _done_row(experiment) -> dict:
    """A finished row for the experiment's only task, as `occnav bench` writes it."""
    from occnav.bench import load_experiment, make_tasks

    task = make_tasks(load_experiment(experiment))[0]
    return {**{k: task[k] for k in ("key", "world", "perception", "seed", "checkpoint", "config_hash")},
            "success": True, "status": "success", "planner": "default", "movement_time_s": 6.0, "energy_j": 100.0,
            "fly_fraction": 0.0, "path_length_m": 6.0, "wall_time_s": 1.0}


def test_resume_warns_about_rows_without_fields_keeps_them_and_runs_nothing_done(experiment, tmp_path, capsys,
                                                                                 no_work):
    out = tmp_path / "o"
    out.mkdir()
    text = json.dumps(_done_row(experiment)) + '\n{"foo": 1}\n'
    (out / "trials.jsonl").write_text(text)
    assert main(["bench", experiment, "--out", str(out), "--resume", "--no-plots", "--no-progress",
                 "--workers", "0"]) == 0
    err = capsys.readouterr().err
    assert "trials.jsonl:2: skipped, not a trial row: no key, world, perception, seed, success fields" in err
    assert (out / "trials.jsonl").read_text() == text  # nothing lost, nothing run again


@pytest.mark.parametrize("content,words", [
    ("", "no trial rows: the file is empty"),
    ("not json\nnull\n[]\n{{{\n", "no usable trial row (4 lines skipped; line 1: not valid JSON"),
    ('{"foo": 1}\n', "no usable trial row (1 line skipped; line 1: not a trial row: no key"),
])
def test_report_without_a_usable_row_is_an_error(tmp_path, capsys, content, words):
    (tmp_path / "trials.jsonl").write_text(content)
    line = fails(capsys, ["report", str(tmp_path), "--no-plots"])
    assert f"{tmp_path / 'trials.jsonl'}: {words}" in line, line
    assert not (tmp_path / "table.md").exists()


def test_report_skips_a_row_without_fields_with_a_warning(experiment, tmp_path, capsys):
    (tmp_path / "trials.jsonl").write_text(json.dumps(_done_row(experiment)) + '\n{"foo": 1}\n')
    assert main(["report", str(tmp_path), "--no-plots"]) == 0
    out, err = capsys.readouterr()
    assert "trials.jsonl:2: skipped, not a trial row" in err and "| none |" in out and "| ? |" not in out


# ---- dataset --frames-per-world 10**12 ----------------------------------------------------------
@pytest.mark.parametrize("worlds,frames,words", [
    ("1", str(10 ** 12), "--frames-per-world: at most 999999 (six-digit frame numbers)"),
    ("2000", "999", "--frames-per-world: the planned dataset has 1998000 frames"),
])
def test_dataset_of_absurd_size_is_refused_before_planning(tmp_path, capsys, worlds, frames, words):
    out = tmp_path / "ds"
    line = fails(capsys, ["dataset", "--no-progress", "--families", "urban", "--worlds", worlds,
                          "--frames-per-world", frames, "--val-worlds", "0", "--test-family", "none",
                          "--out", str(out)])
    assert words in line, line
    assert not out.exists()


# ---- train --lr-decay / --time-limit-min ---------------------------------------------------------
@pytest.mark.parametrize("flag,value,words", [
    ("--lr-decay", "-1", "--lr-decay: must be in (0, 1], got -1.0"),
    ("--lr-decay", "0", "--lr-decay: must be in (0, 1]"),
    ("--lr-decay", "1.5", "--lr-decay: must be in (0, 1]"),
    ("--time-limit-min", "-1", "--time-limit-min: must be > 0"),
    ("--time-limit-min", "0", "--time-limit-min: must be > 0"),
])
def test_train_impossible_schedule_fails_before_reading_data(tmp_path, capsys, flag, value, words):
    out = tmp_path / "run"
    line = fails(capsys, ["train", "--model", "occrwkv", "--config", "tiny", "--data", str(tmp_path / "nosuch"),
                          "--out", str(out), "--epochs", "1", "--log", "none", flag, value])
    assert words in line, line
    assert not out.exists()


def test_train_config_file_names_the_field(tmp_path):
    from occrwkv.train import TrainConfig, TrainConfigError

    f = tmp_path / "t.yaml"
    f.write_text("lr_decay: 0\n")
    with pytest.raises(TrainConfigError, match=r"t.yaml: lr_decay: must be in \(0, 1\]"):
        TrainConfig.from_yaml(f)
    assert TrainConfig(lr_decay=1.0, time_limit_min=0.5).lr_decay == 1.0


# ---- eval --also with a corrupt or missing checkpoint: one line, before any evaluation -----------
@pytest.fixture(scope="module")
def eval_setup(tmp_path_factory):
    import torch

    import occrwkv
    from test_semkitti_io import write_tiny_dataset

    root = tmp_path_factory.mktemp("eval_also")
    data = write_tiny_dataset(root / "data", {"00": 1, "01": 1}, seed=5)
    torch.manual_seed(0)
    good = root / "occrwkv.pt"
    occrwkv.save_checkpoint(occrwkv.build("occrwkv", "tiny"), good)
    corrupt = root / "corrupt.pt"
    corrupt.write_bytes(bytes(range(256)) * 16)
    return data, good, corrupt


@pytest.mark.parametrize("also,words", [
    ("nosuch:{corrupt}", "--also: not a readable checkpoint"),
    ("sconet:{corrupt}", "--also: not a readable checkpoint"),
    ("sconet:{missing}", "--also: checkpoint of sconet not found"),
])
def test_eval_bad_also_checkpoint_is_one_line_before_evaluating(eval_setup, tmp_path, capsys, monkeypatch,
                                                                also, words):
    import occrwkv.evaluate

    data, good, corrupt = eval_setup
    monkeypatch.setattr(occrwkv.evaluate, "evaluate_model", lambda *a, **kw: pytest.fail("evaluation started"))
    also = also.format(corrupt=corrupt, missing=tmp_path / "nosuch.pt")
    line = fails(capsys, ["eval", "--model", "occrwkv", "--checkpoint", str(good), "--data", str(data),
                          "--split", "val", "--fps-frames", "1", "--also", also])
    assert line.startswith("occnav eval: error: ") and words in line, line
