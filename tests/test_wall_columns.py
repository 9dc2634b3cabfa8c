"""experiments/wall_columns.py: how much of a wall the drive map blocks."""
import importlib.util
from pathlib import Path

import numpy as np

spec = importlib.util.spec_from_file_location(
    "wall_columns", Path(__file__).resolve().parents[1] / "experiments" / "wall_columns.py")
wall_columns = importlib.util.module_from_spec(spec)
spec.loader.exec_module(wall_columns)

BODY = dict(voxel_m=0.2, radius_m=0.3, height_m=0.3, z0_m=-0.1)
WALL = 7


def _wall_label():
    label = np.zeros((24, 24, 4), dtype=np.uint8)
    label[12, :, 1:] = WALL          # a wall across the grid at x = 12
    return label


def test_a_wall_with_a_hole_is_not_sealed_and_a_whole_one_is():
    label = _wall_label()
    wall = wall_columns.wall_columns(label, WALL, BODY)
    assert wall[12].all() and not wall[11].any()
    whole = label == WALL
    assert wall_columns.coverage(wall, whole, BODY) == 1.0
    holed = whole.copy()
    holed[12, 8:16] = False          # 1.6 m of it missing: wider than the inflated body
    assert 0.0 < wall_columns.coverage(wall, holed, BODY) < 1.0


def test_the_ground_layer_alone_never_counts_as_a_wall():
    label = np.zeros((24, 24, 4), dtype=np.uint8)
    label[12, :, 0] = WALL
    assert not wall_columns.wall_columns(label, WALL, BODY).any()


def test_the_table_prints_mean_median_and_sealed_shares():
    lines = wall_columns.format_rows({None: [0.5, 1.0], 0.5: [1.0, 1.0]}).splitlines()
    assert lines[1].split() == ["input", "0.750", "0.750", "0.50", "0.50"]
    assert lines[2].split() == ["0.50", "1.000", "1.000", "1.00", "1.00"]


def test_the_gates_default_to_the_recorded_one_and_a_file_without_one_is_refused(capsys):
    from network_frames import gates_or_recorded
    from occnav.perception import fusion_threshold

    shipped = Path("occrwkv/weights/occrwkv_nav.pt")
    assert gates_or_recorded(shipped, [0.5, 0.6]) == [0.5, 0.6]
    assert gates_or_recorded(shipped, None) == [fusion_threshold(shipped)] != [None]
    assert gates_or_recorded(Path("elsewhere/unrecorded.pt"), None) is None
    assert "no recorded gate" in capsys.readouterr().err
