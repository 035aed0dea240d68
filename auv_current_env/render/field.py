"""The current field on a map: speed as a colour map, streamlines, land, and the axis labels.

:func:`plot_field` is the public drawing; :func:`draw_field` is the one the report figures and the env's frames
share (it also returns what they need to add a colour bar and redraw an unsteady field).
"""

from __future__ import annotations

import numpy as np
from matplotlib.axes import Axes
from matplotlib.cm import ScalarMappable
from matplotlib.colors import Normalize
from matplotlib.patches import Patch

from auv_current_env.checks import integer
from auv_current_env.render.style import (
    STREAMLINE_COLOR,
    STREAMLINE_DENSITY,
)
from auv_current_env.scenarios.scenario import land_check

__all__ = ["plot_field", "draw_field", "check_bounds", "field_grid", "sample_velocity", "speed_scale", "LAND_RGBA",
           "projection_origin", "origin_text"]


def check_bounds(bounds) -> tuple[float, float, float, float]:
    arr = np.asarray(bounds, dtype=float)
    if arr.shape != (4,) or not np.all(np.isfinite(arr)) or arr[0] >= arr[1] or arr[2] >= arr[3]:
        raise ValueError(f"bounds must be four finite numbers (xmin, xmax, ymin, ymax) [m] with xmin < xmax and "
                         f"ymin < ymax, got {bounds!r}")
    return float(arr[0]), float(arr[1]), float(arr[2]), float(arr[3])


def field_grid(bounds: tuple[float, float, float, float], resolution: int) -> tuple[np.ndarray, np.ndarray]:
    """Cell-centre sample coordinates [m]: ``resolution`` cells along the longer side, square-ish cells."""
    integer("resolution", resolution, at_least=4)
    xmin, xmax, ymin, ymax = bounds
    span_x, span_y = xmax - xmin, ymax - ymin
    longer = max(span_x, span_y)
    nx = max(4, round(resolution * span_x / longer))
    ny = max(4, round(resolution * span_y / longer))
    x = xmin + (np.arange(nx) + 0.5) * (span_x / nx)
    y = ymin + (np.arange(ny) + 0.5) * (span_y / ny)
    return x, y


def sample_velocity(field, x: np.ndarray, y: np.ndarray, t: float) -> tuple[np.ndarray, np.ndarray]:
    """Current components [m/s] on the grid ``x`` by ``y`` at time ``t`` [s], each shaped ``(len(y), len(x))``."""
    gx, gy = np.meshgrid(x, y)
    u, v = field.velocity(gx, gy, t)
    return (np.broadcast_to(np.asarray(u, dtype=float), gx.shape),
            np.broadcast_to(np.asarray(v, dtype=float), gx.shape))


def speed_scale(speeds: np.ndarray) -> tuple[Normalize, str]:
    """Colour scale 0 .. peak speed [m/s], and the colour bar's ``extend``.

    The top is the peak sampled speed, or the 99th percentile when the peak is a spike more than twice that
    (a near-singular vortex core), in which case the colour bar shows an overflow arrow.
    """
    finite = speeds[np.isfinite(speeds)]
    if finite.size == 0 or float(finite.max()) <= 0.0:
        return Normalize(0.0, 1.0), "neither"   # still water (or no data): keep a legible 0-1 m/s bar
    peak = float(finite.max())
    typical = float(np.percentile(finite, 99.0))
    if typical > 0.0 and peak > 2.0 * typical:
        return Normalize(0.0, typical), "max"
    return Normalize(0.0, peak), "neither"


LAND_RGBA = (0.82, 0.74, 0.55, 1.0)  # land drawn in a sand colour


def projection_origin(field) -> tuple[float, float] | None:
    """``(lon0, lat0)`` [deg] of a field projected from longitude and latitude (its ``metadata["origin"]``, or a
    part's, for a sum of fields), else None."""
    parts = getattr(field, "parts", None) or (field,)
    for part in (field, *parts):
        origin = (getattr(part, "metadata", None) or {}).get("origin")
        if origin is not None:
            return float(origin[0]), float(origin[1])
    return None


def origin_text(origin: tuple[float, float]) -> tuple[str, str]:
    lon, lat = origin
    return f"{abs(lon):.4f}° {'E' if lon >= 0 else 'W'}", f"{abs(lat):.4f}° {'N' if lat >= 0 else 'S'}"


def _axis_labels(field) -> tuple[str, str]:
    """Axis labels in metres; for a field projected from longitude and latitude they name the projection's
    origin (x east of its longitude, y north of its latitude)."""
    origin = projection_origin(field)
    if origin is None:
        return "x (m)", "y (m)"
    east, north = origin_text(origin)
    return f"x (m east of {east})", f"y (m north of {north})"


def draw_field(ax: Axes, field, bounds, t: float, resolution: int, streamlines: bool, cmap,
                norm: Normalize | None = None, view=None):
    """Speed image and streamlines of ``field`` at time ``t`` [s], sampled over ``view`` (``(xmin, xmax, ymin,
    ymax)`` [m], default ``bounds``), which becomes the axes limits.

    Returns (image, streamplot set or None, colour bar ``extend``, legend handle of the land or None).
    """
    bounds = check_bounds(bounds)
    xmin, xmax, ymin, ymax = view = bounds if view is None else check_bounds(view)
    x, y = field_grid(view, resolution)
    u, v = sample_velocity(field, x, y, float(t))
    speed = np.hypot(u, v)
    extend = "neither"
    if norm is None:
        norm, extend = speed_scale(speed)
    image = ax.imshow(np.ma.masked_invalid(speed), origin="lower", extent=(xmin, xmax, ymin, ymax), cmap=cmap,
                      norm=norm, interpolation="bilinear", zorder=0)
    land = land_check(field)
    land_handle = None
    if land is not None:
        on_land = np.asarray(land(*np.meshgrid(x, y)), dtype=bool)
        if on_land.any():
            # Land in a sand colour over the speed image (ocean products mark it with NaN cells).
            rgba = np.zeros(on_land.shape + (4,))
            rgba[on_land] = LAND_RGBA
            ax.imshow(rgba, origin="lower", extent=(xmin, xmax, ymin, ymax), interpolation="nearest", zorder=2)
            land_handle = Patch(facecolor=LAND_RGBA, edgecolor="0.4", linewidth=0.6, label="land")
    stream = None
    if streamlines and np.any(np.nan_to_num(speed) > 0.0):
        stream = ax.streamplot(x, y, u, v, density=STREAMLINE_DENSITY, color=STREAMLINE_COLOR, linewidth=0.7,
                               arrowsize=0.8, zorder=1)
    ax.set_xlim(xmin, xmax)
    ax.set_ylim(ymin, ymax)
    ax.set_aspect("equal")
    xlabel, ylabel = _axis_labels(field)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    return image, stream, extend, land_handle


def plot_field(ax: Axes, field, bounds, t: float = 0.0, resolution: int = 120, streamlines: bool = True,
               cmap="viridis") -> ScalarMappable:
    """Draw the current speed [m/s] of ``field`` at time ``t`` [s] as a colour map, with streamlines, on ``ax``.

    ``bounds`` is ``(xmin, xmax, ymin, ymax)`` [m]; the field is sampled at cell centres, ``resolution``
    cells along the longer side (square cells). The axes get equal aspect, the bounds as limits and labels in
    metres. The colour scale runs from 0 to the peak sampled speed (the 99th percentile when the peak is a
    spike). Returns the image, for a colour bar: ``fig.colorbar(plot_field(ax, ...), ax=ax)``.
    """
    image, _, _, _ = draw_field(ax, field, bounds, t, resolution, streamlines, cmap)
    return image
