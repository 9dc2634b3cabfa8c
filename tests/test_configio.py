"""The one YAML-to-dataclass loader, TrainConfig, and the one error family mapped in cli.py."""
from __future__ import annotations

import pickle
from dataclasses import dataclass, field

import pytest

from occnav.errors import ConfigError, OccNavError
from occrwkv.configio import check_types, load_dataclass
from occrwkv.errors import OccRWKVError


@dataclass(frozen=True)
class Inner:
    k: int = 1
    xs: tuple[float, ...] = (0.5,)


@dataclass(frozen=True)
class Outer:
    name: str = "a"
    flag: bool = False
    n: int | None = None
    x: float = 1.0
    pair: tuple[int, int] = (1, 2)
    inner: Inner = field(default_factory=Inner)

    def __post_init__(self):
        if self.x < 0:
            raise ConfigError(None, "outer.x", "must be >= 0")


def _load(data, **kw):
    return load_dataclass(Outer, data, "f.yaml", "outer", error=ConfigError, **kw)


def test_loader_converts_lists_nested_mappings_and_keeps_yaml_integers_unless_asked():
    o = _load({"name": "b", "n": 3, "x": 2, "pair": [3, 4], "inner": {"xs": [1, 2.5]}})
    assert o == Outer(name="b", n=3, x=2, pair=(3, 4), inner=Inner(xs=(1, 2.5)))
    assert type(o.x) is int and type(_load({"x": 2}, coerce=True).x) is float
    assert _load({"inner": None}).inner == Inner() and _load(None) == Outer()
    base = Outer(name="z", inner=Inner(k=7))
    assert _load({"inner": {"xs": [3]}}, base=base) == Outer(name="z", inner=Inner(k=7, xs=(3,)))


@pytest.mark.parametrize("data,where,words", [
    ({"bogus": 1}, "outer.bogus", "unknown field"),
    ({"name": 5}, "outer.name", "expected a string"),
    ({"flag": "yes"}, "outer.flag", "expected true or false"),
    ({"n": 1.5}, "outer.n", "expected an integer or null"),
    ({"n": True}, "outer.n", "expected an integer or null"),
    ({"x": "far"}, "outer.x", "expected a number"),
    ({"pair": [1]}, "outer.pair", "expected a list of 2 items"),
    ({"pair": [1, "b"]}, "outer.pair[1]", "expected an integer"),
    ({"inner": 3}, "outer.inner", "expected a mapping"),
    ({"inner": {"k": "x"}}, "outer.inner.k", "expected an integer"),
    ({"inner": {"zz": 1}}, "outer.inner.zz", "unknown field"),
    ({"inner": {"xs": [1, None]}}, "outer.inner.xs[1]", "expected a number"),
    ({"x": -1}, "outer.x", "must be >= 0"),            # the dataclass's own check, file added
])
def test_loader_names_file_and_field(data, where, words):
    with pytest.raises(ConfigError) as info:
        _load(data)
    err = info.value
    assert (err.file, err.field) == ("f.yaml", where) and words in err.message, str(err)
    assert str(err).startswith(f"f.yaml: {where}: ") and "\n" not in str(err)


def test_check_types_and_unknown_message_and_a_foreign_error_class():
    check_types(Outer(), "outer", ConfigError)
    with pytest.raises(ConfigError, match=r"^outer\.n: expected an integer or null, got 'x'$"):
        check_types(Outer(n="x"), "outer", ConfigError)
    with pytest.raises(OccRWKVError, match="f.yaml: wings: unknown key"):
        load_dataclass(Outer, {"wings": 1}, "f.yaml", unknown="unknown key")


def test_errors_are_one_family_per_package_and_survive_pickling():
    from occrwkv.checkpoint import CheckpointError
    from occrwkv.config import ModelConfigError
    from occrwkv.data.io import SSCDataError
    from occrwkv.device import DeviceError
    from occrwkv.train import TrainConfigError, TrainingDiverged, TrainingSetupError
    from planners.api import PlannerError

    errors = [CheckpointError("a.pt", "bad"), ModelConfigError("m.yaml", "sizes", "odd"),
              SSCDataError("d", "split", "empty"), DeviceError("no CUDA", "--device"),
              TrainingDiverged("loss is nan"), TrainingSetupError("no frames"),
              TrainConfigError("t.yaml", "lr", "must be > 0")]
    lines = ["a.pt: bad", "m.yaml: sizes: odd", "d: split: empty", "--device: no CUDA", "loss is nan",
             "no frames", "t.yaml: lr: must be > 0"]
    for err, line in zip(errors, lines):
        assert isinstance(err, OccRWKVError) and str(err) == line
        back = pickle.loads(pickle.dumps(err))
        assert type(back) is type(err) and str(back) == line and back.field == err.field
    assert isinstance(errors[0], ValueError) and isinstance(errors[3], ValueError)  # as before
    c = pickle.loads(pickle.dumps(ConfigError("w.yaml", "bounds", "too big")))
    assert isinstance(c, OccNavError) and (c.file, c.field, str(c)) == ("w.yaml", "bounds", "w.yaml: bounds: too big")
    p = PlannerError("unknown planner 'x'", "planner")
    assert isinstance(p, ValueError) and p.file is None and str(p) == "planner: unknown planner 'x'"
    assert str(pickle.loads(pickle.dumps(p))) == str(p)


def test_planner_requests_fail_with_a_planner_error():
    import numpy as np

    from planners.api import ModeCosts, PlannerError, PlanRequest

    costs = ModeCosts(1.0, 10.0, 5.0, 50.0, 20.0)
    with pytest.raises(PlannerError, match="unknown planner 'magic'"):
        PlanRequest(np.zeros((4, 4, 4), np.int8), (0, 0, 0), 0.2, (0, 0, 0), (1, 1, 0), costs, planner="magic")
    with pytest.raises(PlannerError, match="unknown_policy"):
        PlanRequest(np.zeros((4, 4, 4), np.int8), (0, 0, 0), 0.2, (0, 0, 0), (1, 1, 0), costs, unknown_policy="maybe")


def test_train_config_validates_and_loads_yaml(tmp_path):
    from occrwkv.train import TrainConfig, TrainConfigError, _train_config

    assert TrainConfig().epochs == 1
    f = tmp_path / "t.yaml"
    f.write_text("epochs: 3\nlr: 1\nmax_steps: 5\n")
    tc = TrainConfig.from_yaml(f)
    assert (tc.epochs, tc.lr, tc.max_steps) == (3, 1.0, 5)
    f.write_text("epochs: 3\nbatchsize: 2\n")
    with pytest.raises(TrainConfigError, match=r"t\.yaml: batchsize: unknown field"):
        TrainConfig.from_yaml(f)
    with pytest.raises(TrainConfigError, match="log: unknown logger"):
        TrainConfig(log="tensorboard")
    with pytest.raises(TrainConfigError, match="batch_size: must be >= 1"):
        TrainConfig(batch_size=0)
    # the older keyword call: keywords replace the fields of the config (or of the defaults)
    assert _train_config(None, {"epochs": 2, "seed": 1}) == TrainConfig(epochs=2, seed=1)
    assert _train_config(TrainConfig(lr=0.5), {"epochs": 2}) == TrainConfig(lr=0.5, epochs=2)
    with pytest.raises(TypeError, match="unexpected keyword argument 'epoch'"):
        _train_config(None, {"epoch": 2})


def test_train_command_reads_a_config_file_and_flags_override_it(tmp_path):
    from occnav.cli import build_parser
    from occnav.commands.train import train_config_of

    f = tmp_path / "t.yaml"
    f.write_text("epochs: 3\nbatch_size: 4\nval_frames: 10\n")
    base = ["train", "--data", "d", "--out", "o"]
    parse = build_parser().parse_args
    assert train_config_of(parse(base)).epochs == 80                       # the command's default
    tc = train_config_of(parse(base + ["--config-file", str(f), "--batch-size", "1"]))
    assert (tc.epochs, tc.batch_size, tc.val_frames, tc.resume) == (3, 1, 10, False)
    with pytest.raises(ConfigError, match="--epochs: must be >= 1"):
        train_config_of(parse(base + ["--epochs", "0"]))


def test_cli_maps_every_family_to_one_line_and_exit_2(tmp_path, capsys, monkeypatch):
    from occnav import cli
    from occrwkv.train import TrainingDiverged

    f = tmp_path / "t.yaml"
    f.write_text("epochs: x\n")
    assert cli.main(["train", "--data", str(tmp_path), "--out", str(tmp_path / "o"), "--config-file", str(f)]) == 2
    assert capsys.readouterr().err.strip() == f"occnav train: error: {f}: epochs: expected an integer, got 'x'"
    assert cli.main(["train", "--data", str(tmp_path), "--out", str(tmp_path / "o"), "--device", "tpu"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("occnav train: error: --device: ") and "\n" not in err

    def diverge(*a, **k):
        raise TrainingDiverged("loss is nan at epoch 1, step 1")

    monkeypatch.setattr("occrwkv.train.train", diverge)
    assert cli.main(["train", "--data", str(tmp_path), "--out", str(tmp_path / "o")]) == 2
    assert capsys.readouterr().err.strip() == "occnav train: error: loss is nan at epoch 1, step 1"
