"""Top view of a world in the SemanticKITTI palette (matplotlib, Agg; world frame, metres).

`draw_world(ax, spec)` draws onto any axes, so trajectory plots can put a path on top.
Opacity grows with an object's top height (ground-like patches are faint, buildings solid), and
objects taller than the 2.6 m flight ceiling get a dark outline; ground-like patches are drawn
first, then the rest lowest-top first so that tall things are not hidden.
"""
from __future__ import annotations

import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.patches import Circle, Patch, Polygon, Rectangle  # noqa: E402

from occnav.world.connectivity import FLY_CEILING_M  # noqa: E402
from occnav.world.spec import WorldSpec  # noqa: E402
from occrwkv.data.labels import CLASS_ID, PALETTE  # noqa: E402


def class_colour(name: str) -> tuple[float, float, float]:
    r, g, b = PALETTE[CLASS_ID[name]]
    return r / 255, g / 255, b / 255


def _footprint(obj):
    cx, cy = obj.center[:2]
    if obj.shape == "box":
        c, s = math.cos(obj.yaw), math.sin(obj.yaw)
        hx, hy = obj.size[0] / 2, obj.size[1] / 2
        corners = [(cx + c * x - s * y, cy + s * x + c * y) for x, y in ((-hx, -hy), (hx, -hy), (hx, hy), (-hx, hy))]
        return Polygon(corners, closed=True)
    return Circle((cx, cy), obj.radius)


def draw_world(ax, spec: WorldSpec, legend: bool = True, heights: bool = False) -> None:
    """Ground, objects, start and goal on `ax` (x right, y up, equal aspect)."""
    x0, y0, x1, y1 = spec.bounds
    ax.add_patch(Rectangle((x0, y0), x1 - x0, y1 - y0, facecolor=class_colour(spec.ground), alpha=0.15,
                           edgecolor="0.3", lw=0.8, zorder=0))
    order = sorted(range(len(spec.objects)), key=lambda i: (not spec.objects[i].ground_like, spec.objects[i].top_z))
    for z, i in enumerate(order):
        obj = spec.objects[i]
        patch = _footprint(obj)
        top = obj.top_z
        alpha = 0.35 if obj.ground_like else min(1.0, 0.45 + 0.55 * top / FLY_CEILING_M)
        tall = top > FLY_CEILING_M
        patch.set(facecolor=class_colour(obj.class_name), alpha=alpha, zorder=1 + z * 1e-3,
                  edgecolor="black" if tall else "none", lw=0.6 if tall else 0)
        ax.add_patch(patch)
        if heights and not obj.ground_like:
            ax.text(obj.center[0], obj.center[1], f"{top:.1f}", fontsize=4, ha="center", va="center", zorder=3)
    ax.plot(*spec.start, marker="o", ms=9, mfc="lime", mec="black", zorder=4, ls="none", label="start")
    ax.plot(*spec.goal, marker="*", ms=13, mfc="gold", mec="black", zorder=4, ls="none", label="goal")
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    if legend:
        names = [spec.ground] + sorted({o.class_name for o in spec.objects} - {spec.ground}, key=CLASS_ID.get)
        handles = [Patch(facecolor=class_colour(n), label=n + (" (ground)" if n == spec.ground else "")) for n in names]
        handles += ax.get_legend_handles_labels()[0]
        handles.append(Patch(facecolor="white", edgecolor="black", label=f"top > {FLY_CEILING_M} m"))
        ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=7, frameon=False)


def render_world(spec: WorldSpec, out: str | Path, dpi: int = 120) -> Path:
    """Write the top view PNG; returns its path."""
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig, ax = plt.subplots(figsize=(7.5, 6))
    try:
        draw_world(ax, spec, heights=len(spec.objects) <= 120)
        ax.set_title(f"{spec.name}: {len(spec.objects)} objects (opacity ~ height)", fontsize=9)
        fig.tight_layout()
        fig.savefig(out, dpi=dpi)
    finally:
        plt.close(fig)
    return out
