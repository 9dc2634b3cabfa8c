"""Predictions enter the map only in ways that cannot trap the robot; the degraded oracle."""
import numpy as np
import pytest

from occnav.grid import GridSpec
from occrwkv.data.labels import CLASS_ID
from occnav.perception import Completion, PerceptionModule, make_module, parse_name
from occnav.trial import TrialConfig, run_trial
from occnav.trial.perceiving import gate

TINY = TrialConfig(lidar_h_res=120, lidar_rate_hz=5.0, time_limit_s=40.0, planner_iterations=200)
GRID = GridSpec(lims=((0.0, 6.4), (-3.2, 3.2), (-0.1, 3.1)), voxel_m=0.2)
EMPTY = """name: small-empty
bounds: [-4, -3, 4, 3]
start: [-3.0, 0.0]
goal: [3.0, 0.0]
objects: []
"""
PILLAR = EMPTY.replace("objects: []", "objects:\n  - {shape: box, class: building, center: [0.5, 0.0, 0.5], "
                                      "size: [0.6, 2.0, 1.0]}").replace("small-empty", "small-pillar")


class HallucinatedWall(PerceptionModule):
    """Predicts a wall 3.2 m high across the whole local grid, 1.5 m ahead: no way round it, nor
    over it, on the completed map."""

    name = "hallucinated-wall"
    grid = GRID
    uses_input = False

    def complete(self, scan, local_occupancy, points_grid, pose):
        labels = np.zeros(self.grid.dims, dtype=np.uint8)
        labels[7:9, :, 1:] = CLASS_ID["building"]
        return Completion(labels=labels)


@pytest.fixture()
def worlds(tmp_path):
    (tmp_path / "empty.yaml").write_text(EMPTY)
    (tmp_path / "pillar.yaml").write_text(PILLAR)
    return tmp_path


# observed_wins off: the wall then covers space the robot has seen free too, so the completed map
# has no path at any time (with it on, the robot would drive through the holes the scans carve)
WALLED = TrialConfig(**{**TINY.__dict__, "map": type(TINY.map)(observed_wins=False)})


def test_a_hallucinated_wall_across_the_grid_is_no_planning_failure(worlds):
    row = run_trial(str(worlds / "empty.yaml"), HallucinatedWall(), 0, WALLED)
    assert row["status"] == "success" and row["plan_failures"] == 0
    assert row["fallback_plans"] >= 1
    # the fallback path is kept while predictions keep coming: no replan every perception cycle
    assert row["replans"] < row["perception_calls"] / 2


def test_without_the_fallback_the_same_wall_ends_the_trial(worlds):
    cfg = TrialConfig(**{**WALLED.__dict__, "fallback_to_observed": False})
    row = run_trial(str(worlds / "empty.yaml"), HallucinatedWall(), 0, cfg)
    assert row["status"] == "planning_failure" and row["fallback_plans"] == 0


@pytest.mark.parametrize("world", ["empty.yaml", "pillar.yaml"])
def test_degraded_oracle_ends_equal_oracle_and_none(worlds, world):
    keys = ("status", "movement_time_s", "energy_j", "replans")
    path = str(worlds / world)
    full = run_trial(path, "oracle:recall=1,fp=0", 0, TINY)
    assert {k: full[k] for k in keys} == {k: v for k, v in run_trial(path, "oracle", 0, TINY).items() if k in keys}
    blind = run_trial(path, "oracle:recall=0,fp=0", 0, TINY)
    assert {k: blind[k] for k in keys} == {k: v for k, v in run_trial(path, "none", 0, TINY).items() if k in keys}
    assert blind["perception"] == "oracle:recall=0,fp=0"


def test_degraded_oracle_keeps_the_asked_fractions_the_same_from_every_pose():
    from occnav.world.spec import parse_world
    import yaml

    spec = parse_world(yaml.safe_load(PILLAR.replace("size: [0.6, 2.0, 1.0]", "size: [3.0, 4.0, 2.0]")), "t")
    full = make_module("oracle")
    half = make_module("oracle:recall=0.5,fp=0.1")
    full.reset(spec)
    half.reset(spec)
    pose = (-3.0, 0.0, 0.0, 0.0)
    truth = full.complete(None, None, None, pose).labels
    got = half.complete(None, None, None, pose).labels
    occ = truth > 0
    kept = (got[occ] == truth[occ]).mean()
    assert 0.45 < kept < 0.55
    added = ((got > 0) & ~occ)[:, :, 1:].sum() / (~occ)[:, :, 1:].sum()
    assert 0.09 < added < 0.11
    assert np.array_equal(got, half.complete(None, None, None, pose).labels)   # deterministic


def test_seen_objects_oracle_reveals_an_object_once_a_scan_has_hit_it_and_keeps_it():
    from occnav.world.spec import parse_world
    import yaml

    two = PILLAR.replace("small-pillar", "two").replace("size: [0.6, 2.0, 1.0]}", "size: [0.6, 2.0, 1.0]}\n"
                         "  - {shape: cylinder, class: trunk, center: [2.0, 2.0, 0.75], radius: 0.3, height: 1.5}")
    spec = parse_world(yaml.safe_load(two), "t")
    oracle, seen = make_module("oracle"), make_module("oracle-seen")
    assert seen.input_mode == "accumulated"
    oracle.reset(spec)
    seen.reset(spec)
    pose = (-3.0, 0.0, 0.0, 0.0)
    truth = oracle.complete(None, None, None, pose).labels
    g = seen.grid
    occ = np.zeros(g.dims, dtype=bool)
    occ[:, :, 0] = True                    # the ground layer alone reveals nothing
    assert not (seen.complete(None, occ, None, pose).labels == CLASS_ID["building"]).any()
    # one voxel on the box's near face (world x = 0.2, y = 0, z = 0.5: grid x 3.2 ahead of the robot)
    i, j, k = (np.floor((np.array([3.25, 0.05, 0.5]) - g.origin) / g.voxel_m)).astype(int)
    occ[i, j, k] = True
    got = seen.complete(None, occ, None, pose).labels
    box = truth == CLASS_ID["building"]
    assert box.any() and np.array_equal(got == CLASS_ID["building"], box)   # all of it, hidden side too
    assert not (got == CLASS_ID["trunk"]).any() and (truth == CLASS_ID["trunk"]).any()
    occ[:] = False                         # out of sight later: still revealed
    assert np.array_equal(seen.complete(None, occ, None, pose).labels == CLASS_ID["building"], box)
    seen.reset(spec)                       # a new trial forgets
    assert not (seen.complete(None, occ, None, pose).labels == CLASS_ID["building"]).any()


@pytest.mark.parametrize("bad, msg", [("oracle:recall=2", "recall must be in"), ("oracle:speed=1", "is not one of"),
                                      ("none:fp=0.1", "no parameters"), ("oracle:recall=x", "must be a number")])
def test_bad_module_parameters_are_one_line_errors(bad, msg):
    from occnav.errors import ConfigError

    with pytest.raises(ConfigError, match=msg):
        make_module(bad)


def test_names_parse_into_registered_module_and_parameters():
    assert parse_name("oracle:recall=0.5,fp=0.02") == ("oracle", {"recall": 0.5, "fp": 0.02})
    assert parse_name("my.pkg:Module") == ("my.pkg:Module", {})


def test_confidence_gate_drops_unsure_voxels():
    probs = np.zeros((20, 2, 1, 1), dtype=np.float32)
    b = CLASS_ID["building"]
    probs[0, 0], probs[b, 0] = 0.4, 0.6      # p(occupied) 0.6
    probs[0, 1], probs[b, 1] = 0.05, 0.95    # p(occupied) 0.95
    labels = np.array([[[b]], [[b]]], dtype=np.uint8)
    out = gate(Completion(labels=labels, probs=probs), 0.9)
    assert out[0, 0, 0] == 0 and out[1, 0, 0] == b
    assert np.array_equal(gate(Completion(labels=labels, probs=None), 0.9), labels)   # no probs: no gate


def test_gate_takes_an_obstacle_split_over_classes_and_never_ground():
    probs = np.zeros((20, 3, 1, 1), dtype=np.float32)
    road, b, veg = CLASS_ID["road"], CLASS_ID["building"], CLASS_ID["vegetation"]
    probs[road, 0], probs[b, 0], probs[veg, 0] = 0.4, 0.35, 0.25    # argmax road, p(obstacle) 0.6
    probs[road, 1], probs[b, 1] = 0.7, 0.3                          # p(obstacle) 0.3
    probs[0, 2], probs[b, 2] = 0.2, 0.8
    labels = np.array([[[road]], [[road]], [[b]]], dtype=np.uint8)
    free = (road,)
    out = gate(Completion(labels=labels, probs=probs), 0.5, free)
    assert out[:, 0, 0].tolist() == [b, 0, b]


def test_threshold_is_the_lowest_that_reaches_the_precision():
    from occrwkv.fusion import choose_threshold

    rows = [{"threshold": t, "ring": None, "precision": p, "recall": r, "f05": f}
            for t, p, r, f in [(0.5, 0.3, 0.4, 0.33), (0.7, 0.45, 0.2, 0.36), (0.8, 0.55, 0.1, 0.29),
                               (0.9, 0.7, 0.01, 0.05)]]
    rows.append({"threshold": 0.5, "ring": 0, "precision": 0.9, "recall": 0.5, "f05": 0.8})   # a ring row: not chosen
    assert choose_threshold(rows)["threshold"] == 0.8
    assert choose_threshold(rows, "f05")["threshold"] == 0.7
    assert choose_threshold(rows, min_precision=0.95)["threshold"] == 0.9     # none reaches it: the most precise


def test_device_auto_falls_back_to_the_cpu(monkeypatch):
    import torch

    from occrwkv.device import DeviceError, resolve_device

    monkeypatch.setattr(torch.cuda, "is_available", lambda: False)
    assert resolve_device("auto") == "cpu"
    with pytest.raises(DeviceError, match="CUDA is not available"):
        resolve_device("cuda")


def test_trial_replay_is_written_from_the_cli(worlds, tmp_path):
    from PIL import Image

    from occnav.cli import main

    out = tmp_path / "t"
    rc = main(["trial", "--world", str(worlds / "pillar.yaml"), "--perception", "oracle", "--out", str(out),
               "--animate", "--animate-every", "2.0"])
    assert rc == 0
    gif = Image.open(out / "replay.gif")
    assert gif.n_frames >= 3     # a frame every 2 sim s of a trial of more than 6 s


class _Frames:
    """Two frames of a 6x4x3 grid: a wall at x=2 seen in its first column only."""

    def __init__(self):
        b = CLASS_ID["building"]
        self.label = np.zeros((6, 4, 3), dtype=np.uint8)
        self.label[:, :, 0] = CLASS_ID["road"]
        self.label[2, :, 1:] = b
        self.occupancy = np.zeros(self.label.shape, dtype=bool)
        self.occupancy[2, 0, 1:] = True

    def __len__(self):
        return 2

    def load(self, i):
        return {"points": None, "occupancy": self.occupancy, "label": self.label, "has_label": True}


class _Model:
    """p(building) 0.9 on the true wall, 0.7 on the column behind it (x=3), else empty."""

    def __init__(self, frames):
        self.probs = np.zeros((20,) + frames.label.shape, dtype=np.float32)
        self.probs[0] = 1.0
        for x, p in ((2, 0.9), (3, 0.7)):
            self.probs[0, x, :, 1:] = 1.0 - p
            self.probs[CLASS_ID["building"], x, :, 1:] = p

    def predict(self, points, occupancy, with_probs=True):
        return self.probs.argmax(0).astype(np.uint8), self.probs


def test_threshold_table_scores_added_voxels_by_threshold_and_ring():
    from occnav.mapping import GROUND_CLASSES
    from occrwkv.fusion import choose_threshold, threshold_table

    frames = _Frames()
    rows = threshold_table(_Model(frames), frames, GROUND_CLASSES, thresholds=(0.6, 0.8), progress=False)
    by = {(r["ring"], r["threshold"]): r for r in rows}
    # hidden wall voxels: 3 columns x 2 layers = 6 per frame; the x=3 column adds 4 x 2 false ones
    assert by[(None, 0.8)]["precision"] == pytest.approx(1.0) and by[(None, 0.8)]["recall"] == pytest.approx(1.0)
    assert by[(None, 0.6)]["precision"] == pytest.approx(6 / 14) and by[(None, 0.6)]["recall"] == pytest.approx(1.0)
    # the seen column (ring 0) holds no hidden voxel; the false column x=3 lies 1 voxel from it
    assert by[(0, 0.6)]["recall"] == 0.0
    # the counts behind the ratios (experiments/ring_counts.py prints them)
    n = len(frames)
    assert (by[(None, 0.6)]["tp"], by[(None, 0.6)]["fp"], by[(None, 0.6)]["fn"]) == (6 * n, 8 * n, 0)
    assert sum(by[(r, 0.6)]["fp"] for r in range(5)) == by[(None, 0.6)]["fp"]
    assert choose_threshold(rows)["threshold"] == 0.8


def test_the_class_ring_table_splits_the_same_counts_and_gives_each_class_its_limit():
    from occnav.mapping import GROUND_CLASSES
    from occrwkv.fusion import class_ring_limits, class_ring_table, threshold_table

    frames = _Frames()
    rows = class_ring_table(_Model(frames), frames, GROUND_CLASSES, 0.6, progress=False)
    (total,) = [r for r in threshold_table(_Model(frames), frames, GROUND_CLASSES, thresholds=(0.6,), progress=False)
                if r["ring"] is None]
    assert {r["class"] for r in rows} == {CLASS_ID["building"]}
    assert sum(r["tp"] for r in rows) == total["tp"] and sum(r["fp"] for r in rows) == total["fp"]
    cells = [{"class": 1, "ring": 0, "tp": 60, "fp": 40, "precision": 0.6},
             {"class": 1, "ring": 1, "tp": 55, "fp": 45, "precision": 0.55},
             {"class": 1, "ring": 2, "tp": 40, "fp": 60, "precision": 0.4},
             {"class": 1, "ring": 3, "tp": 90, "fp": 10, "precision": 0.9},     # past a failing ring: not reached
             {"class": 2, "ring": 0, "tp": 30, "fp": 70, "precision": 0.3},
             {"class": 3, "ring": 0, "tp": 9, "fp": 1, "precision": 0.9}]       # too few to judge
    assert class_ring_limits(cells) == {1: 2.0, 2: 0.0, 3: 0.0}
    every = [{"class": 4, "ring": k, "tp": 80, "fp": 20, "precision": 0.8} for k in range(5)]
    assert class_ring_limits(every) == {4: float("inf")}


class FlickeringWall(HallucinatedWall):
    """The same wall, sure of it (p = 1) but only on every other call: a gated module."""

    name = "flickering-wall"
    confidence_threshold = 0.5

    def __init__(self):
        self.calls = 0

    def complete(self, scan, local_occupancy, points_grid, pose):
        self.calls += 1
        labels = super().complete(scan, local_occupancy, points_grid, pose).labels
        if self.calls % 2 == 0:
            labels[:] = 0
        probs = np.zeros((20,) + labels.shape, dtype=np.float32)
        probs[0] = labels == 0
        probs[CLASS_ID["building"]] = labels > 0
        return Completion(labels=labels, probs=probs)


def test_persistence_keeps_a_flickering_prediction_out_of_the_map(worlds):
    keys = ("status", "movement_time_s", "energy_j", "replans", "fallback_plans")
    path = str(worlds / "empty.yaml")
    at_once = TrialConfig(**{**WALLED.__dict__, "prediction_persistence": 1})
    flicker = run_trial(path, FlickeringWall(), 0, at_once)
    assert flicker["fallback_plans"] >= 1                      # each cycle it is there, it blocks
    steady = TrialConfig(**{**WALLED.__dict__, "prediction_persistence": 2})
    row = run_trial(path, FlickeringWall(), 0, steady)
    assert {k: row[k] for k in keys} == {k: v for k, v in run_trial(path, "none", 0, steady).items() if k in keys}
    ungated = FlickeringWall()
    ungated.confidence_threshold = None                        # no gate: persistence does not apply
    assert run_trial(path, ungated, 0, steady)["fallback_plans"] >= 1
    with pytest.raises(Exception, match="trial.prediction_persistence"):
        TrialConfig.from_dict({"prediction_persistence": 0}, "x.yaml")


def test_near_seen_keeps_only_the_columns_close_to_what_the_input_saw():
    from occnav.trial.perceiving import near_seen
    occ = np.zeros((12, 12, 4), bool)
    occ[5, 5, 2] = True                      # one obstacle voxel above the ground layer
    occ[0, 11, 0] = True                     # ground layer only: not an obstacle column
    labels = np.full((12, 12, 4), CLASS_ID["building"], np.uint8)
    out = near_seen(labels, occ, 2)
    kept = out.any(axis=2)
    assert kept[5, 5] and kept[6, 5] and kept[6, 6] and kept[4, 4]     # distance 0, 1, 1.41
    assert not kept[7, 5] and not kept[0, 11] and kept.sum() == 9      # distance 2 and beyond: out
    assert not near_seen(labels, np.zeros_like(occ), 2).any()          # nothing seen: nothing added


def test_near_seen_by_class_gives_each_class_its_own_distance():
    from occnav.trial.perceiving import near_seen
    occ = np.zeros((12, 12, 4), bool)
    occ[5, 5, 2] = True
    labels = np.zeros((12, 12, 4), np.uint8)
    labels[:, :, 1] = CLASS_ID["car"]
    labels[:, :, 2] = CLASS_ID["vegetation"]
    labels[:, :, 3] = CLASS_ID["building"]
    out = near_seen(labels, occ, 2, {CLASS_ID["car"]: 4, CLASS_ID["vegetation"]: 1})
    car, veg, bld = (out[:, :, k] > 0 for k in (1, 2, 3))
    assert car[8, 5] and car[7, 7] and not car[9, 5]        # distance 3 and 2.83 in, 4 out
    assert veg[5, 5] and veg.sum() == 1                     # only the seen column
    assert bld.sum() == 9                                   # the others: max_voxels (2), as before
    assert np.array_equal(near_seen(labels, occ, None, {CLASS_ID["vegetation"]: 1})[:, :, 1], labels[:, :, 1])
    # null: no limit for the class (a gated module's Perceiving reads it as inf)
    from occnav.trial.perceiving import Perceiving
    gated = type("Gated", (), {"confidence_threshold": 0.5, "grid": None})()
    cfg = TrialConfig.from_dict({"prediction_near_seen_class_voxels": {"vegetation": None}}, "x.yaml")
    limits = Perceiving(gated, cfg, (0.0, 0.0, 0.0)).near_seen_class_voxels
    assert limits == {CLASS_ID["vegetation"]: float("inf")}
    assert np.array_equal(near_seen(labels, occ, 2, limits)[:, :, 2], labels[:, :, 2])
    with pytest.raises(Exception, match="trial.prediction_near_seen_class_voxels"):
        TrialConfig.from_dict({"prediction_near_seen_class_voxels": {"road": 2}}, "x.yaml")
    with pytest.raises(Exception, match="trial.prediction_near_seen_class_voxels"):
        TrialConfig.from_dict({"prediction_near_seen_class_voxels": {"car": -1}}, "x.yaml")


class SureFarWall(FlickeringWall):
    """The flickering wall's module, sure of it on every call: a gated wall in open space."""

    name = "sure-far-wall"

    def complete(self, scan, local_occupancy, points_grid, pose):
        self.calls = 0                        # the parent counts it to 1: never the empty call
        return super().complete(scan, local_occupancy, points_grid, pose)


def test_a_wall_far_from_anything_seen_stays_out_with_near_seen(worlds):
    keys = ("status", "movement_time_s", "energy_j", "replans", "fallback_plans")
    path = str(worlds / "empty.yaml")
    walled = run_trial(path, SureFarWall(), 0, WALLED)
    assert walled["fallback_plans"] >= 1 and walled["prediction_near_seen_voxels"] is None
    near = TrialConfig(**{**WALLED.__dict__, "prediction_near_seen_voxels": 2.0})
    row = run_trial(path, SureFarWall(), 0, near)
    assert {k: row[k] for k in keys} == {k: v for k, v in run_trial(path, "none", 0, near).items() if k in keys}
    assert row["prediction_near_seen_voxels"] == 2.0
    assert run_trial(path, "oracle", 0, near)["prediction_near_seen_voxels"] is None   # no gate, no filter
    with pytest.raises(Exception, match="trial.prediction_near_seen_voxels"):
        TrialConfig.from_dict({"prediction_near_seen_voxels": 0}, "x.yaml")


def test_a_checkpoints_own_near_seen_filter_comes_from_its_fusion_entry(tmp_path, monkeypatch):
    import occnav.perception as perception
    from occnav.bench import module_fingerprint
    from occnav.errors import ConfigError
    from occnav.trial import TrialConfig
    from occnav.trial.perceiving import Perceiving

    weights = tmp_path / "weights"
    weights.mkdir()
    ckpt = weights / "net.pt"
    import occrwkv
    occrwkv.save_checkpoint(occrwkv.build("occrwkv", "tiny"), ckpt)
    monkeypatch.setattr(perception, "WEIGHTS_DIR", weights)
    monkeypatch.setattr(perception, "FUSION_FILE", weights / "fusion.yaml")
    (weights / "fusion.yaml").write_text("net.pt: {p_obstacle_min: 0.7}\n")
    assert perception.fusion_near_seen(ckpt) is None
    without = module_fingerprint("occrwkv", str(ckpt))
    assert "near_seen_voxels" not in without                 # older entries keep their keys
    (weights / "fusion.yaml").write_text("net.pt: {p_obstacle_min: 0.7, near_seen_voxels: 2}\n")
    assert perception.fusion_near_seen(ckpt) == 2.0
    assert module_fingerprint("occrwkv", str(ckpt)) == {**without, "near_seen_voxels": 2.0}
    (weights / "fusion.yaml").write_text("net.pt: {p_obstacle_min: 0.7, near_seen_voxels: -1}\n")
    with pytest.raises(ConfigError) as e:
        perception.fusion_near_seen(ckpt)
    assert e.value.field == "net.pt.near_seen_voxels"

    class Gated:   # what Perceiving reads of a loaded network module
        confidence_threshold, near_seen_voxels, with_probs = 0.7, 2.0, False

    assert Perceiving(Gated(), TrialConfig(), (0.0, 0.0, 0.0)).near_seen_voxels == 2.0
    cfg = TrialConfig.from_dict({"prediction_near_seen_voxels": 5}, "x.yaml")   # the trial's setting wins
    assert Perceiving(Gated(), cfg, (0.0, 0.0, 0.0)).near_seen_voxels == 5.0
    Gated.confidence_threshold = None                          # ungated: no filter
    assert Perceiving(Gated(), TrialConfig(), (0.0, 0.0, 0.0)).near_seen_voxels is None
