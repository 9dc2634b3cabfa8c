"""experiments/validate_candidate.py: the rule's verdict, and its refusals."""
import subprocess
import sys
from pathlib import Path

import pytest

from occnav.compare import compare_rows

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "experiments"))
from validate_candidate import passes  # noqa: E402


def _rows(factors, failed=()):
    return [{"world": f"w:{i}", "seed": 0, "perception": "occrwkv", "success": i not in failed,
             "status": "timeout" if i in failed else "success", "movement_time_s": 40.0 * ft, "energy_j": 1000.0 * fe}
            for i, (ft, fe) in enumerate(factors)]


@pytest.mark.parametrize("new, failed, ok", [
    ([(1.0, 0.9), (1.02, 0.95)], (), True),      # energy down, time within 3 %
    ([(1.0, 0.9), (1.10, 0.95)], (), False),     # time over the bar
    ([(1.0, 1.0), (1.0, 0.98)], (), False),      # energy not down by 3 %
    ([(0.8, 0.8), (0.8, 0.8)], (1,), False),     # one more failure
])
def test_the_rule_needs_no_more_failures_and_both_geomeans_within_the_bars(new, failed, ok):
    base = _rows([(1.0, 1.0), (1.0, 1.0)])
    summary, _, only_new = compare_rows(base, _rows(new, failed))
    assert passes(summary[-1], only_new, 1.03, 0.97) is ok


def test_a_candidate_without_a_recorded_threshold_is_refused_in_one_line(tmp_path):
    ckpt, base = tmp_path / "cand.pt", ROOT / "docs/results/nav_val_s16_trials.jsonl"
    ckpt.write_bytes(b"x")
    r = subprocess.run([sys.executable, str(ROOT / "experiments/validate_candidate.py"), str(ckpt), "--base",
                        str(base), "--out", str(tmp_path / "out")], capture_output=True, text=True, timeout=120)
    assert r.returncode == 2 and "no fusion threshold recorded" in r.stderr and "Traceback" not in r.stderr
    assert not (tmp_path / "out").exists()


def test_a_base_without_rows_is_refused_before_any_trial(tmp_path):
    base = tmp_path / "base.jsonl"
    base.write_text("not json\n")
    r = subprocess.run([sys.executable, str(ROOT / "experiments/validate_candidate.py"),
                        str(ROOT / "occrwkv/weights/occrwkv_nav.pt"), "--base", str(base), "--out", str(tmp_path / "out")],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 2 and "no usable trial row" in r.stderr and "Traceback" not in r.stderr
    assert not (tmp_path / "out").exists()
