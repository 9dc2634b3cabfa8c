"""Issue 12, the sweep: a dead worker loses no trial, error rows are no navigation outcome,
resume reruns what it should, malformed rows are skipped loudly, bad flags fail up front."""
from __future__ import annotations

import json
import os
import signal

import pytest

from occnav.bench import Experiment, finished_keys, make_tasks, run_bench
from occnav.cli import main
from occnav.perception import PerceptionModule
from occnav.report import build_report, load_rows, summarize
from occnav.trial import TrialConfig

TINY = TrialConfig(lidar_h_res=120, lidar_rate_hz=5.0, time_limit_s=30.0, planner_iterations=200)
EMPTY = "name: small-empty\nbounds: [-4, -3, 4, 3]\nstart: [-3.0, 0.0]\ngoal: [3.0, 0.0]\nobjects: []\n"
TINY_YAML = "{lidar_h_res: 120, lidar_rate_hz: 5.0, time_limit_s: 30.0, planner_iterations: 200}"
ONCE_ENV = "OCCNAV_TEST_DIED_ONCE"  # a marker file: the spawned workers inherit the environment


class KillsItsWorker(PerceptionModule):
    """Dies like an out-of-memory kill, every time it is used."""

    uses_input = False

    def reset(self, world_spec):
        os.kill(os.getpid(), signal.SIGKILL)


class DiesOnce(PerceptionModule):
    """Kills its worker on the first trial only (a transient crash), then sees nothing."""

    uses_input = False

    def reset(self, world_spec):
        marker = os.environ[ONCE_ENV]
        if not os.path.exists(marker):
            open(marker, "w").close()
            os._exit(3)

    def complete(self, scan, local_occupancy, points_grid, pose):
        from occnav.perception import NoPerception

        return NoPerception().complete(scan, local_occupancy, points_grid, pose)


class Raises(PerceptionModule):
    uses_input = False

    def reset(self, world_spec):
        raise RuntimeError("boom")


@pytest.fixture()
def world(tmp_path):
    path = tmp_path / "empty.yaml"
    path.write_text(EMPTY)
    return str(path)


def test_a_dead_worker_loses_no_trial_and_a_killer_becomes_an_infrastructure_row(world, tmp_path, monkeypatch):
    monkeypatch.setenv(ONCE_ENV, str(tmp_path / "died-once"))
    mods = ("none", f"{__name__}:DiesOnce", f"{__name__}:KillsItsWorker")
    exp = Experiment(name="t", worlds=(world,), perception=mods, trial=TINY)
    out = tmp_path / "run"
    rows = run_bench(exp, out, workers=2, progress=False, report=False)
    by = {r["perception"]: r for r in rows}
    assert len(rows) == 3 and set(by) == set(mods)  # one row per trial, none lost, none twice
    # the trial that ran beside a death, and the one that died once, were run again and finished
    assert by["none"]["success"] and by["none"].get("status") != "error"
    assert by[mods[1]]["success"] and (tmp_path / "died-once").exists()
    killer = by[mods[2]]
    assert killer["status"] == "error" and killer["error_kind"] == "infrastructure"
    assert "died 2 times" in killer["error"]
    # the report keeps it out of the navigation numbers and says so
    md = build_report(out, plots=False)
    s = {x["perception"]: x for x in summarize(load_rows(out / "trials.jsonl"))}
    assert s[mods[2]]["n"] == 0 and s[mods[2]]["n_errors"] == 1 and s["none"]["success_rate"] == 1.0
    assert "1 error row left out" in md and "1 infrastructure" in md
    # resume runs the infrastructure error again (it dies again, still one row per key in the report)
    assert finished_keys(out / "trials.jsonl") == {by["none"]["key"], by[mods[1]]["key"]}
    assert finished_keys(out / "trials.jsonl", "none") == {r["key"] for r in rows}


def test_report_leaves_error_rows_out_of_the_success_rate(tmp_path):
    row = lambda k, **kw: dict({"key": k, "world": "w", "seed": 0, "perception": "oracle", "planner": "p",
                                "success": True, "status": "success", "movement_time_s": 5.0, "energy_j": 50.0,
                                "fly_fraction": 0.0, "path_length_m": 6.0}, **kw)
    rows = [row("a"), dict(row("b", seed=1), success=False, status="error", movement_time_s=None, energy_j=None,
                           error="BrokenProcessPool: A process in the process pool was terminated abruptly")]
    s = summarize(rows)[0]
    # a legacy dead-worker row (no error_kind) is an infrastructure error: 100 %, not 50 %
    assert s["success_rate"] == 1.0 and s["n"] == 1 and s["n_errors"] == 1 and s["n_infrastructure_errors"] == 1
    assert rows[1]["spl_energy"] is None


def test_malformed_lines_are_skipped_with_a_warning_naming_them(world, tmp_path, capsys):
    exp = Experiment(name="t", worlds=(world,), perception=("none",), trial=TINY)
    out = tmp_path / "run"
    run_bench(exp, out, workers=0, progress=False, report=False)
    good = (out / "trials.jsonl").read_text()
    bad = good + 'null\n[1, 2]\n' + json.dumps(dict(json.loads(good), key="x", movement_time_s="fast")) + "\n"
    (out / "trials.jsonl").write_text(bad)
    capsys.readouterr()
    assert main(["report", str(out), "--no-plots"]) == 0
    err = capsys.readouterr().err
    for n, words in ((2, "null"), (3, "a list"), (4, "movement_time_s is 'fast'")):
        assert f"trials.jsonl:{n}: skipped" in err and words in err
    # resume reads the same file: it warns too, and runs nothing (the good row is done)
    assert run_bench(exp, out, workers=0, resume=True, progress=False, report=True) == []
    assert "trials.jsonl:2: skipped" in capsys.readouterr().err


def test_resume_reruns_error_rows_unless_kept_and_exit_code_follows_remaining_errors(world, tmp_path, capsys):
    f = tmp_path / "e.yaml"
    f.write_text(f"name: e\nworlds: [{world}]\nperception: [none, '{__name__}:Raises']\ntrial: {TINY_YAML}\n")
    out = str(tmp_path / "x")
    args = ["bench", str(f), "--out", out, "--workers", "0", "--no-plots", "--no-progress"]
    assert main(args) == 1
    n_lines = lambda: len((tmp_path / "x" / "trials.jsonl").read_text().splitlines())
    assert n_lines() == 2
    assert main(args + ["--resume", "--keep-errors"]) == 1 and n_lines() == 2
    assert main(args + ["--resume", "--keep-trial-errors"]) == 1 and n_lines() == 2  # only dead workers rerun
    assert main(args + ["--resume"]) == 1 and n_lines() == 3           # by default: ran again, raised again
    assert "1 of 2 trials ended in an error" in capsys.readouterr().err


@pytest.mark.parametrize("extra,words", [
    (["--seed", "-1"], "--seed: must be >= 0"),
    (["--workers", "-1"], "--workers: must be >= 1"),
    (["--checkpoint", "oracle=x.pt"], "perception 'oracle' has no checkpoint"),
    (["--checkpoint", "none=x.pt", "--perception", "none"], "perception 'none' has no checkpoint"),
    (["--keep-errors"], "--keep-errors: only means something with --resume"),
])
def test_bad_bench_flags_fail_up_front_with_one_line(world, tmp_path, capsys, extra, words):
    out = tmp_path / "o"
    rc = main(["bench", "--worlds", world, "--perception", "none,oracle", "--out", str(out), "--workers", "0",
               "--no-progress", "--no-plots", *extra])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and "\n" not in err and words in err, err
    assert not (out / "trials.jsonl").exists()


def test_bench_out_that_is_a_file_or_under_a_file_fails_before_any_trial(world, tmp_path, capsys):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    for out, words in ((blocker, "exists and is not a directory"), (blocker / "sub", "is a file")):
        rc = main(["bench", "--worlds", world, "--perception", "none", "--out", str(out), "--workers", "0",
                   "--no-progress", "--no-plots"])
        err = capsys.readouterr().err.strip()
        assert rc == 2 and "\n" not in err and words in err and "--out" in err, err


def test_negative_seed_in_an_experiment_file_is_a_config_error(tmp_path):
    from occnav.bench import load_experiment
    from occnav.errors import ConfigError

    f = tmp_path / "e.yaml"
    f.write_text("worlds: [a.yaml]\nseed: -3\n")
    with pytest.raises(ConfigError, match="seed: must be >= 0"):
        load_experiment(f)
    f.write_text("worlds: {families: {wall-pillars: [0, -1]}}\n")
    with pytest.raises(ConfigError, match="worlds.families.wall-pillars"):
        load_experiment(f)
    assert len(make_tasks(Experiment(name="t", worlds=("a.yaml",), perception=("none",)))) == 1


def test_a_duplicate_key_in_an_experiment_file_is_an_error(tmp_path):
    from occnav.bench import load_experiment
    from occnav.errors import ConfigError

    f = tmp_path / "e.yaml"
    f.write_text("worlds: [a.yaml]\nperception: [none]\nperception: [oracle]\n")
    with pytest.raises(ConfigError, match="perception: duplicate key at line 3"):
        load_experiment(f)
