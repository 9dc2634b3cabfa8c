"""Two benchmark runs of the same experiment, row by row: what a change did.

`occnav report` compares modules within one run; deciding whether to keep a change (a checkpoint,
a fusion rule, a controller rule) needs the same trials before and after it. Rows are paired on
(world, seed, perception). Per module and pooled: failures before and after, the rows that newly
fail or newly succeed, how many rows changed at all (any outcome field; wall-clock fields, keys
and the checkpoint path are not outcomes), and over the rows finished both ways the ratio of
summed time and energy (new / base, with a paired-bootstrap 95 % interval) and the geometric mean
of the per-row ratios with its 95 % interval (`geomean_interval`). A rule that acts only in some trials (the stall recovery) should leave
every other row as it was: `changed` counts them. `compare_by` splits the summaries by family or
trial seed, `format_changed` lists the changed pairs.
"""
from __future__ import annotations

import math

import numpy as np

from occnav.report import _ci, _module_order, is_error, paired_ratio

# fields that do not describe a trial's outcome: wall-clock measurements and bookkeeping
_NOT_OUTCOME = ("key", "config_hash", "checkpoint", "wall_time_s", "plan_latency_mean_s", "plan_latency_max_s",
                "perception_latency_mean_s", "perception_latency_max_s", "perception_device")


def outcome(row: dict) -> dict:
    return {k: v for k, v in row.items() if k not in _NOT_OUTCOME and not k.startswith("wall_")}


def changed(a: dict, b: dict) -> bool:
    """Do two rows of one trial differ in an outcome field both have? (A field only one has was
    added by a later version of the code; it is not a difference of the trial.)"""
    oa, ob = outcome(a), outcome(b)
    return any(oa[k] != ob[k] for k in oa.keys() & ob.keys())


def _key(row: dict) -> tuple:
    return (row.get("world"), row.get("seed"), row.get("perception"))


def geomean_interval(ratios) -> tuple[float, float, float]:
    """(geometric mean, 95 % low, 95 % high) of per-pair ratios: exp(m +- 1.96 s / sqrt(n)) over
    their logs, s the sample standard deviation. Why not the bootstrap of the summed ratio: a
    geo-mean weighs every pair alike, so one long trial cannot decide it, and its interval is the
    textbook one for a mean of logs (n of 96 or more here). NaN bounds below two pairs."""
    logs = np.log(np.asarray(ratios, dtype=np.float64))
    if logs.size == 0:
        return math.nan, math.nan, math.nan
    m = float(logs.mean())
    if logs.size < 2:
        return math.exp(m), math.nan, math.nan
    half = 1.96 * float(logs.std(ddof=1)) / math.sqrt(logs.size)
    return math.exp(m), math.exp(m - half), math.exp(m + half)


def _summary(name: str, pairs: list[tuple[dict, dict]]) -> dict:
    ok = lambda r: bool(r.get("success"))
    both = [(b, n) for b, n in pairs if ok(b) and ok(n)]
    s = {"perception": name, "n": len(pairs),
         "failures_base": sum(not ok(b) for b, _ in pairs), "failures_new": sum(not ok(n) for _, n in pairs),
         "newly_failed": sorted(f"{b['world']}/{b['seed']}/{b['perception']}" for b, n in pairs if ok(b) and not ok(n)),
         "newly_succeeded": sorted(f"{b['world']}/{b['seed']}/{b['perception']}" for b, n in pairs
                                   if not ok(b) and ok(n)),
         "changed": sum(changed(b, n) for b, n in pairs), "n_both": len(both)}
    for name_, field in (("time", "movement_time_s"), ("energy", "energy_j")):
        r, lo, hi = paired_ratio([n[field] for _, n in both], [b[field] for b, _ in both])
        s[f"{name_}_ratio"], s[f"{name_}_ratio_lo"], s[f"{name_}_ratio_hi"] = r, lo, hi
        g = geomean_interval([n[field] / b[field] for b, n in both if b[field] > 0 and n[field] > 0])
        s[f"{name_}_geomean"], s[f"{name_}_geomean_lo"], s[f"{name_}_geomean_hi"] = g
    return s


def compare_rows(base: list[dict], new: list[dict]) -> tuple[list[dict], list[tuple], list[tuple]]:
    """(per-module summaries + a pooled "all" line, keys only in base, keys only in new).
    Error rows (no navigation outcome) are left out of both sides."""
    b = {_key(r): r for r in base if not is_error(r)}
    n = {_key(r): r for r in new if not is_error(r)}
    common = [k for k in b if k in n]
    order = _module_order(k[2] for k in common)
    out = [_summary(m, [(b[k], n[k]) for k in common if k[2] == m]) for m in order]
    if len(order) > 1:
        out.append(_summary("all", [(b[k], n[k]) for k in common]))
    return out, sorted(set(b) - set(n), key=str), sorted(set(n) - set(b), key=str)


def compare_by(base: list[dict], new: list[dict], field: str) -> list[dict]:
    """Per-module summaries of `compare_rows`, split by a row field (`family`, `seed`): where a
    change acted. Each summary's `perception` reads "MODULE FIELD=VALUE"."""
    b = {_key(r): r for r in base if not is_error(r)}
    n = {_key(r): r for r in new if not is_error(r)}
    common = [k for k in b if k in n]
    out = []
    for m in _module_order(k[2] for k in common):
        mine = [k for k in common if k[2] == m]
        for g in sorted({b[k].get(field) for k in mine}, key=str):
            out.append(_summary(f"{m} {field}={g}", [(b[k], n[k]) for k in mine if b[k].get(field) == g]))
    return out


def format_changed(base: list[dict], new: list[dict]) -> str:
    """One line per pair whose outcome changed: status, time, energy and take-offs, base -> new."""
    b = {_key(r): r for r in base if not is_error(r)}
    rows = [(b[_key(r)], r) for r in new if not is_error(r) and _key(r) in b and changed(b[_key(r)], r)]
    head = ("world", "seed", "module", "status", "time (s)", "energy (J)", "take-offs", "time ratio", "energy ratio")
    lines = ["| " + " | ".join(head) + " |", "|" + "|".join("---" for _ in head) + "|"]
    for o, r in sorted(rows, key=lambda p: (str(p[0]["world"]), p[0]["seed"], p[0]["perception"])):
        def arrow(f, fmt):
            a, z = o.get(f), r.get(f)
            return "–" if a is None or z is None else f"{a:{fmt}} -> {z:{fmt}}"
        ratio = lambda f: (f"{r[f] / o[f]:.3f}" if o.get(f) and r.get(f) is not None else "–")
        lines.append("| " + " | ".join([str(o["world"]), str(o["seed"]), o["perception"],
                                        f"{o['status']} -> {r['status']}", arrow("movement_time_s", ".1f"),
                                        arrow("energy_j", ".0f"), arrow("takeoffs", "d"), ratio("movement_time_s"),
                                        ratio("energy_j")]) + " |")
    return "\n".join(lines) + "\n"


def format_table(summary: list[dict]) -> str:
    """The comparison's table alone (one line per summary)."""
    def ci(s, name):
        return _ci(s[f"{name}_ratio"], s[f"{name}_ratio_lo"], s[f"{name}_ratio_hi"], 3)

    def geo(s, name):
        g, lo, hi = s[f"{name}_geomean"], s[f"{name}_geomean_lo"], s[f"{name}_geomean_hi"]
        if not math.isfinite(g):
            return "–"
        return f"{g:.3f} [{lo:.3f}, {hi:.3f}]" if math.isfinite(lo) else f"{g:.3f}"

    head = ("module", "rows", "failures base -> new", "changed", "both ok", "time new/base", "energy new/base",
            "geo-mean time", "geo-mean energy")
    lines = ["| " + " | ".join(head) + " |", "|" + "|".join("---" for _ in head) + "|"]
    for s in summary:
        lines.append("| " + " | ".join([
            s["perception"], str(s["n"]), f"{s['failures_base']} -> {s['failures_new']}", str(s["changed"]),
            str(s["n_both"]), ci(s, "time"), ci(s, "energy"),
            geo(s, "time"), geo(s, "energy")]) + " |")
    return "\n".join(lines) + "\n"


def format_comparison(summary: list[dict], only_base=(), only_new=()) -> str:
    lines = [format_table(summary).rstrip("\n")]
    pooled = summary[-1] if summary else None
    if pooled is not None:
        for what in ("newly_failed", "newly_succeeded"):
            if pooled[what]:
                lines.append(f"\n{what.replace('_', ' ')}: {', '.join(pooled[what])}")
    for what, keys in (("only in base", only_base), ("only in new", only_new)):
        if keys:
            lines.append(f"\n{len(keys)} rows {what} (not compared): "
                         + ", ".join(f"{w}/{s}/{p}" for w, s, p in keys[:10]) + (" ..." if len(keys) > 10 else ""))
    lines.append("\nRatios over the rows both runs finished: summed new / summed base with a paired-bootstrap 95 % "
                 "interval, and the geometric mean of the per-row ratios with its 95 % interval (normal, on the logs); changed = rows whose outcome fields "
                 "differ (wall-clock fields, and fields only one run has, excluded).")
    return "\n".join(lines) + "\n"
