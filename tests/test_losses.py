"""Lovasz-softmax and class weights against their definitions."""
import numpy as np
import pytest
import torch

from occrwkv.losses import (ce_lovasz, class_frequencies, class_weights, lovasz_softmax,
                            lovasz_softmax_flat, lovasz_softmax_per_class, occupancy_target)


def test_lovasz_of_a_perfect_prediction_is_zero():
    labels = torch.randint(0, 5, (500,))
    logits = torch.nn.functional.one_hot(labels, 5).float() * 30.0
    assert lovasz_softmax(logits, labels).item() < 1e-6


def test_lovasz_of_hard_predictions_is_one_minus_mean_iou_over_present_classes():
    g = torch.Generator().manual_seed(0)
    labels = torch.randint(0, 4, (400,), generator=g)  # classes 0..3 present, 4 and 5 absent
    pred = torch.randint(0, 6, (400,), generator=g)
    probs = torch.nn.functional.one_hot(pred, 6).double()
    ious = []
    for c in labels.unique().tolist():
        inter = ((pred == c) & (labels == c)).sum().item()
        union = ((pred == c) | (labels == c)).sum().item()
        ious.append(inter / union)
    expected = 1.0 - float(np.mean(ious))
    assert abs(lovasz_softmax_flat(probs, labels).item() - expected) < 1e-9


def test_lovasz_skips_ignored_voxels_and_has_gradients():
    logits = torch.randn(2, 3, 4, 4, requires_grad=True)
    labels = torch.randint(0, 3, (2, 4, 4))
    labels_ign = labels.clone()
    labels_ign[0] = 255
    full = lovasz_softmax(logits[1:], labels[1:])
    part = lovasz_softmax(logits, labels_ign)
    assert torch.allclose(full, part)
    part.backward()
    assert logits.grad[1].abs().sum() > 0 and logits.grad[0].abs().sum() == 0


def test_ce_lovasz_of_an_all_ignored_target_is_zero():
    logits = torch.randn(1, 20, 2, 2, 2, requires_grad=True)
    ce, lz = ce_lovasz(logits, torch.full((1, 2, 2, 2), 255))
    assert ce.item() == 0.0 and lz.item() == 0.0
    (ce + lz).backward()


def test_class_weights_are_inverse_log_counts_and_finite_for_unseen_classes():
    w = class_weights([1e9, 1e3, 0.0], 3)
    assert torch.allclose(w[:2], torch.tensor([1 / np.log(1e9 + 0.001), 1 / np.log(1e3 + 0.001)]).float())
    assert torch.isfinite(w).all() and w[2] <= 1.0
    assert torch.equal(class_weights(None, 4), torch.ones(4))


def test_inv_sqrt_class_weights_are_capped_and_one_for_unseen_classes():
    w = class_weights([1e6, 1e4, 1.0, 0.0], 4, "inv_sqrt")
    assert w[0].item() == 1.0 and w[1].item() == pytest.approx(10.0)
    assert w[2].item() == 25.0 and w[3].item() == 1.0          # capped; unseen
    with pytest.raises(ValueError, match="unknown class weighting"):
        class_weights([1.0], 1, "median")


def test_class_frequencies_count_voxels_and_points():
    lab = np.array([[0, 1, 1], [255, 19, 0]], np.uint8)
    sc, ss = class_frequencies([{"label": lab, "point_labels": np.array([0, 1, 1, 5])}] * 2, progress=False)
    assert sc[0] == 4 and sc[1] == 4 and sc[19] == 2 and sum(sc) == 10
    assert len(ss) == 19 and ss[0] == 4 and ss[4] == 2 and sum(ss) == 6


def test_occupancy_target_maps_classes_to_occupied_and_keeps_ignore():
    t = occupancy_target(torch.tensor([0, 1, 19, 255]))
    assert t.tolist() == [0, 1, 1, 255]


def test_hidden_obstacle_loss_is_the_bce_of_p_obstacle_on_unseen_voxels():
    from occrwkv.data.labels import DRIVABLE_CLASSES
    from occrwkv.losses import hidden_obstacle_loss

    g = torch.Generator().manual_seed(1)
    logits = torch.randn(2, 20, 5, 4, 3, generator=g, dtype=torch.float64, requires_grad=True)
    occ = (torch.rand(2, 5, 4, 3, generator=g) > 0.6).float()
    label = torch.randint(0, 20, (2, 5, 4, 3), generator=g)
    label[0, 1, 1, 1] = 255
    occ[0, 0, 0, 1] = 1.0
    loss = hidden_obstacle_loss(logits, occ, label, DRIVABLE_CLASSES, pos_weight=3.0)
    p = torch.softmax(logits.detach(), dim=1)
    p_obs = 1.0 - p[:, [0, *DRIVABLE_CLASSES]].sum(dim=1)
    mask = (occ == 0) & (label != 255)
    mask[..., 0] = False
    obstacle = (label > 0) & ~torch.isin(label, torch.tensor(DRIVABLE_CLASSES))
    expect = -(3.0 * p_obs[mask & obstacle].log().sum() + (1 - p_obs[mask & ~obstacle]).log().sum()) / mask.sum()
    assert abs(loss.item() - expect.item()) < 1e-10
    loss.backward()
    # an observed voxel, an ignored one and the ground layer take no gradient from this term
    assert torch.all(logits.grad[:, :, :, :, 0] == 0)
    assert torch.all(logits.grad[0, :, 0, 0, 1] == 0)
    assert torch.all(logits.grad[0, :, 1, 1, 1] == 0)
    assert logits.grad.abs().sum() > 0


def test_seen_target_keeps_hidden_obstacles_of_touched_structure_and_leaves_out_untouched_objects():
    from occrwkv.data.labels import CLASS_ID, DRIVABLE_CLASSES
    from occrwkv.losses import hidden_obstacle_loss, seen_structure

    label = torch.zeros(1, 12, 10, 4, dtype=torch.long)
    label[..., 0] = CLASS_ID["road"]
    label[0, 2, :, 1:3] = CLASS_ID["building"]      # a wall across the grid
    label[0, 8:10, 3:5, 1:3] = CLASS_ID["trunk"]    # an object no ray reached
    occ = torch.zeros(1, 12, 10, 4)
    occ[..., 0] = 1.0                               # ground returns everywhere: they reveal nothing
    occ[0, 1, 0, 1] = 1.0                           # one return beside the wall's end
    wall = label == CLASS_ID["building"]
    trunk = label == CLASS_ID["trunk"]
    seen = seen_structure(wall | trunk, occ)
    assert torch.equal(seen, wall)                  # all of the wall, none of the trunk
    logits = torch.randn(1, 20, 12, 10, 4, dtype=torch.float64, requires_grad=True)
    hidden_obstacle_loss(logits, occ, label, DRIVABLE_CLASSES, target="seen").backward()
    g = logits.grad.abs().sum(dim=1)
    assert torch.all(g[trunk] == 0) and torch.all(g[wall] > 0)   # left out; positives
    assert torch.all(g[0, 5, :, 1:] > 0)                         # hidden empty voxels stay negatives
    logits.grad = None
    hidden_obstacle_loss(logits, occ, label, DRIVABLE_CLASSES, target="all").backward()
    assert torch.all(logits.grad.abs().sum(dim=1)[trunk] > 0)
    with pytest.raises(ValueError, match="hidden target"):
        hidden_obstacle_loss(logits, occ, label, target="some")


def test_hidden_obstacle_loss_of_a_fully_observed_grid_is_zero():
    from occrwkv.losses import hidden_obstacle_loss

    logits = torch.randn(1, 20, 3, 3, 3, requires_grad=True)
    loss = hidden_obstacle_loss(logits, torch.ones(1, 3, 3, 3), torch.zeros(1, 3, 3, 3, dtype=torch.long))
    assert loss.item() == 0.0
    loss.backward()


def test_train_config_rejects_a_negative_hidden_weight():
    from occrwkv.train import TrainConfig, TrainConfigError

    with pytest.raises(TrainConfigError, match="hidden_obstacle_weight"):
        TrainConfig(hidden_obstacle_weight=-1.0)
    with pytest.raises(TrainConfigError, match="hidden_pos_weight"):
        TrainConfig(hidden_pos_weight=0.0)
    with pytest.raises(TrainConfigError, match="hidden_target"):
        TrainConfig(hidden_target="unseen")


@pytest.mark.parametrize("ties", [False, True])
def test_the_batched_lovasz_equals_the_class_by_class_one_with_its_gradient(ties):
    g = torch.Generator().manual_seed(3)
    logits = torch.randn(2, 5, 6, 7, 3, generator=g, dtype=torch.float64)
    if ties:   # many equal errors: the order among them must not change the loss
        logits = (logits * 2).round()
    labels = torch.randint(0, 5, (2, 6, 7, 3), generator=g)
    labels[labels == 4] = 1                      # a class absent from the labels
    labels[0, 0, :, 0] = 255                     # ignored voxels
    a = logits.clone().requires_grad_(True)
    fast = lovasz_softmax(a, labels)
    fast.backward()
    b = logits.clone().requires_grad_(True)
    keep = labels.reshape(-1) != 255
    probs = torch.softmax(b.movedim(1, -1).reshape(-1, 5)[keep], dim=1)
    ref = lovasz_softmax_per_class(probs, labels.reshape(-1)[keep])
    ref.backward()
    assert fast.item() == pytest.approx(ref.item(), abs=1e-12)
    if not ties:   # at equal errors the loss is not differentiable: each order gives a subgradient
        assert torch.allclose(a.grad, b.grad, atol=1e-12)


def test_the_hidden_obstacle_loss_equals_its_per_voxel_form():
    from occrwkv.data.labels import DRIVABLE_CLASSES
    from occrwkv.losses import hidden_obstacle_loss

    g = torch.Generator().manual_seed(5)
    logits = torch.randn(1, 20, 8, 8, 4, generator=g, dtype=torch.float64, requires_grad=True)
    label = torch.randint(0, 20, (1, 8, 8, 4), generator=g)
    label[0, :2] = 255
    occ = (torch.rand(1, 8, 8, 4, generator=g) < 0.3).float()
    loss = hidden_obstacle_loss(logits, occ, label, DRIVABLE_CLASSES, pos_weight=2.0)
    free = torch.zeros(20, dtype=torch.bool)
    free[0] = True
    free[list(DRIVABLE_CLASSES)] = True
    mask = (occ <= 0) & (label != 255)
    mask[..., 0] = False
    z = logits.movedim(1, -1)[mask]
    p = torch.softmax(z, dim=1)[:, ~free].sum(1)
    t = label[mask]
    ob = (t > 0) & ~free[t.clamp_max(19)]
    ref = -(2.0 * torch.log(p[ob]).sum() + torch.log(1 - p[~ob]).sum()) / mask.sum()
    assert loss.item() == pytest.approx(ref.item(), rel=1e-10)
