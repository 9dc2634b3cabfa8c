"""`occnav eval`: the Table II columns for trained models and for "no completion".

Rows: the main model, each `--also NAME[:CKPT]`, and (with --no-completion) the input
occupancy as the prediction (class-agnostic: IoU, precision and recall only).
Checkpoints default to the shipped ones, occrwkv/weights/<name>_nav.pt.
"""
from __future__ import annotations

import json
from pathlib import Path

from occnav.errors import ConfigError
from occnav.mapping import INPUT_MODES

_COLS = ("params", "flops_g", "fps", "peak_mem_mb")


def _shipped(name: str) -> Path:
    import occrwkv

    return Path(occrwkv.__file__).parent / "weights" / f"{name}_nav.pt"


def check_device(device: str) -> str:
    """The torch device to use for `--device` (cpu, cuda[:N], auto): a DeviceError naming
    `--device` (one line from occnav.cli) instead of a CUDA traceback."""
    from occrwkv.device import resolve_device

    return resolve_device(device, field="--device")


def register(subparsers) -> None:
    p = subparsers.add_parser("eval", help="evaluate SSC models on a dataset split (Table II columns)")
    p.add_argument("--model", default="occrwkv", help="name of the main model (a row label)")
    p.add_argument("--checkpoint", type=Path, default=None, help="default: occrwkv/weights/<model>_nav.pt")
    p.add_argument("--data", required=True, type=Path)
    p.add_argument("--split", choices=("train", "val", "test"), default="val")
    p.add_argument("--also", nargs="*", default=[], metavar="NAME[:CKPT]", help="more models for the table")
    p.add_argument("--no-completion", action="store_true", help="add the 'no completion' row")
    p.add_argument("--threads", type=int, default=2, help="torch CPU threads for FPS")
    p.add_argument("--fps-frames", type=int, default=10, help="frames timed for the median FPS")
    p.add_argument("--max-frames", type=int, default=None)
    p.add_argument("--device", default="cpu", help="cpu (default), cuda[:N], or auto (GPU if present)")
    p.add_argument("--input-mode", choices=INPUT_MODES, default="auto",
                   help="input occupancy: the frame's scan, or the scans of its route so far; auto "
                        "(default): what each checkpoint was trained on")
    p.add_argument("--json", type=Path)
    p.add_argument("--write-predictions", type=Path, default=None, metavar="DIR",
                   help="also write the main --model's predictions as DIR/sequences/XX/predictions/NNNNNN.label "
                        "(uint16 raw SemanticKITTI ids, the official layout) for `occnav score` and the "
                        "semantic-kitti-api scripts")
    p.add_argument("--choose-threshold", action="store_true",
                   help="choose the fusion confidence threshold of --model on this split (use val, never a "
                        "benchmark world) and print its table")
    p.add_argument("--record", action="store_true",
                   help="with --choose-threshold: record the chosen threshold for the shipped checkpoint in "
                        "occrwkv/weights/fusion.yaml (what trials use by default)")
    p.set_defaults(func=run)


def run(args) -> int:
    import occrwkv
    from occrwkv.data.dataset import SSCDataset
    from occrwkv.errors import OccRWKVError
    from occrwkv.evaluate import evaluate_model, no_completion_metrics
    from occrwkv.metrics import format_table

    if args.fps_frames < 1:
        raise ConfigError(None, "--fps-frames", f"must be at least 1, got {args.fps_frames}")
    if args.threads < 1:
        raise ConfigError(None, "--threads", f"must be at least 1, got {args.threads}")
    args.device = check_device(args.device)
    if args.json:
        from occnav.bench import check_out_file

        check_out_file(args.json, "--json")   # before the evaluation, not after it
    if args.record and not args.choose_threshold:
        raise ConfigError(None, "--record", "records what --choose-threshold chose: give both")
    if args.choose_threshold:
        return _choose_threshold(args)
    if args.write_predictions is not None:
        from occnav.bench import check_out_dir

        check_out_dir(args.write_predictions, "--write-predictions")  # before evaluating every frame
    jobs = [("--checkpoint", args.model, args.checkpoint or _shipped(args.model))]
    for spec in args.also:
        name, _, ckpt = spec.partition(":")
        if not name:
            raise ConfigError(None, "--also", f"expected NAME[:CKPT], got {spec!r}")
        jobs.append(("--also", name, Path(ckpt) if ckpt else _shipped(name)))
    known = occrwkv.available_models()
    # every checkpoint loaded (and checked) before the first evaluation: a bad --also fails in
    # a second with one line, not after the main model's whole evaluation
    models = []
    for flag, name, ckpt in jobs:
        if not Path(ckpt).is_file():
            raise ConfigError(str(ckpt), flag if flag == "--also" else None, f"checkpoint of {name} not found")
        # a row labelled with a model name must hold that model (a free-form label checks nothing)
        try:
            models.append((name, occrwkv.load_checkpoint(ckpt, expect_model=name if name in known else None)))
        except OccRWKVError as err:
            if flag != "--also" or err.field:
                raise
            raise ConfigError(err.file, flag, err.message) from None  # which of the flags it was
    rows: dict[str, dict] = {}
    grid = None
    for name, model in models:
        model = model.to(args.device)
        grid = getattr(model, "cfg", None) or model.config
        ds = SSCDataset(args.data, args.split, grid, max_frames=args.max_frames,
                        input_mode=input_mode_of(args, model, name))
        print(f"{name}: {ds.input_mode} input")
        rows[name] = evaluate_model(model, ds, args.device, threads=args.threads,
                                    fps_frames=args.fps_frames, name=name,
                                    predictions_dir=args.write_predictions if not rows else None)
    if args.no_completion:
        if grid is None:
            raise ConfigError(None, "--model", "no model to take the grid from")
        mode = "scan" if args.input_mode == "auto" else args.input_mode
        rows["no completion"] = no_completion_metrics(
            SSCDataset(args.data, args.split, grid, max_frames=args.max_frames, input_mode=mode))
    print(f"split {args.split} of {args.data}; FPS with {args.threads} CPU threads; params in units, FLOPs in G")
    print(format_table(rows, extra_cols=_COLS))
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps({"split": args.split, "data": str(args.data), "rows": rows}, indent=2) + "\n")
    return 0


def _choose_threshold(args) -> int:
    """Print the fusion table of `--model` on `--split` and record the chosen threshold."""
    import occrwkv
    from occnav.mapping import GROUND_CLASSES
    from occnav.perception import FUSION_FILE, WEIGHTS_DIR, record_fusion_threshold
    from occrwkv.data.dataset import SSCDataset
    from occrwkv.fusion import MIN_PRECISION, choose_threshold, ring_label, threshold_table

    ckpt = Path(args.checkpoint or _shipped(args.model))
    if not ckpt.is_file():
        raise ConfigError(str(ckpt), None, f"checkpoint of {args.model} not found")
    # Why a flag: a table on a few frames or of a candidate checkpoint must not silently replace
    # the threshold the benchmark's trials read
    if args.record and ckpt.resolve().parent != WEIGHTS_DIR.resolve():
        raise ConfigError(str(ckpt), "--record", f"only a shipped checkpoint (in {WEIGHTS_DIR}) has a recorded "
                                                 "threshold; pass prediction_min_confidence in a trial config instead")
    torch_threads(args.threads)
    model = occrwkv.load_checkpoint(ckpt).to(args.device)
    ds = SSCDataset(args.data, args.split, getattr(model, "cfg", None) or model.config, max_frames=args.max_frames,
                    input_mode=input_mode_of(args, model, str(ckpt)))
    rows = threshold_table(model, ds, GROUND_CLASSES)
    best = choose_threshold(rows)
    print(f"{args.model} ({ckpt}) on {args.split} of {args.data}, {len(ds)} frames, {ds.input_mode} input: "
          f"obstacle voxels added to the input at p(obstacle) >= threshold")
    print("threshold  precision  recall   F0.5    IoU   predicted")
    for r in (r for r in rows if r["ring"] is None):
        mark = "  <- chosen" if r is best else ""
        print(f"{r['threshold']:9.2f}  {r['precision']:9.3f}  {r['recall']:6.3f}  {r['f05']:5.3f}  {r['iou']:5.3f}"
              f"  {100 * r['predicted_fraction']:6.2f} %{mark}")
    print("precision / recall by distance (voxels) to the nearest column the scan saw an obstacle in:")
    thresholds = sorted({r["threshold"] for r in rows})
    print("ring   " + "".join(f"{t:>13.2f}" for t in thresholds))
    for ring in sorted({r["ring"] for r in rows if r["ring"] is not None}):
        cells = {r["threshold"]: r for r in rows if r["ring"] == ring}
        print(f"{ring_label(ring):6} " + "".join(f"  {cells[t]['precision']:.2f} / {cells[t]['recall']:.3f}"
                                              for t in thresholds))
    if best["precision"] < MIN_PRECISION:
        print(f"warning: no threshold reaches precision {MIN_PRECISION}; took the most precise one")
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps({"model": args.model, "checkpoint": str(ckpt), "split": args.split,
                                         "data": str(args.data), "frames": len(ds), "chosen": best,
                                         "rows": rows}, indent=2) + "\n")
    if args.record:
        record_fusion_threshold(ckpt.name, best, f"{args.split} split of {args.data} ({len(ds)} frames, "
                                                 f"{ds.input_mode} input)")
        print(f"recorded p_obstacle_min {best['threshold']:g} for {ckpt.name} in {FUSION_FILE}")
    return 0


def input_mode_of(args, model, where: str) -> str:
    """`--input-mode`, or with auto the input the checkpoint was trained on."""
    from occnav.perception import checkpoint_input_mode

    if args.input_mode != "auto":
        return args.input_mode
    return checkpoint_input_mode(getattr(model, "checkpoint_meta", None), where)


def torch_threads(n: int) -> None:
    import torch

    torch.set_num_threads(n)
