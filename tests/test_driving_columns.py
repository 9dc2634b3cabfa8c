"""experiments/driving_columns.py: what added voxels do to the planner's drive map."""
import importlib.util
from pathlib import Path

import numpy as np

spec = importlib.util.spec_from_file_location(
    "driving_columns", Path(__file__).resolve().parents[1] / "experiments" / "driving_columns.py")
driving_columns = importlib.util.module_from_spec(spec)
spec.loader.exec_module(driving_columns)

BODY = dict(voxel_m=0.2, radius_m=0.3, height_m=0.3, z0_m=-0.1)


def _grid(*cells):
    g = np.zeros((24, 24, 4), dtype=bool)
    for c in cells:
        g[c] = True
    return g


def test_a_hidden_voxel_of_the_truth_blocks_only_truly_blocked_columns():
    seen, truth = _grid((12, 5, 1)), _grid((12, 5, 1), (12, 6, 1))
    good, margin, false, want, got = driving_columns.column_counts(_grid((12, 6, 1)), seen, truth, **BODY)
    assert good > 0 and margin == 0 and false == 0
    assert got == want > 0      # it adds all that the truth blocks beyond the seen voxel


def test_a_voxel_far_from_any_obstacle_is_false_and_one_beside_the_truth_is_a_margin():
    seen, truth = _grid((12, 5, 1)), _grid((12, 5, 1), (12, 6, 1))
    good, margin, false, _, got = driving_columns.column_counts(_grid((12, 18, 1)), seen, truth, **BODY)
    assert good == margin == got == 0 and false > 0
    good, margin, false, _, _ = driving_columns.column_counts(_grid((12, 7, 1)), seen, truth, **BODY)
    assert margin > 0 and false == 0


def test_the_ground_layer_and_voxels_above_the_body_never_block_driving():
    empty = _grid()
    assert not driving_columns.drive_blocked(_grid((12, 12, 0)), **BODY).any()
    assert not driving_columns.drive_blocked(_grid((12, 12, 3)), **BODY).any()
    assert driving_columns.drive_blocked(_grid((12, 12, 1)), **BODY)[12, 12]
    assert not driving_columns.column_counts(empty, empty, empty, **BODY).any()


def test_the_table_prints_the_shares_of_the_new_columns():
    lines = driving_columns.format_rows({(0.7, 2.0): np.array([1, 1, 6, 2, 2, 20, 5])}).splitlines()
    assert lines[1].split() == ["0.70", "2", "0.500", "10", "0.600", "0.200", "0.200", "0.250"]
