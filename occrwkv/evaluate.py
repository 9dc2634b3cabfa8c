"""Evaluation: scoring prediction files, and the Table II columns for a model.

`score_predictions` scores `PRED/sequences/XX/predictions/NNNNNN.label` (uint16 raw ids)
against `DATA/sequences/XX/voxels/NNNNNN.{label,invalid}` exactly as `metrics` describes.
Like semantic-kitti-api's `evaluate_completion.py`, it scores every labelled frame of each
sequence and stops at the first one without a prediction (a partial score would look whole);
a prediction without ground truth, or holding an id that is no SemanticKITTI raw label id
(for example learning ids 1..19 written without `learning_to_raw`), is an error too.

`evaluate_model` runs `model.predict` over a split and adds: parameters, FLOPs of one frame
(`torch.utils.flop_counter.FlopCounterMode`, 2 per multiply-add, ops it knows: conv,
matmul, ...), CPU FPS (1 / median seconds per `predict` over frames after one warm-up,
with `threads` torch threads) and peak memory (CUDA: max allocated; CPU: peak rise of the
process's resident set during one `predict`, sampled every 2 ms from /proc/self/statm, after
handing the allocator's free pages back to the OS).

`no_completion_metrics`: the input occupancy as the prediction. It has no semantics, so
it is class-agnostic: it scores only completion IoU / precision / recall, and its mIoU
and per-class entries are None (printed as '-').
"""
from __future__ import annotations

import os
import statistics
import threading
import time
from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

from .data import io
from .data.dataset import SSCDataset
from .data.labels import LEARNING_MAP, learning_to_raw, raw_to_completion
from .metrics import SSCConfusion, ssc_metrics


RAW_IDS = np.array(sorted(LEARNING_MAP), dtype=np.int64)


def score_predictions(dataset_dir, predictions_dir, sequences=None, dims=io.KITTI_DIMS,
                      progress: bool = True) -> tuple[dict, int]:
    """Metrics over every labelled frame of the scored sequences and the number of frames."""
    pred_root = Path(predictions_dir)
    if not (pred_root / "sequences").is_dir():
        raise io.SSCDataError(pred_root, None, "no sequences/ folder of predictions")
    seqs = list(sequences) if sequences else io.list_sequences(pred_root)
    jobs = []
    for s in seqs:
        frames = io.list_frames(pred_root, s, "predictions", ".label")
        if not frames and sequences:
            raise io.SSCDataError(io.sequence_dir(pred_root, s) / "predictions", None, "no .label predictions")
        jobs += _frames_to_score(dataset_dir, pred_root, s, frames)
    if not jobs:
        raise io.SSCDataError(pred_root, None, "no predictions found (sequences/XX/predictions/NNNNNN.label)")
    conf = SSCConfusion()
    for s, f in tqdm(jobs, desc="score", disable=not progress):
        pred_path = io.frame_path(pred_root, s, "predictions", f, ".label")
        raw = io.read_voxel_labels(pred_path, dims)
        _check_raw_ids(pred_path, raw)
        pred = raw_to_completion(raw)
        gt = raw_to_completion(io.read_voxel_labels(io.frame_path(dataset_dir, s, "voxels", f, ".label"), dims))
        invalid_path = io.frame_path(dataset_dir, s, "voxels", f, ".invalid")
        invalid = io.read_voxel_bits(invalid_path, dims)
        conf.add(pred, gt, invalid)
    return conf.metrics(), len(jobs)


def _frames_to_score(dataset_dir, pred_root: Path, sequence: str, predicted: list[str]) -> list[tuple[str, str]]:
    """The sequence's labelled frames, each with its prediction (else the first missing one is
    the error); a sequence with predictions but no labels keeps its predicted frames, so that
    reading their ground truth names the missing file."""
    if not predicted:
        return []
    labelled = io.list_frames(dataset_dir, sequence, "voxels", ".label")
    if not labelled:
        return [(sequence, f) for f in predicted]
    have = set(predicted)
    missing = [f for f in labelled if f not in have]
    if missing:
        raise io.SSCDataError(io.frame_path(pred_root, sequence, "predictions", missing[0], ".label"), None,
                              f"missing prediction ({len(missing)} of {len(labelled)} labelled frames of "
                              f"sequence {sequence} have none)")
    extra = sorted(have - set(labelled))
    if extra:
        raise io.SSCDataError(io.frame_path(dataset_dir, sequence, "voxels", extra[0], ".label"), None,
                              "no ground truth for this predicted frame")
    return [(sequence, f) for f in labelled]


def _check_raw_ids(path, raw: np.ndarray) -> None:
    """Out-of-range ids would silently count as ignored voxels."""
    ids, counts = np.unique(raw, return_counts=True)
    bad = ~np.isin(ids, RAW_IDS)
    if bad.any():
        raise io.SSCDataError(path, None, f"{int(bad.sum())} id(s) that are no SemanticKITTI raw label, e.g. "
                                          f"{int(ids[bad][0])} in {int(counts[bad][0])} voxels (predictions hold "
                                          "raw ids; map learning ids back with learning_to_raw)")


def count_parameters(model: torch.nn.Module) -> int:
    """Parameters `forward` uses (a model's never-called modules are left out when it says so)."""
    if hasattr(model, "num_params"):
        return int(model.num_params(used_only=True))
    return int(sum(p.numel() for p in model.parameters()))


def count_flops(model, points, occupancy) -> int | None:
    from torch.utils.flop_counter import FlopCounterMode

    # oneDNN off while counting: FlopCounterMode has no formula for aten::mkldnn_convolution,
    # which the models' Conv3d calls directly on the CPU, so those convolutions would count 0.
    with torch.no_grad(), torch.backends.mkldnn.flags(enabled=False), FlopCounterMode(display=False) as counter:
        model.predict(points, occupancy, with_probs=False)
    return int(counter.get_total_flops())


def _rss_bytes() -> int | None:
    try:
        with open("/proc/self/statm") as f:
            return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")
    except (OSError, ValueError, IndexError):
        return None


def _release_free_heap() -> None:
    """Return the allocator's free pages to the OS (glibc malloc_trim), so that the RSS rise
    of the next call is its own peak and not hidden by memory freed by earlier frames."""
    try:
        import ctypes

        ctypes.CDLL("libc.so.6").malloc_trim(0)
    except (OSError, AttributeError):  # not glibc: the rise may then under-read
        pass


def peak_memory_mb(fn, device="cpu") -> float | None:
    """Peak extra memory while running fn() (see module doc)."""
    if str(device).startswith("cuda"):
        torch.cuda.reset_peak_memory_stats(device)
        before = torch.cuda.memory_allocated(device)
        fn()
        return (torch.cuda.max_memory_allocated(device) - before) / 2 ** 20
    _release_free_heap()
    base = _rss_bytes()
    if base is None:
        fn()
        return None
    peak, done = [base], threading.Event()

    def sample():
        while not done.is_set():
            peak[0] = max(peak[0], _rss_bytes() or 0)
            time.sleep(0.002)

    t = threading.Thread(target=sample, daemon=True)
    t.start()
    try:
        fn()
    finally:
        done.set()
        t.join()
    peak[0] = max(peak[0], _rss_bytes() or 0)
    return (peak[0] - base) / 2 ** 20


@torch.no_grad()
def evaluate_model(model, dataset: SSCDataset, device="cpu", threads: int = 2, fps_frames: int = 10,
                   progress: bool = True, name: str = "model", predictions_dir=None) -> dict:
    """SSC metrics over the labelled frames plus params, FLOPs, FPS and peak memory.

    With `predictions_dir`, every frame's prediction is also written (outside the timing) as
    `predictions_dir/sequences/XX/predictions/NNNNNN.label`, uint16 raw ids (`learning_to_raw`):
    the layout `score_predictions` and semantic-kitti-api's `evaluate_completion.py` read."""
    if len(dataset) == 0:
        raise io.SSCDataError(dataset.root, dataset.split, "the split has no frames")
    old_threads = torch.get_num_threads()
    torch.set_num_threads(threads)
    model.eval()
    conf, times, labelled = SSCConfusion(), [], 0
    try:
        first = dataset.load(0)
        model.predict(first["points"], first["occupancy"], with_probs=False)  # warm-up
        for i in tqdm(range(len(dataset)), desc=f"eval {name}", disable=not progress):
            item = first if i == 0 else dataset.load(i)
            t0 = time.perf_counter()
            labels, _ = model.predict(item["points"], item["occupancy"], with_probs=False)
            if len(times) < fps_frames:
                times.append(time.perf_counter() - t0)
            if predictions_dir is not None:
                write_prediction(predictions_dir, item["sequence"], item["frame"], labels)
            if item["has_label"]:
                labelled += 1
                conf.add(np.asarray(labels), item["label"])
        mem = peak_memory_mb(lambda: model.predict(first["points"], first["occupancy"], with_probs=False), device)
        flops = count_flops(model, first["points"], first["occupancy"])
    finally:
        torch.set_num_threads(old_threads)
    out = conf.metrics() if labelled else {}
    out.update({"frames": labelled, "params": count_parameters(model), "flops_g": flops / 1e9 if flops else None,
                "fps": 1.0 / statistics.median(times), "peak_mem_mb": mem, "threads": threads})
    return out


def write_prediction(predictions_dir, sequence: str, frame, labels) -> Path:
    """One frame's learning-id labels [X, Y, Z] as the official prediction file (raw ids)."""
    path = io.frame_path(predictions_dir, sequence, "predictions", frame, ".label")
    io.write_voxel_labels(path, learning_to_raw(np.asarray(labels)))
    return path


def no_completion_metrics(dataset: SSCDataset, progress: bool = True) -> dict:
    conf = SSCConfusion(n_classes=2)
    labelled = 0
    for i in tqdm(range(len(dataset)), desc="eval no completion", disable=not progress):
        item = dataset.load(i)
        if not item["has_label"]:
            continue
        labelled += 1
        gt = np.where(item["label"] == 255, 255, (item["label"] > 0).astype(np.uint8))
        conf.add(item["occupancy"].astype(np.uint8), gt)
    m = ssc_metrics(conf.conf)
    return {"iou": m["iou"], "precision": m["precision"], "recall": m["recall"], "miou": None,
            "miou_present": None, "per_class": None, "frames": labelled, "params": 0, "flops_g": 0.0,
            "fps": None, "peak_mem_mb": None}
