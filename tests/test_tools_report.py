"""The report's pictures compare modules over the (world, seed) pairs that every module finished."""
import csv
import json
import math

import pytest

from occnav.report import build_report, common_pairs, plot_bars, summarize
from test_report import _row

# none: easy 10 s / 100 J, hard 20 s / 200 J. sconet: half of none on easy, as slow as none on
# hard. occrwkv: 0.6 of none on easy, fails both hard runs.
SPEED = {"none": {"easy.yaml": 1.0, "hard.yaml": 1.0}, "sconet": {"easy.yaml": 0.5, "hard.yaml": 1.0},
         "occrwkv": {"easy.yaml": 0.6, "hard.yaml": None}}
BASE = {"easy.yaml": 10.0, "hard.yaml": 20.0}


def _rows():
    rows = []
    for world, t in BASE.items():
        for seed in (0, 1):
            for mod, speed in SPEED.items():
                f = speed[world]
                rows.append(_row(world, seed, mod, f is not None, t * f if f else None, 10 * t * f if f else None))
    return rows


def test_common_pairs_ratio_differs_from_per_module_ratio():
    rows = _rows()
    assert common_pairs(rows) == [("easy.yaml", 0), ("easy.yaml", 1)]
    s = {x["perception"]: x for x in summarize(rows)}
    sc, occ = s["sconet"], s["occrwkv"]
    # per module (the table): sconet paired with none on all 4 pairs, occrwkv on its 2 easy ones only
    assert sc["time_ratio"] == pytest.approx(50 / 60) and occ["time_ratio"] == pytest.approx(0.6)
    # common pairs (the picture): both on the 2 easy pairs, where sconet is the faster one
    assert sc["n_common_pairs"] == occ["n_common_pairs"] == 2 and sc["n_world_seed_pairs"] == 4
    assert sc["time_ratio_common"] == pytest.approx(0.5) and sc["energy_ratio_common"] == pytest.approx(0.5)
    assert occ["time_ratio_common"] == pytest.approx(0.6)
    assert sc["time_ratio_common"] != pytest.approx(sc["time_ratio"])
    assert (sc["time_ratio_common_lo"], sc["time_ratio_common_hi"]) == pytest.approx((0.5, 0.5))
    assert s["none"]["time_ratio_common"] == pytest.approx(1.0)
    # per world: the hard world has no common pair (no ratio) and shows occrwkv's failures as success 0
    easy, hard = occ["common_by_world"]["easy.yaml"], occ["common_by_world"]["hard.yaml"]
    assert easy["n_pairs"] == 2 and easy["time_ratio"][0] == pytest.approx(0.6) and easy["success_rate"] == 1.0
    assert hard["n_pairs"] == 0 and math.isnan(hard["time_ratio"][0]) and hard["success_rate"] == 0.0
    assert sc["common_by_world"]["hard.yaml"]["success_rate"] == 1.0


def test_error_row_leaves_its_pair_out_of_the_common_pairs():
    rows = _rows()
    rows.append(dict(_row("easy.yaml", 1, "oracle", False, None, None), status="error",
                     error_kind="infrastructure"))
    rows += [_row("easy.yaml", 0, "oracle", True, 4.0, 40.0)]
    assert common_pairs(rows) == [("easy.yaml", 0)]
    s = {x["perception"]: x for x in summarize(rows)}
    assert s["oracle"]["n_common_pairs"] == 1 and s["oracle"]["time_ratio_common"] == pytest.approx(0.4)
    assert math.isnan(s["oracle"]["time_ratio_common_lo"])       # one pair: no interval


def test_report_pictures_and_summary_line(tmp_path):
    (tmp_path / "trials.jsonl").write_text("\n".join(json.dumps(r) for r in _rows()) + "\n")
    md = build_report(tmp_path)
    assert (tmp_path / "bars.png").stat().st_size > 10_000
    assert md.splitlines()[0].startswith("| Perception | Planner | Move. Time (s) | Ener. Con (J) |")
    assert "over the 2 of 4 (world, seed) pairs that all 3 modules finished successfully" in md
    with open(tmp_path / "summary.csv") as fh:
        rows = {r["perception"]: r for r in csv.DictReader(fh)}
    assert rows["sconet"]["n_common_pairs"] == "2" and float(rows["sconet"]["time_ratio_common"]) == 0.5
    assert float(rows["sconet"]["time_ratio"]) == pytest.approx(50 / 60)


@pytest.mark.parametrize("drop", ["none", "everything-hard-and-easy"])
def test_plot_without_none_or_without_common_pairs(tmp_path, drop):
    rows = _rows()
    if drop == "none":
        rows = [r for r in rows if r["perception"] != "none"]
    else:
        rows = [dict(r, success=False) if r["perception"] == "occrwkv" else r for r in rows]
    summary = summarize(rows)
    plot_bars(summary, tmp_path / "bars.png")          # the old call still works
    assert (tmp_path / "bars.png").stat().st_size > 0
    assert all(math.isnan(s["time_ratio_common"]) for s in summary)
