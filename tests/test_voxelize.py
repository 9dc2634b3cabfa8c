"""Ground-truth voxelizer: exact counts for known primitives, brute-force agreement, ground."""
from __future__ import annotations

import math

import numpy as np
import pytest

from occnav.grid import NAV_GRID, GridSpec, pose_matrix, transform_points
from occnav.world.generate import generate
from occnav.world.spec import ObjectSpec, WorldSpec
from occnav.world.voxelize import voxelize, world_grid
from occrwkv.data.labels import CLASS_ID

GRID = GridSpec(lims=((0.0, 4.0), (-2.0, 2.0), (-0.1, 3.1)), voxel_m=0.2)  # 20 x 20 x 16


def world(*objects, ground="road") -> WorldSpec:
    return WorldSpec(name="t", bounds=(-10, -10, 10, 10), start=(-9, -9), goal=(9, 9), objects=objects, ground=ground)


def no_ground(labels, spec):
    labels = labels.copy()
    labels[:, :, 0][labels[:, :, 0] == spec.ground_id] = 0
    return labels


def test_ground_layer_is_labelled_and_rest_empty():
    spec = world(ground="terrain")
    lab = voxelize(spec, NAV_GRID, (3.0, -2.0, 0.0, 0.7))
    assert lab.shape == (128, 128, 16)
    assert np.all(lab[:, :, 0] == CLASS_ID["terrain"])
    assert not lab[:, :, 1:].any()
    # a grid posed 0.3 m up has no voxel below the ground; 0.3 m down has two ground layers
    assert not voxelize(spec, NAV_GRID, (0, 0, 0.3, 0)).any()
    assert np.all(voxelize(spec, NAV_GRID, (0, 0, -0.3, 0))[:, :, :2] == CLASS_ID["terrain"])


def test_axis_aligned_box_on_voxel_faces_gives_its_volume():
    # x 1.0..2.2 (6 voxels), y -0.6..0.4 (5), z 0.1..1.3 (6 layers): 180 voxels
    spec = world(ObjectSpec("box", "car", (1.6, -0.1, 0.7), size=(1.2, 1.0, 1.2)))
    lab = voxelize(spec, GRID)
    assert np.count_nonzero(lab == CLASS_ID["car"]) == 180
    assert np.all(lab[5:11, 7:12, 1:7] == CLASS_ID["car"])


def test_box_turned_90_degrees_swaps_its_extent():
    spec = world(ObjectSpec("box", "truck", (1.6, -0.1, 0.7), size=(1.0, 1.2, 1.2), yaw=math.pi / 2))
    lab = voxelize(spec, GRID)
    assert np.count_nonzero(lab == CLASS_ID["truck"]) == 180
    assert np.all(lab[5:11, 7:12, 1:7] == CLASS_ID["truck"])


def test_grid_pose_moves_and_turns_the_box():
    # grid turned by 90 degrees at (3, -3): grid x = world y + 3, grid y = 3 - world x, so the box
    # (world x 1.0..2.2, y -0.6..0.4) sits at grid x 2.4..3.4, y 0.8..2.0
    spec = world(ObjectSpec("box", "car", (1.6, -0.1, 0.7), size=(1.2, 1.0, 1.2)))
    lab = voxelize(spec, GRID, pose=(3.0, -3.0, 0.0, math.pi / 2))
    assert np.count_nonzero(lab == CLASS_ID["car"]) == 180
    assert np.all(lab[12:17, 14:20, 1:7] == CLASS_ID["car"])


def brute_force_count(obj: ObjectSpec, grid: GridSpec, pose) -> int:
    centres = transform_points(pose_matrix(*pose), grid.centers().reshape(-1, 3))
    d = centres - np.asarray(obj.center)
    n = 0
    for x, y, z in d:  # one voxel at a time, on purpose: an independent reference
        if obj.shape == "box":
            c, s = math.cos(obj.yaw), math.sin(obj.yaw)
            lx, ly = c * x + s * y, -s * x + c * y
            n += abs(lx) <= obj.size[0] / 2 and abs(ly) <= obj.size[1] / 2 and abs(z) <= obj.size[2] / 2
        elif obj.shape == "cylinder":
            n += x * x + y * y <= obj.radius ** 2 and abs(z) <= obj.height / 2
        else:
            n += x * x + y * y + z * z <= obj.radius ** 2
    return n


@pytest.mark.parametrize("obj", [
    ObjectSpec("cylinder", "trunk", (2.05, 0.13, 1.0), radius=0.55, height=1.7),
    ObjectSpec("sphere", "vegetation", (1.93, -0.27, 1.5), radius=0.9),
    ObjectSpec("box", "building", (2.0, 0.3, 0.9), size=(1.3, 0.7, 1.5), yaw=0.4),
], ids=["cylinder", "sphere", "yawed-box"])
@pytest.mark.parametrize("pose", [(0.0, 0.0, 0.0, 0.0), (0.4, -0.3, 0.0, -0.35)], ids=["identity", "turned"])
def test_primitive_counts_match_brute_force_over_centres(obj, pose):
    lab = voxelize(world(obj), GRID, pose)
    assert np.count_nonzero(lab == obj.class_id) == brute_force_count(obj, GRID, pose) > 20


def test_cylinder_count_analytic():
    # radius 0.35 on a voxel corner: of the 4 x 4 centres at offsets +-0.1, +-0.3 all but the 4
    # corners (0.3^2 + 0.3^2 > 0.35^2 >= 0.1^2 + 0.3^2) -> 12 columns; z 0.1..1.3 -> 6 layers
    spec = world(ObjectSpec("cylinder", "pole", (2.0, 0.0, 0.7), radius=0.35, height=1.2))
    assert np.count_nonzero(voxelize(spec, GRID) == CLASS_ID["pole"]) == 12 * 6


def test_later_objects_win_and_ground_like_patch_relabels_layer_zero():
    car = ObjectSpec("box", "car", (1.6, -0.1, 0.7), size=(1.2, 1.0, 1.2))
    on_top = ObjectSpec("box", "person", (1.6, -0.1, 0.7), size=(0.4, 0.2, 0.4))
    walk = ObjectSpec("box", "sidewalk", (2.0, 0.0, 0.025), size=(2.0, 2.0, 0.05))
    pole = ObjectSpec("box", "pole", (2.7, 0.1, 0.5), size=(0.2, 0.2, 1.0))  # stands on the sidewalk, from z=0
    lab = voxelize(world(car, on_top, pole, walk), GRID)
    assert np.count_nonzero(lab == CLASS_ID["person"]) == 2 * 1 * 2
    assert np.count_nonzero(lab == CLASS_ID["car"]) == 180 - 4
    # the sidewalk (listed last) covers 10 x 10 cells of layer 0 except the pole's foot (centre z = 0)
    assert np.count_nonzero(lab[:, :, 0] == CLASS_ID["sidewalk"]) == 100 - 1
    assert lab[13, 10, 0] == CLASS_ID["pole"] and lab[12, 10, 0] == CLASS_ID["sidewalk"]
    assert not np.any(lab[:, :, 1:] == CLASS_ID["sidewalk"])


def test_generated_world_matches_brute_force_union():
    spec = generate("forest", 3)
    grid = GridSpec(lims=((0.0, 6.4), (-3.2, 3.2), (-0.1, 3.1)), voxel_m=0.2)
    pose = (-6.0, 1.0, 0.0, 0.6)
    lab = voxelize(spec, grid, pose)
    centres = transform_points(pose_matrix(*pose), grid.centers().reshape(-1, 3))
    ref = np.zeros(len(centres), dtype=np.uint8)
    ref[centres[:, 2] - 0.1 < 0] = spec.ground_id
    objs = [o for o in spec.objects if o.ground_like] + [o for o in spec.objects if not o.ground_like]
    for o in objs:
        d = centres - np.asarray(o.center)
        if o.shape == "box":
            c, s = math.cos(o.yaw), math.sin(o.yaw)
            inside = (np.abs(c * d[:, 0] + s * d[:, 1]) <= o.size[0] / 2 + 1e-6) & \
                     (np.abs(-s * d[:, 0] + c * d[:, 1]) <= o.size[1] / 2 + 1e-6)
        else:
            inside = d[:, 0] ** 2 + d[:, 1] ** 2 <= (o.radius + 1e-6) ** 2
        if o.shape == "sphere":
            inside = (d ** 2).sum(1) <= (o.radius + 1e-6) ** 2
        elif o.ground_like:
            inside &= (d[:, 2] - 0.1 < o.half_height) & (d[:, 2] + 0.1 > -o.half_height)
        else:
            inside &= np.abs(d[:, 2]) <= o.half_height + 1e-6
        ref[inside] = o.class_id
    assert np.array_equal(lab.reshape(-1), ref)
    assert len(np.unique(ref)) >= 4


def test_world_grid_covers_bounds_in_world_coordinates():
    spec = WorldSpec(name="t", bounds=(-3.0, -2.0, 3.1, 2.0), start=(-2, 0), goal=(2, 0),
                     objects=(ObjectSpec("box", "building", (1.0, 1.0, 0.5), size=(0.4, 0.4, 1.0)),))
    lab, grid = world_grid(spec)
    assert grid.dims == (31, 20, 16) and lab.shape == grid.dims
    assert grid.lims[0][0] == -3.0 and grid.lims[2] == (-0.1, 3.1)
    idx, inside = grid.index(np.array([[1.0, 1.0, 0.5]]))
    assert inside[0] and lab[tuple(idx[0])] == CLASS_ID["building"]
    assert np.count_nonzero(lab == CLASS_ID["building"]) == 2 * 2 * 5 + 4  # 0.2..1.0 + foot row at z=0 (4)


def test_thin_pole_between_voxel_centres_keeps_its_axis_column():
    # radius 0.08 at (2.19, 0.19): the nearest voxel centre (2.1, 0.1) is 0.127 m away, so the
    # centre rule alone gives nothing; the core rule gives the column holding the axis,
    # voxel (10, 10), over the centre rule's 11 layers (z 0.0 .. 2.0)
    pole = ObjectSpec("cylinder", "pole", (2.19, 0.19, 1.0), radius=0.08, height=2.0)
    assert brute_force_count(pole, GRID, (0.0, 0.0, 0.0, 0.0)) == 0
    lab = voxelize(world(pole), GRID)
    mask = lab == CLASS_ID["pole"]
    assert np.count_nonzero(mask) == 11 and np.all(mask[10, 10, 0:11])
    # the same from a turned grid: still one column of 11 layers
    turned = voxelize(world(pole), GRID, (0.4, -0.3, 0.0, -0.35))
    assert np.count_nonzero(turned == CLASS_ID["pole"]) == 11


def test_tiny_sphere_gets_the_voxel_holding_its_centre():
    spec = world(ObjectSpec("sphere", "vegetation", (2.19, 0.19, 1.09), radius=0.05))
    lab = voxelize(spec, GRID)
    assert np.count_nonzero(lab) == np.count_nonzero(lab[:, :, 0]) + 1 and lab[10, 10, 5] == CLASS_ID["vegetation"]


def test_plate_thinner_than_a_voxel_in_z_takes_the_layer_holding_its_centre():
    # z 1.025..1.075 misses the layer centres 1.0 and 1.2; x 1.6..2.6 and y -0.4..0.6 hold 5 x 5 centres
    spec = world(ObjectSpec("box", "traffic-sign", (2.1, 0.1, 1.05), size=(1.0, 1.0, 0.05)))
    lab = voxelize(spec, GRID)
    sign = lab == CLASS_ID["traffic-sign"]
    assert np.count_nonzero(sign) == 25 and np.all(sign[8:13, 8:13, 5])


def test_thin_yawed_sign_is_a_connected_strip_along_its_mid_line():
    # 0.05 m thick, 1.2 m long, turned 0.5 rad: its mid-line crosses >= 6 voxel columns
    sign = ObjectSpec("box", "traffic-sign", (2.03, 0.07, 1.5), size=(1.2, 0.05, 0.6), yaw=0.5)
    lab = voxelize(world(sign), GRID)
    cols = np.argwhere((lab == CLASS_ID["traffic-sign"]).any(axis=2))
    assert len(cols) >= 6
    # every column's square meets the mid-line segment (centre within voxel/sqrt(2) of it)
    centres = (cols + 0.5) * 0.2 + np.array([0.0, -2.0])
    a = np.array([2.03, 0.07]) - 0.6 * np.array([math.cos(0.5), math.sin(0.5)])
    b = np.array([2.03, 0.07]) + 0.6 * np.array([math.cos(0.5), math.sin(0.5)])
    t = np.clip(((centres - a) @ (b - a)) / ((b - a) @ (b - a)), 0, 1)
    dist = np.linalg.norm(centres - (a + t[:, None] * (b - a)), axis=1)
    assert dist.max() <= 0.2 / math.sqrt(2) + 1e-9
    # and the strip has no gap: consecutive columns along the line touch (8-connected)
    order = np.argsort(t)
    steps = np.abs(np.diff(cols[order], axis=0)).max(axis=1)
    assert steps.max() <= 1
    # layers: the centre rule's z 1.2 .. 1.8 -> 4 layers in every column
    assert np.all((lab == CLASS_ID["traffic-sign"]).sum(axis=2)[tuple(cols.T)] == 4)
