"""experiments/ring_counts.py: the gate's added voxels, right and wrong, by distance ring."""
import importlib.util
from pathlib import Path

spec = importlib.util.spec_from_file_location(
    "ring_counts", Path(__file__).resolve().parents[1] / "experiments" / "ring_counts.py")
ring_counts = importlib.util.module_from_spec(spec)
spec.loader.exec_module(ring_counts)


def test_the_table_gives_each_rings_counts_and_shares():
    rows = [{"threshold": 0.7, "ring": 1, "tp": 1, "fp": 3, "precision": 0.25},
            {"threshold": 0.7, "ring": 0, "tp": 3, "fp": 1, "precision": 0.75},
            {"threshold": 0.7, "ring": None, "tp": 4, "fp": 4, "precision": 0.5}]
    lines = ring_counts.format_counts(rows).splitlines()
    assert lines[1].split() == ["0-1", "3", "1", "0.7500", "0.750", "0.250"]
    assert lines[2].split() == ["1-2", "1", "3", "0.2500", "0.250", "0.750"]
    assert lines[3].split() == ["all", "4", "4", "0.5000"]


def test_the_class_table_gives_each_class_its_cells_and_limit():
    rows = [{"class": 1, "ring": 0, "tp": 3, "fp": 1, "precision": 0.75},
            {"class": 15, "ring": 1, "tp": 1, "fp": 3, "precision": 0.25}]
    lines = ring_counts.format_class_counts(rows, {1: 8.0, 15: 0.0}).splitlines()
    assert lines[1].split() == ["car", "4", "/", "0.750", "-", "-", "-", "-", "8"]
    assert lines[2].split() == ["vegetation", "-", "4", "/", "0.250", "-", "-", "-", "0"]
