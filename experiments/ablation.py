"""Ablation of OccRWKV's RWKV blocks at the nav scale: the full model and the model without its
Sem-, Geo- or BEV-RWKV blocks, trained under one budget and scored on the validation split.

    .venv/bin/python experiments/ablation.py --data data/synth [--frames 900] [--epochs 1]
        [--jobs 4] [--out runs/ablation] [--table docs/results/ablation.md]

Every variant runs `occnav train` with the same data, seed, batch size 1 and frame budget, one
CPU thread each, `--jobs` at a time (resumable: a rerun continues unfinished runs). The table is
the validation row of each run's last epoch (`epochs.csv`, scored by `occrwkv.train.validate`,
the same metrics as `occnav eval`) with the parameter count of each variant. `--frames` caps the
validation split too (the synthetic one has 224 frames: 900 keeps all of them).
`--table-only --out docs/results/runs/ablation_s15` rebuilds session 15's table from its logs.

From a trained model (`--init-from CKPT --steps N`): every variant, the full one included, starts
from CKPT's weights for all it keeps (a variant without a block family drops those blocks' weights)
and trains N steps with a fresh optimiser, so they differ only in the blocks and share one budget in
steps. This answers "does the trained model need these blocks" at a CPU budget where training each
from scratch would not get far (the paper trained each from scratch on SemanticKITTI). `--input-mode`,
`--lr`, `--val-frames` and `--val-every-steps` pass through to `occnav train`; the table is then the
last validation row of each run (its `last.pt`, not the best one: the same step for every variant),
beside a "step 0" row: CKPT's weights with the variant's blocks dropped, before any training.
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
    for flag, value in (("--init-from", args.init_from), ("--max-steps", args.steps), ("--lr", args.lr),
                        ("--input-mode", args.input_mode), ("--val-frames", args.val_frames),
                        ("--val-every-steps", args.val_every_steps)):
        if value is not None:
            cmd += [flag, str(value)]
    if (out / "last_state.pt").is_file():
        cmd.append("--resume")
    return cmd


def _finished(out: Path, args) -> bool:
    rows = _rows(out)
    if not rows:
        return False
    if args.steps is not None:
        return int(rows[-1]["step"]) >= args.steps
    return float(rows[-1]["epoch"]) >= args.epochs


def _rows(out: Path) -> list[dict]:
    path = out / "epochs.csv"
    if not path.is_file():
        return []
    with open(path) as f:
        return list(csv.DictReader(f))


def run_all(args) -> None:
    todo = [(n, c, args.out / _slug(n)) for n, c in VARIANTS.items() if not _finished(args.out / _slug(n), args)]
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


def step0_metrics(args, config: str, out: Path) -> dict:
    """The variant before any training: `--init-from`'s weights with the variant's blocks dropped,
    scored on the same validation frames as its run (`out/step0.csv`, computed once)."""
    path = out / "step0.csv"
    if path.is_file():
        return next(csv.DictReader(open(path, newline="")))
    if not (args.data / "splits.yaml").is_file():
        raise SystemExit(f"ablation: {path} is not there and {args.data} has no splits.yaml to score step 0 on")
    import occrwkv
    from occrwkv.config import resolve_config
    from occrwkv.data.dataset import SSCDataset
    from occrwkv.train import _load_shared_weights, validate

    source = occrwkv.load_checkpoint(str(args.init_from), expect_model="occrwkv")
    own = resolve_config(str(ROOT / config) if config.endswith(".yaml") else config)
    # the source's config carries the class frequencies; only the block switches are the variant's
    cfg = source.cfg.replace(use_sem_rwkv=own.use_sem_rwkv, use_geo_rwkv=own.use_geo_rwkv,
                             use_bev_rwkv=own.use_bev_rwkv)
    model = occrwkv.build("occrwkv", cfg)
    _load_shared_weights(model, source.state_dict(), args.init_from, "occrwkv", cfg.name)
    val = SSCDataset(args.data, "val", cfg, augment=False, seed=args.seed, max_frames=args.frames,
                     input_mode=args.input_mode or "scan")
    val.keep_spread(args.val_frames)   # the frames `occnav train` validates on
    m = validate(model, val, progress=False)
    row = {"epoch": 0, "step": 0, **{f"val_{k}": m[k] for k in ("iou", "miou", "miou_present", "precision", "recall")}}
    out.mkdir(parents=True, exist_ok=True)
    with open(path, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(row))
        w.writeheader()
        w.writerow(row)
    return {k: str(v) for k, v in row.items()}


def table(args) -> str:
    import occrwkv
    from occrwkv.config import resolve_config

    budget = (f"{args.steps} steps each from {args.init_from}" if args.init_from and args.steps
              else f"{args.epochs} epoch(s) each")
    lines = [f"OccRWKV nav ablation: batch 1, seed {args.seed}, first {args.frames} training frames, "
             f"{budget}, scored on " + (f"{args.val_frames} frames spread over " if args.val_frames else "")
             + f"the validation split of {args.data}" + (f" ({args.input_mode} input)" if args.input_mode else ""),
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
        if args.init_from:
            r0 = step0_metrics(args, config, args.out / _slug(name))
            lines.append(f"| {name}, step 0 | {params:,} | 0 | 0 | {100 * float(r0['val_iou']):.1f} | "
                         f"{100 * float(r0['val_miou']):.1f} | {100 * float(r0['val_miou_present']):.1f} | "
                         f"{100 * float(r0['val_precision']):.1f} | {100 * float(r0['val_recall']):.1f} |")
        lines.append(f"| {name} | {params:,} | {float(r['epoch']):.2f} | {r['step']} | {pct('val_iou')} | {pct('val_miou')} | "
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
    ap.add_argument("--init-from", type=Path, default=None,
                    help="start every variant from this checkpoint's weights (what it keeps of them)")
    ap.add_argument("--steps", type=int, default=None, help="optimiser steps per variant (with --init-from)")
    ap.add_argument("--lr", type=float, default=None)
    ap.add_argument("--input-mode", choices=("scan", "accumulated"), default=None)
    ap.add_argument("--val-frames", type=int, default=None, help="validate on N frames spread over the val split")
    ap.add_argument("--val-every-steps", type=int, default=None)
    ap.add_argument("--table", type=Path, default=None, help="also write the markdown table here")
    ap.add_argument("--table-only", action="store_true", help="do not train, only tabulate the runs")
    args = ap.parse_args()
    if not args.table_only and not (args.data / "splits.yaml").is_file():
        print(f"ablation: {args.data}: no splits.yaml (make one with `occnav dataset`)", file=sys.stderr)
        return 2
    if args.frames < 1 or args.epochs < 1 or args.jobs < 1 or (args.steps is not None and args.steps < 1):
        print("ablation: --frames, --epochs, --steps and --jobs must be >= 1", file=sys.stderr)
        return 2
    if args.init_from is not None and not args.init_from.is_file():
        print(f"ablation: {args.init_from}: no such checkpoint (--init-from)", file=sys.stderr)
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
