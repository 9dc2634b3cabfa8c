"""What every completion model shares: the `predict` contract and parameter accounting."""
from __future__ import annotations

import numpy as np
import torch
from torch import nn

from ..config import ModelConfig


def first_argmax(x: torch.Tensor) -> torch.Tensor:
    """Index (uint8) of the maximum over dim 0 of x [K <= 255, N], the first one on exact ties.

    Why not torch.max(dim=0).indices: on the CPU its reduction over the outer dim runs ~4x
    slower than amax (nav head, [20, 262144]: 8.8 ms); amax, one compare and a second amax of
    the tie-breaking rank K - k take 5 ms."""
    K = x.shape[0]
    rank = torch.arange(K, 0, -1, dtype=torch.uint8, device=x.device).view(K, 1)
    labels = K - ((x == x.amax(dim=0)) * rank).amax(dim=0)
    if bool((labels == K).any()):  # a NaN column matches no maximum
        raise ValueError("the model produced NaN logits")
    return labels


class SSCModel(nn.Module):
    """Base of OccRWKV, SCONet and LMSCNet.

    Subclasses set `model_name` and implement `forward(batch) -> {"logits": [B, 20, X, Y, Z], ...}`
    and `loss(outputs, batch) -> (total, {name: float})`.
    """

    model_name = "base"

    def __init__(self, cfg: ModelConfig):
        super().__init__()
        self.cfg = cfg

    @property
    def device(self) -> torch.device:
        return next(self.parameters()).device

    def unused_parameter_names(self) -> set[str]:
        """Parameters instantiated but never touched by `forward` (quirk 1.12.3 and the like)."""
        return set()

    def num_params(self, used_only: bool = False, inference: bool = False) -> int:
        """All parameters; `used_only`: without the never-called ones; `inference`: also
        without the training-only aux heads."""
        skip = self.unused_parameter_names() if (used_only or inference) else set()
        aux = tuple(self.aux_prefixes()) if inference else ()
        return sum(p.numel() for n, p in self.named_parameters()
                   if n not in skip and not (aux and n.startswith(aux)))

    def aux_prefixes(self) -> tuple[str, ...]:
        return ()

    def make_batch(self, points: np.ndarray, occupancy: np.ndarray) -> dict[str, torch.Tensor]:
        dev = self.device
        pts = np.asarray(points, dtype=np.float32).reshape(-1, 4)
        p5 = np.concatenate([np.zeros((len(pts), 1), np.float32), pts], axis=1)
        occ = np.asarray(occupancy)
        if occ.shape != tuple(self.cfg.sizes):
            raise ValueError(f"occupancy shape {occ.shape} != model grid {tuple(self.cfg.sizes)}")
        return {"points": torch.from_numpy(p5).to(dev),
                "occupancy": torch.from_numpy(occ.astype(np.float32))[None].to(dev)}

    def predict(self, points: np.ndarray, occupancy: np.ndarray, with_probs: bool = True,
                with_labels: bool = True) -> tuple[np.ndarray | None, np.ndarray | None]:
        """points [N, 4] (grid frame: x, y, z, intensity), occupancy bool [X, Y, Z]
        -> (labels uint8 [X, Y, Z], probs float32 [20, X, Y, Z] or None).

        Labels are the argmax of the logits (first class on exact ties). `with_probs=False`
        skips the softmax over the ~5 M logits (about a fifth of a nav frame on the CPU) and
        returns None in its place; `with_labels=False` skips the argmax (a caller that builds
        its own labels from the probabilities, as the trial's confidence gate does) and returns
        None in its place. `probs` may be a strided view (no copy); np.ascontiguousarray it if
        you need C order."""
        was_training = self.training
        if was_training:  # Module.train() walks every submodule: ~2 ms each way for OccRWKV
            self.eval()
        try:
            # inference_mode: nothing of a predict outlives it (rulebooks are per call)
            with torch.inference_mode():
                logits = self(self.make_batch(points, occupancy))["logits"][0]
                return self._postprocess(logits, with_probs, with_labels)
        finally:
            if was_training:
                self.train()

    @staticmethod
    def _postprocess(logits: torch.Tensor, with_probs: bool,
                     with_labels: bool = True) -> tuple[np.ndarray | None, np.ndarray | None]:
        # Work in the logits' memory order (the heads emit (class, z, y, x) or (class, z, x, y)):
        # reductions over the strided [20, X, Y, Z] view are ~5x slower on the CPU.
        order = sorted(range(1, 4), key=lambda d: -logits.stride(d))
        raw = logits.float().permute(0, *order)
        back = [0] + [1 + order.index(d) for d in range(1, 4)]
        labels = probs = None
        if with_labels:
            labels = first_argmax(raw.reshape(raw.shape[0], -1)).view(raw.shape[1:])
            labels = labels.permute(*[b - 1 for b in back[1:]]).contiguous().cpu().numpy()
        if with_probs:
            # one fused pass; softmax over the outer (class) axis of a contiguous block
            probs = torch.softmax(raw, dim=0).permute(*back).cpu().numpy()
        return labels, probs
