"""The uniform average of several checkpoints' weights (one model and config), e.g. the step files of
`occnav train --keep-val-checkpoints`:

    .venv/bin/python experiments/average_checkpoints.py OUT.pt runs/RUN/step_*.pt
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out", type=Path)
    ap.add_argument("checkpoints", nargs="+", type=Path)
    args = ap.parse_args()
    from occrwkv.checkpoint import CheckpointError, average_checkpoints

    try:
        path = average_checkpoints(args.checkpoints, args.out)
    except CheckpointError as e:
        print(str(e), file=sys.stderr)
        return 2
    print(f"wrote {path}: the mean of {len(args.checkpoints)} checkpoints")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
