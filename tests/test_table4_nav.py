"""Table IV in navigation: the experiment runs the benchmark's trials with the shipped ablation
checkpoints, and experiments/table4_nav.py joins their SSC rows, gates and navigation ratios."""
import json
import subprocess
import sys
from pathlib import Path

from occnav.bench import check_perception, load_experiment

ROOT = Path(__file__).resolve().parents[1]
EXP = ROOT / "experiments"
SCRIPT = EXP / "table4_nav.py"
RUNS = ROOT / "docs/results/runs/ablation_s15"


def test_the_experiment_runs_the_benchmarks_worlds_and_trial_with_every_variant():
    exp, bench = load_experiment(EXP / "table4_nav.yaml"), load_experiment(EXP / "table3.yaml")
    assert exp.worlds == bench.worlds and exp.trial == bench.trial and exp.trials_per_world == 2
    assert exp.perception[0] == "none" and len(exp.perception) == 5
    check_perception(exp)  # every labelled variant has its checkpoint, and each file loads as occrwkv
    from occnav.perception import fusion_threshold

    for name, path in exp.checkpoints:
        assert fusion_threshold(Path(path)) is not None, name  # gated as the shipped model is


def test_the_table_joins_ssc_gate_and_navigation(tmp_path):
    rows = []
    for world, t in (("urban:100", 40.0), ("forest:100", 60.0)):
        for module, f in (("none", 1.0), ("occrwkv@full", 0.9), ("occrwkv@no-bev-rwkv", 1.1)):
            rows.append({"key": f"{world}|{module}", "world": world, "seed": 0, "perception": module,
                         "status": "success", "success": True, "movement_time_s": t * f, "energy_j": 10 * t * f})
    (tmp_path / "trials.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows))
    r = subprocess.run([sys.executable, str(SCRIPT), "--runs", str(RUNS), "--bench", str(tmp_path),
                        "--out", str(tmp_path / "t.md")], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    lines = {line.split("|")[1].strip(): line for line in r.stdout.splitlines() if line.startswith("| ")}
    assert "0.90 [0.90, 0.90]" in lines["full"] and "1.10 [1.10, 1.10]" in lines["w/o BEV-RWKV"]
    assert "| 1000 |" in lines["full"] and "not run" in lines["w/o Sem-RWKV"]
    assert (tmp_path / "t.md").read_text() == r.stdout.rstrip("\n") + "\n"
    missing = subprocess.run([sys.executable, str(SCRIPT), "--bench", str(tmp_path / "nope")],
                             capture_output=True, text=True, timeout=120)
    assert missing.returncode == 2 and missing.stderr.count("\n") == 1
