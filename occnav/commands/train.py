"""`occnav train`: train an SSC model on a dataset in the SemanticKITTI layout.

Multi-GPU / multi-node: run the same command under torchrun (see `occrwkv.train`).
"""
from __future__ import annotations

from pathlib import Path

from occnav.errors import ConfigError
from occnav.mapping import TRAINED_INPUT_MODES

# The command's defaults where they differ from `TrainConfig`'s (a full run, not a test's epoch).
# Precedence: a flag given > the --config-file's value > these > TrainConfig's defaults.
CLI_DEFAULTS = {"epochs": 80}
# flags that set a TrainConfig field of the same name (parsed with default None: "not given")
_FIELD_FLAGS = ("resume", "epochs", "batch_size", "lr", "lr_decay", "seed", "workers", "time_limit_min",
                "max_frames", "max_steps", "val_every", "init_from", "val_frames", "val_every_steps", "device", "log",
                "hidden_obstacle_weight", "hidden_pos_weight", "hidden_target", "input_mode", "keep_val_checkpoints",
                "class_freq_from_init")


def register(subparsers) -> None:
    p = subparsers.add_parser("train", help="train OccRWKV / SCONet / LMSCNet on an SSC dataset")
    p.add_argument("--model", default="occrwkv", help="occrwkv | sconet | lmscnet")
    p.add_argument("--config", default="nav", help="preset (paper, nav, tiny) or a YAML file")
    p.add_argument("--data", required=True, type=Path, help="dataset root (sequences/, splits.yaml)")
    p.add_argument("--out", required=True, type=Path, help="run folder: last.pt, best.pt, CSV logs")
    p.add_argument("--config-file", type=Path, default=None, metavar="YAML",
                   help="training settings (occrwkv.train.TrainConfig fields: epochs, batch_size, lr, ...); "
                        "flags given on the command line override it")
    p.add_argument("--resume", action="store_true", default=None,
                   help="continue from OUT/last.pt and last_state.pt")
    p.add_argument("--epochs", type=int, default=None)
    p.add_argument("--batch-size", type=int, default=None, help="per process")
    p.add_argument("--lr", type=float, default=None)
    p.add_argument("--lr-decay", type=float, default=None, help="factor per epoch")
    p.add_argument("--seed", type=int, default=None)
    p.add_argument("--workers", type=int, default=None, help="DataLoader worker processes")
    p.add_argument("--time-limit-min", type=float, default=None,
                   help="stop cleanly after this many minutes (resumable mid-epoch)")
    p.add_argument("--max-frames", type=int, default=None, help="use only the first N frames per split")
    p.add_argument("--max-steps", type=int, default=None,
                   help="stop after this many optimiser steps (a budget in steps, not minutes)")
    p.add_argument("--val-every", type=int, default=None, help="validate every N epochs")
    p.add_argument("--init-from", type=Path, default=None,
                   help="start from this checkpoint's weights with a fresh optimiser (e.g. the shipped "
                        "occrwkv/weights/occrwkv_nav.pt); ignored with --resume")
    p.add_argument("--val-frames", type=int, default=None,
                   help="validate on this many frames spread evenly over the val split (default: all)")
    p.add_argument("--val-every-steps", type=int, default=None,
                   help="also validate (and keep the best) every N steps, for runs shorter than an epoch")
    p.add_argument("--hidden-obstacle-weight", type=float, default=None, metavar="W",
                   help="add W x the p(obstacle) cross-entropy on voxels the input did not see (default 0)")
    p.add_argument("--hidden-pos-weight", type=float, default=None, metavar="W",
                   help="that term's weight of hidden obstacle voxels against hidden empty ones (default 1)")
    p.add_argument("--hidden-target", choices=("all", "seen"), default=None,
                   help="that term's obstacle voxels: all hidden ones (default), or only those connected to "
                        "structure the input touched (objects no ray reached are left out)")
    p.add_argument("--input-mode", choices=TRAINED_INPUT_MODES, default=None,
                   help="the input occupancy: the frame's scan (default) or the scans of its route so far, "
                        "as a trial with map.input_mode: accumulated gives it")
    p.add_argument("--keep-val-checkpoints", action="store_true", default=None,
                   help="also keep OUT/step_<N>.pt after every validation (best.pt is by mIoU only)")
    p.add_argument("--class-freq-from-init", action="store_true", default=None,
                   help="weigh the loss by the --init-from checkpoint's class counts instead of counting this "
                        "data's (a fine-tune on a subset of the data that checkpoint was trained on)")
    p.add_argument("--device", default=None, help="cpu (default), cuda[:N], or auto (GPU if present)")
    p.add_argument("--log", choices=("csv", "none"), default=None)
    p.set_defaults(func=run)


def train_config_of(args):
    """The `TrainConfig` of the parsed arguments (see CLI_DEFAULTS for the precedence)."""
    from occrwkv.train import TrainConfig

    for name in ("epochs", "batch_size", "val_every", "val_frames", "val_every_steps"):
        if getattr(args, name) is not None and getattr(args, name) < 1:
            raise ConfigError(None, "--" + name.replace("_", "-"), "must be >= 1")
    from occrwkv.train import TrainConfigError

    config = TrainConfig(**CLI_DEFAULTS)
    if args.config_file is not None:
        config = TrainConfig.from_yaml(args.config_file, base=config)
    given = {k: getattr(args, k) for k in _FIELD_FLAGS if getattr(args, k) is not None}
    try:
        return config.replace(**given)
    except TrainConfigError as err:  # a bad flag: name the flag, not the TrainConfig field
        if err.field in given and not err.file:
            raise TrainConfigError(None, "--" + err.field.replace("_", "-"), err.message) from None
        raise


def run(args) -> int:
    from occrwkv.train import train

    from occnav.commands.eval import check_device

    from occnav.bench import check_out_dir

    config = train_config_of(args)
    config = config.replace(device=check_device(config.device))
    check_out_dir(args.out)   # a run folder that cannot be made fails now, not at the first checkpoint
    result = train(args.model, args.config, args.data, args.out, config)
    state = "stopped early (resume with --resume)" if result.stopped_early else "done"
    best = "-" if result.best_score is None else f"{result.best_score:.4f}"
    print(f"{state}: {result.epochs_done} epochs, {result.step} steps, best score {best}; "
          f"{result.last_path}, {result.best_path}")
    return 0
