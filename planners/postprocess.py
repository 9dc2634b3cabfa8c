"""Post-processing of a real path: energy-aware shortcutting, smoothing, timing.

Every step keeps each segment valid on the `InflatedGrid` (half-voxel checks) and never
increases the energy of `planners.energy`:
- `snap_to_ground`: heights within the snap band become exactly ground_z (when valid).
- `shortcut`: greedy, from each vertex jump to the farthest later vertex whose straight
  segment is valid and costs no more than the sub-path it replaces.
- `reprofile`: keeps the horizontal route and rebuilds the heights (drive where the
  ground layer is free, vertical take-off / level flight / vertical landing over blocked
  stretches), when that is valid and cheaper.
- `tighten_transitions`: a take-off (ground -> air) or landing moves its ground point
  horizontally towards the air point as far as validity allows, so flight starts where
  the obstacle is, not where the random tree happened to leave the ground.
- `lower_air_vertices`: each air vertex tries the ground, then lower heights.
- `smooth`: vertices move half-way to their neighbours' midpoint when that is valid and
  not more expensive (a cheap Laplacian smoothing).
- `guard_landings` (only with a landing map, `PlanRequest.landing_guard_m`): a landing whose
  descent is not clear on that map moves to the cheapest nearby point it can descend to
  vertically; the only step that may cost energy, and the last.
`time_parametrize` then gives trapezoidal velocity profiles: the path is cut into runs
of one mode without sharp turns (> `TURN_STOP_DEG`); the robot is at rest at run ends
and accelerates / cruises / decelerates along each run within the mode's limits. Air
segments cap the speed so that the vertical rate stays <= climb_rate_mps. Phase
boundaries are inserted as waypoints so that every segment has constant acceleration:
`speeds_mps[i]` is the speed at waypoint i and a segment's time is 2 L / (v_i + v_{i+1}).
"""
from __future__ import annotations

import math

import numpy as np

from planners.api import ModeCosts, ModeLimits
from planners.energy import path_modes, segment_energy, segment_mode
from planners.grid import InflatedGrid

TURN_STOP_DEG = 30.0


def _e(a, b, grid: InflatedGrid, c: ModeCosts) -> float:
    return segment_energy(a, b, segment_mode(a[2], b[2], grid.ground_z, grid.snap_m), c)


def _sub_energy(w, i, j, grid, c) -> float:
    return sum(_e(w[k], w[k + 1], grid, c) for k in range(i, j))


def snap_to_ground(w: np.ndarray, grid: InflatedGrid) -> np.ndarray:
    w = w.copy()
    near = (w[:, 2] <= grid.ground_z + grid.snap_m) & (w[:, 2] != grid.ground_z)
    for k in np.flatnonzero(near):
        old = w[k].copy()
        w[k, 2] = grid.ground_z
        if not _neighbours_ok(w, k, grid):
            w[k] = old
    return w


def _neighbours_ok(w, k, grid) -> bool:
    return (k == 0 or grid.segment_valid(w[k - 1], w[k])) and (k == len(w) - 1 or grid.segment_valid(w[k], w[k + 1]))


def shortcut(w: np.ndarray, grid: InflatedGrid, c: ModeCosts) -> np.ndarray:
    out = [0]
    i, n = 0, len(w)
    cum = np.r_[0.0, np.cumsum([_e(w[k], w[k + 1], grid, c) for k in range(n - 1)])].tolist()
    while i < n - 1:
        nxt = i + 1
        for j in range(n - 1, i + 1, -1):
            if _e(w[i], w[j], grid, c) <= cum[j] - cum[i] + 1e-9 and grid.segment_valid(w[i], w[j]):
                nxt = j
                break
        out.append(nxt)
        i = nxt
    return w[out]


def tighten_transitions(w: np.ndarray, grid: InflatedGrid, c: ModeCosts) -> np.ndarray:
    w = w.copy()
    g = grid.ground_z
    for k in range(len(w) - 1):
        for ground_k, air_k in ((k, k + 1), (k + 1, k)):
            a, b = w[ground_k], w[air_k]
            if not (grid.on_ground(a[2]) and not grid.on_ground(b[2])):
                continue
            other = ground_k - 1 if ground_k < air_k else ground_k + 1
            if other < 0 or other >= len(w) or not grid.on_ground(w[other][2]):
                continue
            base = w[other]
            target = np.array([b[0], b[1], g])
            d = np.linalg.norm(target - a)
            if d < 1e-6:
                continue
            before = _e(base, a, grid, c) + _e(a, b, grid, c)
            # candidates from closest to the air point back towards the old ground point
            for t in np.linspace(1.0, 0.0, int(d / grid.voxel_m) + 2)[:-1]:
                cand = a + t * (target - a)
                seg_ok = grid.segment_valid(base, cand) and grid.segment_valid(cand, b)
                if seg_ok and _e(base, cand, grid, c) + _e(cand, b, grid, c) <= before + 1e-9:
                    w[ground_k] = cand
                    break
    return w


def lower_air_vertices(w: np.ndarray, grid: InflatedGrid, c: ModeCosts) -> np.ndarray:
    w = w.copy()
    g = grid.ground_z
    for k in range(1, len(w) - 1):
        if grid.on_ground(w[k, 2]):
            continue
        before = _e(w[k - 1], w[k], grid, c) + _e(w[k], w[k + 1], grid, c)
        old = w[k].copy()
        for z in [g] + list(np.arange(g + grid.voxel_m, old[2], grid.voxel_m)):
            w[k, 2] = z
            if _e(w[k - 1], w[k], grid, c) + _e(w[k], w[k + 1], grid, c) <= before + 1e-9 and _neighbours_ok(w, k, grid):
                break
            w[k] = old
    return w


def smooth(w: np.ndarray, grid: InflatedGrid, c: ModeCosts, passes: int = 2) -> np.ndarray:
    w = w.copy()
    for _ in range(passes):
        for k in range(1, len(w) - 1):
            old = w[k].copy()
            before = _e(w[k - 1], old, grid, c) + _e(old, w[k + 1], grid, c)
            cand = 0.5 * old + 0.25 * (w[k - 1] + w[k + 1])
            if grid.on_ground(old[2]):
                cand[2] = grid.ground_z
            w[k] = cand
            if not (_e(w[k - 1], cand, grid, c) + _e(cand, w[k + 1], grid, c) <= before + 1e-9
                    and _neighbours_ok(w, k, grid)):
                w[k] = old
    return w


def _lowest_flight_z(grid: InflatedGrid, xy: np.ndarray) -> np.ndarray:
    """[M] lowest valid bottom height above the ground at each (x, y) (inf: none)."""
    X, Y, Z = grid.shape
    idx = np.floor((xy - grid.origin[:2]) / grid.voxel_m).astype(np.int64)
    i, j = np.clip(idx[:, 0], 0, X - 1), np.clip(idx[:, 1], 0, Y - 1)
    layer_z = grid.origin[2] + np.arange(Z) * grid.voxel_m + 1e-6
    allowed = (layer_z > grid.ground_z + grid.snap_m) & (layer_z <= grid.ceiling_z)
    ok = grid.air_ok[i, j] & allowed[None, :]
    first = np.argmax(ok, axis=1)
    z = layer_z[first]
    z[~ok.any(axis=1)] = np.inf
    return z


def _drop_collinear(w: np.ndarray) -> np.ndarray:
    if len(w) < 3:
        return w
    d = np.diff(w, axis=0)
    u, v = d[:-1], d[1:]
    nu, nv = np.linalg.norm(u, axis=1), np.linalg.norm(v, axis=1)
    straight = (np.linalg.norm(np.cross(u, v), axis=1) < 1e-9 * np.maximum(nu * nv, 1e-12)) \
        & (np.einsum("ij,ij->i", u, v) > 0)
    # a vertex between two collinear neighbours can go; its neighbours stay, so no chain breaks
    return w[np.r_[True, ~straight, True]]


def reprofile(w: np.ndarray, grid: InflatedGrid, c: ModeCosts) -> np.ndarray:
    """Keep the horizontal route, rebuild the heights: drive wherever the ground layer is
    free, and over each blocked stretch take off vertically, fly level at the lowest
    height that clears it, land vertically. Returned only if valid and cheaper."""
    cand = reprofiled(w, grid, c)
    if cand is not None and _sub_energy(cand, 0, len(cand) - 1, grid, c) < _sub_energy(w, 0, len(w) - 1, grid, c) - 1e-9 \
            and grid.path_valid(cand).all():
        return cand
    return w


def densify_xy(w: np.ndarray, step: float) -> tuple[np.ndarray, np.ndarray]:
    """[M, 2] points along the horizontal route every <= step, and which are vertices."""
    xy = [w[0, :2]]
    corner = [True]
    for a, b in zip(w[:-1, :2], w[1:, :2]):
        n = max(int(np.ceil(np.linalg.norm(b - a) / step)), 1)
        t = np.arange(1, n + 1)[:, None] / n
        xy.extend(a + t * (b - a))
        corner.extend([False] * (n - 1) + [True])
    return np.array(xy), np.array(corner)


def reprofiled(w: np.ndarray, grid: InflatedGrid, c: ModeCosts) -> np.ndarray | None:
    """The height profile of `reprofile` for w's horizontal route (None: not possible);
    neither validity nor energy checked."""
    if not (grid.on_ground(w[0, 2]) and grid.on_ground(w[-1, 2])):
        return None
    g = grid.ground_z
    xy, corner = densify_xy(w, 0.5 * grid.voxel_m)
    ground = grid.is_valid(np.column_stack([xy, np.full(len(xy), g)]))
    if ground.all():
        cand = np.column_stack([xy[corner], np.full(corner.sum(), g)])
    else:
        if not (ground[0] and ground[-1]):
            return None
        seg_len = np.r_[0.0, np.linalg.norm(np.diff(xy, axis=0), axis=1)]
        runs, k = [], 0
        while k < len(xy):
            if ground[k]:
                k += 1
                continue
            e = k
            while not ground[e + 1]:
                e += 1
            runs.append([k, e])
            k = e + 1
        merged = [runs[0]]
        for r in runs[1:]:
            gap = seg_len[merged[-1][1] + 1:r[0] + 1].sum()
            if c.fly_j_per_m * gap < c.drive_j_per_m * gap + c.takeoff_j + c.landing_j:
                merged[-1][1] = r[1]
            else:
                merged.append(r)
        hmin = _lowest_flight_z(grid, xy)
        z = np.full(len(xy), g)
        fly = np.zeros(len(xy), bool)
        for a, b in merged:
            h = float(hmin[a - 1:b + 2].max())
            if not np.isfinite(h):
                return None
            z[a - 1:b + 2] = h
            fly[a - 1:b + 2] = True
        pts = []
        for k in range(len(xy)):
            takeoff = fly[k] and (k == 0 or not fly[k - 1])
            landing = fly[k] and (k == len(xy) - 1 or not fly[k + 1])
            if takeoff:
                pts.append((xy[k, 0], xy[k, 1], g))
            if corner[k] or takeoff or landing:
                pts.append((xy[k, 0], xy[k, 1], z[k]))
            if landing:
                pts.append((xy[k, 0], xy[k, 1], g))
        cand = np.array(pts)
    return _drop_collinear(drop_duplicates(cand))


def drop_duplicates(w: np.ndarray) -> np.ndarray:
    keep = np.ones(len(w), bool)
    keep[1:] = np.linalg.norm(np.diff(w, axis=0), axis=1) > 1e-6
    return w[keep]


LANDING_SEARCH_M = 2.0   # how far from a refused landing point the nearest clear one is looked for
LANDING_BEARINGS = 16


def guard_landings(w: np.ndarray, grid: InflatedGrid, landing, c: ModeCosts, observed=None) -> np.ndarray:
    """Each landing whose descent is not valid on `landing` (a map with `segment_valid`) moves
    to a point q from which a vertical descent is: level flight from the top of the descent to
    above q, down, then drive to where the path goes on. The descent is the whole run of
    vertices falling to the ground vertex b (the profile puts several in one column), not only
    its last segment, which holds the body below half a metre. q is the cheapest such point on
    the nearest ring around b that has one (half-voxel rings up to `LANDING_SEARCH_M`), else the
    first along the ground stretch after b; left as it was when neither exists. `observed` (a
    stricter map, or None): a descent it refuses first looks for q on its rings, then along the
    stretch, and only then is `landing` asked."""
    w = np.asarray(w, dtype=np.float64)
    k = 0
    while k < len(w) - 1:
        if grid.on_ground(w[k][2]) or not grid.on_ground(w[k + 1][2]):
            k += 1
            continue
        top = k
        while top > 0 and not grid.on_ground(w[top - 1][2]) and w[top - 1][2] > w[top][2] + 1e-9:
            top -= 1
        a, descent = w[top], w[top:k + 2]
        e = k + 1
        while e + 1 < len(w) and grid.on_ground(w[e + 1][2]):
            e += 1
        stretch = w[k + 1:e + 1]
        # the observed map is the stricter one: a descent it takes, the guarded map takes too
        if observed is not None and _descent_valid(descent, observed):
            k += 1
            continue
        new = None if observed is None else _moved_landing(a, stretch, grid, observed, c)
        if new is None:
            if _descent_valid(descent, landing):
                k += 1
                continue
            new = _moved_landing(a, stretch, grid, landing, c)
        if new is None:
            k += 1
            continue
        w = drop_duplicates(np.vstack([w[:top + 1], new, w[e + 1:]]))
        k = top + 2      # past the new landing (above q -> q)
    return w


def _descent_valid(descent: np.ndarray, landing) -> bool:
    return all(landing.segment_valid(descent[i], descent[i + 1]) for i in range(len(descent) - 1))


def _moved_landing(a, stretch, grid: InflatedGrid, landing, c: ModeCosts):
    """A descent valid on `landing` near b, else along the stretch (None: neither)."""
    new = _landing_near(a, stretch, grid, landing, c)
    return _landing_along(a, stretch, grid, landing) if new is None else new


def _landing_near(a, stretch, grid: InflatedGrid, landing, c: ModeCosts):
    """[above q, q, (b,) rest of stretch] for the cheapest valid q on the nearest ring around b."""
    b = stretch[0]
    nxt = stretch[1] if len(stretch) > 1 else None
    ang = np.arange(LANDING_BEARINGS) * (2 * np.pi / LANDING_BEARINGS)
    for r in np.arange(0.5 * grid.voxel_m, LANDING_SEARCH_M + 1e-9, 0.5 * grid.voxel_m):
        best, best_e = None, math.inf
        for th in ang:
            q = np.array([b[0] + r * math.cos(th), b[1] + r * math.sin(th), b[2]])
            above = np.array([q[0], q[1], a[2]])
            if not (grid.segment_valid(a, above) and landing.segment_valid(above, q)):
                continue
            # drive on to the stretch's next vertex, or back through b when that is blocked
            if nxt is not None and grid.segment_valid(q, nxt):
                via = [nxt]
            elif grid.segment_valid(q, b):
                via = [b] if nxt is None else [b, nxt]
            else:
                continue
            cand = np.vstack([a, above, q, *via])
            e = _sub_energy(cand, 0, len(cand) - 1, grid, c)
            if e < best_e:
                best, best_e = np.vstack([above, q, *via, stretch[2:]]), e
        if best is not None:
            return best
    return None


def _landing_along(a, stretch, grid: InflatedGrid, landing):
    """[above q, q, rest of stretch] for the first valid landing point q after stretch[0]."""
    for s in range(len(stretch) - 1):
        p0, p1 = stretch[s], stretch[s + 1]
        n = max(int(np.ceil(np.linalg.norm(p1 - p0) / (0.5 * grid.voxel_m))), 1)
        for t in np.arange(1, n + 1) / n:
            q = p0 + t * (p1 - p0)
            above = np.array([q[0], q[1], a[2]])
            if grid.segment_valid(a, above) and landing.segment_valid(above, q) \
                    and (t == 1.0 or grid.segment_valid(q, p1)):
                return np.vstack([above, q, stretch[s + 1:]])
    return None


def improve(w: np.ndarray, grid: InflatedGrid, c: ModeCosts, landing=None) -> np.ndarray:
    """The post-processing chain; `landing`: (the map descents are checked on, the stricter
    map they prefer or None), or None: no guard."""
    w = drop_duplicates(snap_to_ground(w, grid))
    w = shortcut(w, grid, c)
    w = reprofile(w, grid, c)
    w = lower_air_vertices(w, grid, c)
    w = drop_duplicates(tighten_transitions(w, grid, c))
    w = shortcut(w, grid, c)
    w = drop_duplicates(smooth(w, grid, c))
    if landing is not None:
        w = guard_landings(w, grid, landing[0], c, landing[1])
    return w


def _speed_cap(a, b, mode: str, lim: ModeLimits) -> tuple[float, float]:
    if mode == "drive":
        return lim.drive_speed_mps, lim.drive_accel_mps2
    L = float(np.linalg.norm(b - a))
    dz = abs(float(b[2] - a[2]))
    v = lim.fly_speed_mps if dz < 1e-9 else min(lim.fly_speed_mps, lim.climb_rate_mps * L / dz)
    return v, lim.fly_accel_mps2


def _turn_deg(a, b, c) -> float:
    u, v = b - a, c - b
    nu, nv = np.linalg.norm(u), np.linalg.norm(v)
    if nu < 1e-9 or nv < 1e-9:
        return 0.0
    return math.degrees(math.acos(max(-1.0, min(1.0, float(u @ v) / (nu * nv)))))


def time_parametrize(w: np.ndarray, modes: list[str], lim: ModeLimits):
    """Returns (waypoints, times_s, modes, speeds_mps) with phase boundaries inserted."""
    n = len(w)
    if n < 2:
        return w.copy(), np.zeros(n), [], np.zeros(n)
    # run boundaries: mode changes and sharp turns
    cuts = [0]
    for k in range(1, n - 1):
        if modes[k] != modes[k - 1] or _turn_deg(w[k - 1], w[k], w[k + 1]) > TURN_STOP_DEG:
            cuts.append(k)
    cuts.append(n - 1)
    pts, times, seg_modes, speeds = [w[0].copy()], [0.0], [], [0.0]
    for r0, r1 in zip(cuts[:-1], cuts[1:]):
        seg_len = np.linalg.norm(np.diff(w[r0:r1 + 1], axis=0), axis=1)
        caps = [_speed_cap(w[k], w[k + 1], modes[k], lim) for k in range(r0, r1)]
        vmax = min(v for v, _ in caps)
        acc = min(a for _, a in caps)
        total = float(seg_len.sum())
        # trapezoid (or triangle) over the run's arc length
        d_acc = vmax * vmax / (2 * acc)
        if 2 * d_acc > total:
            d_acc = total / 2
            vpeak = math.sqrt(acc * total)
        else:
            vpeak = vmax

        def speed_at(s: float) -> float:
            if s <= d_acc:
                return math.sqrt(max(2 * acc * s, 0.0))
            if s >= total - d_acc:
                return math.sqrt(max(2 * acc * (total - s), 0.0))
            return vpeak

        cum = np.concatenate([[0.0], np.cumsum(seg_len)])
        marks = sorted(set([float(x) for x in cum] + [d_acc, total - d_acc]))
        t = times[-1]
        for s_a, s_b in zip(marks[:-1], marks[1:]):
            if s_b - s_a < 1e-9:
                continue
            k = min(int(np.searchsorted(cum, s_a, side="right")) - 1, r1 - r0 - 1)
            va, vb = speed_at(s_a), speed_at(s_b)
            t += 2 * (s_b - s_a) / max(va + vb, 1e-9)
            frac = (s_b - cum[k]) / max(seg_len[k], 1e-12)
            pts.append(w[r0 + k] + min(frac, 1.0) * (w[r0 + k + 1] - w[r0 + k]))
            times.append(t)
            seg_modes.append(modes[r0 + k])
            speeds.append(vb)
    pts_arr = np.array(pts)
    pts_arr[-1] = w[-1]
    return pts_arr, np.array(times), seg_modes, np.array(speeds)


def modes_of(w: np.ndarray, grid: InflatedGrid) -> list[str]:
    return path_modes(w, grid.ground_z, grid.snap_m)
