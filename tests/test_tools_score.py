"""`occnav score` takes the grid dims from the dataset's own dataset.yaml (as `occnav dataset` writes it)."""
from __future__ import annotations

import json

import pytest

from occnav.cli import main
from occnav.dataset.config import DatasetConfig
from occnav.dataset.writer import write_metadata
from occnav.grid import GridSpec
from test_score import dirs  # noqa: F401  (the 8x8x8 frames with a hand-computed score)

SMALL = GridSpec(lims=((0.0, 1.6), (-0.8, 0.8), (0.0, 1.6)), voxel_m=0.2)   # 8 x 8 x 8


def _score(data, pred, out, *flags):
    return main(["score", "--dataset", str(data), "--predictions", str(pred), "--json", str(out), *flags])


def test_score_reads_grid_dims_of_dataset_yaml(dirs, tmp_path, capsys):  # noqa: F811
    data, pred = dirs
    assert SMALL.dims == (8, 8, 8)
    # without dataset.yaml the default is kitti's 256x256x32: the 8x8x8 frames do not fit
    assert _score(data, pred, tmp_path / "a.json") == 2
    assert "expected 2097152 values, got 512" in capsys.readouterr().err
    write_metadata(DatasetConfig(families=("urban",), grid=SMALL), [], data, [])
    assert _score(data, pred, tmp_path / "a.json") == 0
    assert "grid 8x8x8 (dataset.yaml)" in capsys.readouterr().out
    assert _score(data, pred, tmp_path / "b.json", "--dims", "8", "8", "8") == 0
    a, b = (json.loads((tmp_path / f).read_text()) for f in ("a.json", "b.json"))
    assert a == b and a["iou"] == pytest.approx(3 / 5) and a["frames"] == 2
    # --grid / --dims still win over the file
    assert _score(data, pred, tmp_path / "c.json", "--grid", "nav") == 2
    assert "expected 262144 values, got 512" in capsys.readouterr().err


@pytest.mark.parametrize("text,words", [
    ("config:\n  grid:\n    dims: [8, 8]\n", "config.grid.dims: expected 3 positive integers, got [8, 8]"),
    ("config:\n  grid:\n    dims: [8, 0, 8]\n", "expected 3 positive integers"),
    ("config: [unclosed\n", "dataset.yaml: cannot read it"),
])
def test_bad_dataset_yaml_is_one_line(dirs, tmp_path, capsys, text, words):  # noqa: F811
    data, pred = dirs
    (data / "dataset.yaml").write_text(text)
    assert _score(data, pred, tmp_path / "x.json") == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and words in err and "Traceback" not in err


def test_dataset_yaml_without_grid_falls_back_to_kitti(dirs, tmp_path, capsys):  # noqa: F811
    data, pred = dirs
    (data / "dataset.yaml").write_text("generator: someone else\n")
    assert _score(data, pred, tmp_path / "x.json") == 2
    assert "expected 2097152 values, got 512" in capsys.readouterr().err
