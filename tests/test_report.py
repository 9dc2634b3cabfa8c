"""Tables and plots from a hand-written trials.jsonl with known means, intervals and ratios."""
import csv
import json
import math

import pytest

from occnav.report import build_report, family_table, geo_ratio, load_rows, markdown_table, paired_ratio, summarize

T975_3 = 3.182446305284263  # Student t, 0.975 quantile, 3 degrees of freedom
PAIRS = [("a.yaml", 0), ("a.yaml", 1), ("b.yaml", 0), ("b.yaml", 1)]


def _row(world, seed, perc, ok, time_s, energy_j, fly=0.1, length=20.0):
    return {"key": f"{world}|{seed}|{perc}|h", "world": world, "seed": seed, "perception": perc, "planner": "rrtstar",
            "success": ok, "status": "success" if ok else "collision", "movement_time_s": time_s,
            "energy_j": energy_j, "fly_fraction": fly, "path_length_m": length,
            "trajectory": [[0, -8, 0, 0, 0], [1, 0, 0, 1, 1], [2, 8, 0, 0, 0]]}


@pytest.fixture()
def bench_dir(tmp_path):
    rows = []
    for i, (w, s) in enumerate(PAIRS):
        rows.append(_row(w, s, "none", True, 10 + 2 * i, 100 + 20 * i))
        rows.append(_row(w, s, "sconet", True, (10 + 2 * i) / 2, (100 + 20 * i) / 2))
        rows.append(_row(w, s, "occrwkv", i != 3, 8 + i, 80 + 10 * i))
        rows.append(_row(w, s, "oracle", True, 6 + i, 60 + 10 * i))
    lines = [json.dumps(r) for r in rows]
    stale = dict(rows[0], movement_time_s=999.0)       # an older row of the same key: the last one wins
    lines.insert(0, json.dumps(stale))
    text = "\n".join(lines) + "\n" + '{"key": "cut short'  # a line a crash cut short
    (tmp_path / "trials.jsonl").write_text(text)
    return tmp_path


def test_summary_numbers(bench_dir):
    rows = load_rows(bench_dir / "trials.jsonl")
    assert len(rows) == 16
    s = {r["perception"]: r for r in summarize(rows)}
    assert list(s) == ["none", "sconet", "occrwkv", "oracle"]
    none = s["none"]
    sd = math.sqrt(sum((x - 13) ** 2 for x in (10, 12, 14, 16)) / 3)
    assert none["time_mean_s"] == pytest.approx(13.0)
    assert none["time_ci_hi_s"] - 13.0 == pytest.approx(T975_3 * sd / 2)
    assert none["energy_mean_j"] == pytest.approx(130.0)
    occ = s["occrwkv"]
    assert occ["success_rate"] == pytest.approx(0.75) and occ["n"] == 4 and occ["n_pairs"] == 3
    assert occ["time_mean_s"] == pytest.approx(9.0)            # over successful trials only
    assert occ["time_ratio"] == pytest.approx(27 / 36)          # paired ratio of means
    assert occ["time_ratio_lo"] <= 27 / 36 <= occ["time_ratio_hi"]
    assert occ["energy_ratio"] == pytest.approx((80 + 90 + 100) / (100 + 120 + 140))
    # SPL-E: success * E_oracle / max(E, E_oracle), a failure counts 0
    assert occ["spl_energy_mean"] == pytest.approx((60 / 80 + 70 / 90 + 80 / 100 + 0) / 4)
    assert occ["time_gap_closed"] == pytest.approx((2 + 3 + 4) / (4 + 5 + 6))
    # a module at exactly half of none: ratio 0.5 and a bootstrap interval of zero width
    sc = s["sconet"]
    assert (sc["time_ratio"], sc["time_ratio_lo"], sc["time_ratio_hi"]) == pytest.approx((0.5, 0.5, 0.5))
    assert s["oracle"]["spl_energy_mean"] == pytest.approx(1.0)
    assert s["none"]["time_ratio"] == pytest.approx(1.0)


def test_error_row_counts_zero_in_spl_energy():
    rows = [_row("a.yaml", 0, "oracle", True, 6.0, 60.0), _row("a.yaml", 1, "oracle", True, 6.0, 60.0),
            _row("a.yaml", 0, "occrwkv", True, 8.0, 80.0),
            dict(_row("a.yaml", 1, "occrwkv", False, None, None), status="error", error="RuntimeError: x"),
            _row("b.yaml", 0, "occrwkv", True, 8.0, 80.0)]  # no oracle row for b.yaml: no SPL-E
    s = {r["perception"]: r for r in summarize(rows)}
    assert [r["spl_energy"] for r in rows[2:]] == [pytest.approx(0.75), 0.0, None]
    assert s["occrwkv"]["spl_energy_mean"] == pytest.approx((0.75 + 0.0) / 2)
    assert s["occrwkv"]["n_errors"] == 1


def test_paired_bootstrap_interval_is_seeded_and_covers():
    a, b = [1.0, 2.0, 3.0, 5.0], [2.0, 2.0, 4.0, 4.0]
    r1, r2 = paired_ratio(a, b), paired_ratio(a, b)
    assert r1 == r2 and r1[0] == pytest.approx(11 / 12)
    assert r1[1] < r1[0] < r1[2]


def test_report_files_and_tables(bench_dir):
    md = build_report(bench_dir)
    for name in ("table.md", "table.tex", "summary.csv", "bars.png", "scatter.png", "trajectories.png"):
        assert (bench_dir / name).stat().st_size > 0, name
    assert md.splitlines()[0].startswith("| Perception | Planner | Move. Time (s) | Ener. Con (J) |")
    none_line = next(line for line in md.splitlines() if line.startswith("| none "))
    assert f"13.00 ± {T975_3 * math.sqrt(20 / 3) / 2:.2f}" in none_line and "100.0%" in none_line
    occ_line = next(line for line in md.splitlines() if line.startswith("| occrwkv "))
    assert "75.0%" in occ_line and "0.75 [" in occ_line
    tex = (bench_dir / "table.tex").read_text()
    assert r"\begin{tabular}" in tex and r"$\pm$" in tex and r"75.0\%" in tex
    with open(bench_dir / "summary.csv") as fh:
        rows = {r["perception"]: r for r in csv.DictReader(fh)}
    assert float(rows["oracle"]["time_mean_s"]) == pytest.approx(7.5)
    assert float(rows["occrwkv"]["time_ratio"]) == pytest.approx(0.75)


def test_the_table_says_which_trials_ran_a_stall_recovery():
    from occnav.report import markdown_table

    rows = [dict(_row("a.yaml", s, m, True, 10, 100), stall_recoveries=int(m == "occrwkv" and s == 1))
            for s in (0, 1) for m in ("none", "occrwkv")]
    table = markdown_table(summarize(rows))
    assert "ran in: occrwkv 1 of 2 trials" in table and "none 0" not in table
    assert "Stall recovery" not in markdown_table(summarize([dict(r, stall_recoveries=0) for r in rows]))


def test_the_geometric_mean_counts_each_pair_once():
    """One long flight (10x on a big pair) decides a ratio of sums; the geometric mean of the
    per-pair ratios weighs it as one pair of four."""
    none = [100.0, 100.0, 100.0, 1000.0]
    mod = [50.0, 50.0, 50.0, 10000.0]
    assert paired_ratio(mod, none)[0] == pytest.approx(10150 / 1300)
    g, lo, hi = geo_ratio(mod, none)
    assert g == pytest.approx((0.5 ** 3 * 10) ** 0.25) and lo <= g <= hi
    assert math.isnan(geo_ratio([], [])[0]) and geo_ratio([2.0, 0.0], [1.0, 1.0])[0] == pytest.approx(2.0)
    rows = [{"key": f"{m}{i}", "world": f"w:{i}", "seed": 0, "perception": m, "success": True,
             "movement_time_s": t, "energy_j": t} for i, (a, b) in enumerate(zip(mod, none))
            for m, t in (("occrwkv", a), ("none", b))]
    summary = summarize(rows)
    occ = next(s for s in summary if s["perception"] == "occrwkv")
    assert occ["energy_geo_ratio"] == pytest.approx(g)
    assert f"occrwkv {g:.2f} [" in markdown_table(summary)


def test_the_family_table_pairs_each_family_alone_and_counts_takeoffs():
    rows = []
    for fam, f_time, f_energy, up in (("forest", 1.0, 3.0, 1), ("wall-pillars", 0.5, 0.8, 0)):
        for seed in (0, 1):
            for mod, t, e, k in (("none", 100.0, 1000.0, 0), ("occrwkv", 100.0 * f_time, 1000.0 * f_energy, up)):
                rows.append({"key": f"{fam}{seed}{mod}", "world": f"{fam}:1", "family": fam, "seed": seed,
                             "perception": mod, "success": True, "movement_time_s": t, "energy_j": e, "takeoffs": k})
    lines = {tuple(c.strip() for c in line.split("|")[1:3]): line for line in family_table(rows).splitlines()[2:]}
    assert set(lines) == {("forest", "occrwkv"), ("wall-pillars", "occrwkv")}
    assert "| 2 | 1.00 [1.00, 1.00] | 3.00 [3.00, 3.00] | 1.00 / 3.00 | 2 / 0 |" in lines[("forest", "occrwkv")]
    assert "| 0.50 [0.50, 0.50] | 0.80 [0.80, 0.80] |" in lines[("wall-pillars", "occrwkv")]
    assert family_table([r for r in rows if r["perception"] == "occrwkv"]) == ""   # no `none` to pair with
