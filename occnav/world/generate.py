"""Procedural occlusion-prone worlds, deterministic in (family, seed).

Every family places start and goal on free ground about 16-20 m apart and keeps the robot radius
clear around them; `generate` then checks with the coarse 2.5D search of
`occnav.world.connectivity` that a drivable-or-flyable route joins them, and retries with the
sub-seeds [seed, 1], [seed, 2], ... if not. Heights are mixed on purpose: low walls, fences,
cars and bushes (<= ~1.7 m) are worth flying over, buildings, trucks, tall walls and canopies
are not flyable under the 2.6 m ceiling.

- wall-pillars: AGRNav's scene (20x20 m, a 1 m wall across x = 0, ~70 pillars).
- urban: a street with sidewalks, buildings with side streets (corners), parked cars and trucks
  that hide what stands in the lane behind them, poles, signs and fences.
- forest: trunks with canopies, bushes, hedges and fallen logs on grass patches.
- corridor: a maze of tall walls (dead ends hidden behind corners) with a few low, flyable walls.
- warehouse: rows of tall shelving racks with cross aisles, pallets and low crate stacks in the
  aisles, fenced bays. Not in any benchmark experiment: the synthetic dataset withholds it from
  training as its zero-shot test family, so Table II measures completion of an unseen layout
  while the navigation networks still train on all four benchmark families.
"""
from __future__ import annotations

import math
from typing import Callable

import numpy as np

from occnav.world.connectivity import route_exists
from occnav.world.spec import ROBOT_RADIUS_M, ObjectSpec, WorldSpec, footprint_blocked

FAMILIES = ("wall-pillars", "urban", "forest", "corridor", "warehouse")
# The families the benchmark experiments draw their worlds from (and the nav networks train on).
BENCHMARK_FAMILIES = FAMILIES[:4]
MAX_ATTEMPTS = 50


def _r(x: float, nd: int = 2) -> float:
    # generated files stay readable and round-trip exactly through YAML
    return float(round(float(x), nd))


def box(cls: str, x, y, z_bottom, sx, sy, sz, yaw: float = 0.0) -> ObjectSpec:
    """A box standing at z_bottom (most objects stand on the ground)."""
    return ObjectSpec("box", cls, (_r(x), _r(y), _r(z_bottom + sz / 2, 3)), size=(_r(sx), _r(sy), _r(sz, 3)),
                      yaw=_r(yaw, 3))


def cylinder(cls: str, x, y, z_bottom, radius, height) -> ObjectSpec:
    return ObjectSpec("cylinder", cls, (_r(x), _r(y), _r(z_bottom + height / 2, 3)),
                      radius=_r(radius, 3), height=_r(height, 3))


def sphere(cls: str, x, y, z, radius) -> ObjectSpec:
    return ObjectSpec("sphere", cls, (_r(x), _r(y), _r(z)), radius=_r(radius, 3))


def patch(cls: str, x, y, sx, sy, yaw: float = 0.0) -> ObjectSpec:
    """A ground-like slab (sidewalk, terrain): 0.05 m high, on the ground."""
    return box(cls, x, y, 0.0, sx, sy, 0.05, yaw)


def _keep_clear(objects: list[ObjectSpec], points, clear_m: float) -> list[ObjectSpec]:
    """Drop objects that block any of `points` within `clear_m`."""
    pts = np.asarray(points, dtype=np.float64)
    return [o for o in objects if not (o.blocks_footprint and o.contains_xy(pts, clear_m).any())]


def _overlaps(new: ObjectSpec, objects: list[ObjectSpec], gap_m: float) -> bool:
    """Whether `new`'s bounding rectangle comes within `gap_m` of a blocking object's."""
    lo, hi = new.aabb()
    for o in objects:
        if o.blocks_footprint:
            olo, ohi = o.aabb()
            if np.all(lo[:2] < ohi[:2] + gap_m) and np.all(olo[:2] < hi[:2] + gap_m):
                return True
    return False


# ---------------------------------------------------------------------------- families

def _wall_pillars(rng: np.random.Generator, n_pillars: int = 70) -> dict:
    start, goal = (-8.0, 0.0), (8.0, 0.0)
    objects = [box("building", 0.0, 0.0, 0.0, 0.2, 20.0, 1.0)]
    pillars: list[ObjectSpec] = []
    while len(pillars) < n_pillars:
        side = rng.uniform(0.8, 1.2)
        x, y = rng.uniform(-10 + side / 2, 10 - side / 2, size=2)
        # AGRNav keeps pillars >= 2 m from the start and the goal
        if min(math.dist((x, y), start), math.dist((x, y), goal)) < 2.0:
            continue
        pillars.append(box("pole", x, y, 0.0, side, side, rng.uniform(0.8, 1.25)))
    return dict(bounds=(-10.0, -10.0, 10.0, 10.0), start=start, goal=goal, objects=objects + pillars,
                ground="road", description="AGRNav scene: a 1 m wall across x = 0 and ~70 low pillars")


def _urban(rng: np.random.Generator) -> dict:
    half = 12.0
    road_w = rng.uniform(6.0, 7.5)
    walk_w = rng.uniform(1.5, 2.5)
    edge = road_w / 2
    start = (-10.0, _r(rng.uniform(-1.0, 1.0)))
    goal = (10.0, _r(rng.uniform(-1.0, 1.0)))
    cross_x = rng.uniform(-3.0, 3.0)  # a side street leaves the main road here
    cross_w = rng.uniform(4.0, 6.0)
    side = rng.choice([-1.0, 1.0])
    objs: list[ObjectSpec] = []
    for sgn in (-1.0, 1.0):
        objs.append(patch("sidewalk", 0.0, sgn * (edge + walk_w / 2), 2 * half, walk_w))
    # building blocks behind the sidewalks, interrupted by the side street (blind corners)
    y_in = edge + walk_w
    for sgn in (-1.0, 1.0):
        x = -half
        while x < half - 1.0:
            w = rng.uniform(3.0, 7.0)
            x1 = min(x + w, half)
            if sgn == side and x1 > cross_x - cross_w / 2 and x < cross_x + cross_w / 2:
                x1 = cross_x - cross_w / 2
                if x1 - x > 1.0:
                    depth = half - y_in
                    objs.append(box("building", (x + x1) / 2, sgn * (y_in + depth / 2), 0, x1 - x, depth,
                                    rng.uniform(4.0, 12.0)))
                x = cross_x + cross_w / 2
                continue
            depth = rng.uniform(3.0, half - y_in)
            objs.append(box("building", (x + x1) / 2, sgn * (y_in + depth / 2), 0, x1 - x, depth,
                            rng.uniform(4.0, 12.0)))
            x = x1 + rng.uniform(0.0, 1.5)  # narrow gaps between buildings
    # around the corner of the side street: a parked vehicle and a person, unseen from the road
    objs.append(box(str(rng.choice(["car", "other-vehicle"])), cross_x + rng.uniform(-1, 1),
                    side * (y_in + rng.uniform(1.5, 4.0)), 0, 1.8, 4.2, 1.5, rng.uniform(-0.2, 0.2)))
    objs.append(cylinder("person", cross_x + rng.uniform(-1.5, 1.5), side * (y_in + rng.uniform(4.5, 7.0)),
                         0, 0.3, 1.75))
    # parked cars and trucks along both curbs
    for sgn in (-1.0, 1.0):
        x = -half + rng.uniform(0.0, 3.0)
        while x < half - 4.0:
            if rng.random() < 0.25:
                length, width, height, cls = rng.uniform(6.0, 8.0), 2.5, rng.uniform(2.8, 3.5), "truck"
            else:
                length, width, height, cls = rng.uniform(3.8, 4.6), 1.8, rng.uniform(1.4, 1.6), "car"
            if rng.random() < 0.85:
                objs.append(box(cls, x + length / 2, sgn * (edge - width / 2 - 0.2), 0, length, width, height,
                                rng.uniform(-0.05, 0.05)))
            x += length + rng.uniform(0.5, 2.0)
    # in the lanes, hidden behind the parked ones: stopped vehicles, people, a low barrier
    n_lane, placed = int(rng.integers(2, 5)), 0
    for _ in range(20 * n_lane):
        if placed == n_lane:
            break
        x = rng.uniform(-6.0, 7.0)
        y = rng.uniform(-edge + 1.5, edge - 1.5)
        kind = rng.random()
        if kind < 0.35:
            new = box("car", x, y, 0, 4.2, 1.8, 1.5, rng.uniform(-0.3, 0.3))
        elif kind < 0.55:
            new = box("truck", x, y, 0, 7.0, 2.5, 3.2, rng.uniform(-0.2, 0.2))
        elif kind < 0.8:
            new = cylinder(str(rng.choice(["person", "bicyclist"])), x, y, 0, 0.3, 1.75)
        else:
            new = box("fence", x, y, 0, 0.15, rng.uniform(2.0, road_w * 0.7), rng.uniform(0.9, 1.3))
        if not _overlaps(new, objs, 0.5):
            objs.append(new)
            placed += 1
    # street furniture on the sidewalks
    for sgn in (-1.0, 1.0):
        for x in np.arange(-half + rng.uniform(1, 4), half - 1, rng.uniform(5.0, 8.0)):
            y = sgn * (edge + 0.4)
            objs.append(cylinder("pole", x, y, 0, 0.08, rng.uniform(4.0, 6.0)))
            if rng.random() < 0.4:
                objs.append(box("traffic-sign", x, y, 2.2, 0.05, 0.7, 0.7))
    # a fence along part of a sidewalk (a low wall to fly over or walk around)
    fx = rng.uniform(-8.0, 4.0)
    objs.append(box("fence", fx + 2.5, -side * (edge + walk_w - 0.15), 0, 5.0, 0.1, rng.uniform(1.0, 1.5)))
    objs = _keep_clear(objs, [start, goal], ROBOT_RADIUS_M + 1.0)
    return dict(bounds=(-half, -half, half, half), start=start, goal=goal, objects=objs, ground="road",
                description="street with sidewalks, buildings, a side street, parked and stopped vehicles")


def _forest(rng: np.random.Generator) -> dict:
    half = 12.0
    start = (-9.5, _r(rng.uniform(-2.0, 2.0)))
    goal = (9.5, _r(rng.uniform(-2.0, 2.0)))
    objs: list[ObjectSpec] = []
    for _ in range(int(rng.integers(6, 10))):  # grass patches (ground-like)
        objs.append(patch("terrain", rng.uniform(-half, half), rng.uniform(-half, half),
                          rng.uniform(3.0, 8.0), rng.uniform(3.0, 8.0), rng.uniform(0, math.pi)))
    for _ in range(int(rng.integers(35, 50))):  # trees: trunk + canopy
        x, y = rng.uniform(-half + 0.5, half - 0.5, size=2)
        r = rng.uniform(0.1, 0.3)
        if rng.random() < 0.3:  # young tree: low canopy, flyable just above
            h, cr = rng.uniform(0.8, 1.2), rng.uniform(0.4, 0.6)
        else:
            h, cr = rng.uniform(2.0, 4.5), rng.uniform(1.0, 2.0)
        objs.append(cylinder("trunk", x, y, 0, r, h))
        objs.append(sphere("vegetation", x, y, h + 0.6 * cr, cr))
    for _ in range(int(rng.integers(25, 40))):  # bushes: half sunk spheres, 0.4-1.4 m high
        rb = rng.uniform(0.4, 1.0)
        objs.append(sphere("vegetation", rng.uniform(-half, half), rng.uniform(-half, half),
                           rng.uniform(-0.3, 0.4) * rb, rb))
    for _ in range(int(rng.integers(2, 5))):  # hedges: long low walls that hide what is behind
        objs.append(box("vegetation", rng.uniform(-7, 7), rng.uniform(-half + 2, half - 2), 0,
                        rng.uniform(3.0, 7.0), rng.uniform(0.6, 1.0), rng.uniform(1.0, 1.8), rng.uniform(0, math.pi)))
    for _ in range(int(rng.integers(2, 6))):  # fallen logs
        objs.append(box("trunk", rng.uniform(-8, 8), rng.uniform(-half + 1, half - 1), 0,
                        rng.uniform(2.0, 5.0), 0.4, 0.4, rng.uniform(0, math.pi)))
    objs = _keep_clear(objs, [start, goal], ROBOT_RADIUS_M + 1.0)
    return dict(bounds=(-half, -half, half, half), start=start, goal=goal, objects=objs, ground="other-ground",
                description="trees with canopies, bushes, hedges and logs on grass patches")


def _maze_walls(rng: np.random.Generator, nx: int, ny: int) -> tuple[set, set]:
    """Randomised depth-first maze on nx x ny cells: the walls left standing (vertical, horizontal)."""
    # vertical wall (i, j) sits between cells (i, j) and (i + 1, j); horizontal (i, j) between (i, j), (i, j + 1)
    vert = {(i, j) for i in range(nx - 1) for j in range(ny)}
    horiz = {(i, j) for i in range(nx) for j in range(ny - 1)}
    seen = {(0, ny // 2)}
    stack = [(0, ny // 2)]
    while stack:
        i, j = stack[-1]
        nbrs = [(i + di, j + dj) for di, dj in ((1, 0), (-1, 0), (0, 1), (0, -1))
                if 0 <= i + di < nx and 0 <= j + dj < ny and (i + di, j + dj) not in seen]
        if not nbrs:
            stack.pop()
            continue
        a, b = nbrs[int(rng.integers(len(nbrs)))]
        if a != i:
            vert.discard((min(a, i), j))
        else:
            horiz.discard((i, min(b, j)))
        seen.add((a, b))
        stack.append((a, b))
    return vert, horiz


def _corridor(rng: np.random.Generator) -> dict:
    nx, ny, cell = 6, 6, 4.0
    half = nx * cell / 2
    vert, horiz = _maze_walls(rng, nx, ny)
    # open a few extra passages so that routes differ in length (loops), keep most dead ends
    for wall_set in (vert, horiz):
        for w in sorted(wall_set):
            if rng.random() < 0.06:
                wall_set.discard(w)
    objs: list[ObjectSpec] = []
    thick = 0.3

    def wall(x, y, sx, sy):
        # most walls are too tall to fly over; a few are low (fences) and invite a flight
        if rng.random() < 0.15:
            objs.append(box("fence", x, y, 0, sx, sy, rng.uniform(0.8, 1.4)))
        else:
            objs.append(box("building", x, y, 0, sx, sy, rng.uniform(2.8, 3.5)))

    for i, j in sorted(vert):
        wall(-half + (i + 1) * cell, -half + (j + 0.5) * cell, thick, cell + thick)
    for i, j in sorted(horiz):
        wall(-half + (i + 0.5) * cell, -half + (j + 1) * cell, cell + thick, thick)
    h_out = 3.5
    for sgn in (-1.0, 1.0):  # outer walls
        objs.append(box("building", sgn * (half - thick / 2), 0, 0, thick, 2 * half, h_out))
        objs.append(box("building", 0, sgn * (half - thick / 2), 0, 2 * half, thick, h_out))
    # crates standing in some corridors
    for _ in range(int(rng.integers(3, 7))):
        ci, cj = rng.integers(0, nx), rng.integers(0, ny)
        s = rng.uniform(0.5, 1.0)
        objs.append(box("other-vehicle", -half + (ci + rng.uniform(0.3, 0.7)) * cell,
                        -half + (cj + rng.uniform(0.3, 0.7)) * cell, 0, s, s, rng.uniform(0.5, 1.5)))
    jg = int(rng.integers(0, ny))
    start = (-half + cell / 2, -half + (ny // 2 + 0.5) * cell)
    goal = (half - cell / 2, -half + (jg + 0.5) * cell)
    objs = _keep_clear(objs, [start, goal], ROBOT_RADIUS_M + 0.5)
    return dict(bounds=(-half, -half, half, half), start=start, goal=goal, objects=objs, ground="road",
                description="maze of tall walls with dead ends hidden behind corners and a few low walls")


def _warehouse(rng: np.random.Generator) -> dict:
    half = 12.0
    objs: list[ObjectSpec] = []
    # racks run along x in rows; each row is cut by one or two cross aisles at random places,
    # so the way through is hidden behind the racks until the robot reaches the aisle
    n_rows = int(rng.integers(4, 6))
    ys = np.linspace(-half + 3.0, half - 3.0, n_rows)
    for y in ys:
        depth = rng.uniform(0.8, 1.2)
        cuts = sorted(rng.uniform(-half + 5.0, half - 5.0, size=int(rng.integers(1, 3))))
        x = -half + rng.uniform(3.0, 4.5)
        for c in [*cuts, half - rng.uniform(3.0, 4.5)]:
            x1 = c - rng.uniform(1.0, 1.6)
            if x1 - x > 1.0:
                objs.append(box("building", (x + x1) / 2, y, 0, x1 - x, depth, rng.uniform(2.8, 3.6)))
            x = c + rng.uniform(1.0, 1.6)
    # pallets and crate stacks in the aisles: low enough to fly over, wide enough to block
    for _ in range(int(rng.integers(8, 15))):
        s = rng.uniform(0.8, 1.3)
        objs.append(box("other-vehicle", rng.uniform(-half + 3.0, half - 3.0), rng.uniform(-half + 1.0, half - 1.0),
                        0, s, s, rng.uniform(0.4, 1.5), yaw=rng.uniform(0, np.pi / 2)))
    # a fenced bay against one side wall, and a few columns holding the roof
    bx = rng.uniform(-6.0, 6.0)
    sgn = rng.choice([-1.0, 1.0])
    objs.append(box("fence", bx, sgn * (half - 2.0), 0, rng.uniform(3.0, 6.0), 0.1, rng.uniform(1.0, 1.6)))
    for _ in range(int(rng.integers(4, 9))):
        objs.append(cylinder("pole", rng.uniform(-half + 2.0, half - 2.0), rng.uniform(-half + 1.0, half - 1.0),
                             0, 0.2, 3.5))
    for sgn in (-1.0, 1.0):  # the hall's walls
        objs.append(box("building", sgn * (half - 0.15), 0, 0, 0.3, 2 * half, 4.0))
        objs.append(box("building", 0, sgn * (half - 0.15), 0, 2 * half, 0.3, 4.0))
    # 18-20 m apart, as in the other families
    y0 = rng.uniform(-half + 2.0, half - 2.0)
    start = (-9.0, _r(y0))
    goal = (9.0, _r(float(np.clip(y0 + rng.uniform(-8.0, 8.0), -half + 2.0, half - 2.0))))
    objs = _keep_clear(objs, [start, goal], ROBOT_RADIUS_M + 0.5)
    return dict(bounds=(-half, -half, half, half), start=start, goal=goal, objects=objs, ground="parking",
                description="warehouse: rows of tall racks with hidden cross aisles, pallets, a fenced bay")


_BUILDERS: dict[str, Callable[..., dict]] = {
    "wall-pillars": _wall_pillars, "urban": _urban, "forest": _forest, "corridor": _corridor,
    "warehouse": _warehouse,
}


def generate(family: str, seed: int, **opts) -> WorldSpec:
    """A world of `family`, the same for the same (family, seed, opts); start and goal are free
    (robot radius) and joined by a drivable or flyable route. `opts` go to the family builder
    (e.g. `n_pillars` for wall-pillars)."""
    if family not in _BUILDERS:
        raise ValueError(f"unknown world family {family!r} (one of: {', '.join(FAMILIES)})")
    for attempt in range(MAX_ATTEMPTS):
        rng = np.random.default_rng(seed if attempt == 0 else [seed, attempt])
        d = _BUILDERS[family](rng, **opts)
        spec = WorldSpec(name=f"{family}-{seed}", bounds=tuple(float(b) for b in d["bounds"]),
                         start=tuple(float(v) for v in d["start"]), goal=tuple(float(v) for v in d["goal"]),
                         objects=tuple(d["objects"]), ground=d["ground"], description=d["description"],
                         family=family, seed=int(seed))
        free = not footprint_blocked(spec, [spec.start, spec.goal], ROBOT_RADIUS_M).any()
        if free and route_exists(spec):
            return spec
    raise RuntimeError(f"{family} seed {seed}: no connected world in {MAX_ATTEMPTS} attempts")
