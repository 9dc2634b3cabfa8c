"""`occnav eval --write-predictions DIR` then `occnav score` without --grid, as the README runs them."""
from __future__ import annotations

import json
import shutil

import pytest

from occnav.cli import main
from test_eval import setup  # noqa: F401  (tiny dataset and checkpoints)
from test_semkitti_io import TINY_DIMS


def test_written_predictions_score_without_grid_flag(setup, tmp_path):  # noqa: F811
    _, data, ckpts = setup
    own = shutil.copytree(data, tmp_path / "data")
    (own / "dataset.yaml").write_text(f"generator: occnav dataset\nconfig:\n  grid:\n    dims: {list(TINY_DIMS)}\n")
    pred = tmp_path / "pred"
    assert main(["eval", "--model", "occrwkv", "--checkpoint", str(ckpts["occrwkv"]), "--data", str(own),
                 "--split", "train", "--fps-frames", "1", "--json", str(tmp_path / "e.json"),
                 "--write-predictions", str(pred)]) == 0
    assert sorted(p.name for p in (pred / "sequences/00/predictions").iterdir()) == ["000000.label"]
    assert main(["score", "--dataset", str(own), "--predictions", str(pred), "--json", str(tmp_path / "s.json")]) == 0
    e = json.loads((tmp_path / "e.json").read_text())["rows"]["occrwkv"]
    s = json.loads((tmp_path / "s.json").read_text())
    for k in ("iou", "miou", "precision", "recall"):
        assert s[k] == pytest.approx(e[k])


def test_write_predictions_into_a_file_is_one_line(setup, tmp_path, capsys):  # noqa: F811
    _, data, ckpts = setup
    (tmp_path / "f").write_text("x")
    assert main(["eval", "--checkpoint", str(ckpts["occrwkv"]), "--data", str(data),
                 "--write-predictions", str(tmp_path / "f")]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "--write-predictions: exists and is not a directory" in err
