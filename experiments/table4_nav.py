"""Table IV beside navigation: each OccRWKV ablation variant's SSC scores, its fusion threshold and
what it adds in hidden space, and its paired time and energy ratios to `none` in the benchmark.

    .venv/bin/python experiments/table4_nav.py --runs runs/ablation_s15 --bench results/table4_nav \\
        [--out docs/results/table4_nav.md]

Reads the variants' training runs (`experiments/ablation.py`: the last validation row of each
`epochs.csv`), the thresholds `occnav eval --choose-threshold --record` wrote for their shipped
files (`occrwkv/weights/fusion.yaml`), and the benchmark's rows (`occnav bench
experiments/table4_nav.yaml`), summarised by `occnav.report` (paired ratios of sums to `none`
with bootstrap intervals, the same statistics as every other table).
"""
from __future__ import annotations

import argparse
import csv
import sys
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parents[1]
# table name -> (module label in experiments/table4_nav.yaml, run folder, shipped file, model config)
VARIANTS = {
    "full": ("occrwkv@full", "full", "occrwkv_nav_abl_full.pt", "nav"),
    "w/o Sem-RWKV": ("occrwkv@no-sem-rwkv", "no_sem_rwkv", "occrwkv_nav_abl_no_sem_rwkv.pt",
                     "experiments/ablation/nav_no_sem_rwkv.yaml"),
    "w/o Geo-RWKV": ("occrwkv@no-geo-rwkv", "no_geo_rwkv", "occrwkv_nav_abl_no_geo_rwkv.pt",
                     "experiments/ablation/nav_no_geo_rwkv.yaml"),
    "w/o BEV-RWKV": ("occrwkv@no-bev-rwkv", "no_bev_rwkv", "occrwkv_nav_abl_no_bev_rwkv.pt",
                     "experiments/ablation/nav_no_bev_rwkv.yaml"),
}


def last_val_row(run: Path) -> dict | None:
    path = run / "epochs.csv"
    if not path.is_file():
        return None
    rows = [r for r in csv.DictReader(open(path, newline="")) if r.get("val_iou")]
    return rows[-1] if rows else None


def params_of(config: str) -> int:
    import occrwkv
    from occrwkv.config import resolve_config

    cfg = resolve_config(str(ROOT / config) if config.endswith(".yaml") else config)
    return occrwkv.build("occrwkv", cfg).num_params(inference=True)


def build_table(runs: Path, bench: Path) -> str:
    from occnav.perception import FUSION_FILE
    from occnav.report import load_rows, summarize

    fusion = yaml.safe_load(FUSION_FILE.read_text()) or {}
    summary = {s["perception"]: s for s in summarize(load_rows(bench / "trials.jsonl"))}
    pct = lambda v: f"{100 * float(v):.1f}"  # noqa: E731
    ci = lambda s, k: f"{s[f'{k}_ratio']:.2f} [{s[f'{k}_ratio_lo']:.2f}, {s[f'{k}_ratio_hi']:.2f}]"  # noqa: E731
    lines = ["| variant | params | steps | val IoU | val mIoU | p(obstacle) gate | hidden-obstacle precision / recall "
             "| success | pairs | time / none | energy / none |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]
    for name, (label, folder, shipped, config) in VARIANTS.items():
        row = last_val_row(runs / folder)
        f = fusion.get(shipped) or {}
        s = summary.get(label)
        ssc = ([row["step"], pct(row["val_iou"]), pct(row["val_miou"])] if row else ["-", "-", "-"])
        gate = ([f"{f['p_obstacle_min']:g}", f"{pct(f['precision'])} / {pct(f['recall'])} %"] if f else ["-", "-"])
        nav = ([f"{100 * s['success_rate']:.0f} %", str(s["n_pairs"]), ci(s, "time"), ci(s, "energy")] if s
               else ["not run"] + ["-"] * 3)
        lines.append("| " + " | ".join([name, f"{params_of(config):,}"] + ssc + gate + nav) + " |")
    base = summary.get("none")
    if base:
        lines.append(f"\n`none`: {100 * base['success_rate']:.0f} % success, {base['time_mean_s']:.1f} s, "
                     f"{base['energy_mean_j']:.0f} J (means over its {base['n_success']} successful trials).")
    return "\n".join(lines) + "\n"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--runs", type=Path, default=ROOT / "runs" / "ablation_s15", help="experiments/ablation.py --out")
    ap.add_argument("--bench", type=Path, default=ROOT / "results" / "table4_nav", help="occnav bench --out")
    ap.add_argument("--out", type=Path, default=None, help="also write the markdown table here")
    args = ap.parse_args()
    if not (args.bench / "trials.jsonl").is_file():
        print(f"table4_nav: {args.bench}: no trials.jsonl (run `occnav bench experiments/table4_nav.yaml "
              f"--out {args.bench}` first)", file=sys.stderr)
        return 2
    from occnav.report import print_and_save

    text = build_table(args.runs, args.bench)
    print_and_save(text, args.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
