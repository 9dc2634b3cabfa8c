"""Robot poses of a sequence: the start facing the goal, then poses sampled along the start ->
goal route and a random route (driving, and flying for a fraction of them)."""
from __future__ import annotations

import numpy as np

from occnav.dataset.config import DatasetConfig
from occnav.dataset.routes import RouteMap, random_route, route_map, shortest_route


def arc_lengths(route: np.ndarray) -> np.ndarray:
    """[M] arc length of each vertex of a route [M, 2] from its start."""
    seg = np.hypot(*np.diff(route, axis=0).T) if len(route) > 1 else np.zeros(0)
    return np.concatenate([[0.0], np.cumsum(seg)])


def route_point(route: np.ndarray, s: np.ndarray, arc: float) -> tuple[np.ndarray, np.ndarray]:
    """(xy at arc length `arc`, the route's direction there: the chord from 1 m before to 1 m after)."""
    def at(a):
        return np.array([np.interp(a, s, route[:, 0]), np.interp(a, s, route[:, 1])])
    return at(arc), at(arc + 1.0) - at(arc - 1.0)


def flight_z(rmap: RouteMap, ij, alt: float, config: DatasetConfig) -> float:
    """Robot z flying `alt` above the column `ij`'s obstacles: at least the connectivity rules'
    clearance, at most `max_robot_z_m`."""
    from occnav.world import connectivity as C

    top = float(rmap.top_m[ij] if rmap.fly_safe[ij] else rmap.top_route_m[ij])
    return float(min(max(top + alt, top + C.FLY_CLEARANCE_M), config.max_robot_z_m))


def sample_poses(rmap: RouteMap, routes: list[np.ndarray], counts: list[int], config: DatasetConfig,
                 rng: np.random.Generator, goals: list | None = None, arcs: list | None = None) -> np.ndarray:
    """[K, 4] robot poses (x, y, z, yaw) along the routes: stratified in arc length, offset
    across the route, heading along it with noise (or, for a `goal_facing_fraction` of the poses
    of a route with a goal in `goals`, towards that goal); flying where the route flies and for a
    `fly_fraction` of the rest. `arcs`, if given, receives each route's arc lengths of its poses
    (ascending), where route scans (`occnav.dataset.route_scans`) place the poses before them."""
    out = []
    lo, hi = config.fly_altitude_m
    goals = goals if goals is not None else [None] * len(routes)
    for route, k, goal in zip(routes, counts, goals):
        if k == 0:
            if arcs is not None:
                arcs.append(np.zeros(0))
            continue
        s = arc_lengths(route)
        length = s[-1]
        s_k = (np.arange(k) + rng.random(k)) / k * length
        if arcs is not None:
            arcs.append(s_k)
        for sk in s_k:
            p, d = route_point(route, s, sk)
            heading = float(np.arctan2(d[1], d[0])) if np.hypot(*d) > 1e-6 else float(rng.uniform(-np.pi, np.pi))
            if goal is not None and rng.random() < config.goal_facing_fraction:
                to_goal = np.asarray(goal, dtype=float) - p
                if np.hypot(*to_goal) > 1.0:
                    heading = float(np.arctan2(to_goal[1], to_goal[0]))
            normal = np.array([-np.sin(heading), np.cos(heading)])
            q = p + normal * rng.normal(0.0, config.lateral_noise_m)
            yaw = heading + rng.normal(0.0, config.heading_noise_rad)
            fly = rng.random() < config.fly_fraction
            alt = rng.uniform(lo, hi)
            ok = rmap.fly_safe if fly else rmap.drive_safe
            if not ok[rmap.cell(q)]:
                q = p
            if not rmap.passable[rmap.cell(q)]:   # a diagonal step's corner: take its vertex
                q = route[int(np.argmin(np.hypot(*(route - p).T)))]
            ij = rmap.cell(q)
            if fly and not rmap.fly_safe[ij]:    # under a canopy, say: drive
                fly = False
            fly = fly or not rmap.drive_ok[ij]   # the route flies here
            z = flight_z(rmap, ij, alt, config) if fly else 0.0
            out.append((q[0], q[1], z, float(np.arctan2(np.sin(yaw), np.cos(yaw)))))
    return np.array(out, dtype=np.float64).reshape(-1, 4)


def frame_layout(frames: int, extra_route: bool) -> tuple[int, int, int]:
    """(start frames, start -> goal route frames, random route frames) of a sequence, in
    that order. `occrwkv.data.accumulate.synthetic_chains` restates it (tested)."""
    # the trial's first plan is made at the start, facing the goal (the heading a trial starts with)
    n_start = 1 if frames >= 4 else 0
    rest = frames - n_start
    n_main = rest if not extra_route else int(np.ceil(rest * 0.6))
    return n_start, n_main, rest - n_main


def sequence_poses(spec, config: DatasetConfig, frames: int, rng: np.random.Generator,
                   chains: list | None = None) -> np.ndarray:
    """[K, 4] robot poses: most along the start -> goal route, the rest along a random route.
    `chains`, if given, receives one (route [M, 2], arc lengths of its frames, frame indices)
    per route, in frame order (the start frame, at arc 0, opens the first)."""
    rmap = route_map(spec, config)
    main = shortest_route(rmap, spec.start, spec.goal)
    # the generators guarantee a route; without one, stay at the start (never inside a wall)
    routes = [main if main is not None else np.array([spec.start, spec.start], dtype=float)]
    extra = random_route(rmap, rng) if frames >= 4 else None
    if extra is not None:
        routes.append(extra)
    n_start, n_main, n_extra = frame_layout(frames, extra is not None)
    arcs: list = []
    poses = sample_poses(rmap, routes, [n_main, n_extra], config, rng, goals=[spec.goal, None], arcs=arcs)
    if chains is not None:
        first = n_start
        for i, (route, s_k) in enumerate(zip(routes, arcs)):
            lead = n_start if i == 0 else 0          # the start frame heads the main route's chain
            s_all = np.concatenate([np.zeros(lead), s_k])
            chains.append((route, s_all, np.arange(first - lead, first + len(s_k))))
            first += len(s_k)
    if n_start:
        yaw0 = float(np.arctan2(spec.goal[1] - spec.start[1], spec.goal[0] - spec.start[0]))
        yaw0 += float(rng.normal(0.0, 0.1))
        poses = np.concatenate([[[spec.start[0], spec.start[1], 0.0, yaw0]], poses])
    return poses
