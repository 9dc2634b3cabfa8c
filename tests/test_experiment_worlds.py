"""Which worlds decide and which test: the benchmark, the held-out worlds and the navigation
validation worlds must never share a world, and none of them may be a training world."""
from pathlib import Path

from occnav.bench import load_experiment
from occnav.dataset import SEED_STRIDE, DatasetConfig
from occnav.dataset.splits import plan_sequences

EXP = Path(__file__).resolve().parents[1] / "experiments"
# the dataset the shipped checkpoints were trained on (README: `occnav dataset ...`)
SHIPPED_DATASET = DatasetConfig(families=("wall-pillars", "urban", "forest", "corridor", "warehouse"),
                                worlds=256, frames_per_world=14, val_worlds=32, test_worlds=16, seed=0)


def worlds(name: str) -> set[str]:
    return set(load_experiment(EXP / f"{name}.yaml").worlds)


def test_benchmark_heldout_and_validation_worlds_are_disjoint():
    bench = worlds("table3") | worlds("table3_full") | worlds("benefit_vs_iou")
    held, val = worlds("table3_heldout"), worlds("nav_val") | worlds("nav_val2") | worlds("nav_val3")
    assert worlds("table3") <= worlds("table3_full") and worlds("benefit_vs_iou") == worlds("table3")
    assert not bench & held and not bench & val and not held & val
    for w in bench | held:
        assert int(w.rsplit(":", 1)[1]) < SEED_STRIDE, w     # below every dataset world seed


def test_navigation_validation_worlds_are_the_datasets_validation_worlds():
    seqs = plan_sequences(SHIPPED_DATASET)
    val = {f"{s.family}:{s.world_seed}" for s in seqs if s.split == "val"}
    train = {f"{s.family}:{s.world_seed}" for s in seqs if s.split == "train"}
    for name, n in (("nav_val", 8), ("nav_val2", 8), ("nav_val3", 16)):
        assert worlds(name) <= val and not worlds(name) & train
        assert len(worlds(name)) == n
    assert not worlds("nav_val") & worlds("nav_val2") and not (worlds("nav_val") | worlds("nav_val2")) & worlds("nav_val3")
    assert worlds("nav_val") | worlds("nav_val2") | worlds("nav_val3") == val      # all 32, each once


def test_validation_worlds_run_the_benchmarks_trial():
    assert load_experiment(EXP / "nav_val.yaml").trial == load_experiment(EXP / "table3.yaml").trial
    assert load_experiment(EXP / "nav_val2.yaml").trial == load_experiment(EXP / "table3.yaml").trial
    assert load_experiment(EXP / "nav_val3.yaml").trial == load_experiment(EXP / "table3.yaml").trial
    assert load_experiment(EXP / "table3_heldout.yaml").trial == load_experiment(EXP / "table3.yaml").trial
