"""The one way to name a world: a `WorldSpec`, a world file, or `FAMILY:SEED` (generated)."""
from __future__ import annotations

from pathlib import Path

from occnav.errors import ConfigError


def resolve_world(world):
    """A WorldSpec from a spec, a world file path, or "family:seed" (generated)."""
    from occnav.world.spec import WorldSpec, load_world

    if isinstance(world, WorldSpec):
        return world
    s = str(world)
    if ":" in s and not Path(s).exists():
        from occnav.world.generate import FAMILIES, generate

        fam, _, seed = s.rpartition(":")
        if fam not in FAMILIES or not seed.isdigit():
            raise ConfigError(s, "world", f"not a world file or 'family:seed' with a seed >= 0 "
                                          f"(families: {', '.join(FAMILIES)})")
        return generate(fam, int(seed))
    return load_world(s)
