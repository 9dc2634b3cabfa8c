"""Tables and plots of a benchmark directory, from DIR/trials.jsonl only.

Statistics (documented choices):
- Movement time, energy, flight fraction and path length are averaged over a module's
  SUCCESSFUL trials (a failed trial has no movement time to speak of); success rate is over
  all its trials. Their 95% intervals are Student-t intervals over the trials
  (worlds x seeds): mean +- t(0.975, n-1) * s / sqrt(n).
- Paired ratios to `none`: over the (world, seed) pairs where both the module and `none`
  succeeded, the ratio of means sum(x_module) / sum(x_none), with a 95% percentile interval
  from a paired bootstrap (the pairs are resampled together; 2000 resamples, fixed seed 0).
- Geometric means of the per-pair ratios (`*_geo_ratio*`, a line under the table): exp of the
  mean log(x_module / x_none) over the same pairs, with a bootstrap interval over the pairs. A
  ratio of sums weighs each pair by its size, so one long flight can decide it; here each pair
  counts once. The validation rules (docs/results/rule*.txt) decide on these.
- By family (`by_family.md`): the same paired ratios (and geometric means) within each world family,
  with the takeoffs of both sides: a flight costs several times a drive, so a family where one
  module takes off once more can double its ratio.
- Common pairs (bars.png, `n_common_pairs`, `*_ratio_common*`): the same paired ratios to
  `none`, but over only the (world, seed) pairs that EVERY module finished successfully,
  overall and per world, so all modules are compared on the same runs; each module's success
  rate (over all its trials, and per world) is drawn beside them.
- SPL-style energy efficiency (`spl_energy`) per trial, against the oracle run of the same
  (world, seed): success * E_oracle / max(E, E_oracle); trials whose oracle run is missing or
  failed are left out. Mean with a t-interval.
- Gap closed in movement time: (T_none - T_module) / (T_none - T_oracle) as a ratio of sums
  over the (world, seed) triples where none, the module and the oracle all succeeded.
- Error rows (`status: "error"`: the trial raised, or its worker died) are no navigation
  outcome: they are left out of `n`, the success rate, the means and the ratios, and counted
  in `n_errors` (the table's last column, and a line under it). In SPL-E a trial that raised
  still scores 0 (a module that crashes must not look better for it), while an
  infrastructure error (`error_kind: "infrastructure"`, a dead worker) counts nowhere.
Rows with the same `key` are deduplicated (the last one wins). A line that is not a row (not
JSON, cut short by a crash, `null`, a list, a field of the wrong type, an object without the
fields every row has: key, world, perception, seed, success) is skipped with a warning on
stderr naming its line number; a file with no usable row at all is an error, not an empty table.
"""
from __future__ import annotations

import csv
import json
import math
import sys
from collections import defaultdict
from pathlib import Path

import numpy as np

ORDER = ("none", "sconet", "occrwkv", "oracle")
BOOTSTRAP_N = 2000
SUMMARY_FIELDS = (
    "perception", "planner", "n", "n_success", "success_rate",
    "time_mean_s", "time_ci_lo_s", "time_ci_hi_s", "energy_mean_j", "energy_ci_lo_j", "energy_ci_hi_j",
    "fly_fraction_mean", "fly_fraction_ci_lo", "fly_fraction_ci_hi", "path_length_mean_m",
    "path_length_ci_lo_m", "path_length_ci_hi_m",
    "n_pairs", "time_ratio", "time_ratio_lo", "time_ratio_hi", "energy_ratio", "energy_ratio_lo", "energy_ratio_hi",
    "spl_energy_mean", "spl_energy_ci_lo", "spl_energy_ci_hi", "time_gap_closed", "energy_gap_closed", "n_errors",
    "n_infrastructure_errors", "n_stall_recovered",
    "time_geo_ratio", "time_geo_ratio_lo", "time_geo_ratio_hi", "energy_geo_ratio", "energy_geo_ratio_lo",
    "energy_geo_ratio_hi",
    "n_common_pairs", "n_world_seed_pairs", "time_ratio_common", "time_ratio_common_lo", "time_ratio_common_hi",
    "energy_ratio_common", "energy_ratio_common_lo", "energy_ratio_common_hi",
)


NUMBER_FIELDS = ("movement_time_s", "energy_j", "fly_fraction", "path_length_m", "wall_time_s")
TEXT_FIELDS = ("key", "world", "perception", "status", "error_kind")
# every row `occnav bench` writes has these (a trial's outcome and an error row alike)
REQUIRED_FIELDS = ("key", "world", "perception", "seed", "success")


def print_and_save(text: str, path: str | Path | None) -> None:
    """Print a script's table and, with a path, write it there too (folders made): the one way the
    analysis scripts under experiments/ leave their figures for the README to quote."""
    print(text)
    if path:
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text if text.endswith("\n") else text + "\n")


def _warn(message: str) -> None:
    print(f"occnav: warning: {message}", file=sys.stderr)


def row_problem(row) -> str | None:
    """Why a parsed JSON line is not a usable row (None: it is one). Checks the fields the
    report and `bench --resume` compute with."""
    if not isinstance(row, dict):
        what = {type(None): "null", list: "a list", str: "a string", bool: "a boolean"}.get(type(row), "a number")
        return f"{what}, not a row object"
    missing = [name for name in REQUIRED_FIELDS if name not in row]
    if missing:
        return f"not a trial row: no {', '.join(missing)} field{'s' if len(missing) > 1 else ''}"
    for name in TEXT_FIELDS:
        if name in row and not isinstance(row[name], str):
            return f"{name} is {row[name]!r}, not a string"
    for name in NUMBER_FIELDS:
        v = row.get(name)
        if v is not None and (isinstance(v, bool) or not isinstance(v, (int, float))):
            return f"{name} is {v!r}, not a number"
    if "success" in row and not isinstance(row["success"], bool):
        return f"success is {row['success']!r}, not true or false"
    if "seed" in row and row["seed"] is not None and (isinstance(row["seed"], bool) or not isinstance(row["seed"], int)):
        return f"seed is {row['seed']!r}, not an integer"
    if row.get("trajectory") is not None and not isinstance(row["trajectory"], list):
        return "trajectory is not a list"
    return None


def iter_rows(path: str | Path, warn=_warn):
    """(line number, row) of each usable line; every other non-blank line gets a warning."""
    with open(path, encoding="utf-8") as fh:
        for lineno, line in enumerate(fh, 1):
            line = line.strip()
            if not line:
                continue
            try:
                row = json.loads(line)
            except json.JSONDecodeError as err:
                warn(f"{path}:{lineno}: skipped, not valid JSON (cut short by a crash?): {err.msg}")
                continue
            problem = row_problem(row)
            if problem:
                warn(f"{path}:{lineno}: skipped, {problem}")
                continue
            yield lineno, row


def load_rows(path: str | Path, warn=_warn) -> list[dict]:
    rows: dict[str, dict] = {}
    anon: list[dict] = []
    for _, row in iter_rows(path, warn):
        if row.get("key") is not None:
            rows[row["key"]] = row
        else:
            anon.append(row)
    return list(rows.values()) + anon


def is_error(row: dict) -> bool:
    return row.get("status") == "error"


def error_kind(row: dict) -> str:
    """"trial" or "infrastructure"; rows written before `error_kind` existed are told apart by
    the dead pool's message."""
    kind = row.get("error_kind")
    if kind:
        return kind
    return "infrastructure" if str(row.get("error") or "").startswith("BrokenProcessPool") else "trial"


def t_interval(values) -> tuple[float, float, float]:
    """(mean, lo, hi) of a 95% Student-t interval; NaN bounds with fewer than two values."""
    from scipy import stats

    x = np.asarray([v for v in values if v is not None and np.isfinite(v)], dtype=np.float64)
    if len(x) == 0:
        return math.nan, math.nan, math.nan
    m = float(x.mean())
    if len(x) < 2:
        return m, math.nan, math.nan
    half = float(stats.t.ppf(0.975, len(x) - 1) * x.std(ddof=1) / math.sqrt(len(x)))
    return m, m - half, m + half


def paired_ratio(num, den, n_boot: int = BOOTSTRAP_N, seed: int = 0) -> tuple[float, float, float]:
    """Ratio of means of paired samples with a paired-bootstrap 95% percentile interval."""
    a, b = np.asarray(num, np.float64), np.asarray(den, np.float64)
    if len(a) == 0 or b.sum() == 0:
        return math.nan, math.nan, math.nan
    r = float(a.sum() / b.sum())
    if len(a) < 2:
        return r, math.nan, math.nan
    idx = np.random.default_rng(seed).integers(0, len(a), size=(n_boot, len(a)))
    den_b = b[idx].sum(axis=1)
    boots = a[idx].sum(axis=1) / np.where(den_b == 0, np.nan, den_b)
    lo, hi = np.nanpercentile(boots, [2.5, 97.5])
    return r, float(lo), float(hi)


def geo_ratio(num, den, n_boot: int = BOOTSTRAP_N, seed: int = 0) -> tuple[float, float, float]:
    """Geometric mean of the paired ratios num/den with a paired-bootstrap 95% percentile interval
    (pairs with a non-positive value are left out: they have no log)."""
    a, b = np.asarray(num, np.float64), np.asarray(den, np.float64)
    keep = (a > 0) & (b > 0)
    logs = np.log(a[keep] / b[keep])
    if len(logs) == 0:
        return math.nan, math.nan, math.nan
    g = float(np.exp(logs.mean()))
    if len(logs) < 2:
        return g, math.nan, math.nan
    idx = np.random.default_rng(seed).integers(0, len(logs), size=(n_boot, len(logs)))
    lo, hi = np.exp(np.percentile(logs[idx].mean(axis=1), [2.5, 97.5]))
    return g, float(lo), float(hi)


def _module_order(names) -> list[str]:
    names = set(names)
    return [m for m in ORDER if m in names] + sorted(names - set(ORDER))


def _pair_key(row) -> tuple:
    return (row.get("world"), row.get("seed"))


def add_spl_energy(rows: list[dict]) -> None:
    """Fill row['spl_energy'] from the oracle row of the same (world, seed), where there is one."""
    oracle = {_pair_key(r): r for r in rows if r.get("perception") == "oracle" and r.get("success")}
    for r in rows:
        o = oracle.get(_pair_key(r))
        if o is None or (is_error(r) and error_kind(r) == "infrastructure"):  # no outcome to score
            r["spl_energy"] = None
            continue
        if not r.get("success"):  # a failed or errored trial (energy None) scores 0, not "missing"
            r["spl_energy"] = 0.0
            continue
        if r.get("energy_j") is None:
            r["spl_energy"] = None
            continue
        e, eo = float(r["energy_j"]), float(o["energy_j"])
        r["spl_energy"] = float(bool(r.get("success"))) * eo / max(e, eo) if max(e, eo) > 0 else None


def summarize(rows: list[dict]) -> list[dict]:
    add_spl_energy(rows)
    by_mod: dict[str, list[dict]] = defaultdict(list)
    for r in rows:
        by_mod[r.get("perception", "?")].append(r)
    ok = lambda r: bool(r.get("success"))
    base = {_pair_key(r): r for r in by_mod.get("none", []) if ok(r)}
    orac = {_pair_key(r): r for r in by_mod.get("oracle", []) if ok(r)}
    out = []
    for mod in _module_order(by_mod):
        every = by_mod[mod]
        rs = [r for r in every if not is_error(r)]  # the trials with a navigation outcome
        succ = [r for r in rs if ok(r)]
        s = {"perception": mod, "planner": ",".join(sorted({str(r.get("planner", "")) for r in every})),
             "n": len(rs), "n_success": len(succ), "success_rate": len(succ) / len(rs) if rs else math.nan,
             "n_errors": len(every) - len(rs),
             "n_infrastructure_errors": sum(1 for r in every if is_error(r) and error_kind(r) == "infrastructure"),
             # trials whose planner priced driving like flying after a stall (occnav.trial.stall)
             "n_stall_recovered": sum(1 for r in rs if (r.get("stall_recoveries") or 0) > 0)}
        for name, field in (("time", "movement_time_s"), ("energy", "energy_j"),
                            ("fly_fraction", "fly_fraction"), ("path_length", "path_length_m")):
            unit = {"time": "_s", "energy": "_j", "path_length": "_m"}.get(name, "")
            m, lo, hi = t_interval([r.get(field) for r in succ])
            s[f"{name}_mean{unit}"], s[f"{name}_ci_lo{unit}"], s[f"{name}_ci_hi{unit}"] = m, lo, hi
        pairs = [(r, base[_pair_key(r)]) for r in succ if _pair_key(r) in base]
        s["n_pairs"] = len(pairs)
        for name, field in (("time", "movement_time_s"), ("energy", "energy_j")):
            s[f"{name}_ratio"], s[f"{name}_ratio_lo"], s[f"{name}_ratio_hi"] = paired_ratio(
                [p[field] for p, _ in pairs], [q[field] for _, q in pairs])
            s[f"{name}_geo_ratio"], s[f"{name}_geo_ratio_lo"], s[f"{name}_geo_ratio_hi"] = geo_ratio(
                [p[field] for p, _ in pairs], [q[field] for _, q in pairs])
        m, lo, hi = t_interval([r.get("spl_energy") for r in every])
        s["spl_energy_mean"], s["spl_energy_ci_lo"], s["spl_energy_ci_hi"] = m, lo, hi
        trip = [(p, q, orac[_pair_key(p)]) for p, q in pairs if _pair_key(p) in orac]
        for name, field in (("time", "movement_time_s"), ("energy", "energy_j")):
            # the share of the none -> oracle gap this module closes, over the triples all three finished
            gap = sum(q[field] - o[field] for _, q, o in trip)
            s[f"{name}_gap_closed"] = (sum(q[field] - p[field] for p, q, _ in trip) / gap
                                       if trip and gap > 0 else math.nan)
        out.append(s)
    add_common_ratios(rows, out)
    return out


def common_pairs(rows: list[dict]) -> list[tuple]:
    """The (world, seed) pairs that every module of the rows finished successfully (a pair
    where one module failed, raised or has no row is left out)."""
    done: dict[tuple, set] = defaultdict(set)
    mods = set()
    for r in rows:
        mods.add(r.get("perception", "?"))
        if r.get("success") and not is_error(r):
            done[_pair_key(r)].add(r.get("perception", "?"))
    return sorted((k for k, m in done.items() if m >= mods), key=str)


def add_common_ratios(rows: list[dict], summary: list[dict]) -> None:
    """Ratios to `none` over the common pairs only (`common_pairs`; 2000-resample paired
    bootstrap as `paired_ratio`): overall in the summary's `*_ratio_common*` fields with
    `n_common_pairs` (and `n_world_seed_pairs`, all pairs seen), and per world in
    `common_by_world`: world -> n_pairs (its common pairs), time_ratio and energy_ratio (each
    (ratio, lo, hi); NaN without common pairs) and the module's success rate over its trials
    there. Unlike the per-module `time_ratio`, every module's ratio then covers the same worlds
    and seeds, so a module that fails a hard world does not look faster for leaving it out."""
    common = common_pairs(rows)
    ok_rows = {(r.get("perception", "?"), _pair_key(r)): r for r in rows if r.get("success") and not is_error(r)}
    has_none = any(s["perception"] == "none" for s in summary)
    worlds = sorted({r.get("world") for r in rows}, key=str)
    n_all = len({_pair_key(r) for r in rows})

    def ratios(mod: str, keys: list) -> dict:
        out = {"n_pairs": len(keys)}
        for name, field in (("time", "movement_time_s"), ("energy", "energy_j")):
            out[f"{name}_ratio"] = (paired_ratio([ok_rows[(mod, k)][field] for k in keys],
                                                 [ok_rows[("none", k)][field] for k in keys])
                                    if has_none else (math.nan, math.nan, math.nan))
        return out

    for s in summary:
        mod = s["perception"]
        s["n_common_pairs"], s["n_world_seed_pairs"] = len(common), n_all
        overall = ratios(mod, common)
        for name in ("time", "energy"):
            s[f"{name}_ratio_common"], s[f"{name}_ratio_common_lo"], s[f"{name}_ratio_common_hi"] = \
                overall[f"{name}_ratio"]
        s["common_by_world"] = {}
        for world in worlds:
            out = ratios(mod, [k for k in common if k[0] == world])
            trials = [r for r in rows if r.get("perception", "?") == mod and r.get("world") == world
                      and not is_error(r)]
            out["success_rate"] = sum(1 for r in trials if r.get("success")) / len(trials) if trials else math.nan
            s["common_by_world"][world] = out


def common_pairs_note(summary: list[dict]) -> str:
    """The line under the table saying what bars.png compares."""
    if not summary:
        return ""
    s = summary[0]
    return (f"\nbars.png: ratios to `none` over the {s.get('n_common_pairs', 0)} of {s.get('n_world_seed_pairs', 0)} "
            f"(world, seed) pairs that all {len(summary)} modules finished successfully (the table's ratio "
            "columns pair each module with `none` on its own successes).\n")


def _fmt(v, digits=2) -> str:
    return "–" if v is None or (isinstance(v, float) and not math.isfinite(v)) else f"{v:.{digits}f}"


def _pm(m, lo, hi, digits=2) -> str:
    if not math.isfinite(m):
        return "–"
    return f"{m:.{digits}f} ± {(hi - lo) / 2:.{digits}f}" if math.isfinite(lo) else f"{m:.{digits}f}"


def _ci(m, lo, hi, digits=2) -> str:
    if not math.isfinite(m):
        return "–"
    return f"{m:.{digits}f} [{lo:.{digits}f}, {hi:.{digits}f}]" if math.isfinite(lo) else f"{m:.{digits}f}"


HEADER = ("Perception", "Planner", "Move. Time (s)", "Ener. Con (J)", "Success", "Flight frac.",
          "Path (m)", "Time / none", "Energy / none", "SPL-E", "n", "Errors")


def table_cells(s: dict) -> list[str]:
    return [s["perception"], s["planner"], _pm(s["time_mean_s"], s["time_ci_lo_s"], s["time_ci_hi_s"]),
            _pm(s["energy_mean_j"], s["energy_ci_lo_j"], s["energy_ci_hi_j"], 1),
            f"{100 * s['success_rate']:.1f}%" if math.isfinite(s["success_rate"]) else "–",
            _pm(s["fly_fraction_mean"], s["fly_fraction_ci_lo"], s["fly_fraction_ci_hi"], 3),
            _pm(s["path_length_mean_m"], s["path_length_ci_lo_m"], s["path_length_ci_hi_m"], 1),
            _ci(s["time_ratio"], s["time_ratio_lo"], s["time_ratio_hi"]),
            _ci(s["energy_ratio"], s["energy_ratio_lo"], s["energy_ratio_hi"]),
            _pm(s["spl_energy_mean"], s["spl_energy_ci_lo"], s["spl_energy_ci_hi"], 3), str(s["n"]),
            str(s.get("n_errors", 0))]


def markdown_table(summary: list[dict]) -> str:
    lines = ["| " + " | ".join(HEADER) + " |", "|" + "|".join("---" for _ in HEADER) + "|"]
    lines += ["| " + " | ".join(table_cells(s)) + " |" for s in summary]
    note = ("\nMeans over successful trials ± half-width of the 95% t-interval; ratios to `none` are ratios of "
            "means over paired (world, seed) runs with 95% paired-bootstrap intervals; SPL-E = success · "
            "E_oracle / max(E, E_oracle).")
    return ("\n".join(lines) + "\n" + note + "\n" + geo_note(summary) + common_pairs_note(summary)
            + recovery_note(summary) + error_note(summary))


def geo_note(summary: list[dict]) -> str:
    """The geometric means of the per-pair ratios, a line under the table (empty without pairs)."""
    cells = [f"{s['perception']} {_ci(s['time_geo_ratio'], s['time_geo_ratio_lo'], s['time_geo_ratio_hi'])} / "
             f"{_ci(s['energy_geo_ratio'], s['energy_geo_ratio_lo'], s['energy_geo_ratio_hi'])}"
             for s in summary if s["perception"] != "none" and math.isfinite(s.get("time_geo_ratio", math.nan))]
    if not cells:
        return ""
    return ("\nGeometric means of the per-pair ratios to `none` (each (world, seed) pair counts once, "
            f"whatever its size), time / energy: {'; '.join(cells)}.\n")


def recovery_note(summary: list[dict]) -> str:
    """One line under the table when a stall recovery ran in some trials (empty otherwise)."""
    used = [f"{s['perception']} {s['n_stall_recovered']} of {s['n']}" for s in summary if s.get("n_stall_recovered")]
    if not used:
        return ""
    return ("\nStall recovery (driving priced like flying once the robot stopped getting closer to the goal; "
            f"`occnav/trial/stall.py`) ran in: {', '.join(used)} trials.\n")


def error_note(summary: list[dict]) -> str:
    """One line under the table when error rows were left out (empty otherwise)."""
    n = sum(s.get("n_errors", 0) for s in summary)
    if not n:
        return ""
    infra = sum(s.get("n_infrastructure_errors", 0) for s in summary)
    return (f"\n**{n} error row{'s' if n != 1 else ''} left out** of n, success and means: {infra} infrastructure "
            f"(a worker died; `occnav bench --resume` runs them again), {n - infra} raised in the trial "
            "(`--resume --rerun-errors`).\n")


def latex_table(summary: list[dict]) -> str:
    esc = lambda t: t.replace("%", r"\%").replace("±", r"$\pm$").replace("_", r"\_")
    lines = [r"\begin{tabular}{ll" + "r" * (len(HEADER) - 2) + "}", r"\toprule",
             " & ".join(esc(h) for h in HEADER) + r" \\", r"\midrule"]
    lines += [" & ".join(esc(c) for c in table_cells(s)) + r" \\" for s in summary]
    lines += [r"\bottomrule", r"\end{tabular}"]
    return "\n".join(lines) + "\n"


def write_summary_csv(summary: list[dict], path: Path) -> None:
    with open(path, "w", newline="", encoding="utf-8") as fh:
        w = csv.DictWriter(fh, fieldnames=SUMMARY_FIELDS)
        w.writeheader()
        for s in summary:
            w.writerow({k: s.get(k) for k in SUMMARY_FIELDS})


# ---- plots --------------------------------------------------------------------------
def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def plot_bars(summary: list[dict], path: Path) -> None:
    """bars.png: what the table's ratio columns say, over the common pairs only (see
    `add_common_ratios`). Per module, the paired ratio to `none` of movement time and of
    energy with its 95% paired-bootstrap interval, overall (black) and per world (colours),
    and its success rate (overall bar, per-world dots) in a third panel."""
    plt = _plt()
    mods = [s["perception"] for s in summary]
    worlds = sorted({w for s in summary for w in s.get("common_by_world", {})}, key=str)
    offsets = np.concatenate([[0.0], np.linspace(0.18, 0.4, len(worlds)) if len(worlds) > 1 else [0.2] * len(worlds)])
    colors = plt.get_cmap("tab10" if len(worlds) <= 10 else "tab20")
    height = 1.6 + len(mods) * (0.45 + 0.1 * len(worlds))
    fig, axes = plt.subplots(1, 3, figsize=(13, height), sharey=True, gridspec_kw={"width_ratios": [3, 3, 2]})
    y = -np.arange(len(mods), dtype=float)
    n_common = summary[0].get("n_common_pairs", 0) if summary else 0
    n_all = summary[0].get("n_world_seed_pairs", 0) if summary else 0
    for ax, key, label in ((axes[0], "time", "movement time / none"), (axes[1], "energy", "energy / none")):
        ax.axvline(1.0, color="grey", ls="--", lw=0.8)
        for i, s in enumerate(summary):
            _ratio_marker(ax, [s.get(f"{key}_ratio_common", math.nan), s.get(f"{key}_ratio_common_lo", math.nan),
                               s.get(f"{key}_ratio_common_hi", math.nan)], y[i] + offsets[0], "black", 6,
                          "ratio over all common pairs" if i == 0 else None)
            for j, w in enumerate(worlds):
                c = s.get("common_by_world", {}).get(w)
                if c is not None:
                    _ratio_marker(ax, c[f"{key}_ratio"], y[i] + offsets[j + 1], colors(j % colors.N), 4, None)
        ax.set_xlabel(f"{label}: ratio of means, 95% interval")
        ax.grid(axis="x", alpha=0.3)
    ax = axes[2]
    rates = np.array([s.get("success_rate", math.nan) for s in summary], dtype=float)
    ax.barh(y, np.nan_to_num(rates), height=0.7, color="0.85", label="all trials")
    for j, w in enumerate(worlds):
        per = [(y[i] + offsets[j + 1], s["common_by_world"][w]["success_rate"]) for i, s in enumerate(summary)
               if w in s.get("common_by_world", {})]
        if per:
            yy, rr = np.array(per, dtype=float).T
            n_w = next(s["common_by_world"][w]["n_pairs"] for s in summary if w in s.get("common_by_world", {}))
            ax.plot(rr, yy, "o", ms=4, color=colors(j % colors.N), label=f"{_world_label(w)} ({n_w} common)")
    ax.set_xlim(0, 1.05)
    ax.set_xlabel("success rate (all trials)")
    ax.grid(axis="x", alpha=0.3)
    handles, names = axes[0].get_legend_handles_labels()
    more, more_names = ax.get_legend_handles_labels()
    ax.legend(handles + more, names + more_names, fontsize=7, loc="lower left", bbox_to_anchor=(1.02, 0.0),
              frameon=False)
    labels = [f"{m}\n{s.get('n_success', 0)}/{s.get('n', 0)} ok" for m, s in zip(mods, summary)]
    axes[0].set_yticks(y, labels)
    axes[0].set_ylim(y[-1] - 0.5 if len(y) else -0.5, 0.55)
    title = (f"Paired ratios to none over the {n_common} of {n_all} (world, seed) pairs that every module "
             "finished successfully" if n_common else
             "no (world, seed) pair was finished successfully by every module: no common-pairs ratios")
    if summary and not any(s["perception"] == "none" for s in summary):
        title = "no `none` runs: no ratios to none"
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=120, bbox_inches="tight")
    plt.close(fig)


def _ratio_marker(ax, ratio, y, color, size, label) -> None:
    r, lo, hi = (float(v) if v is not None else math.nan for v in ratio)
    if not math.isfinite(r):
        return
    err = [[r - lo], [hi - r]] if math.isfinite(lo) and math.isfinite(hi) else None
    ax.errorbar([r], [y], xerr=err, fmt="o", ms=size, color=color, capsize=2, lw=1, label=label)


def _world_label(world) -> str:
    return Path(str(world)).stem if world is not None else "?"


def plot_scatter(rows: list[dict], path: Path) -> None:
    plt = _plt()
    base = {_pair_key(r): r for r in rows if r.get("perception") == "none" and r.get("success")}
    fig, axes = plt.subplots(1, 2, figsize=(9, 4))
    mods = [m for m in _module_order({r.get("perception") for r in rows}) if m != "none"]
    for ax, (field, label) in zip(axes, (("movement_time_s", "movement time (s)"), ("energy_j", "energy (J)"))):
        allv = []
        for mod in mods:
            pts = [(base[_pair_key(r)][field], r[field]) for r in rows
                   if r.get("perception") == mod and r.get("success") and _pair_key(r) in base]
            if pts:
                x, y = np.array(pts).T
                ax.scatter(x, y, s=14, label=mod)
                allv += list(x) + list(y)
        if allv:
            lim = (0, max(allv) * 1.05)
            ax.plot(lim, lim, "k--", lw=0.8)
        ax.set_xlabel(f"none: {label}")
        ax.set_ylabel(f"module: {label}")
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=8)
    fig.suptitle("Per (world, seed): module vs no perception")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def draw_trajectory(ax, traj, **kw) -> None:
    """Trajectory rows [t, x, y, z, flying]: driven segments solid, flown ones dashed red."""
    tr = np.asarray(traj, dtype=float)
    if len(tr) < 2:
        return
    fly = tr[:, 4] > 0.5
    for i in range(len(tr) - 1):
        f = fly[i] or fly[i + 1]
        ax.plot(tr[i:i + 2, 1], tr[i:i + 2, 2], color="tab:red" if f else kw.get("color", "tab:blue"),
                ls="--" if f else "-", lw=1.5)


def plot_trajectories(rows: list[dict], path: Path) -> None:
    plt = _plt()
    with_traj = [r for r in rows if r.get("trajectory")]
    if not with_traj:
        return
    counts: dict = defaultdict(set)
    for r in with_traj:
        counts[_pair_key(r)].add(r.get("perception"))
    key = max(sorted(counts, key=str), key=lambda k: len(counts[k]))
    sel = {r["perception"]: r for r in with_traj if _pair_key(r) == key}
    mods = _module_order(sel)
    fig, axes = plt.subplots(1, len(mods), figsize=(4 * len(mods), 4), squeeze=False)
    spec = None
    try:
        from occnav.world.resolve import resolve_world

        spec = resolve_world(key[0])
    except Exception:  # the plot still shows the paths without the world
        spec = None
    for ax, mod in zip(axes[0], mods):
        r = sel[mod]
        if spec is not None:
            try:
                from occnav.world.render import draw_world

                draw_world(ax, spec, legend=False)
            except Exception:
                pass
        draw_trajectory(ax, r["trajectory"])
        ax.set_title(f"{mod}: {'ok' if r.get('success') else r.get('status', 'failed')}, "
                     f"{_fmt(r.get('movement_time_s'), 1)} s, {_fmt(r.get('energy_j'), 0)} J", fontsize=9)
        ax.set_aspect("equal")
    fig.suptitle(f"world {key[0]}, seed {key[1]} (red dashed: flown)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def load_rows_or_fail(path: str | Path) -> list[dict]:
    """`load_rows`, but a file without one usable row is a ConfigError (one line) instead of an
    empty table; the skipped lines of a file that has rows get their warnings."""
    from occnav.errors import ConfigError

    skipped: list[str] = []
    rows = load_rows(path, skipped.append)
    if not rows:
        if not skipped:
            raise ConfigError(str(path), None, "no trial rows: the file is empty (run occnav bench)")
        lineno, _, why = skipped[0].removeprefix(f"{path}:").partition(": skipped, ")
        n = len(skipped)
        raise ConfigError(str(path), None, f"no usable trial row ({n} line{'s' if n > 1 else ''} skipped; "
                                           f"line {lineno}: {why})")
    for message in skipped:
        _warn(message)
    return rows


def family_table(rows: list[dict]) -> str:
    """Paired time / energy ratios to `none` (ratio of sums, geometric mean) per world family and
    module, with the pairs and takeoffs behind them: where a module pays off and where a few
    flights decide the ratio. Empty when the rows have no `none` or no family."""
    fams = sorted({r.get("family") for r in rows if r.get("family")})
    by_mod = defaultdict(list)
    for r in rows:
        by_mod[r.get("perception", "?")].append(r)
    if not fams or "none" not in by_mod or len(by_mod) < 2:
        return ""
    base = {_pair_key(r): r for r in by_mod["none"] if r.get("success")}
    lines = ["| family | module | pairs | time / none | energy / none | geo-mean time / energy | takeoffs (module / none) |",
             "|---|---|---|---|---|---|---|"]
    for fam in fams:
        for mod in _module_order(by_mod):
            if mod == "none":
                continue
            pairs = [(r, base[_pair_key(r)]) for r in by_mod[mod]
                     if r.get("family") == fam and r.get("success") and _pair_key(r) in base]
            if not pairs:
                continue
            cells = [fam, mod, str(len(pairs))]
            for field in ("movement_time_s", "energy_j"):
                cells.append(_ci(*paired_ratio([p[field] for p, _ in pairs], [q[field] for _, q in pairs])))
            g = [geo_ratio([p[f] for p, _ in pairs], [q[f] for _, q in pairs])[0] for f in ("movement_time_s", "energy_j")]
            cells.append(f"{_fmt(g[0])} / {_fmt(g[1])}")
            cells.append(f"{sum(p.get('takeoffs') or 0 for p, _ in pairs)} / {sum(q.get('takeoffs') or 0 for _, q in pairs)}")
            lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def build_report(directory: str | Path, plots: bool = True) -> str:
    """Write table.md, table.tex, summary.csv, by_family.md and the plots into DIR; return the
    markdown table."""
    d = Path(directory)
    rows = load_rows_or_fail(d / "trials.jsonl")
    summary = summarize(rows)
    md = markdown_table(summary)
    (d / "table.md").write_text(md, encoding="utf-8")
    fam = family_table(rows)
    if fam:
        (d / "by_family.md").write_text(fam, encoding="utf-8")
    (d / "table.tex").write_text(latex_table(summary), encoding="utf-8")
    write_summary_csv(summary, d / "summary.csv")
    if plots and summary:
        plot_bars(summary, d / "bars.png")
        plot_scatter(rows, d / "scatter.png")
        plot_trajectories(rows, d / "trajectories.png")
    return md


def plot_trial(result: TrialResult, path: str | Path) -> None:
    """Top view: the world, observed obstacle voxels (grey), the last prediction (orange,
    where not observed), driven (blue) and flown (red, dashed) segments, start and goal."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from occnav.trial.metrics import AIRBORNE_CODES
    from occnav.world.render import draw_world

    m = result.voxel_map
    fig, ax = plt.subplots(figsize=(7, 7))
    draw_world(ax, result.spec, legend=False)
    occ = m.occupied.any(axis=2)
    pred = (m.predicted & ~m.observed).any(axis=2) & ~occ
    x0, x1 = m.grid.lims[0]
    y0, y1 = m.grid.lims[1]
    over = np.zeros(occ.shape + (4,))
    over[occ] = (0.2, 0.2, 0.2, 0.55)
    over[pred] = (1.0, 0.55, 0.0, 0.55)
    ax.imshow(np.transpose(over, (1, 0, 2)), origin="lower", extent=(x0, x1, y0, y1), interpolation="nearest")
    tr = result.trajectory
    flying = np.isin(tr[:, 5], AIRBORNE_CODES).astype(float)
    draw_trajectory(ax, np.column_stack([tr[:, :4], flying]))
    ax.plot(*result.spec.start, "go", ms=8)
    ax.plot(*result.spec.goal, "r*", ms=12)
    r = result.row
    ax.set_title(f"{r['world_name']} / {r['perception']} / seed {r['seed']}: {r['status']}, "
                 f"{r['movement_time_s']:.1f} s, {r['energy_j']:.0f} J", fontsize=9)
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def animate_trial(result, path, fps: int = 8) -> None:
    """A GIF replay of a trial recorded with `simulate(..., record_s=...)`: per frame the world,
    the observed obstacle columns (grey), the predicted-only ones (orange), the rest of the
    current plan (dashed; red while it is a fallback plan on the observed map) and the path
    driven (blue) and flown (red) so far."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.animation import PillowWriter

    from occnav.trial.metrics import AIRBORNE_CODES
    from occnav.world.render import draw_world

    frames = result.frames or []
    if not frames:
        raise ValueError("the trial was run without record_s: nothing to animate")
    m, tr = result.voxel_map, result.trajectory
    (x0, x1), (y0, y1) = m.grid.lims[0], m.grid.lims[1]
    fig, ax = plt.subplots(figsize=(6, 6))
    writer = PillowWriter(fps=fps)
    with writer.saving(fig, str(path), dpi=80):
        for f in frames:
            ax.clear()
            draw_world(ax, result.spec, legend=False)
            n = int(np.prod(f["shape"]))
            occ = np.unpackbits(f["occupied"])[:n].reshape(f["shape"]).astype(bool)
            pred = np.unpackbits(f["predicted"])[:n].reshape(f["shape"]).astype(bool)
            over = np.zeros(occ.shape + (4,))
            over[occ] = (0.2, 0.2, 0.2, 0.6)
            over[pred] = (1.0, 0.55, 0.0, 0.6)
            ax.imshow(np.transpose(over, (1, 0, 2)), origin="lower", extent=(x0, x1, y0, y1),
                      interpolation="nearest")
            done = tr[tr[:, 0] <= f["t_s"] + 1e-9]
            if len(done):
                flying = np.isin(done[:, 5], AIRBORNE_CODES).astype(float)
                draw_trajectory(ax, np.column_stack([done[:, :4], flying]))
            if len(f["path"]):
                ax.plot(f["path"][:, 0], f["path"][:, 1], ls="--", lw=1.2,
                        color="crimson" if f["fallback"] else "black")
            ax.plot(*f["position"][:2], "o", color="navy", ms=7)
            ax.plot(*result.spec.goal, "r*", ms=12)
            ax.set_xlim(x0, x1)
            ax.set_ylim(y0, y1)
            ax.set_title(f"{result.row['world_name']} / {result.row['perception']}: t = {f['t_s']:.1f} s, "
                         f"{f['mode']}" + (" (fallback plan)" if f["fallback"] else ""), fontsize=9)
            writer.grab_frame()
    plt.close(fig)
