"""`occnav eval`: one table for models and "no completion", consistent with `occnav score`."""
from __future__ import annotations

import json

import numpy as np
import pytest
import torch

import occrwkv
from occnav.cli import main
from occrwkv.config import TINY
from occrwkv.data import io
from occrwkv.data.dataset import SSCDataset
from occrwkv.data.labels import learning_to_raw
from test_semkitti_io import TINY_DIMS, write_tiny_dataset


@pytest.fixture(scope="module")
def setup(tmp_path_factory):
    root = tmp_path_factory.mktemp("eval")
    data = write_tiny_dataset(root / "data", {"00": 1, "01": 2}, seed=5)
    ckpts = {}
    for name in ("occrwkv", "sconet"):
        torch.manual_seed(0)
        model = occrwkv.build(name, "tiny")
        ckpts[name] = root / f"{name}.pt"
        occrwkv.save_checkpoint(model, ckpts[name])
    return root, data, ckpts


def test_eval_table_models_and_no_completion(setup, capsys):
    root, data, ckpts = setup
    out = root / "eval.json"
    assert main(["eval", "--model", "occrwkv", "--checkpoint", str(ckpts["occrwkv"]), "--data", str(data),
                 "--split", "val", "--also", f"sconet:{ckpts['sconet']}", "--no-completion",
                 "--fps-frames", "2", "--json", str(out)]) == 0
    table = capsys.readouterr().out
    assert "| occrwkv |" in table and "| sconet |" in table and "| no completion |" in table
    rows = json.loads(out.read_text())["rows"]
    assert list(rows) == ["occrwkv", "sconet", "no completion"]
    for name in ("occrwkv", "sconet"):
        r = rows[name]
        assert r["frames"] == 2 and r["fps"] > 0 and r["flops_g"] > 0 and r["params"] > 1000
        assert 0.0 <= r["iou"] <= 1.0 and len(r["per_class"]) == 19
    assert rows["occrwkv"]["params"] == occrwkv.load_checkpoint(ckpts["occrwkv"]).num_params(used_only=True)
    # no completion, by hand: occupied input voxels vs non-empty ground truth, invalid masked
    tp = fp = fn = 0
    ds = SSCDataset(data, "val", TINY)
    for i in range(len(ds)):
        item = ds.load(i)
        keep = item["label"] != 255
        occ, gt = item["occupancy"][keep], item["label"][keep] > 0
        tp, fp, fn = tp + np.sum(occ & gt), fp + np.sum(occ & ~gt), fn + np.sum(~occ & gt)
    nc = rows["no completion"]
    assert nc["iou"] == pytest.approx(tp / (tp + fp + fn)) and nc["precision"] == pytest.approx(1.0)
    assert nc["recall"] == pytest.approx(tp / (tp + fn)) and nc["miou"] is None


def test_eval_agrees_with_score_of_written_predictions(setup, tmp_path):
    root, data, ckpts = setup
    model = occrwkv.load_checkpoint(ckpts["sconet"])
    ds = SSCDataset(data, "val", TINY)
    for i, (seq, frame) in enumerate(ds.frames):
        item = ds.load(i)
        labels, _ = model.predict(item["points"], item["occupancy"], with_probs=False)
        io.write_voxel_labels(io.frame_path(tmp_path / "pred", seq, "predictions", frame, ".label"),
                              learning_to_raw(labels))
    assert main(["score", "--dataset", str(data), "--predictions", str(tmp_path / "pred"),
                 "--dims", *map(str, TINY_DIMS), "--json", str(tmp_path / "s.json")]) == 0
    # eval --write-predictions writes the main model's files (only), the same bytes as by hand
    assert main(["eval", "--model", "sconet", "--checkpoint", str(ckpts["sconet"]), "--data", str(data),
                 "--split", "val", "--fps-frames", "1", "--json", str(tmp_path / "e.json"),
                 "--also", f"occrwkv:{ckpts['occrwkv']}", "--write-predictions", str(tmp_path / "written")]) == 0
    hand = sorted(p.relative_to(tmp_path / "pred") for p in (tmp_path / "pred").rglob("*.label"))
    written = sorted(p.relative_to(tmp_path / "written") for p in (tmp_path / "written").rglob("*.label"))
    assert written == hand and [str(p) for p in hand] == ["sequences/01/predictions/000000.label",
                                                          "sequences/01/predictions/000001.label"]
    for rel in hand:
        assert (tmp_path / "written" / rel).read_bytes() == (tmp_path / "pred" / rel).read_bytes()
    assert main(["score", "--dataset", str(data), "--predictions", str(tmp_path / "written"),
                 "--dims", *map(str, TINY_DIMS), "--json", str(tmp_path / "w.json")]) == 0
    s = json.loads((tmp_path / "s.json").read_text())
    w = json.loads((tmp_path / "w.json").read_text())
    e = json.loads((tmp_path / "e.json").read_text())["rows"]["sconet"]
    for k in ("iou", "miou", "precision", "recall"):
        assert e[k] == pytest.approx(s[k]) and w[k] == pytest.approx(s[k])
    assert w["per_class"] == pytest.approx(e["per_class"]) and w["frames"] == e["frames"] == 2


def test_eval_missing_checkpoint_is_one_line(setup, capsys):
    _, data, _ = setup
    assert main(["eval", "--checkpoint", "/nonexistent/x.pt", "--data", str(data)]) == 2
    assert capsys.readouterr().err.strip().endswith("checkpoint of occrwkv not found")


def test_wrong_model_checkpoint_is_a_config_error(setup, capsys):
    from occnav.errors import ConfigError
    from occnav.perception import NetworkPerception

    _, data, ckpts = setup
    # perception: a SCONet checkpoint handed to the occrwkv module
    with pytest.raises(ConfigError) as info:
        NetworkPerception("occrwkv", ckpts["sconet"])
    msg = str(info.value)
    assert "holds model 'sconet', expected 'occrwkv'" in msg and str(ckpts["sconet"]) in msg and "\n" not in msg
    # eval: the main model and an --also row
    assert main(["eval", "--model", "occrwkv", "--checkpoint", str(ckpts["sconet"]), "--data", str(data)]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "holds model 'sconet', expected 'occrwkv'" in err
    assert main(["eval", "--model", "occrwkv", "--checkpoint", str(ckpts["occrwkv"]), "--data", str(data),
                 "--also", f"sconet:{ckpts['occrwkv']}", "--fps-frames", "1"]) == 2
    err = capsys.readouterr().err.strip().splitlines()[-1]
    assert "holds model 'occrwkv', expected 'sconet'" in err


@pytest.mark.parametrize("flags,words", [
    (["--fps-frames", "0"], "--fps-frames: must be at least 1"),
    (["--threads", "0"], "--threads: must be at least 1"),
    (["--device", "cuda"], "CUDA is not available"),
    (["--device", "gpu7"], "not a torch device"),
])
def test_eval_bad_options_are_one_line(setup, capsys, flags, words):
    if flags == ["--device", "cuda"] and torch.cuda.is_available():
        pytest.skip("this machine has CUDA")
    _, data, ckpts = setup
    assert main(["eval", "--checkpoint", str(ckpts["occrwkv"]), "--data", str(data), *flags]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and words in err and "Traceback" not in err


def test_eval_uses_the_input_each_checkpoint_was_trained_on(setup, capsys, tmp_path):
    root, data, ckpts = setup
    torch.manual_seed(0)
    acc = tmp_path / "acc.pt"
    occrwkv.save_checkpoint(occrwkv.build("occrwkv", "tiny"), acc, input_mode="accumulated")
    assert main(["eval", "--model", "occrwkv", "--checkpoint", str(acc), "--data", str(data), "--split", "val",
                 "--also", f"sconet:{ckpts['sconet']}", "--fps-frames", "1"]) == 0
    out = capsys.readouterr().out
    assert "occrwkv: accumulated input" in out and "sconet: scan input" in out
    assert main(["eval", "--model", "occrwkv", "--checkpoint", str(acc), "--data", str(data), "--split", "val",
                 "--input-mode", "scan", "--fps-frames", "1"]) == 0
    assert "occrwkv: scan input" in capsys.readouterr().out
