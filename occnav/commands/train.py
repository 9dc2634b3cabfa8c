"""`occnav train`: train an SSC model on a dataset in the SemanticKITTI layout.

Multi-GPU / multi-node: run the same command under torchrun (see `occrwkv.train`).
"""
from __future__ import annotations

from pathlib import Path

from occnav.errors import ConfigError, OccNavError


class TrainingError(OccNavError):
    """Training stopped (NaN loss); the message says which checkpoint was kept."""


def register(subparsers) -> None:
    p = subparsers.add_parser("train", help="train OccRWKV / SCONet / LMSCNet on an SSC dataset")
    p.add_argument("--model", default="occrwkv", help="occrwkv | sconet | lmscnet")
    p.add_argument("--config", default="nav", help="preset (paper, nav, tiny) or a YAML file")
    p.add_argument("--data", required=True, type=Path, help="dataset root (sequences/, splits.yaml)")
    p.add_argument("--out", required=True, type=Path, help="run folder: last.pt, best.pt, CSV logs")
    p.add_argument("--resume", action="store_true", help="continue from OUT/last.pt and last_state.pt")
    p.add_argument("--epochs", type=int, default=80)
    p.add_argument("--batch-size", type=int, default=2, help="per process")
    p.add_argument("--lr", type=float, default=1e-3)
    p.add_argument("--lr-decay", type=float, default=0.98, help="factor per epoch")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--workers", type=int, default=0, help="DataLoader worker processes")
    p.add_argument("--time-limit-min", type=float, default=None,
                   help="stop cleanly after this many minutes (resumable mid-epoch)")
    p.add_argument("--max-frames", type=int, default=None, help="use only the first N frames per split")
    p.add_argument("--val-every", type=int, default=1, help="validate every N epochs")
    p.add_argument("--device", default="cpu", help="cpu or cuda")
    p.add_argument("--log", choices=("csv", "none"), default="csv")
    p.set_defaults(func=run)


def run(args) -> int:
    from occrwkv.checkpoint import CheckpointError
    from occrwkv.config import ModelConfigError
    from occrwkv.data.io import SSCDataError
    from occrwkv.train import TrainingDiverged, TrainingSetupError, train

    for name in ("epochs", "batch_size", "val_every"):
        if getattr(args, name) < 1:
            raise ConfigError(None, "--" + name.replace("_", "-"), "must be >= 1")
    from occnav.commands.eval import check_device

    check_device(args.device)
    try:
        result = train(args.model, args.config, args.data, args.out, epochs=args.epochs,
                       batch_size=args.batch_size, lr=args.lr, lr_decay=args.lr_decay, seed=args.seed,
                       resume=args.resume, workers=args.workers, log=args.log, max_frames=args.max_frames,
                       time_limit_min=args.time_limit_min, val_every=args.val_every, device=args.device)
    except TrainingDiverged as err:
        raise TrainingError(str(err)) from None
    except TrainingSetupError as err:
        raise ConfigError(None, None, str(err)) from None
    except (SSCDataError, ModelConfigError) as err:
        raise ConfigError(err.file, err.field, err.message) from None
    except CheckpointError as err:
        raise ConfigError(err.file, None, err.message) from None
    state = "stopped early (resume with --resume)" if result.stopped_early else "done"
    best = "-" if result.best_score is None else f"{result.best_score:.4f}"
    print(f"{state}: {result.epochs_done} epochs, {result.step} steps, best score {best}; "
          f"{result.last_path}, {result.best_path}")
    return 0
