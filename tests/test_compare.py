"""`occnav compare`: two runs of the same trials, row by row, from hand-written rows."""
import json
import math

import pytest

from occnav.cli import main
from occnav.compare import compare_rows


def _row(world, seed, perc, ok, t, e, **extra):
    return {"key": f"{world}|{seed}|{perc}|h", "world": world, "seed": seed, "perception": perc, "success": ok,
            "status": "success" if ok else "timeout", "movement_time_s": t, "energy_j": e, **extra}


def _runs():
    base = [_row("a", 0, "none", True, 10.0, 100.0, wall_lidar_s=1.0),
            _row("b", 0, "none", True, 20.0, 200.0),
            _row("a", 0, "occrwkv", False, 120.0, 300.0),
            _row("b", 0, "occrwkv", True, 30.0, 300.0)]
    new = [_row("a", 0, "none", True, 10.0, 100.0, wall_lidar_s=9.0, stall_recoveries=0),   # same trial
           _row("b", 0, "none", True, 15.0, 400.0, stall_recoveries=1),
           _row("a", 0, "occrwkv", True, 60.0, 600.0),
           _row("b", 0, "occrwkv", False, 120.0, 900.0),
           _row("c", 0, "none", True, 5.0, 50.0)]                                            # only in new
    return base, new


def test_rows_are_paired_and_counted():
    base, new = _runs()
    s, only_base, only_new = compare_rows(base, new)
    by = {x["perception"]: x for x in s}
    assert list(by) == ["none", "occrwkv", "all"] and only_base == [] and only_new == [("c", 0, "none")]
    # wall-clock fields and fields only the newer run has are no change of the trial
    assert by["none"]["changed"] == 1 and by["occrwkv"]["changed"] == 2 and by["all"]["changed"] == 3
    assert by["none"]["time_ratio"] == pytest.approx(25 / 30) and by["none"]["energy_ratio"] == pytest.approx(500 / 300)
    assert by["none"]["time_geomean"] == pytest.approx(math.sqrt(1.0 * 0.75))
    assert by["occrwkv"]["n_both"] == 0 and math.isnan(by["occrwkv"]["time_ratio"])
    assert by["all"]["newly_failed"] == ["b/0/occrwkv"] and by["all"]["newly_succeeded"] == ["a/0/occrwkv"]
    assert (by["all"]["failures_base"], by["all"]["failures_new"]) == (1, 1)


def test_cli_prints_the_table_and_fails_in_one_line(tmp_path, capsys):
    base, new = _runs()
    for name, rows in (("base", base), ("new", new)):
        (tmp_path / name).mkdir()
        (tmp_path / name / "trials.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows))
    assert main(["compare", str(tmp_path / "base"), str(tmp_path / "new" / "trials.jsonl")]) == 0
    out = capsys.readouterr().out
    assert "| none | 2 | 0 -> 0 | 1 | 2 |" in out and "newly failed: b/0/occrwkv" in out
    assert "1 rows only in new" in out
    assert main(["compare", str(tmp_path / "missing"), str(tmp_path / "new")]) == 2
    err = capsys.readouterr().err
    assert "missing" in err and "Traceback" not in err and len(err.strip().splitlines()) == 1
    (tmp_path / "other.jsonl").write_text(json.dumps(_row("z", 3, "none", True, 1.0, 1.0)) + "\n")
    assert main(["compare", str(tmp_path / "base"), str(tmp_path / "other.jsonl")]) == 2
    assert "not the same trials" in capsys.readouterr().err


def test_the_comparison_splits_by_family_and_lists_the_changed_pairs(tmp_path, capsys):
    from occnav.compare import compare_by, format_changed
    base, new = _runs()
    for rows in (base, new):
        for r in rows:
            r["family"] = "fam-" + r["world"]
    by = {s["perception"]: s for s in compare_by(base, new, "family")}
    assert list(by) == ["none family=fam-a", "none family=fam-b", "occrwkv family=fam-a", "occrwkv family=fam-b"]
    assert by["none family=fam-a"]["changed"] == 0 and by["none family=fam-b"]["changed"] == 1
    assert by["none family=fam-b"]["energy_geomean"] == pytest.approx(2.0)
    table = format_changed(base, new)
    assert "| b | 0 | none | success -> success | 20.0 -> 15.0 | 200 -> 400 | – | 0.750 | 2.000 |" in table
    assert "| a | 0 | none |" not in table and len(table.strip().splitlines()) == 2 + 3   # head + 3 changed
    for name, rows in (("base", base), ("new", new)):
        (tmp_path / f"{name}.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows))
    assert main(["compare", str(tmp_path / "base.jsonl"), str(tmp_path / "new.jsonl"), "--by", "seed", "--changed"]) == 0
    out = capsys.readouterr().out
    assert "by seed:" in out and "| none seed=0 | 2 |" in out and "changed pairs:" in out


def test_the_geomean_interval_is_the_normal_one_on_the_logs():
    from occnav.compare import geomean_interval
    r = [0.5, 1.0, 2.0, 1.0]   # logs -l, 0, l, 0: mean 0, sample SD l * sqrt(2 / 3)
    g, lo, hi = geomean_interval(r)
    half = 1.96 * math.log(2.0) * math.sqrt(2 / 3) / 2
    assert g == pytest.approx(1.0) and lo == pytest.approx(math.exp(-half)) and hi == pytest.approx(math.exp(half))
    assert math.isnan(geomean_interval([1.2])[1]) and geomean_interval([1.2])[0] == pytest.approx(1.2)
    assert all(math.isnan(v) for v in geomean_interval([]))
    # the table prints it beside the geo-mean
    base = [_row(w, 0, "none", True, 10.0, 100.0) for w in "abcd"]
    new = [_row(w, 0, "none", True, 10.0 * x, 100.0) for w, x in zip("abcd", r)]
    from occnav.compare import format_table
    line = format_table(compare_rows(base, new)[0]).splitlines()[2]
    assert f"1.000 [{math.exp(-half):.3f}, {math.exp(half):.3f}]" in line and "1.000 [1.000, 1.000]" in line
