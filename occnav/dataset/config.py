"""What a dataset is: its `DatasetConfig` (checked by `validate`, written by `config_dict`), the
world-seed rule, one `SequenceTask` per world and the `DatasetSummary` of a run."""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path

from occnav.errors import ConfigError
from occnav.grid import NAV_GRID, GridSpec

SPLITS = ("train", "val", "test")
# World seeds: (seed + 1) * SEED_STRIDE + SPLIT_OFFSET[split] + index, so the three splits use
# disjoint seed ranges for any seed and any count below SPLIT_SPAN, and every dataset world seed
# is >= SEED_STRIDE: benchmark and experiment worlds take seeds below it.
SEED_STRIDE = 1_000_000
SPLIT_SPAN = 300_000
SPLIT_OFFSET = {"train": 0, "val": SPLIT_SPAN, "test": 2 * SPLIT_SPAN}
DEFAULT_TEST_FAMILY = "warehouse"
# The supervised fraction is reported per band of horizontal distance from the sensor.
BAND_M = 5.0
LIDAR_PRESETS = ("vlp16", "hdl64")
# Size limits, checked before anything is planned or written: a few digits too many must fail
# with one line, not allocate the poses of a petabyte dataset. The SemanticKITTI layout numbers
# frames with six digits; a million frames of the nav grid are about 0.6 TB of labels alone.
MAX_FRAMES_PER_WORLD = 999_999
MAX_DATASET_FRAMES = 1_000_000


@dataclass(frozen=True)
class DatasetConfig:
    """Everything that determines a generated dataset (written to `DIR/dataset.yaml`)."""

    families: tuple[str, ...]
    worlds: int = 8                    # training worlds
    frames_per_world: int = 50
    seed: int = 0
    val_worlds: int | None = None      # None: max(1, worlds // 8)
    test_worlds: int | None = None     # None: as many as val worlds
    test_family: str = DEFAULT_TEST_FAMILY   # "none": no test split
    lidar: str = "vlp16"
    azimuth_steps: int | None = None   # rays per beam per revolution; None: the preset's (as trials)
    full_scan: bool = False            # False: cast only the half revolution facing the grid
    grid: GridSpec = NAV_GRID
    fly_fraction: float = 0.25         # frames flown although driving would be possible
    fly_altitude_m: tuple[float, float] = (0.5, 2.0)   # robot z above the column top
    max_robot_z_m: float = 2.3         # sensor <= 2.7 m: well inside the 3.1 m grid
    lateral_noise_m: float = 0.4       # pose offset across the route (std)
    heading_noise_rad: float = 0.35    # heading about the route direction (std)
    mount_z_m: float | None = None     # None: the LiDAR preset's mount height
    ray_step_m: float | None = None    # None: half a voxel
    goal_facing_fraction: float = 0.25 # start -> goal route frames heading at the goal
    # route scans between frames (`occnav.dataset.route_scans`): None = none, as before
    route_scan_spacing_m: float | None = None
    route_scan_h_res: int = 600        # the mapping LiDAR's azimuth steps of `experiments/table3.yaml`

    @property
    def n_val(self) -> int:
        return max(1, self.worlds // 8) if self.val_worlds is None else self.val_worlds

    @property
    def n_test(self) -> int:
        if self.test_family == "none":
            return 0
        return self.n_val if self.test_worlds is None else self.test_worlds

    @property
    def train_families(self) -> tuple[str, ...]:
        return tuple(f for f in self.families if f != self.test_family)


@dataclass(frozen=True)
class SequenceTask:
    name: str
    split: str
    family: str
    world_seed: int
    frames: int


@dataclass
class DatasetSummary:
    out: Path
    sequences: list[SequenceTask] = field(default_factory=list)
    frames: int = 0
    wall_s: float = 0.0
    # per BAND_M band of horizontal distance from the sensor: (supervised voxels, voxels)
    bands: list[tuple[int, int]] = field(default_factory=list)

    def supervised_fraction(self) -> list[tuple[float, float, float]]:
        """[(band start m, band end m, fraction of voxels with a known label)] over all frames."""
        return [(k * BAND_M, (k + 1) * BAND_M, sup / tot if tot else 1.0)
                for k, (sup, tot) in enumerate(self.bands)]

    @property
    def frames_per_s(self) -> float:
        return self.frames / self.wall_s if self.wall_s > 0 else 0.0


def validate(config: DatasetConfig) -> None:
    from occnav.world.generate import FAMILIES

    def bad(field_: str, msg: str):
        raise ConfigError(None, field_, msg)

    for f in config.families:
        if f not in FAMILIES:
            bad("families", f"unknown family {f!r} (known: {', '.join(FAMILIES)})")
    if config.test_family != "none" and config.test_family not in FAMILIES:
        bad("test_family", f"unknown family {config.test_family!r} (known: {', '.join(FAMILIES)}, none)")
    if not config.train_families:
        bad("families", f"no family left for training once the test family {config.test_family!r} is withheld")
    for name, value in (("worlds", config.worlds), ("frames_per_world", config.frames_per_world)):
        if value < 1:
            bad(name, f"must be at least 1, got {value}")
    for name, value in (("val_worlds", config.n_val), ("test_worlds", config.n_test)):
        if value < 0:
            bad(name, f"must be at least 0, got {value}")
    if max(config.worlds, config.n_val, config.n_test) >= SPLIT_SPAN:
        bad("worlds", f"at most {SPLIT_SPAN - 1} worlds per split")
    if config.frames_per_world > MAX_FRAMES_PER_WORLD:
        bad("frames_per_world", f"at most {MAX_FRAMES_PER_WORLD} (six-digit frame numbers), "
                                f"got {config.frames_per_world}")
    total = (config.worlds + config.n_val + config.n_test) * config.frames_per_world
    if total > MAX_DATASET_FRAMES:
        nx, ny, nz = config.grid.dims
        tb = total * (nx * ny * nz * 2.25) / 1e12  # uint16 labels + two packed bit grids per frame
        bad("frames_per_world", f"the planned dataset has {total} frames ({config.worlds + config.n_val + config.n_test}"
                                f" worlds x {config.frames_per_world}, about {tb:.3g} TB of labels); "
                                f"at most {MAX_DATASET_FRAMES} frames in all")
    if config.seed < 0:
        bad("seed", "must be non-negative")
    if config.lidar not in LIDAR_PRESETS:
        bad("lidar", f"unknown preset {config.lidar!r} (known: {', '.join(LIDAR_PRESETS)})")
    if config.azimuth_steps is not None and config.azimuth_steps < 8:
        bad("azimuth_steps", "must be at least 8")
    if config.route_scan_spacing_m is not None and not config.route_scan_spacing_m > 0:
        bad("route_scan_spacing_m", f"must be positive (or left out for no route scans), got {config.route_scan_spacing_m}")
    if config.route_scan_h_res < 8:
        bad("route_scan_h_res", "must be at least 8")
    for name in ("fly_fraction", "goal_facing_fraction"):
        if not 0.0 <= getattr(config, name) <= 1.0:
            bad(name, "must be in [0, 1]")


def config_dict(config: DatasetConfig) -> dict:
    """The config as plain YAML types (`dataset.yaml` and each sequence's `generation.yaml`)."""
    d = dataclasses.asdict(config)
    d["families"] = list(config.families)
    d["fly_altitude_m"] = list(config.fly_altitude_m)
    d["grid"] = {"lims": [list(map(float, l)) for l in config.grid.lims], "voxel_m": float(config.grid.voxel_m),
                 "dims": list(config.grid.dims)}
    d["val_worlds"], d["test_worlds"] = config.n_val, config.n_test
    return d
