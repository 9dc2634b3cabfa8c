"""Which worlds go to which split: one `SequenceTask` per world, seeds by the rule in `config`."""
from __future__ import annotations

from occnav.dataset.config import SEED_STRIDE, SPLIT_OFFSET, DatasetConfig, SequenceTask


def plan_sequences(config: DatasetConfig) -> list[SequenceTask]:
    """Train, then val, then test sequences, numbered 00, 01, ... (more digits if needed)."""
    specs: list[tuple[str, str, int]] = []
    train_f = config.train_families
    for i in range(config.worlds):
        specs.append(("train", train_f[i % len(train_f)], i))
    for i in range(config.n_val):
        specs.append(("val", train_f[i % len(train_f)], i))
    for i in range(config.n_test):
        specs.append(("test", config.test_family, i))
    digits = max(2, len(str(len(specs) - 1)))
    return [
        SequenceTask(
            name=f"{k:0{digits}d}", split=split, family=family,
            world_seed=(config.seed + 1) * SEED_STRIDE + SPLIT_OFFSET[split] + i,
            frames=config.frames_per_world,
        )
        for k, (split, family, i) in enumerate(specs)
    ]
