"""What does a completion IoU buy in navigation? The degraded-oracle curve (issue 11, part 4).

Reads the rows of `occnav bench experiments/benefit_vs_iou.yaml` (the oracle at several recall /
false-positive settings, from `none` to the oracle, on the same worlds and seeds), and plots the
movement-time and energy ratios to `none` (paired over (world, seed), 95 % paired-bootstrap
intervals, the report's `paired_ratio`) against two scores of each setting on validation frames:

- top row: the SSC completion IoU (SemanticKITTI's, what `occnav eval` and the paper report). A
  setting's value is its expectation on the frames' ground truth: the oracle keeps a fraction r
  of the T occupied voxels and marks a fraction fp of the E empty voxels above the ground layer,
  so IoU = r T / (T + fp E);
- bottom row: the IoU of the obstacle voxels the completion adds where the scan saw nothing (above
  the ground layer, classes other than drivable ground): what the planner's map actually takes
  from it. For the oracle r T_h / (T_h + fp E_h) over the hidden obstacle and hidden empty voxels;
  for a network the IoU at its fusion threshold from `occnav eval --choose-threshold --json`.

The trained networks are placed from their measured scores (`--networks`: the JSON of `occnav
eval --json`; `--fusion`: the JSONs of `--choose-threshold --json`) and their ratios from a
benchmark run (`--bench`: a results folder with their rows, e.g. the default `make run`). A module
of the rows with no recall / fp (`oracle-seen`: the truth of only the objects a scan has hit, the
most a completion of partly seen structure can give) is drawn as a level with its interval.

    .venv/bin/python experiments/benefit_vs_iou.py results/benefit_vs_iou --data data/synth2 \\
        --networks docs/results/table2_val.json --fusion docs/results/fusion_*.json \\
        --bench results/table3 --out docs/results/benefit_vs_iou.png
    # the same T and E without the dataset, from the counts the run above saved:
    .venv/bin/python experiments/benefit_vs_iou.py results/benefit_vs_iou \
        --counts docs/results/benefit_vs_iou_counts.json ...
"""
from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from occnav.perception import parse_name
from occnav.report import load_rows, paired_ratio


def voxel_counts(data: Path, split: str, max_frames: int | None) -> dict:
    """Truth voxel counts of a split's labelled frames: `occ` (occupied), `empty` (empty above
    the ground layer), and among the voxels the scan did not see, above the ground layer,
    `hidden_obs` (obstacle classes) and `hidden_empty`."""
    from occnav.grid import NAV_GRID
    from occnav.mapping import GROUND_CLASSES
    from occrwkv.data.dataset import SSCDataset

    ds = SSCDataset(data, split, NAV_GRID, max_frames=max_frames)
    n = dict.fromkeys(("occ", "empty", "hidden_obs", "hidden_empty"), 0)
    for i in range(len(ds)):
        item = ds.load(i)
        lab = item["label"]
        valid = lab != 255
        n["occ"] += int(((lab > 0) & valid).sum())
        n["empty"] += int(((lab == 0) & valid)[:, :, 1:].sum())
        hidden = (valid & ~item["occupancy"])[:, :, 1:]
        above = lab[:, :, 1:]
        n["hidden_obs"] += int((hidden & (above > 0) & ~np.isin(above, GROUND_CLASSES)).sum())
        n["hidden_empty"] += int((hidden & (above == 0)).sum())
    return n


def counts(args) -> tuple[dict, str]:
    """The voxel counts and where they come from: measured on `--data` (and saved beside the
    plot), or read from `--counts`."""
    keys = ("occ", "empty", "hidden_obs", "hidden_empty")
    if args.counts is not None:
        try:
            saved = json.loads(args.counts.read_text())
            n = {k: int(saved[k]) for k in keys}
        except (OSError, ValueError, KeyError, TypeError) as e:
            raise SystemExit(f"{args.counts}: not a counts file of this script ({e})")
        return n, f"{saved.get('split', '?')} of {saved.get('data', '?')} (counts from {args.counts})"
    n = voxel_counts(args.data, args.split, args.max_frames)
    path = args.out.with_name(args.out.stem + "_counts.json")
    path.write_text(json.dumps({**n, "data": str(args.data), "split": args.split, "max_frames": args.max_frames},
                               indent=1) + "\n")
    return n, f"{args.split} of {args.data}"


# modules off the recall / fp axis, drawn as a level with its interval
LEVEL_LABELS = {"oracle-seen": "oracle-seen: the truth of the objects a scan has hit (no IoU axis)"}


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
    src = ap.add_mutually_exclusive_group(required=True)
    src.add_argument("--data", type=Path, help="dataset whose split gives T and E (the counts are also "
                     "written beside --out as *_counts.json)")
    src.add_argument("--counts", type=Path, help="the *_counts.json of an earlier run: the same T and E "
                     "without the dataset (they depend on the frames only, not on the trials)")
    ap.add_argument("--split", default="val")
    ap.add_argument("--max-frames", type=int, default=None)
    ap.add_argument("--networks", type=Path, default=None, help="occnav eval --json output (val split)")
    ap.add_argument("--bench", type=Path, default=None, help="a benchmark results folder with the networks' rows")
    ap.add_argument("--fusion", nargs="*", default=None,
                    help="occnav eval --choose-threshold --json outputs (their chosen row's IoU)")
    ap.add_argument("--out", type=Path, default=Path("docs/results/benefit_vs_iou.png"))
    args = ap.parse_args()

    rows = load_rows(args.results / "trials.jsonl")
    n, source = counts(args)
    points, levels = [], []
    for module in sorted({r["perception"] for r in rows}):
        rf = setting(module)
        if rf is None:  # on no recall / fp axis (oracle-seen): a level across the plot
            levels.append((module, ratios(rows, module)))
            continue
        r, fp = rf
        ssc = r * n["occ"] / (n["occ"] + fp * n["empty"]) if n["occ"] else 0.0
        obs = r * n["hidden_obs"] / (n["hidden_obs"] + fp * n["hidden_empty"]) if n["hidden_obs"] else 0.0
        points.append((module, (ssc, obs), rf, ratios(rows, module)))
    points.sort(key=lambda p: (p[2][1], p[1][0]))
    nets = networks(args) if args.networks and args.bench else []

    print(f"{source}: T = {n['occ']} occupied, E = {n['empty']} empty voxels above the "
          f"ground; hidden: {n['hidden_obs']} obstacle, {n['hidden_empty']} empty")
    print("module                      SSC IoU  obstacle IoU (hidden)  time/none [95% CI]      energy/none [95% CI]    success")
    def line(name, ssc_s, obs_s, r):
        t, e = r["time"], r["energy"]
        print(f"{name:28s} {ssc_s:>6s}  {obs_s:>21s}  {t[0]:.3f} [{t[1]:.3f}, {t[2]:.3f}]   "
              f"{e[0]:.3f} [{e[1]:.3f}, {e[2]:.3f}]   {100 * r['success']:.0f} %")

    for name, (ssc, obs), _, r in points + [(a, b, None, c) for a, b, c in nets]:
        line(name, f"{100 * ssc:.1f}", "   -" if obs is None else f"{100 * obs:5.1f}", r)
    for name, r in levels:
        line(name, "-", "-", r)
    plot(points, nets, args.out, levels)
    print(f"wrote {args.out}")
    return 0


def networks(args) -> list:
    """[(name, (ssc IoU, obstacle IoU or None), ratios)] of the trained networks in `--bench`."""
    ssc = {k: v["iou"] for k, v in json.loads(args.networks.read_text())["rows"].items() if "iou" in v}
    obstacle = {}
    for f in args.fusion or []:
        d = json.loads(Path(f).read_text())
        obstacle[d["model"]] = d["chosen"]["iou"]
    brows = load_rows(args.bench / "trials.jsonl")
    return [(name, (iou, obstacle.get(name)), ratios(brows, name)) for name, iou in ssc.items()
            if any(r.get("perception") == name for r in brows)]


def plot(points, nets, path: Path, levels=()) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 2, figsize=(11, 8.2))
    xlabels = ("SSC completion IoU on validation frames (%)",
               "IoU of the obstacle voxels added where the scan saw nothing (%)")
    for row, xlabel in enumerate(xlabels):
        for ax, key, title in ((axes[row, 0], "time", "movement time / none"),
                               (axes[row, 1], "energy", "energy / none")):
            _curve(ax, points, key, row)
            for name, xs, r in nets:
                if xs[row] is None:
                    continue
                y, lo, hi = r[key]
                err = np.nan_to_num(np.array([[y - lo], [hi - y]]), nan=0.0)
                ax.errorbar([100 * xs[row]], [y], yerr=err, marker="*", ms=13, capsize=3, ls="none",
                            label=f"{name} (trained)")
            for (name, r), colour in zip(levels, ("black", "tab:brown", "tab:olive")):
                ax.axhspan(r[key][1], r[key][2], color=colour, alpha=0.08)
                ax.axhline(r[key][0], color=colour, lw=1.0, ls="--", label=LEVEL_LABELS.get(name, name))
            ax.axhline(1.0, color="grey", lw=0.8, ls=":")
            ax.set_xlabel(xlabel, fontsize=8)
            ax.set_ylabel(title)
            ax.grid(alpha=0.3)
    axes[0, 0].legend(fontsize=7, loc="lower left")
    fig.suptitle("What an SSC score buys in navigation (paired ratios to no perception, 95 % bootstrap CIs)",
                 fontsize=10)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _curve(ax, points, key: str, which: int) -> None:
    for fp_group in sorted({p[2][1] for p in points}):
        grp = sorted((p for p in points if p[2][1] == fp_group), key=lambda p: p[1][which])
        x = np.array([100 * p[1][which] for p in grp])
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


if __name__ == "__main__":
    raise SystemExit(main())
