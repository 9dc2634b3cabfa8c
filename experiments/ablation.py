"""Ablation of OccRWKV's RWKV blocks at the nav scale: the full model and the model without its
Sem-, Geo- or BEV-RWKV blocks, trained under one budget and scored on the validation split.

    .venv/bin/python experiments/ablation.py --data data/synth [--frames 900] [--epochs 1]
        [--jobs 4] [--out runs/ablation] [--table docs/results/ablation.md]

Every variant runs `occnav train` with the same data, seed, batch size 1 and frame budget, one
CPU thread each, `--jobs` at a time (resumable: a rerun continues unfinished runs). The table is
the validation row of each run's last epoch (`epochs.csv`, scored by `occrwkv.train.validate`,
the same metrics as `occnav eval`) with the parameter count of each variant. `--frames` caps the
validation split too (the synthetic one has 224 frames: 900 keeps all of them).
"""
from __future__ import annotations

import argparse
import csv
import os
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
VARIANTS = {  # name -> model config (a preset or a YAML under experiments/ablation/)
    "full": "nav",
    "w/o Sem-RWKV": "experiments/ablation/nav_no_sem_rwkv.yaml",
    "w/o Geo-RWKV": "experiments/ablation/nav_no_geo_rwkv.yaml",
    "w/o BEV-RWKV": "experiments/ablation/nav_no_bev_rwkv.yaml",
}


def _slug(name: str) -> str:
    return name.replace("w/o ", "no_").replace("-", "_").lower()


def _command(args, config: str, out: Path) -> list[str]:
    cmd = [str(ROOT / ".venv" / "bin" / "occnav"), "train", "--model", "occrwkv", "--config", config,
           "--data", str(args.data), "--out", str(out), "--epochs", str(args.epochs), "--batch-size", "1",
           "--seed", str(args.seed), "--max-frames", str(args.frames)]
    if (out / "last_state.pt").is_file():
        cmd.append("--resume")
    return cmd


def _finished(out: Path, epochs: int) -> bool:
    rows = _rows(out)
    return bool(rows) and int(rows[-1]["epoch"]) >= epochs


def _rows(out: Path) -> list[dict]:
    path = out / "epochs.csv"
    if not path.is_file():
        return []
    with open(path) as f:
        return list(csv.DictReader(f))


def run_all(args) -> None:
    todo = [(n, c, args.out / _slug(n)) for n, c in VARIANTS.items() if not _finished(args.out / _slug(n), args.epochs)]
    running: list[tuple[str, subprocess.Popen, object]] = []
    env = dict(os.environ, OMP_NUM_THREADS="1")
    start = time.monotonic()
    while todo or running:
        while todo and len(running) < args.jobs:
            name, config, out = todo.pop(0)
            out.mkdir(parents=True, exist_ok=True)
            log = open(out / "train.log", "a")
            proc = subprocess.Popen(_command(args, config, out), cwd=ROOT, env=env, stdout=log, stderr=subprocess.STDOUT)
            running.append((name, proc, log))
            print(f"[{time.monotonic() - start:6.0f} s] started {name} -> {out}", flush=True)
        time.sleep(5)
        for item in list(running):
            name, proc, log = item
            if proc.poll() is not None:
                log.close()
                running.remove(item)
                status = "done" if proc.returncode == 0 else f"FAILED (exit {proc.returncode}, see {args.out / _slug(name)}/train.log)"
                print(f"[{time.monotonic() - start:6.0f} s] {name}: {status}", flush=True)


def table(args) -> str:
    import occrwkv
    from occrwkv.config import resolve_config

    lines = [f"OccRWKV nav ablation: batch 1, seed {args.seed}, first {args.frames} training frames, "
             f"{args.epochs} epoch(s) each, scored on the validation split of {args.data}",
             "| variant | params | epochs | steps | val IoU | val mIoU | val mIoU (present) | Prec | Recall |",
             "|---|---|---|---|---|---|---|---|---|"]
    for name, config in VARIANTS.items():
        rows = _rows(args.out / _slug(name))
        params = occrwkv.build("occrwkv", resolve_config(str(ROOT / config) if config.endswith(".yaml") else config)
                               ).num_params(inference=True)
        if not rows:
            lines.append(f"| {name} | {params:,} | - | - | not run | | | | |")
            continue
        r = rows[-1]
        pct = lambda k: f"{100 * float(r[k]):.1f}" if r.get(k) else "-"  # noqa: E731
        lines.append(f"| {name} | {params:,} | {r['epoch']} | {r['step']} | {pct('val_iou')} | {pct('val_miou')} | "
                     f"{pct('val_miou_present')} | {pct('val_precision')} | {pct('val_recall')} |")
    return "\n".join(lines) + "\n"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--data", type=Path, required=True)
    ap.add_argument("--frames", type=int, default=900, help="training frames per variant (first N of the split)")
    ap.add_argument("--epochs", type=int, default=1)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--jobs", type=int, default=4, help="trainings at once (one CPU thread each)")
    ap.add_argument("--out", type=Path, default=ROOT / "runs" / "ablation")
    ap.add_argument("--table", type=Path, default=None, help="also write the markdown table here")
    ap.add_argument("--table-only", action="store_true", help="do not train, only tabulate the runs")
    args = ap.parse_args()
    if not (args.data / "splits.yaml").is_file():
        print(f"ablation: {args.data}: no splits.yaml (make one with `occnav dataset`)", file=sys.stderr)
        return 2
    if args.frames < 1 or args.epochs < 1 or args.jobs < 1:
        print("ablation: --frames, --epochs and --jobs must be >= 1", file=sys.stderr)
        return 2
    if not args.table_only:
        run_all(args)
    text = table(args)
    print(text)
    if args.table:
        args.table.parent.mkdir(parents=True, exist_ok=True)
        args.table.write_text(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
