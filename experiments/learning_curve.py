"""The learning curve of the nav networks: validation completion IoU and mIoU against epochs.

Reads `epochs.csv` of one or more `occnav train` runs (rows at each `--val-every-steps` and at
each epoch's end; fractional epochs) and concatenates runs that continue one another (a later
sitting starting from an earlier one's checkpoint: `--continues` offsets its epochs by the
earlier run's last epoch).

    .venv/bin/python experiments/learning_curve.py occrwkv=runs/occrwkv_nav_s3 sconet=runs/sconet_nav_s3 \\
        --out docs/results/learning_curve.png
"""
from __future__ import annotations

import argparse
import csv
from pathlib import Path


def read(run: Path) -> list[dict]:
    with open(run / "epochs.csv", newline="") as fh:
        return [{k: float(v) for k, v in r.items() if v not in ("", None)} for r in csv.DictReader(fh)]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("runs", nargs="+", help="NAME=RUN_DIR[,RUN_DIR...] (later dirs continue earlier ones)")
    ap.add_argument("--out", type=Path, default=Path("docs/results/learning_curve.png"))
    ap.add_argument("--title", default="nav networks on the synthetic dataset (validation frames)")
    args = ap.parse_args()
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    for spec in args.runs:
        name, _, dirs = spec.partition("=")
        xs, iou, miou, offset = [], [], [], 0.0
        for d in dirs.split(","):
            rows = [r for r in read(Path(d)) if "val_iou" in r]
            xs += [offset + r["epoch"] for r in rows]
            iou += [100 * r["val_iou"] for r in rows]
            miou += [100 * r["val_miou"] for r in rows]
            offset = xs[-1] if xs else offset
        axes[0].plot(xs, iou, marker="o", label=name)
        axes[1].plot(xs, miou, marker="o", label=name)
        if xs:
            print(f"{name}: {len(xs)} points, last epoch {xs[-1]:.2f}: IoU {iou[-1]:.1f}, mIoU {miou[-1]:.1f}; "
                  f"best IoU {max(iou):.1f}, best mIoU {max(miou):.1f}")
    for ax, what in zip(axes, ("completion IoU (%)", "mIoU (%)")):
        ax.set_xlabel("epoch (of this training set)")
        ax.set_ylabel(what)
        ax.grid(alpha=0.3)
        ax.legend()
    fig.suptitle(args.title, fontsize=10)
    fig.tight_layout()
    args.out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.out, dpi=120)
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
