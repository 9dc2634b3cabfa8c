"""A candidate network checkpoint on the validation worlds, judged against stored rows: one command
for the rules of the README's validation section (rules 5, 9, 10: no more failures, geometric means
of the per-pair ratios candidate / shipped within the bars).

Runs `occnav bench` on each validation experiment once per trial seed with the candidate in place
of the module's shipped checkpoint (its fusion threshold comes from `occrwkv/weights/fusion.yaml`
under the checkpoint's file name, so record it there first: `occnav eval --choose-threshold
--record` on a copy in `occrwkv/weights/`), gathers the rows in OUT/trials.jsonl, and compares
them with BASE by `occnav.compare` (pairs on world, seed and module). Never run it on benchmark
or held-out worlds: it is how a choice is made.

    .venv/bin/python experiments/validate_candidate.py occrwkv/weights/occrwkv_nav_r10.pt \\
        --base docs/results/nav_val_s16_trials.jsonl --out results/r10_nav_val
    .venv/bin/python experiments/validate_candidate.py occrwkv/weights/occrwkv_nav.pt \\
        --base docs/results/nav_val_s16_trials.jsonl --out results/r11e \\
        --set trial.prediction_risk_min_confidence=0.4 --set trial.prediction_risk_j_per_m=300
Exit status 0 when the candidate passes, 1 when it does not, 2 on bad input.
"""
from __future__ import annotations

import argparse
import json
import math
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

VALIDATION = ("experiments/nav_val.yaml", "experiments/nav_val2.yaml", "experiments/nav_val3.yaml")


def passes(pooled: dict, only_new, max_time: float, max_energy: float) -> bool:
    """The rule: no more failures than the base, every candidate row paired with a base row, and
    the geometric means of the per-pair ratios candidate / base within the bars."""
    return (pooled["failures_new"] <= pooled["failures_base"] and not only_new
            and math.isfinite(pooled["time_geomean"]) and pooled["time_geomean"] <= max_time
            and math.isfinite(pooled["energy_geomean"]) and pooled["energy_geomean"] <= max_energy)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("checkpoint", type=Path, help="the candidate checkpoint")
    ap.add_argument("--base", type=Path, required=True, help="the shipped checkpoint's rows of the same trials")
    ap.add_argument("--out", type=Path, required=True, help="results folder (one subfolder per experiment and seed; resumable)")
    ap.add_argument("--module", default="occrwkv", help="the network module the candidate replaces")
    ap.add_argument("--experiments", nargs="+", default=list(VALIDATION))
    ap.add_argument("--seeds", nargs="+", type=int, default=[0, 1])
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--set", action="append", default=[], metavar="trial.FIELD=VALUE", dest="overrides",
                    help="a trial setting the candidate changes (passed to occnav bench --set; repeatable): "
                         "a rule about a setting rather than a checkpoint runs the shipped checkpoint with it")
    ap.add_argument("--max-time", type=float, default=1.03, help="bar on the geo-mean time ratio")
    ap.add_argument("--max-energy", type=float, default=0.97, help="bar on the geo-mean energy ratio")
    args = ap.parse_args()
    for path, what in ((args.checkpoint, "checkpoint"), (args.base, "--base")):
        if not path.is_file():
            print(f"{path}: no such file ({what})", file=sys.stderr)
            return 2

    from occnav.compare import compare_by, compare_rows, format_comparison, format_table
    from occnav.errors import ConfigError
    from occnav.perception import fusion_threshold
    from occnav.report import load_rows_or_fail

    try:   # before the benches: a bad base file should not cost a quarter of an hour first
        base = [r for r in load_rows_or_fail(args.base) if r.get("perception") == args.module]
    except ConfigError as e:
        print(str(e), file=sys.stderr)
        return 2
    if not base:
        print(f"{args.base}: no {args.module} rows to compare with", file=sys.stderr)
        return 2

    if fusion_threshold(args.checkpoint) is None:   # ungated, a network's every guess would enter the map
        print(f"{args.checkpoint}: no fusion threshold recorded in occrwkv/weights/fusion.yaml (copy it to "
              f"occrwkv/weights/ and run occnav eval --choose-threshold --record on validation frames)",
              file=sys.stderr)
        return 2
    rows = []
    for seed in args.seeds:
        for experiment in args.experiments:   # `occnav bench` takes one experiment file
            out = args.out / f"{Path(experiment).stem}_seed{seed}"
            cmd = [sys.executable, "-m", "occnav.cli", "bench", experiment, "--perception", args.module,
                   "--checkpoint", f"{args.module}={args.checkpoint}", "--seed", str(seed), "--out", str(out),
                   "--workers", str(args.workers), "--no-progress", "--no-plots", "--resume"]
            for item in args.overrides:
                cmd += ["--set", item]
            print("$", " ".join(cmd), flush=True)
            if subprocess.run(cmd, cwd=ROOT).returncode != 0:
                print(f"{out}: the benchmark failed (see above)", file=sys.stderr)
                return 2
            rows += [json.loads(line) for line in (out / "trials.jsonl").read_text().splitlines() if line.strip()]
    (args.out / "trials.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows))

    summary, only_base, only_new = compare_rows(base, rows)
    if not summary:
        print(f"{args.base}: no (world, seed, {args.module}) rows in common with the candidate's", file=sys.stderr)
        return 2
    print(format_comparison(summary, only_base, only_new), end="")
    for field in ("family", "seed"):   # where the change acted: the verdict's first question after
        print(f"\nby {field}:\n" + format_table(compare_by(base, rows, field)), end="")
    s = summary[-1]
    ok = passes(s, only_new, args.max_time, args.max_energy)
    print(f"\nfailures {s['failures_base']} -> {s['failures_new']}; geo-means candidate / base: time "
          f"{s['time_geomean']:.3f} (bar {args.max_time}), energy {s['energy_geomean']:.3f} (bar {args.max_energy}) "
          f"over {s['n_both']} pairs -> {'PASSES' if ok else 'does not pass'}")
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
