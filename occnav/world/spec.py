"""World files: the YAML schema, its validation and 2D footprint queries (world frame, metres).

A world is a rectangle of flat ground at z = 0 (class `ground`) with static primitives on it:

    name: occluded-wall
    bounds: [-10, -10, 10, 10]      # x_min, y_min, x_max, y_max
    ground: road                     # optional, default road
    start: [-8.0, 0.0]
    goal: [8.0, 0.0]
    objects:
      - {shape: box, class: building, center: [0, 0, 0.5], size: [0.2, 20, 1.0], yaw: 0.0}
      - {shape: cylinder, class: trunk, center: [3, 2, 1.0], radius: 0.2, height: 2.0}
      - {shape: sphere, class: vegetation, center: [3, 2, 2.5], radius: 1.0}

Optional top-level fields: `description`, `family`, `seed` (set by the generators).

Decisions documented here because several parts rely on them:
- *Ground-like* objects: an object whose top is at most `GROUND_LIKE_TOP_M` (0.1 m) above the
  ground is a flat patch (sidewalk, terrain, parking): it relabels the ground but never blocks
  driving, so start/goal may lie on it and the connectivity check ignores it.
- *Blocking* a footprint point: the point (x, y) lies inside the object's horizontal extent
  (the box's rotated rectangle, the circle of a cylinder or sphere), and the object is not
  ground-like and its bottom is below `BODY_HEIGHT_M` (0.3 m, the robot's body height): a robot
  standing there would intersect it. Objects floating higher (canopies, signs) do not block.
  `validate` checks start and goal with the bare point; generators additionally keep
  `ROBOT_RADIUS_M` of clearance (see `footprint_blocked(..., margin_m=...)`).

Limits (`validate` rejects a world beyond them with one line naming the field), so that a world
the check accepts can also be built, voxelized and planned on:
- at most `MAX_OBJECTS` (2000) objects;
- bounds at most `MAX_EXTENT_M` (200 m) per side: the ground-truth grid is 0.2 m voxels over the
  bounds (1000 x 1000 x 16 at the limit; +-1e6 m would be petabytes);
- object sizes (box sizes, radii, heights) at most `MAX_SIZE_M` (100 m);
- every coordinate (bounds, start, goal, centres) within +-`MAX_COORD_M` (10 km), and every
  number finite: squares of 1e300 overflow Python floats.
Also errors: a key given twice in one mapping of the file (YAML would keep the last silently),
start equal to goal. An empty world (no objects) is allowed (see `worlds/empty.yaml`);
`world_warnings` says so, for `occnav world check` to print.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from occnav.errors import ConfigError
from occrwkv.configio import unique_key_loader, yaml_problem
from occrwkv.data.labels import CLASS_ID, CLASS_NAMES

SHAPES = ("box", "cylinder", "sphere")
OBJECT_CLASSES: tuple[str, ...] = CLASS_NAMES[1:]
ROBOT_RADIUS_M = 0.3
BODY_HEIGHT_M = 0.3
GROUND_LIKE_TOP_M = 0.1
MAX_OBJECTS = 2000
MAX_EXTENT_M = 200.0
MAX_SIZE_M = 100.0
MAX_COORD_M = 10_000.0

_TOP_KEYS = ("name", "bounds", "ground", "start", "goal", "objects", "description", "family", "seed")
_REQUIRED_TOP = ("name", "bounds", "start", "goal")
_SHAPE_KEYS = {
    "box": (("shape", "class", "center", "size"), ("yaw",)),
    "cylinder": (("shape", "class", "center", "radius", "height"), ()),
    "sphere": (("shape", "class", "center", "radius"), ()),
}


@dataclass(frozen=True)
class ObjectSpec:
    """One static primitive. `center` is the shape's centre; `size` is the box's full extent
    along its own axes (x, y after turning by `yaw` about z); cylinders stand upright."""

    shape: str
    class_name: str
    center: tuple[float, float, float]
    size: tuple[float, float, float] | None = None
    yaw: float = 0.0
    radius: float | None = None
    height: float | None = None

    @property
    def class_id(self) -> int:
        return CLASS_ID[self.class_name]

    @property
    def half_height(self) -> float:
        if self.shape == "box":
            return self.size[2] / 2
        if self.shape == "cylinder":
            return self.height / 2
        return self.radius

    @property
    def bottom_z(self) -> float:
        return self.center[2] - self.half_height

    @property
    def top_z(self) -> float:
        return self.center[2] + self.half_height

    @property
    def ground_like(self) -> bool:
        return self.top_z <= GROUND_LIKE_TOP_M

    @property
    def blocks_footprint(self) -> bool:
        return not self.ground_like and self.bottom_z < BODY_HEIGHT_M

    def horizontal_half_extent(self) -> tuple[float, float]:
        """Half sizes of the world-axis-aligned bounding rectangle."""
        if self.shape == "box":
            c, s = abs(math.cos(self.yaw)), abs(math.sin(self.yaw))
            hx, hy = self.size[0] / 2, self.size[1] / 2
            return c * hx + s * hy, s * hx + c * hy
        return self.radius, self.radius

    def aabb(self) -> tuple[np.ndarray, np.ndarray]:
        """World-axis-aligned bounding box (lo [3], hi [3])."""
        ex, ey = self.horizontal_half_extent()
        half = np.array([ex, ey, self.half_height])
        c = np.asarray(self.center, dtype=np.float64)
        return c - half, c + half

    def contains_xy(self, xy: np.ndarray, margin_m: float = 0.0) -> np.ndarray:
        """Which points [N, 2] lie within the horizontal extent grown by `margin_m`."""
        xy = np.atleast_2d(np.asarray(xy, dtype=np.float64))
        d = xy - np.asarray(self.center[:2])
        if self.shape == "box":
            c, s = math.cos(self.yaw), math.sin(self.yaw)
            lx, ly = c * d[:, 0] + s * d[:, 1], -s * d[:, 0] + c * d[:, 1]
            # distance to the rectangle, so that the margin rounds the corners like a disc would
            qx = np.maximum(np.abs(lx) - self.size[0] / 2, 0.0)
            qy = np.maximum(np.abs(ly) - self.size[1] / 2, 0.0)
            return qx * qx + qy * qy <= margin_m * margin_m
        return np.einsum("ij,ij->i", d, d) <= (self.radius + margin_m) ** 2

    def to_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {"shape": self.shape, "class": self.class_name, "center": list(self.center)}
        if self.shape == "box":
            out["size"] = list(self.size)
            if self.yaw:
                out["yaw"] = self.yaw
        elif self.shape == "cylinder":
            out.update(radius=self.radius, height=self.height)
        else:
            out["radius"] = self.radius
        return out


@dataclass(frozen=True)
class WorldSpec:
    name: str
    bounds: tuple[float, float, float, float]
    start: tuple[float, float]
    goal: tuple[float, float]
    objects: tuple[ObjectSpec, ...] = ()
    ground: str = "road"
    description: str = ""
    family: str | None = None
    seed: int | None = None
    # not part of equality/hash: where the spec came from, for error messages
    source: str | None = field(default=None, compare=False)

    @property
    def ground_id(self) -> int:
        return CLASS_ID[self.ground]

    def to_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {"name": self.name}
        if self.description:
            out["description"] = self.description
        if self.family is not None:
            out["family"] = self.family
        if self.seed is not None:
            out["seed"] = self.seed
        out.update(bounds=list(self.bounds), ground=self.ground, start=list(self.start),
                   goal=list(self.goal), objects=[o.to_dict() for o in self.objects])
        return out


def footprint_blocked(objects: tuple[ObjectSpec, ...] | WorldSpec, xy: np.ndarray,
                      margin_m: float = 0.0) -> np.ndarray:
    """Which ground points [N, 2] a robot (of radius `margin_m`) could not stand on."""
    if isinstance(objects, WorldSpec):
        objects = objects.objects
    xy = np.atleast_2d(np.asarray(xy, dtype=np.float64))
    blocked = np.zeros(len(xy), dtype=bool)
    for obj in objects:
        if obj.blocks_footprint:
            blocked |= obj.contains_xy(xy, margin_m)
    return blocked


def blocking_object(spec: WorldSpec, xy, margin_m: float = 0.0) -> int | None:
    """Index of the first object blocking the ground point `xy`, or None."""
    for i, obj in enumerate(spec.objects):
        if obj.blocks_footprint and obj.contains_xy(np.asarray(xy), margin_m)[0]:
            return i
    return None


# ---------------------------------------------------------------- parsing and validation

def _is_number(v: Any) -> bool:
    if not isinstance(v, (int, float)) or isinstance(v, bool):
        return False
    try:
        return math.isfinite(v)
    except OverflowError:  # an integer too large for a float
        return False


def _vector(file, fld: str, v: Any, n: int, limit: float = MAX_COORD_M) -> tuple[float, ...]:
    if not isinstance(v, (list, tuple)):
        raise ConfigError(file, fld, f"expected a list of {n} numbers, got {type(v).__name__} {v!r}")
    if len(v) != n:
        raise ConfigError(file, fld, f"expected {n} numbers, got {len(v)}")
    for x in v:
        if not _is_number(x):
            raise ConfigError(file, fld, f"expected numbers, got {x!r}")
    out = tuple(float(x) for x in v)
    _at_most(file, fld, out, limit)
    return out


def _number(file, fld: str, v: Any, limit: float = MAX_COORD_M, unit: str = " m") -> float:
    if not _is_number(v):
        raise ConfigError(file, fld, f"expected a number, got {v!r}")
    _at_most(file, fld, (float(v),), limit, unit)
    return float(v)


def _at_most(file, fld: str, values: tuple[float, ...], limit: float, unit: str = " m") -> None:
    """Finite numbers can still be too large to compute with (1e300 squared overflows)."""
    big = next((x for x in values if abs(x) > limit), None)
    if big is not None:
        raise ConfigError(file, fld, f"{big:g} is beyond the limit of +-{limit:g}{unit} (see occnav.world.spec)")


def _positive(file, fld: str, values: tuple[float, ...]) -> None:
    if any(x <= 0 for x in values):
        raise ConfigError(file, fld, f"must be positive, got {list(values) if len(values) > 1 else values[0]}")


def _class(file, fld: str, v: Any) -> str:
    if v not in OBJECT_CLASSES:
        raise ConfigError(file, fld, f"unknown class {v!r} (one of: {', '.join(OBJECT_CLASSES)})")
    return v


def _check_extent(file, bounds: tuple[float, ...]) -> None:
    """Cap the bounds: every grid over them (ground truth, map, planner) grows with the area."""
    for axis, lo, hi in (("x", bounds[0], bounds[2]), ("y", bounds[1], bounds[3])):
        if hi - lo > MAX_EXTENT_M:
            raise ConfigError(file, "bounds", f"{axis} extent {hi - lo:g} m is beyond the limit of "
                                              f"{MAX_EXTENT_M:g} m per side")


def world_warnings(spec: WorldSpec) -> list[str]:
    """Accepted but probably not what a user meant (printed by `occnav world check`)."""
    if not spec.objects:
        return ["no objects (nothing to perceive or avoid)"]
    return []


def _check_keys(file, where: str, d: dict, allowed, required) -> None:
    for k in d:
        if k not in allowed:
            fld = f"{where}.{k}" if where else str(k)
            raise ConfigError(file, fld, f"unknown key {k!r} (allowed: {', '.join(allowed)})")
    for k in required:
        if k not in d:
            fld = f"{where}.{k}" if where else k
            raise ConfigError(file, fld, "missing field")


def _parse_object(file, i: int, d: Any) -> ObjectSpec:
    where = f"objects[{i}]"
    if not isinstance(d, dict):
        raise ConfigError(file, where, f"expected a mapping, got {type(d).__name__}")
    if "shape" not in d:
        raise ConfigError(file, f"{where}.shape", "missing field")
    shape = d["shape"]
    if shape not in SHAPES:
        raise ConfigError(file, f"{where}.shape", f"unknown shape {shape!r} (one of: {', '.join(SHAPES)})")
    required, optional = _SHAPE_KEYS[shape]
    _check_keys(file, where, d, required + optional, required)
    cls = _class(file, f"{where}.class", d["class"])
    center = _vector(file, f"{where}.center", d["center"], 3)
    if shape == "box":
        size = _vector(file, f"{where}.size", d["size"], 3, MAX_SIZE_M)
        _positive(file, f"{where}.size", size)
        yaw = _number(file, f"{where}.yaw", d.get("yaw", 0.0), limit=1e6, unit=" rad")
        return ObjectSpec("box", cls, center, size=size, yaw=yaw)
    radius = _number(file, f"{where}.radius", d["radius"], MAX_SIZE_M)
    _positive(file, f"{where}.radius", (radius,))
    if shape == "cylinder":
        height = _number(file, f"{where}.height", d["height"], MAX_SIZE_M)
        _positive(file, f"{where}.height", (height,))
        return ObjectSpec("cylinder", cls, center, radius=radius, height=height)
    return ObjectSpec("sphere", cls, center, radius=radius)


def parse_world(data: Any, file: str | Path | None = None) -> WorldSpec:
    """Validate a YAML-loaded mapping and build the spec; raises ConfigError(file, field, msg)."""
    file = str(file) if file is not None else None
    if not isinstance(data, dict):
        raise ConfigError(file, None, f"a world file must be a mapping, got {type(data).__name__}")
    _check_keys(file, "", data, _TOP_KEYS, _REQUIRED_TOP)
    name = data["name"]
    if not isinstance(name, str) or not name:
        raise ConfigError(file, "name", f"expected a non-empty string, got {name!r}")
    bounds = _vector(file, "bounds", data["bounds"], 4)
    if not (bounds[0] < bounds[2] and bounds[1] < bounds[3]):
        raise ConfigError(file, "bounds", f"need x_min < x_max and y_min < y_max, got {list(bounds)}")
    _check_extent(file, bounds)
    ground = _class(file, "ground", data.get("ground", "road"))
    description = data.get("description", "")
    if not isinstance(description, str):
        raise ConfigError(file, "description", f"expected a string, got {description!r}")
    family = data.get("family")
    if family is not None and not isinstance(family, str):
        raise ConfigError(file, "family", f"expected a string, got {family!r}")
    seed = data.get("seed")
    if seed is not None and (not isinstance(seed, int) or isinstance(seed, bool)):
        raise ConfigError(file, "seed", f"expected an integer, got {seed!r}")
    raw_objects = data.get("objects") or []
    if not isinstance(raw_objects, list):
        raise ConfigError(file, "objects", f"expected a list, got {type(raw_objects).__name__}")
    if len(raw_objects) > MAX_OBJECTS:
        raise ConfigError(file, "objects", f"{len(raw_objects)} objects, more than the limit of {MAX_OBJECTS}")
    objects = tuple(_parse_object(file, i, d) for i, d in enumerate(raw_objects))
    spec = WorldSpec(name=name, bounds=bounds, start=_vector(file, "start", data["start"], 2),
                     goal=_vector(file, "goal", data["goal"], 2), objects=objects, ground=ground,
                     description=description, family=family, seed=seed, source=file)
    if math.dist(spec.start, spec.goal) < 1e-6:  # a trial would end before it starts
        raise ConfigError(file, "goal", f"equals the start {list(spec.start)}")
    for key in ("start", "goal"):
        x, y = getattr(spec, key)
        if not (bounds[0] <= x <= bounds[2] and bounds[1] <= y <= bounds[3]):
            raise ConfigError(file, key, f"({x}, {y}) lies outside the bounds {list(bounds)}")
        hit = blocking_object(spec, (x, y))
        if hit is not None:
            raise ConfigError(file, key, f"({x}, {y}) lies inside objects[{hit}] ({objects[hit].class_name} {objects[hit].shape})")
    return spec


# The project's one duplicate-key-refusing loader (occrwkv.configio); these names stay for callers.
UniqueKeyLoader, DuplicateKeyError = unique_key_loader()


def load_world(path: str | Path) -> WorldSpec:
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as err:
        raise ConfigError(str(path), None, f"cannot read: {err.strerror or err}") from None
    except UnicodeDecodeError:
        raise ConfigError(str(path), None, "not a UTF-8 text file") from None
    try:
        data = yaml.load(text, Loader=UniqueKeyLoader)  # noqa: S506 (a SafeLoader subclass)
    except DuplicateKeyError as err:
        raise ConfigError(str(path), str(err.key), f"duplicate key at line {err.mark.line + 1} "
                                                   "(YAML would keep the last one silently)") from None
    except yaml.YAMLError as err:
        raise ConfigError(str(path), None, yaml_problem(err)) from None
    return parse_world(data, path)


def dump_world(spec: WorldSpec) -> str:
    """YAML text with one flow-style line per object, like the hand-written worlds."""
    d = spec.to_dict()
    objects = d.pop("objects")
    text = yaml.safe_dump(d, sort_keys=False, default_flow_style=None, width=1 << 16)
    if not objects:
        return text + "objects: []\n"
    lines = [f"  - {yaml.safe_dump(o, sort_keys=False, default_flow_style=True, width=1 << 16).strip()}"
             for o in objects]
    return text + "objects:\n" + "\n".join(lines) + "\n"


def save_world(spec: WorldSpec, path: str | Path) -> None:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(dump_world(spec))
