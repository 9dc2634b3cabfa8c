"""experiments/clear_ground.py: which unseen columns a network calls clear, and how often rightly."""
import importlib.util
from pathlib import Path

import numpy as np

spec = importlib.util.spec_from_file_location(
    "clear_ground", Path(__file__).resolve().parents[1] / "experiments" / "clear_ground.py")
clear_ground = importlib.util.module_from_spec(spec)
spec.loader.exec_module(clear_ground)


def test_clear_counts_score_unseen_labelled_columns_by_the_bands_worst_voxel():
    shape = (4, 1, 12)
    p = np.zeros(shape)
    truth = np.zeros(shape, bool)
    occ = np.zeros(shape, bool)
    labelled = np.ones(shape, bool)
    p[1, 0, 5] = 0.5                  # column 1: one unsure voxel in the band -> not predicted clear
    truth[2, 0, 3] = True             # column 2: predicted clear (p 0 everywhere) but an obstacle stands there
    occ[3, 0, 2] = True               # column 3: the input saw its band: not counted
    p[0, 0, 10] = 0.9                 # column 0: an unsure voxel above the band does not matter
    labelled[1, 0, 0] = False         # unlabelled below the band does not matter either
    ring = np.zeros((4, 1), int)
    out = clear_ground.clear_counts(p, truth, occ, labelled, ring, n_rings=1, qs=(0.1, 0.6))
    # columns 0, 1, 2 counted; 0 and 1 truly clear; at q 0.1: 0 and 2 predicted clear, 0 rightly;
    # at q 0.6 all three predicted clear, 0 and 1 rightly
    assert out[0].tolist() == [3, 2, 2, 1, 3, 2]
    labelled[2, 0, 4] = False         # a band not fully labelled is left out
    out = clear_ground.clear_counts(p, truth, occ, labelled, ring, n_rings=1, qs=(0.1,))
    assert out[0].tolist() == [2, 2, 1, 1]
