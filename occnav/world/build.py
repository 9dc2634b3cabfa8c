"""Build a WorldSpec as static bodies in a pybullet client (DIRECT mode is enough).

Default (`merge=True`): the objects of each class become ONE static triangle mesh body
(concave `GEOM_MESH` with indices, allowed for mass-0 bodies), so a ray hit's body id still
maps to its class through `BuiltWorld.body_class`. Ground-like objects (sidewalks, terrain
patches) are merged separately from the others of their class, so callers can keep telling them
apart (the robot ignores contacts with them). Why: Bullet narrow-phases every body whose AABB a
ray crosses; one BVH per class is 2-3x faster for rayTestBatch than 200 primitive bodies
(experiments/perf/lidar.py), with hit distances within ~1 mm on boxes.

Mesh approximations (the voxelizer stays exact w.r.t. the spec, these are pybullet-only):
- boxes (yawed too): exact, 8 vertices / 12 triangles.
- cylinders: `CYLINDER_SIDES`-sided prisms *circumscribed* about the circle (their faces touch
  it, their edges lie r / cos(pi / N) out: +0.86 % of the radius at 24 sides, 1.7 mm for a
  0.2 m trunk), so a robot never enters the true cylinder undetected.
- spheres: icospheres (`ICO_SUBDIV` subdivisions, 320 faces) scaled to circumscribe the sphere
  (every face plane at >= r; vertices at most ~1.6 % of r out).
`mesh_round=False` keeps cylinders and spheres as exact GEOM_CYLINDER / GEOM_SPHERE bodies
(one per object) while boxes are still merged.

The ground is a GEOM_PLANE at z = 0 (`ground="plane"`, default: infinite, so every ray that
goes down hits it; with merged meshes it casts faster than the old 100 m box, and the LiDAR's
scene-box clipping treats a level plane as spanning only z = 0), or the old thin box spanning
the bounds plus `GROUND_MARGIN_M` (`ground="box"`).

`merge=False` gives the previous layout: one exact primitive body per object.

`BuiltWorld.object_ids[i]` is the body holding `spec.objects[i]` (merged bodies repeat), so
`zip(object_ids, spec.objects)` still works; `body_ids` lists each body once.

pybullet takes at most 131072 vertices and 524288 indices in one mesh (B3_MAX_NUM_VERTICES,
B3_MAX_NUM_INDICES; beyond them it returns -1 or raises). A class's objects are cut into chunks
under `MAX_MESH_VERTICES` and `MAX_MESH_INDICES`, and a chunk pybullet still refuses is split in
halves until it is taken; one object it refuses, or any negative body or shape id, is a
`ConfigError` naming the object, never a negative id passed on.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
import pybullet as p

from occnav.errors import ConfigError
from occnav.world.spec import ObjectSpec, WorldSpec

GROUND_MARGIN_M = 100.0
GROUND_THICKNESS_M = 0.1
CYLINDER_SIDES = 24
ICO_SUBDIV = 2
MAX_MESH_VERTICES = 100_000  # split a class into several bodies beyond these (pybullet's limits,
MAX_MESH_INDICES = 480_000   # 131072 vertices and 524288 indices, with a margin)


@dataclass(frozen=True)
class BuiltWorld:
    client_id: int
    body_class: dict[int, int]  # pybullet body id -> learning class id (ground included)
    ground_id: int
    object_ids: tuple[int, ...] = ()  # body id holding spec.objects[i] (merged bodies repeat)

    @property
    def body_ids(self) -> tuple[int, ...]:
        """Each object body once (ground excluded), in creation order."""
        return tuple(dict.fromkeys(self.object_ids))


# ---------------------------------------------------------------------------------- meshes
def _box_mesh(half) -> tuple[np.ndarray, np.ndarray]:
    hx, hy, hz = half
    v = np.array([[sx * hx, sy * hy, sz * hz] for sz in (-1, 1) for sy in (-1, 1) for sx in (-1, 1)])
    # outward-wound quads split in two (vertex index = x + 2 y + 4 z)
    quads = [(0, 2, 3, 1), (4, 5, 7, 6), (0, 1, 5, 4), (2, 6, 7, 3), (0, 4, 6, 2), (1, 3, 7, 5)]
    tri = [(a, b, c) for a, b, c, d in quads] + [(a, c, d) for a, b, c, d in quads]
    return v, np.array(tri)


@lru_cache(maxsize=4)
def _unit_prism(n: int) -> tuple[np.ndarray, np.ndarray]:
    """n-gon prism of half height 1 circumscribed about the unit circle."""
    ang = (np.arange(n) + 0.5) * (2 * math.pi / n)
    rr = 1.0 / math.cos(math.pi / n)
    ring = np.stack([rr * np.cos(ang), rr * np.sin(ang)], 1)
    v = np.concatenate([np.c_[ring, -np.ones(n)], np.c_[ring, np.ones(n)]])
    i = np.arange(n)
    j = (i + 1) % n
    side = np.concatenate([np.stack([i, j, j + n], 1), np.stack([i, j + n, i + n], 1)])
    fan = np.arange(1, n - 1)
    bottom = np.stack([np.zeros(n - 2, int), fan + 1, fan], 1)
    top = np.stack([np.full(n - 2, n), fan + n, fan + 1 + n], 1)
    return v, np.concatenate([side, bottom, top])


@lru_cache(maxsize=4)
def _unit_icosphere(subdiv: int) -> tuple[np.ndarray, np.ndarray]:
    """Icosphere whose every face plane is at distance >= 1 from the centre."""
    t = (1 + math.sqrt(5)) / 2
    v = [(-1, t, 0), (1, t, 0), (-1, -t, 0), (1, -t, 0), (0, -1, t), (0, 1, t), (0, -1, -t), (0, 1, -t),
         (t, 0, -1), (t, 0, 1), (-t, 0, -1), (-t, 0, 1)]
    verts = [np.array(x, float) / np.linalg.norm(x) for x in v]
    faces = [(0, 11, 5), (0, 5, 1), (0, 1, 7), (0, 7, 10), (0, 10, 11), (1, 5, 9), (5, 11, 4), (11, 10, 2),
             (10, 7, 6), (7, 1, 8), (3, 9, 4), (3, 4, 2), (3, 2, 6), (3, 6, 8), (3, 8, 9), (4, 9, 5),
             (2, 4, 11), (6, 2, 10), (8, 6, 7), (9, 8, 1)]
    for _ in range(subdiv):
        mid: dict[tuple[int, int], int] = {}

        def m(a, b):
            key = (min(a, b), max(a, b))
            if key not in mid:
                c = verts[a] + verts[b]
                verts.append(c / np.linalg.norm(c))
                mid[key] = len(verts) - 1
            return mid[key]
        faces = [f for a, b, c in faces for f in
                 ((a, m(a, b), m(c, a)), (b, m(b, c), m(a, b)), (c, m(c, a), m(b, c)), (m(a, b), m(b, c), m(c, a)))]
    V, F = np.array(verts), np.array(faces)
    n = np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]])
    plane_d = np.abs(np.einsum("ij,ij->i", n / np.linalg.norm(n, axis=1, keepdims=True), V[F[:, 0]]))
    return V / plane_d.min(), F


def object_mesh(obj: ObjectSpec) -> tuple[np.ndarray, np.ndarray]:
    """World-frame vertices [V, 3] and triangles [T, 3] of one object (approximations above)."""
    c = np.asarray(obj.center, float)
    if obj.shape == "box":
        v, f = _box_mesh(np.asarray(obj.size) / 2)
        cy, sy = math.cos(obj.yaw), math.sin(obj.yaw)
        v = v @ np.array([[cy, sy, 0], [-sy, cy, 0], [0, 0, 1]])  # rows: R @ x
    elif obj.shape == "cylinder":
        v, f = _unit_prism(CYLINDER_SIDES)
        v = v * (obj.radius, obj.radius, obj.height / 2)
    else:
        v, f = _unit_icosphere(ICO_SUBDIV)
        v = v * obj.radius
    return v + c, f


def _mesh_shape(objs: list[ObjectSpec], cid: int) -> int:
    """pybullet's collision shape id of the merged mesh, negative where it refuses it."""
    parts = [object_mesh(o) for o in objs]
    offsets = np.cumsum([0] + [len(v) for v, _ in parts[:-1]])
    verts = np.concatenate([v for v, _ in parts])
    idx = np.concatenate([f + k for (_, f), k in zip(parts, offsets)]).astype(np.int64).reshape(-1)
    try:
        return p.createCollisionShape(p.GEOM_MESH, vertices=verts.tolist(), indices=idx.tolist(),
                                      physicsClientId=cid)
    except (p.error, SystemError):  # over its buffers it raises instead of returning -1
        return -1


def _mesh_bodies(spec: WorldSpec, members: list[int], cid: int) -> list[tuple[int, list[int]]]:
    """[(body id, object indices)] of one chunk; halves it while pybullet refuses the mesh."""
    shape = _mesh_shape([spec.objects[k] for k in members], cid)
    if shape < 0 and len(members) > 1:
        half = len(members) // 2
        return _mesh_bodies(spec, members[:half], cid) + _mesh_bodies(spec, members[half:], cid)
    if shape < 0:
        _refused(spec, members[0], "collision shape")
    return [(_checked_body(p.createMultiBody(0, shape, -1, [0, 0, 0], physicsClientId=cid), spec, members[0]),
             members)]


def _refused(spec: WorldSpec, i: int | None, what: str):
    where = f"objects[{i}]" if i is not None else "ground"
    obj = f" ({spec.objects[i].class_name} {spec.objects[i].shape})" if i is not None else ""
    raise ConfigError(spec.source or spec.name, where, f"pybullet refused the {what}{obj}")


def _checked_body(body: int, spec: WorldSpec, i: int | None) -> int:
    """pybullet signals failure with a negative id; passed on, it breaks ray hits much later."""
    if body < 0:
        _refused(spec, i, "body or its collision shape")
    return body


def _chunks(spec: WorldSpec, members: list[int]) -> list[list[int]]:
    """Consecutive runs of objects whose mesh stays under both caps."""
    sizes = {s: (len(m[0]), m[1].size) for s, m in (("box", _box_mesh((1, 1, 1))),
                                                    ("cylinder", _unit_prism(CYLINDER_SIDES)),
                                                    ("sphere", _unit_icosphere(ICO_SUBDIV)))}
    out: list[list[int]] = []
    n_vert = n_idx = 0
    for i in members:
        nv, ni = sizes[spec.objects[i].shape]
        if not out or n_vert + nv > MAX_MESH_VERTICES or n_idx + ni > MAX_MESH_INDICES:
            out.append([])
            n_vert = n_idx = 0
        out[-1].append(i)
        n_vert, n_idx = n_vert + nv, n_idx + ni
    return out


def _primitive_body(obj: ObjectSpec, cid: int) -> int:
    if obj.shape == "box":
        shape = p.createCollisionShape(p.GEOM_BOX, halfExtents=[s / 2 for s in obj.size], physicsClientId=cid)
    elif obj.shape == "cylinder":
        shape = p.createCollisionShape(p.GEOM_CYLINDER, radius=obj.radius, height=obj.height, physicsClientId=cid)
    else:
        shape = p.createCollisionShape(p.GEOM_SPHERE, radius=obj.radius, physicsClientId=cid)
    if shape < 0:
        return shape
    quat = p.getQuaternionFromEuler([0.0, 0.0, obj.yaw])
    return p.createMultiBody(0, shape, -1, list(obj.center), quat, physicsClientId=cid)


def _ground(spec: WorldSpec, cid: int, kind: str) -> int:
    if kind == "plane":
        shape = p.createCollisionShape(p.GEOM_PLANE, planeNormal=[0, 0, 1], physicsClientId=cid)
        return shape if shape < 0 else p.createMultiBody(0, shape, -1, [0, 0, 0], physicsClientId=cid)
    if kind != "box":
        raise ValueError(f"ground must be 'plane' or 'box', not {kind!r}")
    x0, y0, x1, y1 = spec.bounds
    half = [(x1 - x0) / 2 + GROUND_MARGIN_M, (y1 - y0) / 2 + GROUND_MARGIN_M, GROUND_THICKNESS_M / 2]
    shape = p.createCollisionShape(p.GEOM_BOX, halfExtents=half, physicsClientId=cid)
    if shape < 0:
        return shape
    return p.createMultiBody(0, shape, -1, [(x0 + x1) / 2, (y0 + y1) / 2, -GROUND_THICKNESS_M / 2],
                             physicsClientId=cid)


def build_world(spec: WorldSpec, client_id: int, merge: bool = True, mesh_round: bool = True,
                ground: str = "plane") -> BuiltWorld:
    """Add the ground and the objects as static (mass 0) bodies; returns the id -> class map.

    merge: one triangle-mesh body per (class, ground-like) group; else one primitive per object.
    mesh_round: with merge, mesh cylinders and spheres too; else they stay exact primitives.
    ground: "plane" (GEOM_PLANE at z = 0) or "box" (thin box over the bounds + margin).
    """
    cid = client_id
    p.setPhysicsEngineParameter(deterministicOverlappingPairs=1, physicsClientId=cid)
    g = _checked_body(_ground(spec, cid, ground), spec, None)
    body_class = {g: spec.ground_id}
    ids: list[int | None] = [None] * len(spec.objects)
    groups: dict[tuple[int, bool], list[int]] = {}
    for i, obj in enumerate(spec.objects):
        if merge and (mesh_round or obj.shape == "box"):
            groups.setdefault((obj.class_id, obj.ground_like), []).append(i)
        else:
            ids[i] = _checked_body(_primitive_body(obj, cid), spec, i)
            body_class[ids[i]] = obj.class_id
    for (cls, _flat), members in groups.items():
        for chunk in _chunks(spec, members):
            for body, objs in _mesh_bodies(spec, chunk, cid):
                body_class[body] = cls
                for k in objs:
                    ids[k] = body
    return BuiltWorld(client_id=cid, body_class=body_class, ground_id=g, object_ids=tuple(ids))
