"""Model configurations: grid geometry, channel widths, loss weights, ablation switches.

One `ModelConfig` serves all three models (OccRWKV, SCONet, LMSCNet): the baselines use only
the geometry and the class frequencies. Presets: `paper` (SemanticKITTI's grid and the authors'
widths), `nav` (the simulator's local grid, widths cut to run in real time on a 2-core CPU)
and `tiny` (tests). YAML files map onto the dataclasses field by field (`load_config`).

Quirks of the authors' code (reference notes 1.12) and what we do:
- `use_ln0`: every RWKV block was built with layer_id 0, so it normalises its input with an extra
  LayerNorm before the residual stream. Kept (True) in all presets: faithful, and harmless.
- `build_unused_up_rwkv`: the authors instantiate four decoder RWKV blocks that `forward` never
  calls (4.7 M parameters). True for `paper` only, to reproduce the 37.9 M they log; they get no
  gradient and change no output.
- `fine_offset_fix`: the 0.1 m point-feature grid computed voxel centres with the 0.2 m pitch, so
  that offset feature was wrong. Fixed (True) in all presets since we train from scratch; False
  reproduces the bug.
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from .configio import load_dataclass, read_yaml
from .errors import OccRWKVError


class ModelConfigError(OccRWKVError, ValueError):
    """A bad model config; `str()` is one line naming the file and the field."""

    def __init__(self, file: str | None, field_name: str | None, message: str):
        super().__init__(file, field_name, message)


CLASS_WEIGHTINGS = ("log", "inv_sqrt")


def _round8(c: float) -> int:
    return max(8, int(round(c / 8.0)) * 8)


@dataclass(frozen=True)
class Widths:
    """Channel widths of OccRWKV, defaults = the authors' code (reference notes 1.3 to 1.5)."""

    vfe_hidden: int = 16                      # per-scale VFE width; the VFE output is sem_in[0]
    sem_in: tuple[int, int, int] = (32, 64, 128)     # SFE widths = SGFE reduce widths, stages 1..3
    sem_out: tuple[int, int, int] = (64, 128, 256)   # SGFE outputs = branch BEV widths
    com: tuple[int, int, int] = (16, 32, 64)         # completion 3D conv widths, 1:2 .. 1:8
    unet: tuple[int, int, int, int, int] = (64, 128, 256, 512, 512)  # inc, down1..down4
    up: tuple[int, int, int, int] = (512, 256, 128, 128)             # up1..up4
    sem_aux_hidden: int = 64

    def scaled(self, factor: float) -> "Widths":
        if factor == 1.0:
            return self
        s = lambda t: tuple(_round8(c * factor) for c in t)  # noqa: E731
        return Widths(
            vfe_hidden=_round8(self.vfe_hidden * factor), sem_in=s(self.sem_in),
            sem_out=s(self.sem_out), com=s(self.com), unet=s(self.unet), up=s(self.up),
            sem_aux_hidden=_round8(self.sem_aux_hidden * factor),
        )


@dataclass(frozen=True)
class ModelConfig:
    name: str = "custom"
    lims: tuple[tuple[float, float], tuple[float, float], tuple[float, float]] = (
        (0.0, 51.2), (-25.6, 25.6), (-2.0, 4.4))
    sizes: tuple[int, int, int] = (256, 256, 32)  # X, Y, Z voxels, each divisible by 8
    voxel_m: float = 0.2
    num_classes: int = 20
    widths: Widths = field(default_factory=Widths)
    width_factor: float = 1.0
    # Voxel counts per class 0..19 (completion) and point counts per class 1..19 (semantics);
    # loss weights from them per `class_weighting`. None: uniform weights (compute them with
    # occrwkv.losses.class_frequencies from the training data and store them here).
    sc_class_freq: tuple[float, ...] | None = None
    ss_class_freq: tuple[float, ...] | None = None
    # "log": 1 / ln(count), the authors' (near-uniform: ~2x between the commonest and the
    # rarest class); "inv_sqrt": sqrt(max count / count), capped at 25 (see losses.class_weights)
    class_weighting: str = "log"
    use_sem_rwkv: bool = True
    use_geo_rwkv: bool = True
    use_bev_rwkv: bool = True
    build_unused_up_rwkv: bool = False
    fine_offset_fix: bool = True
    use_ln0: bool = True
    dropout: float = 0.5

    @property
    def w(self) -> Widths:
        """The widths actually built (`widths` scaled by `width_factor`)."""
        return self.widths.scaled(self.width_factor)

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    def replace(self, **changes: Any) -> "ModelConfig":
        return dataclasses.replace(self, **changes)

    def validate(self, file: str | None = None) -> "ModelConfig":
        for a, ((lo, hi), n) in enumerate(zip(self.lims, self.sizes)):
            if n <= 0 or n % 8:
                raise ModelConfigError(file, f"sizes[{a}]", f"{n} must be a positive multiple of 8")
            if not hi > lo:
                raise ModelConfigError(file, f"lims[{a}]", f"max {hi} must exceed min {lo}")
            if not math.isclose((hi - lo) / n, self.voxel_m, rel_tol=1e-4):
                raise ModelConfigError(file, f"lims[{a}]",
                                       f"extent {hi - lo:g} m / {n} voxels != voxel_m {self.voxel_m:g}")
        if self.num_classes != 20:
            raise ModelConfigError(file, "num_classes", "must be 20 (SemanticKITTI learning ids)")
        if self.sc_class_freq is not None and len(self.sc_class_freq) != self.num_classes:
            raise ModelConfigError(file, "sc_class_freq", f"needs {self.num_classes} counts")
        if self.ss_class_freq is not None and len(self.ss_class_freq) != self.num_classes - 1:
            raise ModelConfigError(file, "ss_class_freq", f"needs {self.num_classes - 1} counts")
        if not self.width_factor > 0:
            raise ModelConfigError(file, "width_factor", "must be > 0")
        if self.class_weighting not in CLASS_WEIGHTINGS:
            raise ModelConfigError(file, "class_weighting", f"{self.class_weighting!r} is not one of {', '.join(CLASS_WEIGHTINGS)}")
        if not 0.0 <= self.dropout < 1.0:
            raise ModelConfigError(file, "dropout", "must be in [0, 1)")
        return self


PAPER = ModelConfig(name="paper", build_unused_up_rwkv=True).validate()
# nav: the authors' topology with widths cut (about 1/8, thinner still at full resolution,
# where the 128 x 128 maps and the 3D convs cost the most) to run in real time on 2 CPU cores.
# Trained for a few CPU epochs rather than the authors' 80 GPU epochs, so two training choices
# differ from `paper`: dropout 0.1 (0.5 on the head's 8 input channels zeroes half of them) and
# inv_sqrt class weights (with the authors' near-uniform 1/ln weights the short run collapsed
# to ground + empty: val recall 25 %, every object class at IoU 0).
NAV = ModelConfig(
    name="nav", lims=((0.0, 25.6), (-12.8, 12.8), (-0.1, 3.1)), sizes=(128, 128, 16),
    widths=Widths(vfe_hidden=8, sem_in=(8, 8, 16), sem_out=(8, 16, 32), com=(4, 8, 8),
                  unet=(8, 16, 32, 64, 64), up=(64, 32, 16, 8), sem_aux_hidden=16),
    dropout=0.1, class_weighting="inv_sqrt",
).validate()
TINY = ModelConfig(
    name="tiny", lims=((0.0, 6.4), (-3.2, 3.2), (-0.1, 1.5)), sizes=(32, 32, 8),
    width_factor=0.125, dropout=0.0,
).validate()
PRESETS: dict[str, ModelConfig] = {c.name: c for c in (PAPER, NAV, TINY)}


def config_from_dict(d: dict[str, Any], file: str | None = None) -> ModelConfig:
    """Map a plain dict (YAML, a checkpoint) onto ModelConfig; unknown keys and wrong types
    are errors naming the field (`occrwkv.configio.load_dataclass`).

    A `base: paper|nav|tiny` key starts from that preset; a partial `widths` mapping changes
    only the widths it names.
    """
    if not isinstance(d, dict):
        raise ModelConfigError(file, None, "a model config must be a mapping")
    d = dict(d)
    base = d.pop("base", None)
    if base is not None and (not isinstance(base, str) or base not in PRESETS):
        raise ModelConfigError(file, "base", f"unknown preset {base!r} (one of {sorted(PRESETS)})")
    names = {f.name for f in dataclasses.fields(ModelConfig)}
    for k in d:
        if k not in names:
            raise ModelConfigError(file, k, f"unknown field (known: {', '.join(sorted(names))})")
    cfg = load_dataclass(ModelConfig, d, file, error=ModelConfigError, coerce=True,
                         base=PRESETS[base] if base else ModelConfig())
    return cfg.validate(file)


def load_config(path: str | Path) -> ModelConfig:
    p = Path(path)
    return config_from_dict(read_yaml(p, ModelConfigError) or {}, str(p))


def resolve_config(config: "str | Path | ModelConfig | dict | None") -> ModelConfig:
    """A preset name, a ModelConfig, a dict or a YAML path -> ModelConfig."""
    if config is None:
        return NAV
    if isinstance(config, ModelConfig):
        return config.validate()
    if isinstance(config, dict):
        return config_from_dict(config)
    s = str(config)
    if s in PRESETS:
        return PRESETS[s]
    if s.endswith((".yaml", ".yml")) or Path(s).exists():
        return load_config(s)
    raise ModelConfigError(None, "config", f"unknown config {s!r}: a preset ({', '.join(PRESETS)}) or a YAML path")
