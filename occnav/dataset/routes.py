"""Ground-truth routes for sampling poses: the route map over the world grid's columns (by the
drive / fly rules of `occnav.world.connectivity`) and Dijkstra shortest and random routes on it:
exact, deterministic and independent of the OMPL planner's time budget."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra

from occnav.dataset.config import DatasetConfig


@dataclass
class RouteMap:
    """2D maps over the world grid's columns (world-aligned, cell (i, j) centre at xy)."""

    origin_xy: np.ndarray   # min corner of cell (0, 0)
    cell_m: float
    drive_ok: np.ndarray    # bool [X, Y]: the robot (inflated) fits on the ground
    top_m: np.ndarray       # float [X, Y]: highest obstacle surface within the safe radius
    top_route_m: np.ndarray # float [X, Y]: the same within the robot radius
    fly_ok: np.ndarray      # bool [X, Y]: everything within the robot radius can be flown over
    passable: np.ndarray    # bool [X, Y]: driven or flown over on a route
    drive_safe: np.ndarray  # bool [X, Y]: drivable with a voxel of margin (for pose offsets)
    fly_safe: np.ndarray    # bool [X, Y]: flyable with a voxel of margin

    def cell(self, xy) -> tuple[int, int]:
        ij = np.floor((np.asarray(xy, dtype=float) - self.origin_xy) / self.cell_m).astype(int)
        ij = np.clip(ij, 0, np.array(self.drive_ok.shape) - 1)
        return int(ij[0]), int(ij[1])

    def center(self, ij) -> np.ndarray:
        return self.origin_xy + (np.asarray(ij, dtype=float) + 0.5) * self.cell_m


def route_map(spec, config: DatasetConfig) -> RouteMap:
    """Drivable / flyable columns by the rules of `occnav.world.connectivity` (the generators
    guarantee a route on them): drivable when no obstacle below DRIVE_CLEAR_M lies within the
    robot radius, flyable when the tallest obstacle within it leaves clearance under the ceiling."""
    from occnav.world import connectivity as C

    cols = C.world_columns(spec, voxel_m=config.grid.voxel_m)
    v = cols.voxel_m
    # Routes use the generator's rule (so they exist); poses off the route keep one more voxel
    # of margin, since a centre-labelled voxel hides up to half a voxel of its object.
    d_route, d_safe = C.disc_footprint(C.ROBOT_RADIUS_M, v), C.disc_footprint(C.ROBOT_RADIUS_M + v, v)
    drive_ok = C.drivable_columns(cols.low, d_route)
    top_route = C.top_within(cols.top_m, d_route)
    fly_ok = C.flyable(top_route)
    top_safe = C.top_within(cols.top_m, d_safe)
    drive_safe = C.drivable_columns(cols.low, d_safe)
    return RouteMap(cols.origin_xy, v, drive_ok, top_safe, top_route, fly_ok, drive_ok | fly_ok,
                    drive_safe, C.flyable(top_safe))


def _nearest(mask: np.ndarray, ij: tuple[int, int]) -> tuple[int, int]:
    if mask[ij]:
        return ij
    cand = np.argwhere(mask)
    if len(cand) == 0:
        return ij
    k = int(np.argmin(((cand - np.array(ij)) ** 2).sum(axis=1)))
    return int(cand[k, 0]), int(cand[k, 1])


def _route_graph(rmap: RouteMap, fly_cost: float):
    """The 8-connected graph over passable cells (csr), weighted by step length and cell cost."""
    nx, ny = rmap.passable.shape
    # driving close to obstacles costs double, so routes keep to the middle of passages
    cost = np.where(rmap.drive_safe, 1.0, np.where(rmap.drive_ok, 2.0, fly_cost))
    ids = np.arange(nx * ny).reshape(nx, ny)
    rows, cols, w = [], [], []
    for di, dj in ((1, 0), (0, 1), (1, 1), (1, -1)):
        a = (slice(max(0, -di), nx - max(0, di)), slice(max(0, -dj), ny - max(0, dj)))
        b = (slice(a[0].start + di, a[0].stop + di), slice(a[1].start + dj, a[1].stop + dj))
        ok = rmap.passable[a] & rmap.passable[b]
        step = np.hypot(di, dj) * 0.5 * (cost[a] + cost[b])
        rows.append(ids[a][ok]); cols.append(ids[b][ok]); w.append(step[ok])
    rows, cols, w = np.concatenate(rows), np.concatenate(cols), np.concatenate(w)
    return coo_matrix((w, (rows, cols)), shape=(nx * ny, nx * ny)).tocsr(), ids


def shortest_route(rmap: RouteMap, start_xy, goal_xy, fly_cost: float = 10.0) -> np.ndarray | None:
    """[N, 2] world xy of the cheapest 8-connected cell path (None if there is none); flown
    cells cost `fly_cost` times a driven one.

    A ground-truth route for sampling poses: Dijkstra on the columns, deterministic and
    independent of the OMPL planner's time budget.
    """
    ny = rmap.passable.shape[1]
    graph, ids = _route_graph(rmap, fly_cost)
    s = _nearest(rmap.passable, rmap.cell(start_xy))
    g = _nearest(rmap.passable, rmap.cell(goal_xy))
    _, pred = dijkstra(graph, directed=False, indices=ids[s], return_predecessors=True)
    node, path = ids[g], []
    if pred[node] < 0 and node != ids[s]:
        return None
    while node >= 0:
        path.append(node)
        node = pred[node]
    path = np.array(path[::-1])
    return rmap.center(np.stack([path // ny, path % ny], axis=1))


def random_route(rmap: RouteMap, rng: np.random.Generator, min_len_m: float = 8.0) -> np.ndarray | None:
    """The shortest route between two random drivable cells at least `min_len_m` apart (20 tries)."""
    cand = np.argwhere(rmap.drive_ok)
    if len(cand) < 2:
        return None
    for _ in range(20):
        a, b = cand[rng.integers(len(cand), size=2)]
        if np.hypot(*(a - b)) * rmap.cell_m >= min_len_m:
            route = shortest_route(rmap, rmap.center(a), rmap.center(b))
            if route is not None:
                return route
    return None
