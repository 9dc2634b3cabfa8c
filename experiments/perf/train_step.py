"""Where a training step's time goes, and the loss's share: forward, loss, backward, optimizer.

    OMP_NUM_THREADS=2 .venv/bin/python experiments/perf/train_step.py --data data/synth3 --steps 12

Times `occrwkv.train`'s step (the model's loss plus the hidden-obstacle term of the shipped
`nav` OccRWKV's runs) on real frames of DATA's train split, median over STEPS steps after 3 warm-up
steps, from the shipped checkpoint (a learning rate of 0, so that every step sees the same
weights). `--compare` alternates, step by step in one process, the losses as first written (the
Lovasz-softmax sorted class by class over an [N, C] copy; the hidden-obstacle term's three
logsumexps over the masked [N, C] rows) with the current ones, and prints both medians and their
ratio: the figure the README quotes.
"""
from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))


def reference_lovasz(logits, labels, ignore=255):
    """The Lovasz-softmax as first written (session 2): an [N, C] copy, one sort per class."""
    import torch.nn.functional as F

    from occrwkv.losses import lovasz_softmax_per_class

    c = logits.shape[1]
    if logits.dim() > 2:
        logits = logits.movedim(1, -1).reshape(-1, c)
    labels = labels.reshape(-1)
    keep = labels != ignore
    return lovasz_softmax_per_class(F.softmax(logits[keep], dim=1), labels[keep])


def reference_hidden(logits, occupancy, label, free_classes, pos_weight, ignore=255):
    """The hidden-obstacle term as first written (session 5): masked [N, C] rows, three logsumexps."""
    import torch

    c = logits.shape[1]
    mask = (occupancy <= 0) & (label != ignore)
    mask[..., 0] = False
    free = torch.zeros(c, dtype=torch.bool)
    free[0] = True
    free[[int(k) for k in free_classes]] = True
    z = logits.movedim(1, -1)[mask]
    lse = torch.logsumexp(z, dim=1)
    log_p = torch.logsumexp(z[:, ~free], dim=1) - lse
    log_q = torch.logsumexp(z[:, free], dim=1) - lse
    t = label[mask]
    obstacle = (t > 0) & ~free[t.long().clamp_max(c - 1)]
    return -(pos_weight * log_p[obstacle].sum() + log_q[~obstacle].sum()) / mask.sum()


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--data", type=Path, default=ROOT / "data" / "synth3")
    ap.add_argument("--checkpoint", type=Path, default=ROOT / "occrwkv" / "weights" / "occrwkv_nav.pt")
    ap.add_argument("--steps", type=int, default=12)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--compare", action="store_true", help="alternate the first-written losses with the current ones")
    args = ap.parse_args(argv)
    if not (args.data / "dataset.yaml").is_file():
        print(f"{args.data}: no dataset here (dataset.yaml); make one with `occnav dataset` (README)", file=sys.stderr)
        return 2

    import torch

    import occrwkv
    import occrwkv.losses as losses
    from occrwkv.data.dataset import SSCDataset, collate
    from occrwkv.data.labels import DRIVABLE_CLASSES

    torch.set_num_threads(args.threads)
    torch.manual_seed(0)
    model = occrwkv.load_checkpoint(args.checkpoint, expect_model="occrwkv")
    model.train()
    data = SSCDataset(args.data, "train", model.cfg, augment=False, seed=0,
                      input_mode=model.checkpoint_meta.get("input_mode", "scan"))
    n = args.steps + 3
    batches = [collate([data[i]]) for i in range(0, len(data), max(len(data) // n, 1))][:n]
    opt = torch.optim.Adam(model.parameters(), lr=0.0)
    current = (losses.lovasz_softmax, losses.hidden_obstacle_loss)

    def use(lovasz, hidden) -> None:
        losses.lovasz_softmax = lovasz   # what `ce_lovasz`, and so the model's loss, calls
        losses.hidden_obstacle_loss = hidden

    def step(batch) -> tuple[float, float, float, float]:
        t0 = time.perf_counter()
        out = model(batch)
        t1 = time.perf_counter()
        total, _ = model.loss(out, batch)
        total = total + 10.0 * losses.hidden_obstacle_loss(out["logits"], batch["occupancy"], batch["label"],
                                                           DRIVABLE_CLASSES, 2.0)
        t2 = time.perf_counter()
        opt.zero_grad(set_to_none=True)
        total.backward()
        t3 = time.perf_counter()
        opt.step()
        t4 = time.perf_counter()
        return t1 - t0, t2 - t1, t3 - t2, t4 - t3

    variants = {"current": current}
    if args.compare:
        variants = {"first written": (reference_lovasz, reference_hidden), "current": current}
    times = {k: [] for k in variants}
    for i, batch in enumerate(batches):
        for name, fns in variants.items():
            use(*fns)
            t = step(batch)
            if i >= 3:
                times[name].append(t)
    use(*current)
    print(f"OccRWKV nav training step, {args.threads} threads, median of {len(batches) - 3} steps (s):")
    print("| losses | forward | loss | backward | optimizer | step |")
    print("|---|---|---|---|---|---|")
    med = {}
    for name, ts in times.items():
        parts = [statistics.median(t[j] for t in ts) for j in range(4)]
        med[name] = statistics.median(sum(t) for t in ts)
        print(f"| {name} | " + " | ".join(f"{p:.3f}" for p in parts) + f" | {med[name]:.3f} |")
    if args.compare:
        print(f"step time current / first written: {med['current'] / med['first written']:.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
