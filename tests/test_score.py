"""`occnav score` against hand-computed confusion matrices (ignored and invalid voxels)."""
from __future__ import annotations

import json

import numpy as np
import pytest

from occnav.cli import main
from occrwkv.data import io
from occrwkv.metrics import SSCConfusion

DIMS = (8, 8, 8)
CAR, ROAD, BUILDING, OTHER_STRUCTURE = 10, 40, 50, 52  # raw ids (52 is ignored in completion)


def _frame(root, pred_root, frame, gt_set, pred_set, invalid_set):
    gt = np.zeros(512, np.uint16)
    pred = np.zeros(512, np.uint16)
    inv = np.zeros(512, bool)
    for v, c in gt_set.items():
        gt[v] = c
    for v, c in pred_set.items():
        pred[v] = c
    inv[list(invalid_set)] = True
    io.write_voxel_labels(io.frame_path(root, "08", "voxels", frame, ".label"), gt.reshape(DIMS))
    io.write_voxel_bits(io.frame_path(root, "08", "voxels", frame, ".invalid"), inv.reshape(DIMS))
    io.write_voxel_labels(io.frame_path(pred_root, "08", "predictions", frame, ".label"), pred.reshape(DIMS))


@pytest.fixture
def dirs(tmp_path):
    data, pred = tmp_path / "data", tmp_path / "pred"
    # frame 0: v3 is ignored (raw 52), v4 and v5 invalid; v6 a false positive building
    _frame(data, pred, 0, {0: CAR, 1: CAR, 2: ROAD, 3: OTHER_STRUCTURE, 4: BUILDING},
           {0: CAR, 1: ROAD, 2: ROAD, 3: CAR, 4: CAR, 5: CAR, 6: BUILDING}, {4, 5})
    # frame 1: a missed building
    _frame(data, pred, 1, {0: BUILDING}, {}, set())
    return data, pred


def test_score_matches_hand_computed_confusion(dirs, tmp_path, capsys):
    data, pred = dirs
    out = tmp_path / "score.json"
    assert main(["score", "--dataset", str(data), "--predictions", str(pred), "--dims", "8", "8", "8",
                 "--json", str(out)]) == 0
    m = json.loads(out.read_text())
    # conf[pred, gt] over 509 + 512 voxels: car/car 1, road/car 1, road/road 1, building/empty 1,
    # empty/building 1, empty/empty 505 + 511
    assert m["voxels"] == 1021 and m["frames"] == 2
    assert m["iou"] == pytest.approx(3 / 5)
    assert m["precision"] == pytest.approx(3 / 4) and m["recall"] == pytest.approx(3 / 4)
    assert m["per_class"]["car"] == pytest.approx(1 / 2)
    assert m["per_class"]["road"] == pytest.approx(1 / 2)
    assert m["per_class"]["building"] == 0.0 and m["per_class"]["person"] == 0.0
    assert m["miou"] == pytest.approx(1.0 / 19)
    assert m["miou_present"] == pytest.approx(1.0 / 3)
    assert set(m) >= {"iou", "miou", "precision", "recall", "per_class"} and len(m["per_class"]) == 19
    table = capsys.readouterr().out
    assert "| predictions | 60.0 | 5.3 |" in table


def test_confusion_matrix_accumulates_over_frames():
    conf = SSCConfusion()
    conf.add(np.array([1, 1, 0, 2]), np.array([1, 255, 0, 1]), invalid=np.array([0, 0, 0, 1], bool))
    conf.add(np.array([2]), np.array([2]))
    expect = np.zeros((20, 20), int)
    expect[1, 1] = expect[0, 0] = expect[2, 2] = 1
    assert np.array_equal(conf.conf, expect)


def test_score_errors_are_one_line(dirs, capsys):
    data, pred = dirs
    assert main(["score", "--dataset", str(data), "--predictions", str(pred), "--grid", "nav"]) == 2
    err = capsys.readouterr().err
    last = err.strip().splitlines()[-1]  # earlier lines: the progress bar
    assert last.startswith("occnav score: error:") and "expected 262144 values, got 512" in last
    assert "Traceback" not in err
    io.frame_path(data, "08", "voxels", 1, ".invalid").unlink()
    assert main(["score", "--dataset", str(data), "--predictions", str(pred), "--dims", "8", "8", "8"]) == 2
    last = capsys.readouterr().err.strip().splitlines()[-1]
    assert last.startswith("occnav score: error:") and last.endswith("000001.invalid: file not found")
    assert main(["score", "--dataset", str(data), "--predictions", str(pred), "--sequences", "09",
                 "--dims", "8", "8", "8"]) == 2
