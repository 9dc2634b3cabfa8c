"""What does a completion IoU buy in navigation? The degraded-oracle curve (issue 11, part 4).

Reads the rows of `occnav bench experiments/benefit_vs_iou.yaml` (the oracle at several recall /
false-positive settings, from `none` to the oracle, on the same worlds and seeds), and plots the
movement-time and energy ratios to `none` (paired over (world, seed), 95 % paired-bootstrap
intervals, the report's `paired_ratio`) against each setting's completion IoU on validation
frames. A setting's IoU is its expected value on the frames' ground truth: the oracle keeps a
fraction r of the T occupied voxels and marks a fraction fp of the E empty voxels above the
ground layer, so IoU = r T / (T + fp E), with T and E counted on the `--data` split (the same
voxels `occnav eval` scores). The trained networks are placed on the curve from their measured
validation IoU (`--networks`: the JSON of `occnav eval --json`) and their ratios from a benchmark
run (`--bench`: a results folder with their rows, e.g. the default `make run`).

    .venv/bin/python experiments/benefit_vs_iou.py results/benefit_vs_iou --data data/synth2 \\
        --networks docs/results/table2_val.json --bench results/table3 --out docs/results/benefit_vs_iou.png
"""
from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from occnav.perception import parse_name
from occnav.report import load_rows, paired_ratio


def voxel_counts(data: Path, split: str, max_frames: int | None) -> tuple[int, int]:
    """(occupied, empty above the ground layer) truth voxels of a split's labelled frames."""
    from occnav.grid import NAV_GRID
    from occrwkv.data.dataset import SSCDataset

    ds = SSCDataset(data, split, NAV_GRID, max_frames=max_frames)
    occ = empty = 0
    for i in range(len(ds)):
        lab = ds.load(i)["label"]
        valid = lab != 255
        occ += int(((lab > 0) & valid).sum())
        empty += int(((lab == 0) & valid)[:, :, 1:].sum())
    return occ, empty


def setting(name: str) -> tuple[float, float] | None:
    """(recall, fp) of a module name on the curve: none = (0, 0), oracle = (1, 0)."""
    base, params = parse_name(name)
    if base == "none":
        return 0.0, 0.0
    if base == "oracle":
        return float(params.get("recall", 1.0)), float(params.get("fp", 0.0))
    return None


def ratios(rows: list[dict], module: str) -> dict:
    base = {(r["world"], r["seed"]): r for r in rows if r.get("perception") == "none" and r.get("success")}
    mine = [r for r in rows if r.get("perception") == module and not str(r.get("status", "")).startswith("error")]
    pairs = [(r, base[(r["world"], r["seed"])]) for r in mine if r.get("success") and (r["world"], r["seed"]) in base]
    out = {"n": len(mine), "success": np.mean([bool(r.get("success")) for r in mine]) if mine else np.nan}
    for key, field in (("time", "movement_time_s"), ("energy", "energy_j")):
        out[key] = paired_ratio([p[field] for p, _ in pairs], [q[field] for _, q in pairs])
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("results", type=Path, help="folder with the sweep's trials.jsonl")
    ap.add_argument("--data", type=Path, required=True, help="dataset whose split gives T and E")
    ap.add_argument("--split", default="val")
    ap.add_argument("--max-frames", type=int, default=None)
    ap.add_argument("--networks", type=Path, default=None, help="occnav eval --json output (val split)")
    ap.add_argument("--bench", type=Path, default=None, help="a benchmark results folder with the networks' rows")
    ap.add_argument("--out", type=Path, default=Path("docs/results/benefit_vs_iou.png"))
    args = ap.parse_args()

    rows = load_rows(args.results / "trials.jsonl")
    occ, empty = voxel_counts(args.data, args.split, args.max_frames)
    points = []
    for module in sorted({r["perception"] for r in rows}):
        rf = setting(module)
        if rf is None:
            continue
        iou = rf[0] * occ / (occ + rf[1] * empty) if occ else 0.0
        points.append((module, iou, rf, ratios(rows, module)))
    points.sort(key=lambda p: (p[2][1], p[1]))
    nets = []
    if args.networks and args.bench:
        ious = {k: v["iou"] for k, v in json.loads(args.networks.read_text())["rows"].items() if "iou" in v}
        brows = load_rows(args.bench / "trials.jsonl")
        for name, iou in ious.items():
            if any(r.get("perception") == name for r in brows):
                nets.append((name, iou, ratios(brows, name)))

    print(f"T = {occ} occupied, E = {empty} empty voxels above the ground ({args.split} of {args.data})")
    print("module                          IoU    time/none [95% CI]      energy/none [95% CI]    success")
    for name, iou, _, r in points + [(n, i, None, r) for n, i, r in nets]:
        t, e = r["time"], r["energy"]
        print(f"{name:30s} {100 * iou:5.1f}  {t[0]:.3f} [{t[1]:.3f}, {t[2]:.3f}]   {e[0]:.3f} [{e[1]:.3f}, {e[2]:.3f}]"
              f"   {100 * r['success']:.0f} %")
    plot(points, nets, args.out)
    print(f"wrote {args.out}")
    return 0


def plot(points, nets, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(11, 4.4), sharex=True)
    for ax, key, title in ((axes[0], "time", "movement time / none"), (axes[1], "energy", "energy / none")):
        for fp_group in sorted({p[2][1] for p in points}):
            grp = [p for p in points if p[2][1] == fp_group]
            x = np.array([100 * p[1] for p in grp])
            y = np.array([p[3][key][0] for p in grp])
            lo = np.array([p[3][key][1] for p in grp])
            hi = np.array([p[3][key][2] for p in grp])
            err = np.nan_to_num(np.vstack([y - lo, hi - y]), nan=0.0)
            label = "degraded oracle, fp = 0 (recall varies)" if fp_group == 0 else f"fp = {fp_group:g}"
            ax.errorbar(x, y, yerr=err, marker="o", capsize=3, label=label, lw=1.5 if fp_group == 0 else 0.8,
                        ls="-" if fp_group == 0 else "none")
            for p, xi, yi in zip(grp, x, y):
                r, f = p[2]
                ax.annotate(f"r={r:g}" + (f", fp={f:g}" if f else ""), (xi, yi), textcoords="offset points",
                            xytext=(4, 4), fontsize=7)
        for name, iou, r in nets:
            y, lo, hi = r[key]
            err = np.nan_to_num(np.array([[y - lo], [hi - y]]), nan=0.0)
            ax.errorbar([100 * iou], [y], yerr=err, marker="*", ms=13, capsize=3, ls="none", label=f"{name} (trained)")
        ax.axhline(1.0, color="grey", lw=0.8, ls=":")
        ax.set_xlabel("completion IoU on validation frames (%)")
        ax.set_ylabel(title)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=7, loc="lower left")
    fig.suptitle("What an SSC score buys in navigation (paired ratios to no perception, 95 % bootstrap CIs)",
                 fontsize=10)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    plt.close(fig)


if __name__ == "__main__":
    raise SystemExit(main())
