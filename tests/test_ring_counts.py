"""experiments/ring_counts.py: the gate's added voxels, right and wrong, by distance ring."""
import importlib.util
from pathlib import Path

import numpy as np

spec = importlib.util.spec_from_file_location(
    "ring_counts", Path(__file__).resolve().parents[1] / "experiments" / "ring_counts.py")
ring_counts = importlib.util.module_from_spec(spec)
spec.loader.exec_module(ring_counts)


def test_added_voxels_are_counted_right_and_wrong_in_their_columns_ring():
    added = np.zeros((3, 2, 2), bool)
    truth = np.zeros_like(added)
    ring = np.array([[0, 1], [2, 4], [4, 0]])
    added[0, 0, :] = True                # ring 0: one right, one wrong
    truth[0, 0, 0] = True
    added[1, 1, 1] = truth[1, 1, 1] = True   # ring 4: right
    added[2, 0, 0] = True                # ring 4: wrong
    truth[0, 1, :] = True                # not added: counted nowhere
    right, wrong = ring_counts.count_by_ring(added, truth, ring)
    assert right.tolist() == [1, 0, 0, 0, 1] and wrong.tolist() == [1, 0, 0, 0, 1]
