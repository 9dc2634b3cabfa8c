"""experiments/benefit_vs_iou.py: the saved voxel counts stand in for the dataset."""
import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = ROOT / "experiments/benefit_vs_iou.py"


def _rows(path: Path) -> None:
    rows = []
    for w, base_t in (("urban:1", 40.0), ("forest:2", 60.0)):
        for module, f in (("none", 1.0), ("oracle:recall=0.5,fp=0", 0.8), ("oracle", 0.7), ("oracle-seen", 0.9)):
            rows.append({"key": f"{w}|{module}", "world": w, "seed": 0, "perception": module, "status": "success",
                         "success": True, "movement_time_s": base_t * f, "energy_j": 10 * base_t * f})
    path.write_text("".join(json.dumps(r) + "\n" for r in rows))


def test_saved_counts_give_the_curve_without_the_dataset(tmp_path):
    _rows(tmp_path / "trials.jsonl")
    counts = tmp_path / "c.json"
    counts.write_text(json.dumps({"occ": 100, "empty": 1000, "hidden_obs": 50, "hidden_empty": 1000,
                                  "data": "d", "split": "val"}))
    r = subprocess.run([sys.executable, str(SCRIPT), str(tmp_path), "--counts", str(counts),
                        "--out", str(tmp_path / "b.png")], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    line = next(x for x in r.stdout.splitlines() if x.startswith("oracle:recall=0.5,fp=0"))
    assert line.split()[1:3] == ["50.0", "50.0"]          # r T / T at fp 0, both IoUs
    assert "0.800 [0.800, 0.800]" in line                 # the paired time ratio to none
    assert (tmp_path / "b.png").stat().st_size > 0
    seen = next(x for x in r.stdout.splitlines() if x.startswith("oracle-seen"))
    assert seen.split()[1:3] == ["-", "-"] and "0.900 [0.900, 0.900]" in seen   # a level: no IoU axis


def test_a_file_that_is_not_a_counts_file_is_one_line(tmp_path):
    _rows(tmp_path / "trials.jsonl")
    bad = tmp_path / "c.json"
    bad.write_text(json.dumps({"occ": 1}))
    r = subprocess.run([sys.executable, str(SCRIPT), str(tmp_path), "--counts", str(bad),
                        "--out", str(tmp_path / "b.png")], capture_output=True, text=True, timeout=120)
    assert r.returncode != 0
    assert "not a counts file" in r.stderr and "Traceback" not in r.stderr
