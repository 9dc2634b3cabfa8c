"""Worlds: the YAML schema (spec), generators, the pybullet builder and the ground truth.

    spec.py          WorldSpec / ObjectSpec, load_world, save_world, validation, footprint queries
    generate.py      FAMILIES, generate(family, seed)
    connectivity.py  coarse 2.5D drive-or-fly reachability (used by the generators)
    voxelize.py      voxelize(spec, grid, pose), world_grid(spec)
    build.py         build_world(spec, client_id) -> BuiltWorld (pybullet)
    render.py        draw_world(ax, spec), render_world(spec, png)

Only the spec is imported here, so that `import occnav.world` pulls in neither pybullet nor
matplotlib.
"""
from occnav.world.spec import ObjectSpec, WorldSpec, load_world, parse_world, save_world

__all__ = ["ObjectSpec", "WorldSpec", "load_world", "parse_world", "save_world"]
