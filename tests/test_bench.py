"""The sweep: failure isolation, resume, consistent rows, and Ray giving the pool's rows."""
import dataclasses
import json

import pytest

from occnav.bench import Experiment, load_experiment, make_tasks, run_bench
from occnav.errors import ConfigError
from occnav.perception import PerceptionModule
from occnav.trial import TrialConfig

TINY = TrialConfig(lidar_h_res=120, lidar_rate_hz=5.0, time_limit_s=30.0, planner_iterations=200)
EMPTY = """name: small-empty
bounds: [-4, -3, 4, 3]
start: [-3.0, 0.0]
goal: [3.0, 0.0]
objects: []
"""
VOLATILE = ("plan_latency_mean_s", "plan_latency_max_s", "perception_latency_mean_s", "perception_latency_max_s",
            "wall_time_s")


class Exploding(PerceptionModule):
    """A user module (by import path) that fails on its first call."""

    uses_input = False

    def complete(self, scan, local_occupancy, points_grid, pose):
        raise RuntimeError("boom in perception")


@pytest.fixture()
def world(tmp_path):
    path = tmp_path / "empty.yaml"
    path.write_text(EMPTY)
    return str(path)


def _lines(path):
    return [json.loads(line) for line in path.read_text().splitlines()]


def test_raising_module_gives_a_failed_row_and_resume_skips_done(world, tmp_path):
    exp = Experiment(name="t", worlds=(world,), perception=("none", f"{__name__}:Exploding"), trial=TINY)
    out = tmp_path / "run"
    rows = run_bench(exp, out, workers=0, progress=False)
    assert len(rows) == 2
    by = {r["perception"]: r for r in rows}
    assert by["none"]["success"] and by["none"]["error"] is None
    bad = by[f"{__name__}:Exploding"]
    assert not bad["success"] and bad["status"] == "error" and "boom in perception" in bad["error"]
    assert (out / "table.md").exists() and len(_lines(out / "trials.jsonl")) == 2
    # resume: the error row runs again by default; keeping error rows, nothing is left to do
    again = run_bench(exp, out, workers=0, resume=True, progress=False, report=False)
    assert [r["perception"] for r in again] == [f"{__name__}:Exploding"]
    assert run_bench(exp, out, workers=0, resume=True, progress=False, report=False, rerun_errors="none") == []
    # a crash left half a line; one more seed: only its two trials run, the file stays whole lines
    with open(out / "trials.jsonl", "a") as fh:
        fh.write('{"key": "half')
    more = dataclasses.replace(exp, trials_per_world=2)
    new = run_bench(more, out, workers=0, resume=True, progress=False, report=False, rerun_errors="none")
    assert sorted(r["seed"] for r in new) == [1, 1]
    lines = _lines(out / "trials.jsonl")
    assert len(lines) == 5 and len({r["key"] for r in lines}) == 4


def test_keys_depend_on_config_and_unknown_module_fails_fast(world, tmp_path):
    exp = Experiment(name="t", worlds=(world,), perception=("none",), trial=TINY)
    k1 = make_tasks(exp)[0]["key"]
    k2 = make_tasks(dataclasses.replace(exp, trial=dataclasses.replace(TINY, replan_period_s=2.0)))[0]["key"]
    assert k1 != k2
    with pytest.raises(ConfigError, match="unknown module 'nope'"):
        run_bench(dataclasses.replace(exp, perception=("nope",)), tmp_path / "x", workers=0, progress=False)


def test_experiment_file_and_default_experiment(tmp_path, world):
    f = tmp_path / "e.yaml"
    f.write_text(f"name: e\nworlds: {{files: [{world}], families: {{wall-pillars: [3, 4]}}}}\n"
                 "perception: [none, oracle]\ntrials_per_world: 2\ntrial: {time_limit_s: 20}\n")
    exp = load_experiment(f)
    assert exp.worlds == (world, "wall-pillars:3", "wall-pillars:4")
    assert exp.trial.time_limit_s == 20 and len(make_tasks(exp)) == 3 * 2 * 2
    f.write_text("name: e\nworlds: {files: [a.yaml]}\ntrial: {speed: 3}\n")
    with pytest.raises(ConfigError, match="trial.speed"):
        load_experiment(f)
    default = load_experiment(None)
    assert set(default.perception) == {"none", "sconet", "occrwkv", "oracle"}


def test_ray_backend_gives_the_pool_rows(world, tmp_path):
    pytest.importorskip("ray", reason="ray is an optional extra: pip install 'occnav[ray]'")
    exp = Experiment(name="t", worlds=(world,), perception=("none", "oracle"), trial=TINY)
    pool = run_bench(exp, tmp_path / "pool", workers=2, backend="pool", progress=False, report=False)
    ray_rows = run_bench(exp, tmp_path / "ray", workers=2, backend="ray", progress=False, report=False)
    strip = lambda rows: sorted(({k: v for k, v in r.items() if k not in VOLATILE and not k.startswith("wall_")}
                                 for r in rows),
                                key=lambda r: r["key"])
    assert len(pool) == 2 and all(r["success"] for r in pool)
    assert strip(pool) == strip(ray_rows)


@pytest.mark.parametrize("body,field", [
    ("worlds: [a.yaml]\ntrial: [1, 2]\n", "trial"),
    ("worlds: [a.yaml]\nperception: 5\n", "perception"),
    ("worlds: [a.yaml]\nseed: x\n", "seed"),
    ("worlds: [a.yaml]\ncheckpoints: [a]\n", "checkpoints"),
    ("worlds: {files: [1, 2]}\n", "worlds.files"),
    ("worlds: [a.yaml]\ntrial: {map: 5}\n", "trial.map"),
    ("worlds: [a.yaml]\ntrial: {planner_iterations: abc}\n", "trial.planner_iterations"),
    ("worlds: [a.yaml]\ntrial: {planner: nope}\n", "trial.planner"),
])
def test_experiment_wrong_types_name_their_field(tmp_path, body, field):
    f = tmp_path / "e.yaml"
    f.write_text(body)
    with pytest.raises(ConfigError) as info:
        load_experiment(f)
    assert info.value.file == str(f) and info.value.field == field and "\n" not in str(info.value)


def test_a_lone_world_file_string_is_one_world(tmp_path):
    f = tmp_path / "e.yaml"
    f.write_text("worlds: {files: a.yaml}\n")
    assert load_experiment(f).worlds == ("a.yaml",)


def test_bench_cli_missing_world_fails_fast_and_error_rows_exit_1(world, tmp_path, capsys):
    from occnav.cli import main

    f = tmp_path / "e.yaml"
    f.write_text(f"name: e\nworlds: [{world}]\nperception: ['{__name__}:Exploding']\n"
                 "trial: {lidar_h_res: 120, lidar_rate_hz: 5.0, time_limit_s: 30.0, planner_iterations: 200}\n")
    missing = tmp_path / "missing.yaml"
    assert main(["bench", str(f), "--worlds", str(missing), "--out", str(tmp_path / "m"), "--workers", "0",
                 "--no-plots", "--no-progress"]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and str(missing) in err and "cannot read" in err
    assert not (tmp_path / "m" / "trials.jsonl").exists() or not (tmp_path / "m" / "trials.jsonl").read_text()
    # a module that raises: the table is still written, the exit status says 1 of 1 failed
    assert main(["bench", str(f), "--out", str(tmp_path / "x"), "--workers", "0", "--no-plots",
                 "--no-progress"]) == 1
    out, err = capsys.readouterr()
    assert "1 of 1 trials ended in an error" in err and (tmp_path / "x" / "table.md").exists()
