"""A tiny OccRWKV memorises one synthetic frame: the whole training path works end to end."""
import numpy as np
import pytest
import torch

import occrwkv
from _ssc_frames import box_frame, completion_iou, make_batch


@pytest.mark.timeout(120)
def test_tiny_occrwkv_overfits_one_box_frame():
    torch.manual_seed(0)
    model = occrwkv.build("occrwkv", "tiny")
    pts, occ, label, plabels = box_frame(model.cfg, np.random.default_rng(0), n_points=600)
    batch = make_batch(pts, occ, label, plabels)
    # the input sees only the boxes' front and top faces: completion has to fill the rest
    assert completion_iou(occ.astype(np.uint8), label) < 0.5
    opt = torch.optim.Adam(model.parameters(), lr=1e-2)
    model.train()
    losses = []
    for _ in range(50):
        total, parts = model.loss(model(batch), batch)
        opt.zero_grad()
        total.backward()
        opt.step()
        losses.append(total.item())
    assert set(parts) >= {"main_ce", "main_lovasz", "sem0_ce", "sem2_lovasz", "occ0_ce", "occ2_lovasz"}
    assert losses[0] / losses[-1] >= 10.0, losses
    labels, probs = model.predict(pts, occ)
    assert completion_iou(labels, label) >= 0.9
    valid = (label > 0)
    assert (labels[valid] == label[valid]).mean() >= 0.8  # semantics learnt too
