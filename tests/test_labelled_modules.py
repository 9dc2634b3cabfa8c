"""`occrwkv@label`: one sweep runs several checkpoints of a network module side by side (the
ablated OccRWKV variants of `experiments/table4_nav.yaml`), each with its own rows."""
import pytest

from occnav.bench import Experiment, check_perception, load_experiment, run_bench
from occnav.errors import ConfigError
from occnav.perception import REGISTRY, is_labelled, parse_name
from test_bench import EMPTY, TINY  # the sweep tests' small world and fast trial


def test_a_label_names_the_same_module():
    assert parse_name("occrwkv@no-sem-rwkv") == ("occrwkv", {})
    assert is_labelled("occrwkv@no-sem-rwkv") and not is_labelled("occrwkv")
    assert not is_labelled("oracle:recall=0.5") and not is_labelled("my.mod@x:Class")
    assert parse_name("my.mod@x:Class") == ("my.mod@x:Class", {})


@pytest.mark.parametrize("name,why", [
    ("oracle@x", "only a network module"),
    ("none@x", "only a network module"),
    ("occrwkv@a b", "a label after @"),
    ("occrwkv@", "a label after @"),
    ("occrwkv@x:recall=1", "takes no parameters"),
])
def test_bad_labels_are_one_line(name, why):
    with pytest.raises(ConfigError, match=why) as info:
        parse_name(name)
    assert "\n" not in str(info.value)


def test_a_labelled_module_must_be_given_its_checkpoint(tmp_path):
    f = tmp_path / "e.yaml"
    f.write_text("worlds: {families: {wall-pillars: [3]}}\nperception: [none, occrwkv, occrwkv@copy]\n")
    with pytest.raises(ConfigError) as info:
        check_perception(load_experiment(f))
    assert info.value.field == "checkpoints.occrwkv@copy"
    shipped = REGISTRY["occrwkv"].checkpoint
    f.write_text("worlds: {families: {wall-pillars: [3]}}\nperception: [none, occrwkv, occrwkv@copy]\n"
                 f"checkpoints: {{occrwkv@copy: {shipped}}}\n")
    check_perception(load_experiment(f))


def test_labelled_rows_are_their_own_and_equal_for_the_same_weights(tmp_path):
    world = tmp_path / "empty.yaml"
    world.write_text(EMPTY)
    shipped = str(REGISTRY["occrwkv"].checkpoint)
    exp = Experiment(name="t", worlds=(str(world),), perception=("occrwkv", "occrwkv@same"),
                     checkpoints=(("occrwkv@same", shipped),), trial=TINY)
    rows = {r["perception"]: r for r in run_bench(exp, tmp_path / "run", workers=0, progress=False)}
    a, b = rows["occrwkv"], rows["occrwkv@same"]
    assert a["success"] and b["success"] and a["key"] != b["key"]
    assert (a["movement_time_s"], a["energy_j"], a["replans"]) == (b["movement_time_s"], b["energy_j"], b["replans"])
    assert "occrwkv@same" in (tmp_path / "run" / "table.md").read_text()


def test_a_single_trial_of_a_labelled_module_needs_its_checkpoint():
    from occnav.perception import make_module

    with pytest.raises(ConfigError, match="labelled variant"):
        make_module("occrwkv@x")
