"""Build a WorldSpec as static bodies in a pybullet client (DIRECT mode is enough).

Geometry is exact (GEOM_BOX, GEOM_CYLINDER, GEOM_SPHERE), so the voxelizer and the LiDAR agree.
(A 16-sided convex prism casts rays ~20 % faster than GEOM_CYLINDER in the shared reference
measurements, but would shave up to 2 % of the radius off; exactness wins here.)
The ground is one thin box whose top is z = 0, spanning the bounds plus `GROUND_MARGIN_M` on
every side: the voxelizer treats the ground as an infinite plane, and a margin this wide makes
every LiDAR ray that would hit that plane within 100 m of the world do so in pybullet as well.
A box ground casts rays faster than GEOM_PLANE (reference measurements).
"""
from __future__ import annotations

from dataclasses import dataclass

import pybullet as p

from occnav.world.spec import WorldSpec

GROUND_MARGIN_M = 100.0
GROUND_THICKNESS_M = 0.1


@dataclass(frozen=True)
class BuiltWorld:
    client_id: int
    body_class: dict[int, int]  # pybullet body id -> learning class id (ground included)
    ground_id: int
    object_ids: tuple[int, ...] = ()  # body id of spec.objects[i]


def _shape(obj, cid: int) -> int:
    if obj.shape == "box":
        return p.createCollisionShape(p.GEOM_BOX, halfExtents=[s / 2 for s in obj.size], physicsClientId=cid)
    if obj.shape == "cylinder":
        return p.createCollisionShape(p.GEOM_CYLINDER, radius=obj.radius, height=obj.height, physicsClientId=cid)
    return p.createCollisionShape(p.GEOM_SPHERE, radius=obj.radius, physicsClientId=cid)


def build_world(spec: WorldSpec, client_id: int) -> BuiltWorld:
    """Add the ground and every object as static (mass 0) bodies; returns the id -> class map."""
    cid = client_id
    p.setPhysicsEngineParameter(deterministicOverlappingPairs=1, physicsClientId=cid)
    x0, y0, x1, y1 = spec.bounds
    half = [(x1 - x0) / 2 + GROUND_MARGIN_M, (y1 - y0) / 2 + GROUND_MARGIN_M, GROUND_THICKNESS_M / 2]
    ground_shape = p.createCollisionShape(p.GEOM_BOX, halfExtents=half, physicsClientId=cid)
    ground = p.createMultiBody(0, ground_shape, -1, [(x0 + x1) / 2, (y0 + y1) / 2, -GROUND_THICKNESS_M / 2],
                               physicsClientId=cid)
    body_class = {ground: spec.ground_id}
    ids = []
    for obj in spec.objects:
        quat = p.getQuaternionFromEuler([0.0, 0.0, obj.yaw])
        body = p.createMultiBody(0, _shape(obj, cid), -1, list(obj.center), quat, physicsClientId=cid)
        body_class[body] = obj.class_id
        ids.append(body)
    return BuiltWorld(client_id=cid, body_class=body_class, ground_id=ground, object_ids=tuple(ids))
