"""A network's p(obstacle) on the labelled frames of a dataset split, with what each frame's input
did not see: the loop the drive-map scripts (`driving_columns.py`, `wall_columns.py`) share.

`occrwkv.fusion.threshold_table` scores voxels; these scripts score what the planner's drive map
makes of them, so each needs the frame, the probabilities and the hidden voxels, not a table.
"""
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))


def add_frame_args(ap, max_frames: int | None = 168) -> None:
    """The arguments every drive-map script takes: which network, which frames, which gates."""
    ap.add_argument("--checkpoint", type=Path, default=Path("occrwkv/weights/occrwkv_nav.pt"))
    ap.add_argument("--data", type=Path, required=True)
    ap.add_argument("--split", default="val")
    if max_frames is not None:
        ap.add_argument("--max-frames", type=int, default=max_frames)
    ap.add_argument("--gates", type=float, nargs="+", default=None, help="default: the checkpoint's recorded gate")
    ap.add_argument("--threads", type=int, default=2)


def gates_or_recorded(checkpoint: Path, gates) -> list[float] | None:
    """`gates` if given, else the checkpoint's recorded fusion gate; None (and says so on stderr)
    when it has none."""
    from occnav.perception import fusion_threshold

    if gates:
        return list(gates)
    recorded = fusion_threshold(checkpoint)
    if recorded is None:
        print(f"{checkpoint}: no recorded gate; give --gates", file=sys.stderr)
        return None
    return [recorded]


@dataclass
class Frame:
    index: int
    item: dict             # SSCDataset.load: points, occupancy, label, ...
    p_obstacle: np.ndarray  # float [X, Y, Z]: occrwkv.fusion.obstacle_probability
    hidden: np.ndarray      # bool [X, Y, Z]: labelled, not in the input, above the ground layer
    right: np.ndarray       # bool [X, Y, Z]: the hidden voxels that are obstacles


class NetworkFrames:
    """The checkpoint, its dataset split in the input mode it was trained on, and its frames."""

    def __init__(self, checkpoint: Path, data: Path, split: str = "val", max_frames: int | None = None,
                 threads: int = 2):
        import torch

        import occrwkv
        from occnav.mapping import GROUND_CLASSES
        from occnav.perception import checkpoint_input_mode
        from occrwkv.data.dataset import SSCDataset

        torch.set_num_threads(threads)
        self.model = occrwkv.load_checkpoint(checkpoint)
        mode = checkpoint_input_mode(getattr(self.model, "checkpoint_meta", None), str(checkpoint))
        self.dataset = SSCDataset(data, split, self.model.cfg, max_frames=max_frames, input_mode=mode)
        self.free = np.asarray(sorted(GROUND_CLASSES), dtype=np.int64)
        self.voxel_m, self.z0_m = self.model.cfg.voxel_m, self.model.cfg.lims[2][0]

    def frames(self, indices=None, keep=None):
        """Yield a `Frame` for each labelled frame of `indices` (default: all) whose item passes
        `keep(item)` (checked before the network runs)."""
        import torch
        from tqdm import tqdm

        from occrwkv.fusion import _hidden_obstacles, obstacle_probability

        indices = range(len(self.dataset)) if indices is None else indices
        with torch.no_grad():
            for i in tqdm(indices, desc="frames", leave=False):
                item = self.dataset.load(i)
                if not item["has_label"] or (keep is not None and not keep(item)):
                    continue
                _, probs = self.model.predict(item["points"], item["occupancy"], with_probs=True)
                hidden, right = _hidden_obstacles(item, self.free)
                yield Frame(i, item, obstacle_probability(probs, self.free), hidden, right)
