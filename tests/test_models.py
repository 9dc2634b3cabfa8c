"""OccRWKV, SCONet and LMSCNet: shapes, parameter counts, ablations, axes, checkpoints, configs."""
import numpy as np
import pytest
import torch

import occrwkv
from occrwkv.checkpoint import CheckpointError
from occrwkv.config import PRESETS, ModelConfigError, load_config
from occrwkv.models.vrwkv import BEVRWKV
from _ssc_frames import box_frame, make_batch

MODELS = ("occrwkv", "sconet", "lmscnet")


def meta_build(name, cfg):
    with torch.device("meta"):
        return occrwkv.build(name, cfg)


def rwkv_params(c, ln0=True):
    return 13 * c * c + 13 * c - (0 if ln0 else 2 * c)


@pytest.fixture(scope="module")
def tiny_frame():
    cfg = PRESETS["tiny"]
    return box_frame(cfg, np.random.default_rng(1), n_points=500)


@pytest.mark.parametrize("name", MODELS)
def test_tiny_models_give_the_contract_shapes(name, tiny_frame):
    torch.manual_seed(0)
    model = occrwkv.build(name, "tiny")
    pts, occ, label, plabels = tiny_frame
    X, Y, Z = model.cfg.sizes
    model.train()
    out = model(make_batch(pts, occ, label, plabels))
    assert out["logits"].shape == (1, 20, X, Y, Z)
    total, parts = model.loss(out, make_batch(pts, occ, label, plabels))
    assert total.requires_grad and np.isfinite(parts["total"])
    labels, probs = model.predict(pts, occ)
    assert labels.shape == (X, Y, Z) and labels.dtype == np.uint8
    assert probs.shape == (20, X, Y, Z) and probs.dtype == np.float32
    np.testing.assert_allclose(probs.sum(0), 1.0, atol=1e-4)
    assert np.array_equal(labels, probs.argmax(0))
    assert model.training  # predict restores the mode


def test_occrwkv_predicts_without_any_point_in_the_grid(tiny_frame):
    model = occrwkv.build("occrwkv", "tiny")
    _, occ, _, _ = tiny_frame
    far = np.array([[100.0, 0.0, 0.0, 0.5]], np.float32)  # outside the grid: cropped
    labels, probs = model.predict(far, occ)
    assert labels.shape == occ.shape and np.isfinite(probs).all()


def test_occrwkv_aux_outputs_match_the_scales(tiny_frame):
    model = occrwkv.build("occrwkv", "tiny").train()
    out = model(make_batch(*tiny_frame))
    X, Y, Z = model.cfg.sizes
    for s, lg in zip((2, 4, 8), out["com_logits"]):
        assert lg.shape == (1, 2, X // s, Y // s, Z // s)
    for lg, t in zip(out["sem_logits"], out["sem_targets"]):
        assert lg.shape == (t.shape[0], 19) and t.max() <= 18


def test_paper_config_has_the_authors_parameter_count():
    model = meta_build("occrwkv", "paper")
    n = model.num_params()
    assert abs(n - 37.9e6) / 37.9e6 < 0.03, n
    used = model.num_params(used_only=True)
    assert abs(used - 33.2e6) / 33.2e6 < 0.03, used
    # the 4 never-called decoder blocks: 512, 256, 128, 128 channels
    # unused: the 4 never-called decoder blocks (512, 256, 128, 128) and SGFE's scale_selection
    sgfe_unused = sum(p.numel() for n, p in model.named_parameters() if ".scale_selection." in n)
    assert n - used == sum(rwkv_params(c) for c in (512, 256, 128, 128)) + sgfe_unused


def test_baselines_have_their_parameter_counts_at_the_paper_grid():
    sconet = meta_build("sconet", "paper").num_params()
    assert abs(sconet - 0.65e6) / 0.65e6 < 0.05, sconet
    lmscnet = meta_build("lmscnet", "paper").num_params()
    assert abs(lmscnet - 0.393e6) / 0.393e6 < 0.03, lmscnet
    # SCONet's attention layers are sized by the grid: the nav grid has fewer parameters
    assert meta_build("sconet", "nav").num_params() < sconet


@pytest.mark.parametrize("switch, removed", [
    ("use_sem_rwkv", lambda w: w.sem_out),
    ("use_geo_rwkv", lambda w: w.sem_out),
    ("use_bev_rwkv", lambda w: w.unet[1:] + w.up),  # used blocks + the unused ones of `paper`
])
def test_each_ablation_switch_removes_exactly_its_blocks(switch, removed):
    cfg = PRESETS["paper"]
    full = meta_build("occrwkv", cfg)
    abl = meta_build("occrwkv", cfg.replace(**{switch: False}))
    count = lambda m: sum(isinstance(x, BEVRWKV) for x in m.modules())  # noqa: E731
    widths = removed(cfg.w)
    assert count(full) == 14 and count(full) - count(abl) == len(widths)
    assert full.num_params() - abl.num_params() == sum(rwkv_params(c) for c in widths)
    branch = {"use_sem_rwkv": "sem.rwkv", "use_geo_rwkv": "com.rwkv", "use_bev_rwkv": "bev.rwkv"}[switch]
    assert not any(n.startswith(branch) for n, _ in abl.named_parameters())


def test_ln0_and_unused_blocks_switches():
    cfg = PRESETS["paper"]
    full = meta_build("occrwkv", cfg)
    no_ln0 = meta_build("occrwkv", cfg.replace(use_ln0=False))
    widths = cfg.w.sem_out * 2 + cfg.w.unet[1:] + cfg.w.up
    assert full.num_params() - no_ln0.num_params() == sum(2 * c for c in widths)
    lean = meta_build("occrwkv", cfg.replace(build_unused_up_rwkv=False))
    assert full.num_params() - lean.num_params() == sum(rwkv_params(c) for c in cfg.w.up)
    assert lean.num_params(used_only=True) == full.num_params(used_only=True)


def _column_influence(model, occ, pts, x, y):
    """|d logits[:, :, x, y, :] / d occupancy| summed over z -> [X, Y]."""
    batch = model.make_batch(pts, occ)
    occ_t = batch["occupancy"].requires_grad_(True)
    out = model(batch)["logits"]
    w = torch.randn(out.shape[1], out.shape[-1], generator=torch.Generator().manual_seed(0))
    (out[0, :, x, y, :] * w).sum().backward()
    return occ_t.grad[0].abs().sum(-1)


@pytest.mark.parametrize("name", ["occrwkv", "lmscnet"])
def test_an_occupied_column_drives_the_output_at_the_same_xy(name, tiny_frame):
    torch.manual_seed(0)
    model = occrwkv.build(name, "tiny").eval()
    pts, occ, _, _ = tiny_frame
    for x, y in ((6, 21), (25, 9)):  # x != y catches a transposed axis
        g = _column_influence(model, occ, pts, x, y)
        gx, gy = np.unravel_index(int(g.argmax()), g.shape)
        assert abs(gx - x) <= 2 and abs(gy - y) <= 2, (x, y, gx, gy)


def test_points_drive_the_occrwkv_output_at_their_xy():
    torch.manual_seed(0)
    model = occrwkv.build("occrwkv", "tiny").eval()
    cfg = model.cfg
    lo = np.array([l for l, _ in cfg.lims])
    occ = np.zeros(cfg.sizes, bool)
    rng = np.random.default_rng(0)
    with torch.no_grad():
        base = model(model.make_batch(np.zeros((0, 4), np.float32), occ))["logits"][0]
        for x, y, z in ((5, 22, 2), (26, 8, 3)):  # a cluster of points about 3 voxels wide
            xyz = lo + (np.array([x, y, z]) + rng.uniform(-1.0, 2.0, (30, 3))) * cfg.voxel_m
            pts = np.concatenate([xyz, rng.uniform(0, 1, (30, 1))], 1).astype(np.float32)
            out = model(model.make_batch(pts, occ))["logits"][0]
            change = (out - base).abs().sum(dim=(0, 3))  # [X, Y]
            gx, gy = np.unravel_index(int(change.argmax()), change.shape)
            assert abs(gx - x) <= 2 and abs(gy - y) <= 2, (x, y, gx, gy)


def test_checkpoint_round_trip_keeps_predictions_config_and_meta(tmp_path, tiny_frame):
    torch.manual_seed(0)
    model = occrwkv.build("occrwkv", "tiny")
    path = occrwkv.save_checkpoint(model, tmp_path / "m.pt", epochs=3, metrics={"miou": 0.25},
                                   command="occnav train --epochs 3")
    assert not list(tmp_path.glob("*.tmp"))
    loaded = occrwkv.load_checkpoint(path, expect_model="occrwkv", expect_config="tiny")
    pts, occ, _, _ = tiny_frame
    a, pa = model.predict(pts, occ)
    b, pb = loaded.predict(pts, occ)
    assert np.array_equal(a, b) and np.allclose(pa, pb, atol=1e-6)
    assert loaded.cfg == model.cfg
    assert loaded.checkpoint_meta["metrics"]["miou"] == 0.25 and loaded.checkpoint_meta["epochs"] == 3


def test_checkpoint_errors_name_the_file_and_the_mismatch(tmp_path):
    path = occrwkv.save_checkpoint(occrwkv.build("sconet", "tiny"), tmp_path / "s.pt")
    with pytest.raises(CheckpointError, match=r"s\.pt: holds model 'sconet', expected 'occrwkv'"):
        occrwkv.load_checkpoint(path, expect_model="occrwkv")
    with pytest.raises(CheckpointError, match=r"s\.pt: config 'tiny' does not match expected 'nav': lims"):
        occrwkv.load_checkpoint(path, expect_config="nav")
    (tmp_path / "junk.pt").write_bytes(b"not a checkpoint at all")
    with pytest.raises(CheckpointError, match=r"junk\.pt: not a readable checkpoint"):
        occrwkv.load_checkpoint(tmp_path / "junk.pt")
    torch.save({"state_dict": {}}, tmp_path / "foreign.pt")
    with pytest.raises(CheckpointError, match=r"foreign\.pt: not an occrwkv checkpoint"):
        occrwkv.load_checkpoint(tmp_path / "foreign.pt")
    with pytest.raises(CheckpointError, match="no such checkpoint"):
        occrwkv.load_checkpoint(tmp_path / "missing.pt")
    for err in ("holds model",):
        try:
            occrwkv.load_checkpoint(path, expect_model="lmscnet")
        except CheckpointError as e:
            assert "\n" not in str(e) and err in str(e)


@pytest.mark.parametrize("name", sorted(PRESETS))
def test_yaml_configs_equal_the_presets(name):
    from importlib.resources import files

    assert load_config(files("occrwkv") / "configs" / f"{name}.yaml") == PRESETS[name]


def test_bad_yaml_config_names_the_file_and_field(tmp_path):
    p = tmp_path / "bad.yaml"
    p.write_text("base: nav\nsizes: [128, 128, 15]\n")
    with pytest.raises(ModelConfigError, match=r"bad\.yaml: sizes\[2\]: 15 must be a positive multiple of 8"):
        load_config(p)
    p.write_text("base: nav\nwidht_factor: 0.5\n")
    with pytest.raises(ModelConfigError, match=r"bad\.yaml: widht_factor: unknown field"):
        load_config(p)
    cfg = occrwkv.build("occrwkv", _write(tmp_path / "ok.yaml", "base: tiny\nuse_bev_rwkv: false\n")).cfg
    assert cfg.use_bev_rwkv is False and cfg.sizes == (32, 32, 8)


def _write(p, text):
    p.write_text(text)
    return str(p)


def test_import_occrwkv_does_not_import_torch():
    import subprocess
    import sys

    code = "import sys, occrwkv, occrwkv.data.labels; assert 'torch' not in sys.modules"
    subprocess.run([sys.executable, "-c", code], check=True)


def test_sgfe_dense_cell_table_equals_the_unique_cell_path(tiny_frame, monkeypatch):
    import occrwkv.models.semantic_branch as sb
    torch.manual_seed(0)
    model = occrwkv.build("occrwkv", "tiny").eval()
    pts, occ, _, _ = tiny_frame
    dense = model.predict(pts, occ)[1]
    monkeypatch.setattr(sb, "DENSE_CELL_VALUES", 0)
    unique = model.predict(pts, occ)[1]
    np.testing.assert_allclose(dense, unique, atol=1e-6)
