"""Tables and plots of a benchmark directory, from DIR/trials.jsonl only.

Statistics (documented choices):
- Movement time, energy, flight fraction and path length are averaged over a module's
  SUCCESSFUL trials (a failed trial has no movement time to speak of); success rate is over
  all its trials. Their 95% intervals are Student-t intervals over the trials
  (worlds x seeds): mean +- t(0.975, n-1) * s / sqrt(n).
- Paired ratios to `none`: over the (world, seed) pairs where both the module and `none`
  succeeded, the ratio of means sum(x_module) / sum(x_none), with a 95% percentile interval
  from a paired bootstrap (the pairs are resampled together; 2000 resamples, fixed seed 0).
- SPL-style energy efficiency (`spl_energy`) per trial, against the oracle run of the same
  (world, seed): success * E_oracle / max(E, E_oracle); trials whose oracle run is missing or
  failed are left out. Mean with a t-interval.
- Gap closed in movement time: (T_none - T_module) / (T_none - T_oracle) as a ratio of sums
  over the (world, seed) triples where none, the module and the oracle all succeeded.
Rows with the same `key` are deduplicated (the last one wins); a line that does not parse
(for example one cut short by a crash) is skipped.
"""
from __future__ import annotations

import csv
import json
import math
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
    "spl_energy_mean", "spl_energy_ci_lo", "spl_energy_ci_hi", "time_gap_closed", "n_errors",
)


def load_rows(path: str | Path) -> list[dict]:
    rows: dict[str, dict] = {}
    anon: list[dict] = []
    with open(path, encoding="utf-8") as fh:
        for line in fh:
            line = line.strip()
            if not line:
                continue
            try:
                row = json.loads(line)
            except json.JSONDecodeError:
                continue
            if "key" in row:
                rows[row["key"]] = row
            else:
                anon.append(row)
    return list(rows.values()) + anon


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
        if o is None:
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
        rs = by_mod[mod]
        succ = [r for r in rs if ok(r)]
        s = {"perception": mod, "planner": ",".join(sorted({str(r.get("planner", "")) for r in rs})),
             "n": len(rs), "n_success": len(succ), "success_rate": len(succ) / len(rs) if rs else math.nan,
             "n_errors": sum(1 for r in rs if r.get("error"))}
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
        m, lo, hi = t_interval([r.get("spl_energy") for r in rs])
        s["spl_energy_mean"], s["spl_energy_ci_lo"], s["spl_energy_ci_hi"] = m, lo, hi
        trip = [(p, q, orac[_pair_key(p)]) for p, q in pairs if _pair_key(p) in orac]
        gap = sum(q["movement_time_s"] - o["movement_time_s"] for _, q, o in trip)
        s["time_gap_closed"] = (sum(q["movement_time_s"] - p["movement_time_s"] for p, q, _ in trip) / gap
                                if trip and gap > 0 else math.nan)
        out.append(s)
    return out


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
          "Path (m)", "Time / none", "Energy / none", "SPL-E", "n")


def table_cells(s: dict) -> list[str]:
    return [s["perception"], s["planner"], _pm(s["time_mean_s"], s["time_ci_lo_s"], s["time_ci_hi_s"]),
            _pm(s["energy_mean_j"], s["energy_ci_lo_j"], s["energy_ci_hi_j"], 1),
            f"{100 * s['success_rate']:.1f}%" if math.isfinite(s["success_rate"]) else "–",
            _pm(s["fly_fraction_mean"], s["fly_fraction_ci_lo"], s["fly_fraction_ci_hi"], 3),
            _pm(s["path_length_mean_m"], s["path_length_ci_lo_m"], s["path_length_ci_hi_m"], 1),
            _ci(s["time_ratio"], s["time_ratio_lo"], s["time_ratio_hi"]),
            _ci(s["energy_ratio"], s["energy_ratio_lo"], s["energy_ratio_hi"]),
            _pm(s["spl_energy_mean"], s["spl_energy_ci_lo"], s["spl_energy_ci_hi"], 3), str(s["n"])]


def markdown_table(summary: list[dict]) -> str:
    lines = ["| " + " | ".join(HEADER) + " |", "|" + "|".join("---" for _ in HEADER) + "|"]
    lines += ["| " + " | ".join(table_cells(s)) + " |" for s in summary]
    note = ("\nMeans over successful trials ± half-width of the 95% t-interval; ratios to `none` are ratios of "
            "means over paired (world, seed) runs with 95% paired-bootstrap intervals; SPL-E = success · "
            "E_oracle / max(E, E_oracle).")
    return "\n".join(lines) + "\n" + note + "\n"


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
    plt = _plt()
    fig, axes = plt.subplots(1, 2, figsize=(9, 3.5))
    names = [s["perception"] for s in summary]
    for ax, (key, unit, label) in zip(axes, (("time", "_s", "Movement time (s)"), ("energy", "_j", "Energy (J)"))):
        m = np.array([s[f"{key}_mean{unit}"] for s in summary], dtype=float)
        lo = np.array([s[f"{key}_ci_lo{unit}"] for s in summary], dtype=float)
        hi = np.array([s[f"{key}_ci_hi{unit}"] for s in summary], dtype=float)
        err = np.nan_to_num(np.stack([m - lo, hi - m]), nan=0.0)
        ax.bar(names, np.nan_to_num(m), yerr=err, capsize=4, color="tab:blue")
        ax.set_ylabel(label)
        ax.set_title(label + ", 95% CI")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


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
        from occnav.trial import resolve_world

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


def build_report(directory: str | Path, plots: bool = True) -> str:
    """Write table.md, table.tex, summary.csv and the plots into DIR; return the markdown table."""
    d = Path(directory)
    rows = load_rows(d / "trials.jsonl")
    summary = summarize(rows)
    md = markdown_table(summary)
    (d / "table.md").write_text(md, encoding="utf-8")
    (d / "table.tex").write_text(latex_table(summary), encoding="utf-8")
    write_summary_csv(summary, d / "summary.csv")
    if plots and summary:
        plot_bars(summary, d / "bars.png")
        plot_scatter(rows, d / "scatter.png")
        plot_trajectories(rows, d / "trajectories.png")
    return md
