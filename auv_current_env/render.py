"""Drawing the environment and the report figures, with matplotlib only.

Two parts:

* :class:`EnvRenderer`, behind ``AUVCurrentEnv.render()``. Each episode it draws a static background once
  (current speed as a colour map with a colour bar, streamlines, domain bounds, start, goal and goal circle,
  title) and caches it as a pixel buffer; every frame restores that buffer and draws only the dynamic artists
  on top (trajectory, vehicle glyph, text box). ``"rgb_array"`` renders off-screen on a
  :class:`~matplotlib.figure.Figure` with an Agg canvas (headless, no pyplot); ``"human"`` opens a pyplot
  window and paces it with ``plt.pause(1 / render_fps)``.
* Report helpers for the evaluation CLI, in the layout of the seed paper's figures: :func:`plot_field` (the
  current field), :func:`plot_paths` (trajectories over the field, Figs. 8-10), :func:`plot_time_series`
  (headings, Fig. 11, and thruster deflections, Fig. 12) and :func:`save_figure` (atomic write). They build
  plain :class:`~matplotlib.figure.Figure` objects, never pyplot ones, so they work headless and leak nothing.

Units: positions in metres, speeds in m/s, times in seconds; headings and deflections are read in radians
and shown in degrees.

Frame rate
----------
A frame is drawn once per control step ("human" mode renders in ``step``; gymnasium's ``RecordVideo`` captures
after each step), so frames are ``control_period`` seconds of simulated time apart. The env's
``metadata["render_fps"]`` is ``AUVCurrentEnv.RENDER_SPEEDUP / control_period`` (10 s of simulated time per
second of video or window time: 10 fps at the default 1 s period, 1/3 fps at 30 s), as HighwayEnv ties its
fps to its policy frequency; ``RecordVideo`` reads it for the video and "human" mode pauses
``1 / render_fps`` per frame.

Cost of a frame
---------------
Restoring the cached background, drawing the trail and the vehicle, blending the text box from cached glyph
masks (:class:`_Readout`) and copying the RGB planes; measured in ``docs/benchmarks.md`` ("Recording an
episode").

Unsteady fields
---------------
The background of a steady field (``field.steady`` True) is drawn once per episode, with streamlines. An
unsteady field (``steady`` False or missing) is shown at one instant, named in the title, with arrows of the
instantaneous current instead of streamlines (streamlines of a snapshot are not the paths water follows, and
integrating them costs ~0.2 s). When the simulated time has moved ``background_interval``
(:data:`UNSTEADY_BACKGROUND_INTERVAL`, 20 s, by default) past that instant, the next frame first refreshes the
speed image, the arrows and the title and re-caches the layer (one full canvas draw): at the default control
period of 1 s that is once every 20 frames, not every frame. The colour scale and the arrow scale stay fixed
for the episode, from the speeds sampled at nine instants over the scenario's time limit, so snapshots
compare.
"""

from __future__ import annotations

import math
import os
import uuid
import warnings
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib import patheffects
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.cm import ScalarMappable
from matplotlib.colors import Normalize
from matplotlib.figure import Figure
from matplotlib.font_manager import FontProperties
from matplotlib.lines import Line2D
from matplotlib.patches import Circle, Patch, Polygon, Rectangle
from matplotlib.transforms import offset_copy
from mpl_toolkits.axes_grid1 import make_axes_locatable

__all__ = [
    "EnvRenderer",
    "UNSTEADY_BACKGROUND_INTERVAL",
    "coinciding_paths",
    "paths_view",
    "plot_field",
    "plot_paths",
    "plot_time_series",
    "save_figure",
]

UNSTEADY_BACKGROUND_INTERVAL = 20.0  # s of simulated time between background redraws of an unsteady field
RENDER_MODES = ("human", "rgb_array")
SPEED_LABEL = "current speed (m/s)"
SAVE_FORMATS = ("png", "pdf", "svg")

# Look of the map: streamlines over the colour map, markers and the vehicle.
STREAMLINE_COLOR = (1.0, 1.0, 1.0, 0.55)
STREAMLINE_DENSITY = 1.1          # matplotlib streamplot density
ARROW_COLOR = (1.0, 1.0, 1.0, 0.75)
UNSTEADY_ARROWS = 24              # arrows along the longer side for an unsteady field
OUTSIDE_COLOR = "0.82"            # axes face outside the domain bounds
TRAJECTORY_COLOR = "#ff3030"
VEHICLE_COLOR = "#ff3030"
START_STYLE = {"marker": "o", "markersize": 9, "markerfacecolor": "white", "markeredgecolor": "black",
               "markeredgewidth": 1.2, "linestyle": "none"}
GOAL_STYLE = {"marker": "*", "markersize": 17, "markerfacecolor": "#ffd700", "markeredgecolor": "black",
              "markeredgewidth": 1.0, "linestyle": "none"}
# The vehicle glyph, a dart pointing along +x, in units of its length (the origin is the vehicle's position).
VEHICLE_GLYPH = np.array([[0.6, 0.0], [-0.4, 0.34], [-0.18, 0.0], [-0.4, -0.34]])
VEHICLE_GLYPH_FRACTION = 0.045    # glyph length / the longer side of the domain
# The text box: (label, unit) rows, column widths in characters, font size [pt], baseline-to-baseline distance
# and padding (in font sizes), box fill opacity and edge grey level.
READOUT_ROWS = (("t", " s"), ("to goal", " m"), ("heading", "°"), ("δ", "°"))
READOUT_LABEL_CHARS, READOUT_VALUE_CHARS = 8, 8
READOUT_FONT_SIZE = 8.5
READOUT_LINE_SPACING = 1.25
READOUT_PAD = 0.4
READOUT_BOX_ALPHA = 0.92
READOUT_EDGE_GREY = 0.5
READOUT_FIGURES = "0123456789.+-"   # characters of the values, rasterised with the box
# Sample times used to fix the colour scale of an unsteady field for an episode.
UNSTEADY_COLOUR_SAMPLES = 9

# Paths of the paper's guidance laws, on the map (light colours with a black outline) and in time series
# (on white). Other labels take the fallback styles in turn.
PATH_STYLES: dict[str, dict[str, Any]] = {
    "pn": {"map_color": "#ff3030", "line_color": "#d62728", "linestyle": "--"},
    "tracking": {"map_color": "#ffa500", "line_color": "#ff7f0e", "linestyle": "-."},
    "optimal": {"map_color": "#ffffff", "line_color": "#000000", "linestyle": "-"},
    "optimal (reference)": {"map_color": "#00e5ff", "line_color": "#1f77b4", "linestyle": ":"},
    "minimum-time reference": {"map_color": "#00e5ff", "line_color": "#1f77b4", "linestyle": ":"},
    "optimal-replan": {"map_color": "#c9a0ff", "line_color": "#9467bd", "linestyle": (0, (6, 2))},
}
FALLBACK_STYLES: tuple[dict[str, Any], ...] = (
    {"map_color": "#ff66cc", "line_color": "#e377c2", "linestyle": "-"},
    {"map_color": "#b6ff00", "line_color": "#2ca02c", "linestyle": "--"},
    {"map_color": "#ffe680", "line_color": "#8c564b", "linestyle": ":"},
    {"map_color": "#ff9d5c", "line_color": "#bcbd22", "linestyle": "-."},
)
PATH_WIDTH = 2.0                  # pt, a path on the map (with a black outline 1.6 pt wider)
# Paths that coincide on the map are stacked: the first drawn is the widest, each next one STACK_STEP pt
# narrower (less in a large group, so that the widest is at most STACK_WIDEST pt), so every colour shows as a
# band; each stacked path gets a marker of its own at staggered places along it.
STACK_STEP = 1.5                  # pt
STACK_WIDEST = 6.5                # pt
STACK_MARKERS = ("o", "s", "^", "D", "v", "P", "X", "h", "<", ">")
COINCIDE_FRACTION = 0.025         # paths closer than this fraction of the view's longer side coincide
# The view of a paths figure: the paths' bounding box (with start and goal) grown by PATH_VIEW_MARGIN of its
# longer side on each side, clipped to the domain; the whole domain when that covers more than
# PATH_ZOOM_AREA of the domain's area.
PATH_VIEW_MARGIN = 0.08
PATH_ZOOM_AREA = 0.5
LEGEND_DROP = 34.0                # pt from a strip's bottom edge to the legend under it (clears the x label)


# ---------------------------------------------------------------------------------------------------------------
# The current field on a map
# ---------------------------------------------------------------------------------------------------------------

def _check_bounds(bounds) -> tuple[float, float, float, float]:
    arr = np.asarray(bounds, dtype=float)
    if arr.shape != (4,) or not np.all(np.isfinite(arr)) or arr[0] >= arr[1] or arr[2] >= arr[3]:
        raise ValueError(f"bounds must be four finite numbers (xmin, xmax, ymin, ymax) [m] with xmin < xmax and "
                         f"ymin < ymax, got {bounds!r}")
    return float(arr[0]), float(arr[1]), float(arr[2]), float(arr[3])


def _field_grid(bounds: tuple[float, float, float, float], resolution: int) -> tuple[np.ndarray, np.ndarray]:
    """Cell-centre sample coordinates [m]: ``resolution`` cells along the longer side, square-ish cells."""
    if isinstance(resolution, bool) or not isinstance(resolution, (int, np.integer)) or resolution < 4:
        raise ValueError(f"resolution must be an integer >= 4 (samples along the longer side), got {resolution!r}")
    xmin, xmax, ymin, ymax = bounds
    span_x, span_y = xmax - xmin, ymax - ymin
    longer = max(span_x, span_y)
    nx = max(4, round(resolution * span_x / longer))
    ny = max(4, round(resolution * span_y / longer))
    x = xmin + (np.arange(nx) + 0.5) * (span_x / nx)
    y = ymin + (np.arange(ny) + 0.5) * (span_y / ny)
    return x, y


def _sample_velocity(field, x: np.ndarray, y: np.ndarray, t: float) -> tuple[np.ndarray, np.ndarray]:
    """Current components [m/s] on the grid ``x`` by ``y`` at time ``t`` [s], each shaped ``(len(y), len(x))``."""
    gx, gy = np.meshgrid(x, y)
    u, v = field.velocity(gx, gy, t)
    return (np.broadcast_to(np.asarray(u, dtype=float), gx.shape),
            np.broadcast_to(np.asarray(v, dtype=float), gx.shape))


def _speed_scale(speeds: np.ndarray) -> tuple[Normalize, str]:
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


def _projection_origin(field) -> tuple[float, float] | None:
    """``(lon0, lat0)`` [deg] of a field projected from longitude and latitude (its ``metadata["origin"]``, or a
    part's, for a sum of fields), else None."""
    parts = getattr(field, "parts", None) or (field,)
    for part in (field, *parts):
        origin = (getattr(part, "metadata", None) or {}).get("origin")
        if origin is not None:
            return float(origin[0]), float(origin[1])
    return None


def _origin_text(origin: tuple[float, float]) -> tuple[str, str]:
    lon, lat = origin
    return f"{abs(lon):.4f}° {'E' if lon >= 0 else 'W'}", f"{abs(lat):.4f}° {'N' if lat >= 0 else 'S'}"


def _axis_labels(field) -> tuple[str, str]:
    """Axis labels in metres; for a field projected from longitude and latitude they name the projection's
    origin (x east of its longitude, y north of its latitude)."""
    origin = _projection_origin(field)
    if origin is None:
        return "x (m)", "y (m)"
    east, north = _origin_text(origin)
    return f"x (m east of {east})", f"y (m north of {north})"


def _draw_field(ax: Axes, field, bounds, t: float, resolution: int, streamlines: bool, cmap,
                norm: Normalize | None = None, view=None):
    """Speed image and streamlines of ``field`` at time ``t`` [s], sampled over ``view`` (``(xmin, xmax, ymin,
    ymax)`` [m], default ``bounds``), which becomes the axes limits.

    Returns (image, streamplot set or None, colour bar ``extend``, legend handle of the land or None).
    """
    bounds = _check_bounds(bounds)
    xmin, xmax, ymin, ymax = view = bounds if view is None else _check_bounds(view)
    x, y = _field_grid(view, resolution)
    u, v = _sample_velocity(field, x, y, float(t))
    speed = np.hypot(u, v)
    extend = "neither"
    if norm is None:
        norm, extend = _speed_scale(speed)
    image = ax.imshow(np.ma.masked_invalid(speed), origin="lower", extent=(xmin, xmax, ymin, ymax), cmap=cmap,
                      norm=norm, interpolation="bilinear", zorder=0)
    from auv_current_env.scenarios import land_check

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
    image, _, _, _ = _draw_field(ax, field, bounds, t, resolution, streamlines, cmap)
    return image


def _root_figure(ax: Axes) -> Figure:
    try:
        return ax.get_figure(root=True)
    except TypeError:  # matplotlib < 3.10: ax.figure is the root figure unless in a subfigure
        figure = ax.figure
        return getattr(figure, "figure", figure)


def _styles(labels: Sequence[str]) -> list[dict[str, Any]]:
    """The style of each label: its fixed one (:data:`PATH_STYLES`, any case), else the fallbacks in turn."""
    styles, unknown = [], 0
    for label in labels:
        style = PATH_STYLES.get(label.strip().lower())
        if style is None:
            style = FALLBACK_STYLES[unknown % len(FALLBACK_STYLES)]
            unknown += 1
        styles.append(style)
    return styles


def paths_view(paths: Mapping[str, tuple[Sequence[float], Sequence[float]]], start, goal, bounds, *,
               margin: float = PATH_VIEW_MARGIN, zoom_area: float = PATH_ZOOM_AREA) -> tuple[float, ...]:
    """The axes limits ``(xmin, xmax, ymin, ymax)`` [m] that :func:`plot_paths` shows.

    The bounding box of every finite point of ``paths`` (label -> ``(x_array, y_array)`` [m]) and of ``start``
    and ``goal`` (``(x, y)`` [m]), grown on every side by ``margin`` times its longer side, clipped to
    ``bounds``. The whole of ``bounds`` when there are no paths or when that box covers more than ``zoom_area``
    of the domain's area (zooming would gain little).
    """
    xmin, xmax, ymin, ymax = bounds = _check_bounds(bounds)
    if not (math.isfinite(margin) and margin >= 0.0):
        raise ValueError(f"margin must be a finite fraction >= 0 of the box's longer side, got {margin!r}")
    if not (math.isfinite(zoom_area) and 0.0 <= zoom_area <= 1.0):
        raise ValueError(f"zoom_area must be a fraction of the domain's area in [0, 1], got {zoom_area!r}")
    if not paths:
        return bounds
    points = [np.asarray(start, dtype=float).reshape(1, 2), np.asarray(goal, dtype=float).reshape(1, 2)]
    points += [np.column_stack(_xy(f"paths[{label!r}]", value)) for label, value in paths.items()]
    cloud = np.concatenate(points)
    cloud = cloud[np.all(np.isfinite(cloud), axis=1)]
    low, high = cloud.min(axis=0), cloud.max(axis=0)
    grow = margin * float(max(high - low))
    view = (max(xmin, low[0] - grow), min(xmax, high[0] + grow), max(ymin, low[1] - grow), min(ymax, high[1] + grow))
    if view[0] >= view[1] or view[2] >= view[3]:
        return bounds
    if (view[1] - view[0]) * (view[3] - view[2]) > zoom_area * (xmax - xmin) * (ymax - ymin):
        return bounds
    return tuple(float(v) for v in view)


def _resample(xs: np.ndarray, ys: np.ndarray, spacing: float) -> np.ndarray:
    """Points every ``spacing`` [m] (at most 4,000) along the polyline, its vertices' finite part."""
    keep = np.isfinite(xs) & np.isfinite(ys)
    xy = np.column_stack([xs[keep], ys[keep]])
    if len(xy) < 2:
        return xy
    arc = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(xy, axis=0).T))])
    count = int(min(4000, max(2, math.ceil(arc[-1] / spacing) + 1)))
    at = np.linspace(0.0, arc[-1], count)
    return np.column_stack([np.interp(at, arc, xy[:, 0]), np.interp(at, arc, xy[:, 1])])


def _farthest(a: np.ndarray, b: np.ndarray) -> float:
    """The largest distance [m] from a point of ``a`` to its nearest point of ``b`` (both ``(n, 2)``)."""
    worst = 0.0
    for chunk in range(0, len(a), 256):
        gap = np.hypot(a[chunk:chunk + 256, None, 0] - b[None, :, 0], a[chunk:chunk + 256, None, 1] - b[None, :, 1])
        worst = max(worst, float(gap.min(axis=1).max()))
    return worst


def coinciding_paths(paths: Mapping[str, tuple[Sequence[float], Sequence[float]]],
                     tolerance: float) -> list[list[str]]:
    """Groups of labels whose paths coincide on a map: every point of one lies within ``tolerance`` [m] of the
    other and back (the symmetric Hausdorff distance of the polylines, measured on points every
    ``tolerance / 4``), chained transitively. Groups of two or more, each in the order of ``paths``."""
    if not (math.isfinite(tolerance) and tolerance > 0.0):
        raise ValueError(f"tolerance must be a positive distance [m], got {tolerance!r}")
    labels = list(paths)
    samples = [_resample(*_xy(f"paths[{label!r}]", paths[label]), tolerance / 4.0) for label in labels]
    parent = list(range(len(labels)))

    def root(i: int) -> int:
        while parent[i] != i:
            i = parent[i]
        return i

    for i in range(len(labels)):
        for j in range(i + 1, len(labels)):
            a, b = samples[i], samples[j]
            if len(a) and len(b) and _farthest(a, b) <= tolerance and _farthest(b, a) <= tolerance:
                parent[root(j)] = root(i)
    groups: dict[int, list[str]] = {}
    for i, label in enumerate(labels):
        groups.setdefault(root(i), []).append(label)
    return [group for group in groups.values() if len(group) > 1]


def _xy(name: str, value) -> tuple[np.ndarray, np.ndarray]:
    try:
        xs, ys = value
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a pair (x_array, y_array), got {type(value).__name__}") from None
    xs, ys = np.asarray(xs, dtype=float).reshape(-1), np.asarray(ys, dtype=float).reshape(-1)
    if xs.shape != ys.shape:
        raise ValueError(f"{name}: the two arrays differ in length ({xs.size} and {ys.size})")
    return xs, ys


def _draw_start_goal(ax: Axes, start, goal, goal_radius: float) -> list[Line2D]:
    """Start marker, goal star and goal circle (radius [m]); returns the two markers, for a legend."""
    sx, sy = np.asarray(start, dtype=float).reshape(2)
    gx, gy = np.asarray(goal, dtype=float).reshape(2)
    start_marker = ax.plot([sx], [sy], label="start", zorder=6, **START_STYLE)[0]
    ax.add_patch(Circle((gx, gy), goal_radius, fill=False, edgecolor="black", linewidth=1.0, zorder=6))
    goal_marker = ax.plot([gx], [gy], label=f"goal (radius {goal_radius:g} m)", zorder=6, **GOAL_STYLE)[0]
    return [start_marker, goal_marker]


def plot_paths(field, bounds, paths: Mapping[str, tuple[Sequence[float], Sequence[float]]], *, start, goal,
               goal_radius: float = 5.0, title: str = "", t: float = 0.0, ax: Axes | None = None) -> Figure:
    """Trajectories over the current field, with a legend, as the seed paper's Figs. 8-10.

    ``paths`` maps a label to ``(x_array, y_array)`` [m]. "PN", "Tracking", "Optimal", "Optimal-replan",
    "Optimal (reference)" and "Minimum-time reference" have fixed colours and line styles (any case); other
    labels take the fallback styles in turn. ``start`` and ``goal`` are ``(x, y)`` [m]; the goal gets its
    ``goal_radius`` [m] circle and a star (the circle alone is too small to see on a kilometre map). The field
    is drawn at time ``t`` [s].

    The view is :func:`paths_view`: the paths' bounding box with a margin, or the whole domain (no paths, or
    paths that span most of it). Paths that coincide at the map's scale (:func:`coinciding_paths`, within
    :data:`COINCIDE_FRACTION` of the view's longer side) are stacked so that each stays visible: the first
    drawn widest, each next one :data:`STACK_STEP` pt narrower (the widest at most :data:`STACK_WIDEST` pt),
    each with a marker of its own, and the legend says so. Land, when the field has any in view, gets a
    legend entry; a field projected from longitude and latitude names the projection's origin on the axes and
    above them.

    Draws on ``ax`` when given (adding a colour bar beside it), else on a new headless :class:`Figure` sized
    to the view; returns the figure.
    """
    bounds = _check_bounds(bounds)
    if not isinstance(paths, Mapping):
        raise ValueError(f"paths must be a mapping label -> (x_array, y_array), got {type(paths).__name__}")
    radius = float(goal_radius)
    if not (math.isfinite(radius) and radius >= 0.0):
        raise ValueError(f"goal_radius must be a finite number >= 0 [m], got {goal_radius!r}")
    checked = {str(label): _xy(f"paths[{label!r}]", value) for label, value in paths.items()}
    view = paths_view(checked, start, goal, bounds)
    aspect = (view[3] - view[2]) / (view[1] - view[0])
    wide = aspect < 0.6   # a strip: the legend goes under the map
    if ax is None:
        figure = Figure(figsize=(7.0, float(np.clip(5.6 * aspect + (2.0 if wide else 1.0), 3.0, 7.5))),
                        layout="constrained")
        ax = figure.add_subplot()
    else:
        figure = _root_figure(ax)
    image, _, extend, land = _draw_field(ax, field, bounds, t, 120, True, "viridis", view=view)
    # The colour bar as an inset beside the axes: it follows their box as the equal aspect shrinks it.
    colour_axes = ax.inset_axes((1.03, 0.0, 0.035 if not wide else 0.02, 1.0))
    ax.figure.colorbar(image, cax=colour_axes, label=SPEED_LABEL, extend=extend)
    tolerance = COINCIDE_FRACTION * max(view[1] - view[0], view[3] - view[2])
    groups = coinciding_paths(checked, tolerance) if len(checked) > 1 else []
    stacked = {label: (position, len(group)) for group in groups for position, label in enumerate(group)}
    marker_of = {label: STACK_MARKERS[k % len(STACK_MARKERS)]
                 for k, label in enumerate(label for label in checked if label in stacked)}
    for (label, (xs, ys)), style in zip(checked.items(), _styles(list(checked)), strict=True):
        options: dict[str, Any] = {"color": style["map_color"], "linestyle": style["linestyle"], "label": label}
        if label in stacked:
            position, size = stacked[label]
            step = min(STACK_STEP, (STACK_WIDEST - PATH_WIDTH) / (size - 1))
            width = PATH_WIDTH + step * (size - 1 - position)
            options.update(linewidth=width, zorder=4 + 0.1 * position, marker=marker_of[label], markersize=5.5,
                           markeredgecolor="black", markeredgewidth=0.8, markerfacecolor=style["map_color"],
                           markevery=(0.02 + 0.1 * position / size, 0.1))
            if position == 0:  # only the widest gets an outline (under it, sparing the markers): one on top
                # would hide the bands below
                ax.plot(xs, ys, color="black", linewidth=width + 1.6, zorder=3.9, label="_outline")
        else:
            options.update(linewidth=PATH_WIDTH, zorder=4,
                           path_effects=[patheffects.withStroke(linewidth=PATH_WIDTH + 1.6, foreground="black")])
        ax.plot(xs, ys, **options)
    _draw_start_goal(ax, start, goal, radius)
    handles, _ = ax.get_legend_handles_labels()
    if land is not None:
        handles.append(land)
    note = None
    if groups:
        note = (f"paths within {tolerance:.0f} m of each other: widest drawn first"
                if len(groups) == 1 else f"paths within {tolerance:.0f} m: stacked, widest first")
    legend_options: dict[str, Any] = {"fontsize": 8, "framealpha": 0.85, "title": note, "title_fontsize": 7.5}
    if wide:  # a strip: the legend under the map (below the x label), where the layout makes room for it
        under = offset_copy(ax.transAxes, fig=figure, y=-LEGEND_DROP, units="points")
        ax.legend(handles=handles, loc="upper center", bbox_to_anchor=(0.5, 0.0), bbox_transform=under, ncols=3,
                  **legend_options)
    else:
        ax.legend(handles=handles, loc="best", **legend_options)
    origin = _projection_origin(field)
    if origin is not None:
        east, north = _origin_text(origin)
        ax.annotate(f"local projection about ({east}, {north})", (0.0, 1.0), xycoords="axes fraction",
                    xytext=(0, 3), textcoords="offset points", fontsize=7, ha="left", va="bottom")
    if title:
        ax.set_title(title)
    return figure


def plot_time_series(series: Mapping[str, tuple[Sequence[float], Sequence[float]]], *, ylabel: str,
                     title: str = "", xlabel: str = "time (s)", ax: Axes | None = None,
                     hlines: Mapping[str, float] | None = None) -> Figure:
    """Time series, one line per label, as the seed paper's Figs. 11 (headings) and 12 (deflections).

    ``series`` maps a label to ``(t_array, y_array)``; ``t`` in seconds, ``y`` in whatever unit ``ylabel``
    names (the CLI passes degrees). The paper's labels keep the colours of :func:`plot_paths` (the white
    "Optimal" becomes black on white). ``hlines`` maps a label to a constant drawn as a grey dotted line, e.g.
    ``{"+20° limit": 20, "-20° limit": -20}`` for the thruster's deflection range. Draws on ``ax`` when given,
    else on a new headless :class:`Figure`; returns the figure.
    """
    if not isinstance(series, Mapping):
        raise ValueError(f"series must be a mapping label -> (t_array, y_array), got {type(series).__name__}")
    checked = {str(label): _xy(f"series[{label!r}]", value) for label, value in series.items()}
    limits: dict[str, float] = {}
    for label, value in (hlines or {}).items():
        level = float(value)
        if not math.isfinite(level):
            raise ValueError(f"hlines[{label!r}] must be a finite number, got {value!r}")
        limits[str(label)] = level
    if ax is None:
        figure = Figure(figsize=(7.0, 3.6), layout="constrained")
        ax = figure.add_subplot()
    else:
        figure = _root_figure(ax)
    for (label, (ts, ys)), style in zip(checked.items(), _styles(list(checked)), strict=True):
        ax.plot(ts, ys, color=style["line_color"], linestyle=style["linestyle"], linewidth=1.6, label=label)
    for label, level in limits.items():
        ax.axhline(level, color="0.4", linestyle=":", linewidth=1.2, label=label)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.grid(True, alpha=0.3)
    if checked or limits:
        ax.legend(loc="best", fontsize=8, framealpha=0.85)
    if title:
        ax.set_title(title)
    return figure


def save_figure(fig: Figure, path: str | os.PathLike, dpi: int = 120) -> Path:
    """Write ``fig`` to ``path`` atomically; the format (png, pdf or svg) comes from the suffix.

    Parent directories are created. The figure goes to a temporary file in the same directory which then
    replaces ``path`` (``os.replace``), so readers never see a half-written file and a failure leaves any
    previous file untouched and no temporary behind. ``dpi`` is dots per inch (raster resolution of PNGs).
    Returns the path written.
    """
    target = Path(path)
    fmt = target.suffix.lower().lstrip(".")
    if fmt not in SAVE_FORMATS:
        raise ValueError(f"cannot infer the figure format of {os.fspath(path)!r}: the suffix must be one of "
                         f"{', '.join('.' + f for f in SAVE_FORMATS)}")
    target.parent.mkdir(parents=True, exist_ok=True)
    temporary = target.with_name(f".{target.name}.{uuid.uuid4().hex}.tmp")
    # os.open with mode 0o666 lets the umask set the permissions, as for a file written directly.
    descriptor = os.open(temporary, os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_BINARY", 0), 0o666)
    # Drop the creation date from vector formats so that the same figure gives the same bytes.
    metadata = {"pdf": {"CreationDate": None}, "svg": {"Date": None}}.get(fmt)
    try:
        with os.fdopen(descriptor, "wb") as stream:
            fig.savefig(stream, format=fmt, dpi=dpi, metadata=metadata)
            stream.flush()
            os.fsync(stream.fileno())
        os.replace(temporary, target)
    except BaseException:
        temporary.unlink(missing_ok=True)
        raise
    return target


# ---------------------------------------------------------------------------------------------------------------
# The environment's renderer
# ---------------------------------------------------------------------------------------------------------------

def _vehicle_outline(x: float, y: float, heading: float, length: float) -> np.ndarray:
    """Corners [m] of the vehicle glyph at ``(x, y)`` [m], nose along ``heading`` [rad, counter-clockwise from +x]."""
    c, s = math.cos(heading), math.sin(heading)
    forward, port = VEHICLE_GLYPH[:, 0] * length, VEHICLE_GLYPH[:, 1] * length
    return np.column_stack([x + c * forward - s * port, y + s * forward + c * port])


class _Readout:
    """The frame's text box (time, distance to goal, heading, deflection), drawn from cached glyph masks.

    Matplotlib lays text out and rasterises it glyph by glyph in Python: drawing the four changing values as a
    :class:`~matplotlib.text.Text` was most of a frame's cost. Here every character is rasterised once, by
    matplotlib itself (black on a transparent Agg canvas, pen on a whole pixel), and a frame blends the cached
    coverage masks into the canvas's pixel buffer. The font is monospaced and the geometry is in whole pixels
    at the canvas's ``dpi``: ``advance`` pixels per character, rows ``line`` pixels apart, ``pad`` pixels of
    padding, a ``width`` x ``height`` pixel box (white, opacity :data:`READOUT_BOX_ALPHA`, a one-pixel grey
    edge). Labels and units are composed once per box; only the values are blended per frame.
    """

    def __init__(self, font: FontProperties, dpi: float):
        self.font, self.dpi = font, float(dpi)
        self._glyphs: dict[str, tuple[np.ndarray, int, int]] = {}   # char -> (coverage, column, row offsets)
        size = font.get_size_in_points() * self.dpi / 72.0          # font size in pixels
        self._cell = int(math.ceil(3.0 * size)) + 4                 # scratch cell per character [px]
        labels = "".join(label + unit for label, unit in READOUT_ROWS)
        self._rasterise(set(labels) | set(READOUT_FIGURES) | {"0"})
        probe = FigureCanvasAgg(Figure(dpi=self.dpi)).get_renderer()
        width = probe.get_text_width_height_descent("0" * 10, font, ismath=False)[0] / 10.0
        self.advance = max(1, round(width))
        masks = [self._glyphs[c] for c in set(labels) | set(READOUT_FIGURES) if self._glyphs[c][0].size]
        self.ascent = max(-row for _, _, row in masks)              # rows above the baseline
        self.descent = max(row + mask.shape[0] for mask, _, row in masks)
        self.line = max(round(READOUT_LINE_SPACING * size), self.ascent + self.descent)
        self.pad = max(1, round(READOUT_PAD * size))
        columns = READOUT_LABEL_CHARS + READOUT_VALUE_CHARS + max(len(unit) for _, unit in READOUT_ROWS)
        self.width = 2 * self.pad + columns * self.advance
        self.height = 2 * self.pad + (len(READOUT_ROWS) - 1) * self.line + self.ascent + self.descent
        # The static block, premultiplied: colour (0..1) times opacity, and opacity.
        opacity = np.full((self.height, self.width), READOUT_BOX_ALPHA, dtype=np.float32)
        colour = np.full((self.height, self.width), READOUT_BOX_ALPHA, dtype=np.float32)
        edge = np.zeros((self.height, self.width), dtype=bool)
        edge[[0, -1], :] = edge[:, [0, -1]] = True
        opacity[edge], colour[edge] = 1.0, READOUT_EDGE_GREY
        for index, (label, unit) in enumerate(READOUT_ROWS):
            self._blend_text(colour, opacity, label, 0, index)
            self._blend_text(colour, opacity, unit, READOUT_LABEL_CHARS + READOUT_VALUE_CHARS, index)
        self._colour, self._opacity = colour[:, :, None] * 255.0, opacity[:, :, None]

    def _rasterise(self, chars) -> None:
        """Rasterise ``chars`` not cached yet: one scratch canvas, one cell per character, pen on whole pixels."""
        todo = sorted(set(chars) - set(self._glyphs))
        if not todo:
            return
        cell = self._cell
        figure = Figure(figsize=(cell * len(todo) / self.dpi, cell / self.dpi), dpi=self.dpi, facecolor="none")
        canvas = FigureCanvasAgg(figure)
        pen = cell // 3
        for k, char in enumerate(todo):
            figure.text((k * cell + pen) / (cell * len(todo)), pen / cell, char, fontproperties=self.font,
                        ha="left", va="baseline", color="black")
        canvas.draw()
        coverage = np.asarray(canvas.buffer_rgba())[:, :, 3].astype(np.float32) / 255.0
        baseline_row = coverage.shape[0] - pen   # first buffer row below the baseline
        for k, char in enumerate(todo):
            block = coverage[:, k * cell:(k + 1) * cell]
            rows, cols = np.nonzero(block.any(axis=1))[0], np.nonzero(block.any(axis=0))[0]
            if rows.size == 0:   # a space
                self._glyphs[char] = (np.zeros((0, 0), np.float32), 0, 0)
                continue
            self._glyphs[char] = (block[rows[0]:rows[-1] + 1, cols[0]:cols[-1] + 1].copy(), int(cols[0]) - pen,
                                  int(rows[0]) - baseline_row)

    def _glyph_spans(self, text: str, column: int, row: int):
        """(coverage, row slice, column slice) of each visible character of ``text`` from character ``column``
        of text row ``row``, in pixels of the box (clipped to it)."""
        self._rasterise(text)
        baseline = self.pad + self.ascent + row * self.line
        for k, char in enumerate(text):
            mask, dx, dy = self._glyphs[char]
            if not mask.size:
                continue
            top, left = baseline + dy, self.pad + (column + k) * self.advance + dx
            r0, c0 = max(top, 0), max(left, 0)
            r1, c1 = min(top + mask.shape[0], self.height), min(left + mask.shape[1], self.width)
            if r0 < r1 and c0 < c1:
                yield mask[r0 - top:r1 - top, c0 - left:c1 - left], slice(r0, r1), slice(c0, c1)

    def _blend_text(self, colour: np.ndarray, opacity: np.ndarray, text: str, column: int, row: int) -> None:
        for mask, rows, cols in self._glyph_spans(text, column, row):
            colour[rows, cols] *= 1.0 - mask                      # black ink over the premultiplied block
            opacity[rows, cols] = opacity[rows, cols] * (1.0 - mask) + mask

    def _value_texts(self, values: Sequence[str]) -> list[tuple[str, int]]:
        if len(values) != len(READOUT_ROWS):
            raise ValueError(f"values must hold {len(READOUT_ROWS)} strings (one a row), got {len(values)}")
        end = READOUT_LABEL_CHARS + READOUT_VALUE_CHARS   # values end here (right-aligned)
        return [(text, end - len(text)) for text in map(str, values)]

    def paint(self, rgba: np.ndarray, left: int, top: int, values: Sequence[str]) -> None:
        """Blend the box with ``values`` (one string a row) into ``rgba`` (an ``(H, W, 4)`` ``uint8`` buffer,
        row 0 at the top) with its top-left pixel at column ``left``, row ``top``; clipped to the buffer."""
        r0, c0 = max(top, 0), max(left, 0)
        r1, c1 = min(top + self.height, rgba.shape[0]), min(left + self.width, rgba.shape[1])
        if r0 >= r1 or c0 >= c1:
            return
        box = (slice(r0 - top, r1 - top), slice(c0 - left, c1 - left))
        region = rgba[r0:r1, c0:c1, :3].astype(np.float32)
        region *= 1.0 - self._opacity[box]
        region += self._colour[box]
        shift_r, shift_c = r0 - top, c0 - left
        for row, (text, column) in enumerate(self._value_texts(values)):
            for mask, rows, cols in self._glyph_spans(text, column, row):
                target = (slice(rows.start - shift_r, rows.stop - shift_r),
                          slice(cols.start - shift_c, cols.stop - shift_c))
                clipped = region[target]
                clipped *= 1.0 - mask[:clipped.shape[0], :clipped.shape[1], None]
        rgba[r0:r1, c0:c1, :3] = np.rint(region).astype(np.uint8)

    def image(self, values: Sequence[str]) -> np.ndarray:
        """The box with ``values`` as an ``(height, width, 4)`` ``uint8`` RGBA image (straight alpha), for
        canvases that cannot blit (the box is then an image artist of the full redraw)."""
        colour, opacity = self._colour[:, :, 0] / 255.0, self._opacity[:, :, 0].copy()
        for row, (text, column) in enumerate(self._value_texts(values)):
            self._blend_text(colour, opacity, text, column, row)
        grey = np.divide(colour, opacity, out=np.zeros_like(colour), where=opacity > 0)
        out = np.empty((self.height, self.width, 4), dtype=np.uint8)
        out[:, :, :3] = np.rint(255.0 * np.clip(grey, 0.0, 1.0))[:, :, None]
        out[:, :, 3] = np.rint(255.0 * opacity)
        return out


def _rgb(rgba: np.ndarray) -> np.ndarray:
    """A contiguous ``(H, W, 3)`` copy of an RGBA buffer, channel by channel: several times faster than copying
    the strided ``rgba[:, :, :3]`` view in one go (``docs/benchmarks.md``)."""
    out = np.empty(rgba.shape[:2] + (3,), dtype=np.uint8)
    for channel in range(3):
        out[:, :, channel] = rgba[:, :, channel]
    return out


class EnvRenderer:
    """Draws an :class:`~auv_current_env.env.AUVCurrentEnv`: static background once, dynamic artists per frame.

    ``render_mode`` is ``"rgb_array"`` (off-screen Agg canvas; :meth:`draw` returns an ``(height, width, 3)``
    ``uint8`` array) or ``"human"`` (a pyplot window; :meth:`draw` returns None). ``width`` and ``height`` are
    the frame size in pixels at ``dpi`` dots per inch. ``background_interval`` [s of simulated time] is how
    far time may move before an unsteady field's background is redrawn (see the module docstring);
    ``resolution`` is the number of field samples along the domain's longer side.

    The renderer reads ``env.scenario``, ``env.state``, ``env.time``, ``env.trajectory``,
    ``env.config.goal_radius`` and ``env.metadata["render_fps"]``.
    """

    def __init__(self, render_mode: str, width: int = 640, height: int = 640, dpi: int = 100, *,
                 background_interval: float = UNSTEADY_BACKGROUND_INTERVAL, resolution: int = 120):
        if render_mode not in RENDER_MODES:
            raise ValueError(f"render_mode must be one of {RENDER_MODES}, got {render_mode!r}")
        for name, value in (("width", width), ("height", height)):
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or not 16 <= value <= 10000:
                raise ValueError(f"{name} must be an integer number of pixels in [16, 10000], got {value!r}")
        if isinstance(dpi, bool) or not isinstance(dpi, (int, float, np.integer, np.floating)) \
                or not (math.isfinite(dpi) and dpi > 0):
            raise ValueError(f"dpi must be a positive number of dots per inch, got {dpi!r}")
        interval = float(background_interval)
        if not (math.isfinite(interval) and interval > 0.0):
            raise ValueError(f"background_interval must be a positive number of seconds, got {background_interval!r}")
        _field_grid((0.0, 1.0, 0.0, 1.0), resolution)  # validates resolution
        self.render_mode = render_mode
        self.width, self.height, self.dpi = int(width), int(height), float(dpi)
        self.background_interval = interval
        self.resolution = int(resolution)
        self._figure: Figure | None = None
        self._canvas = None
        self._draw_connection: int | None = None
        self._blit = True
        self._interactive = False
        self._pyplot = None
        self._background = None          # pixel buffer of the static layer
        self._background_time = 0.0      # s, the instant the background's current field shows
        self._steady = True
        self._norm: Normalize | None = None
        self._extend = "neither"
        self._axes: Axes | None = None
        self._image = None               # the speed colour map
        self._arrows = None              # current arrows of an unsteady field
        self._title = None
        self._trail: Line2D | None = None
        self._vehicle: Polygon | None = None
        self._readout = None
        self._vehicle_length = 1.0       # m
        self._pause = 0.1                # s per frame in "human" mode

    # -- figure ------------------------------------------------------------------------------------------------
    def _ensure_figure(self) -> None:
        if self._figure is not None:
            if self.render_mode != "human" or self._pyplot.fignum_exists(self._figure.number):
                return
            self._release()  # the window was closed: open a new one
        size = (self.width / self.dpi, self.height / self.dpi)
        if self.render_mode == "human":
            import matplotlib.pyplot as plt

            self._pyplot = plt
            figure = plt.figure(figsize=size, dpi=self.dpi)
            self._interactive = type(figure.canvas).required_interactive_framework is not None
            if self._interactive:
                figure.canvas.manager.set_window_title("auv-current-env")
                plt.show(block=False)
            else:
                warnings.warn(f"render_mode='human' with the non-interactive matplotlib backend "
                              f"{plt.get_backend()!r}: frames are drawn but no window can be shown; use "
                              f"render_mode='rgb_array' or an interactive backend (e.g. MPLBACKEND=TkAgg)",
                              UserWarning, stacklevel=4)
        else:
            figure = Figure(figsize=size, dpi=self.dpi)
            FigureCanvasAgg(figure)
        self._figure, self._canvas = figure, figure.canvas
        self._blit = bool(getattr(self._canvas, "supports_blit", False))
        self._draw_connection = self._canvas.mpl_connect("draw_event", self._on_full_draw)

    def _release(self) -> None:
        if self._figure is not None:
            if self._draw_connection is not None:
                self._canvas.mpl_disconnect(self._draw_connection)
            if self._pyplot is not None:
                self._pyplot.close(self._figure)
            self._figure.clear()
        self._figure = self._canvas = self._draw_connection = None
        self._background = self._axes = self._trail = self._vehicle = self._readout_image = None

    def _on_full_draw(self, event) -> None:
        """After any full draw (ours, or a window resize): cache the static layer, then add the dynamic one."""
        if self._trail is None or not self._blit:
            return
        self._background = self._canvas.copy_from_bbox(self._figure.bbox)
        self._place_readout()
        self._draw_dynamic()

    # -- background ----------------------------------------------------------------------------------------------
    def reset(self, env) -> None:
        """Start an episode: fix the colour scale and draw the static background of ``env.scenario``."""
        self._ensure_figure()
        scenario = env.scenario
        field = scenario.field
        self._steady = bool(getattr(field, "steady", False))
        x, y = _field_grid(_check_bounds(scenario.bounds), self.resolution)
        if self._steady:
            times = [0.0]
        else:
            times = np.linspace(0.0, float(scenario.time_limit), UNSTEADY_COLOUR_SAMPLES) + float(env.time)
        speeds = np.stack([np.hypot(*_sample_velocity(field, x, y, float(t))) for t in times])
        self._norm, self._extend = _speed_scale(speeds)
        self._draw_background(env)

    def _draw_background(self, env) -> None:
        """Build the whole figure: the static layer (field, bounds, markers, title) and the dynamic artists.

        A steady field gets streamlines; an unsteady one gets arrows of the current at ``env.time``, which
        :meth:`_refresh_current` updates cheaply.
        """
        scenario = env.scenario
        bounds = _check_bounds(scenario.bounds)
        xmin, xmax, ymin, ymax = bounds
        snapshot = 0.0 if self._steady else float(env.time)
        figure = self._figure
        figure.clear()
        figure.subplots_adjust(left=0.12, right=0.9, bottom=0.08, top=0.95)
        ax = figure.add_subplot()
        self._axes = ax
        self._image, _, _, land = _draw_field(ax, scenario.field, bounds, snapshot, self.resolution,
                                              self._steady, "viridis", norm=self._norm)
        self._arrows = None if self._steady else self._add_arrows(ax, scenario.field, bounds, snapshot)
        colour_axes = make_axes_locatable(ax).append_axes("right", size="4%", pad=0.12)
        figure.colorbar(self._image, cax=colour_axes, label=SPEED_LABEL, extend=self._extend)
        margin = 0.03 * max(xmax - xmin, ymax - ymin)
        ax.set_xlim(xmin - margin, xmax + margin)
        ax.set_ylim(ymin - margin, ymax + margin)
        ax.set_facecolor(OUTSIDE_COLOR)
        ax.add_patch(Rectangle((xmin, ymin), xmax - xmin, ymax - ymin, fill=False, edgecolor="black",
                               linewidth=1.2, linestyle="--", zorder=2))
        start, goal = np.asarray(scenario.start, float), np.asarray(scenario.goal, float)
        ax.plot([start[0], goal[0]], [start[1], goal[1]], color="white", linewidth=0.8, linestyle=(0, (4, 4)),
                alpha=0.7, zorder=3)
        markers = _draw_start_goal(ax, start, goal, float(env.config.goal_radius))
        self._title = ax.set_title(self._title_text(scenario.name, snapshot), fontsize=11)
        # Dynamic artists: animated, so a full draw leaves them out of the cached background.
        self._vehicle_length = VEHICLE_GLYPH_FRACTION * max(xmax - xmin, ymax - ymin)
        self._trail = Line2D([], [], color=TRAJECTORY_COLOR, linewidth=1.8, label="trajectory", zorder=7,
                             animated=self._blit)
        ax.add_line(self._trail)
        self._vehicle = Polygon(_vehicle_outline(start[0], start[1], 0.0, self._vehicle_length), closed=True,
                                facecolor=VEHICLE_COLOR, edgecolor="black", linewidth=1.0, zorder=8,
                                animated=self._blit)
        ax.add_patch(self._vehicle)
        self._add_readout(ax)
        handles = [*markers, self._trail] + ([land] if land is not None else [])
        ax.legend(handles=handles, loc="lower right", fontsize=7.5, framealpha=0.85)
        self._update_dynamic(env)
        self._cache_background()
        self._background_time = snapshot

    def _title_text(self, name: str, snapshot: float) -> str:
        return name if self._steady else f"{name}  (current at t = {snapshot:.0f} s)"

    def _add_arrows(self, ax: Axes, field, bounds, t: float):
        """Arrows of the current at time ``t`` [s]; an arrow of the colour scale's top speed spans 0.9 cells."""
        x, y = _field_grid(bounds, UNSTEADY_ARROWS)
        u, v = _sample_velocity(field, x, y, t)
        cell = max(bounds[1] - bounds[0], bounds[3] - bounds[2]) / UNSTEADY_ARROWS
        return ax.quiver(x, y, np.ma.masked_invalid(u), np.ma.masked_invalid(v), color=ARROW_COLOR, angles="xy",
                         scale_units="xy", scale=self._norm.vmax / (0.9 * cell), width=0.0028, zorder=1)

    def _refresh_current(self, env) -> None:
        """Show an unsteady field at ``env.time``: new speed image, arrows and title, then re-cache the layer."""
        scenario = env.scenario
        bounds = _check_bounds(scenario.bounds)
        snapshot = float(env.time)
        x, y = _field_grid(bounds, self.resolution)
        self._image.set_data(np.ma.masked_invalid(np.hypot(*_sample_velocity(scenario.field, x, y, snapshot))))
        ax, ay = _field_grid(bounds, UNSTEADY_ARROWS)
        u, v = _sample_velocity(scenario.field, ax, ay, snapshot)
        self._arrows.set_UVC(np.ma.masked_invalid(u), np.ma.masked_invalid(v))
        self._title.set_text(self._title_text(scenario.name, snapshot))
        self._cache_background()
        self._background_time = snapshot

    def _cache_background(self) -> None:
        self._background = None
        self._canvas.draw()       # fires _on_full_draw, which caches the background
        if not self._blit:
            self._background = True  # nothing to cache: every frame is a full draw

    def _add_readout(self, ax: Axes) -> None:
        """Prepare the text box (see :class:`_Readout`), at the canvas's dpi, and place it.

        Blitting canvases get it blended into the pixel buffer each frame; others get an image artist that
        the full redraw draws.
        """
        font = FontProperties(family="DejaVu Sans Mono", size=READOUT_FONT_SIZE)
        dpi = float(self._figure.dpi)
        if self._readout is None or self._readout.dpi != dpi:
            self._readout = _Readout(font, dpi)
        self._readout_values = ("", "", "", "")
        self._readout_image = None
        if not self._blit:
            self._readout_image = self._figure.figimage(self._readout.image(self._readout_values), origin="upper",
                                                        zorder=10)
        self._place_readout()

    def _place_readout(self) -> None:
        """The box's top-left pixel: 2 % of the axes in from their top-left corner, in pixels of the canvas now
        (again after every full draw, since a window may resize or change the figure's dpi)."""
        dpi = float(self._figure.dpi)
        if self._readout.dpi != dpi:
            self._readout = _Readout(self._readout.font, dpi)
        x, y = self._axes.transAxes.transform((0.02, 0.98))
        height = int(round(self._figure.bbox.height))
        self._readout_left, self._readout_top = int(round(x)), height - int(round(y))
        if self._readout_image is not None:
            self._readout_image.ox = self._readout_left
            self._readout_image.oy = height - self._readout_top - self._readout.height

    # -- frames --------------------------------------------------------------------------------------------------
    def _update_dynamic(self, env) -> None:
        state = np.asarray(env.state, dtype=float)
        x, y, heading, deflection = float(state[0]), float(state[1]), float(state[2]), float(state[6])
        trajectory = np.asarray(env.trajectory, dtype=float).reshape(-1, 3)
        self._trail.set_data(trajectory[:, 1], trajectory[:, 2])
        self._vehicle.set_xy(_vehicle_outline(x, y, heading, self._vehicle_length))
        goal = np.asarray(env.scenario.goal, dtype=float)
        distance = math.hypot(x - goal[0], y - goal[1])
        self._readout_values = (f"{env.time:.1f}", f"{distance:.1f}", f"{math.degrees(heading) % 360.0:.1f}",
                                f"{math.degrees(deflection):+.1f}")
        if self._readout_image is not None:
            self._readout_image.set_data(self._readout.image(self._readout_values))

    def _draw_dynamic(self) -> None:
        """Draw the dynamic layer over the restored background: trail, vehicle, then the text box."""
        for artist in (self._trail, self._vehicle):
            self._axes.draw_artist(artist)
        self._readout.paint(np.asarray(self._canvas.buffer_rgba()), self._readout_left, self._readout_top,
                            self._readout_values)

    def draw(self, env):
        """Draw the current frame of ``env``: an ``(H, W, 3)`` ``uint8`` array ("rgb_array") or None ("human")."""
        if self._figure is None or self._background is None or self._axes is None:
            self.reset(env)
        elif self.render_mode == "human" and not self._pyplot.fignum_exists(self._figure.number):
            self.reset(env)  # the window was closed
        elif not self._steady and abs(float(env.time) - self._background_time) >= self.background_interval:
            self._refresh_current(env)
        self._update_dynamic(env)
        if self._blit:
            self._canvas.restore_region(self._background)
            self._draw_dynamic()
        else:  # a canvas without blitting (some GUI backends): full redraw, the text box as an image artist
            self._place_readout()
            self._canvas.draw_idle()
        if self.render_mode == "rgb_array":
            return _rgb(np.asarray(self._canvas.buffer_rgba()))
        if self._blit:
            self._canvas.blit(self._figure.bbox)
        if self._interactive:
            fps = float(env.metadata.get("render_fps") or 10)
            self._pyplot.pause(1.0 / fps)
        return None

    def close(self) -> None:
        """Release the figure (and close the window in "human" mode); a later draw opens a new one."""
        self._release()
