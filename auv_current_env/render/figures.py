"""Report figures for the evaluation CLI, in the layout of the seed paper's figures.

:func:`plot_paths` (trajectories over the field, Figs. 8-10), :func:`plot_time_series` (headings, Fig. 11, and
thruster deflections, Fig. 12), :func:`paths_view` and :func:`coinciding_paths` (the view and the stacking of
paths that coincide) and :func:`save_figure` (atomic write). They build plain :class:`~matplotlib.figure.Figure`
objects, never pyplot ones, so they work headless and leak nothing.
"""

from __future__ import annotations

import math
import os
import uuid
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib import patheffects
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Circle
from matplotlib.transforms import offset_copy

from auv_current_env.render.field import (
    check_bounds,
    draw_field,
    origin_text,
    projection_origin,
)
from auv_current_env.render.style import (
    COINCIDE_FRACTION,
    FALLBACK_STYLES,
    GOAL_STYLE,
    LEGEND_DROP,
    PATH_STYLES,
    PATH_VIEW_MARGIN,
    PATH_WIDTH,
    PATH_ZOOM_AREA,
    SAVE_FORMATS,
    SPEED_LABEL,
    STACK_MARKERS,
    STACK_STEP,
    STACK_WIDEST,
    START_STYLE,
)

__all__ = ["paths_view", "coinciding_paths", "plot_paths", "plot_time_series", "save_figure", "draw_start_goal"]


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
    xmin, xmax, ymin, ymax = bounds = check_bounds(bounds)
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


def draw_start_goal(ax: Axes, start, goal, goal_radius: float) -> list[Line2D]:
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
    bounds = check_bounds(bounds)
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
    image, _, extend, land = draw_field(ax, field, bounds, t, 120, True, "viridis", view=view)
    # The colour bar as an inset beside the axes: it follows their box as the equal aspect shrinks it.
    colour_axes = ax.inset_axes((1.03, 0.0, 0.035 if not wide else 0.02, 1.0))
    ax.figure.colorbar(image, cax=colour_axes, label=SPEED_LABEL, extend=extend)
    tolerance = COINCIDE_FRACTION * max(view[1] - view[0], view[3] - view[2])
    groups = coinciding_paths(checked, tolerance) if len(checked) > 1 else []
    _draw_paths(ax, checked, groups)
    draw_start_goal(ax, start, goal, radius)
    _paths_legend(ax, figure, land, groups, tolerance, wide)
    origin = projection_origin(field)
    if origin is not None:
        east, north = origin_text(origin)
        ax.annotate(f"local projection about ({east}, {north})", (0.0, 1.0), xycoords="axes fraction",
                    xytext=(0, 3), textcoords="offset points", fontsize=7, ha="left", va="bottom")
    if title:
        ax.set_title(title)
    return figure


def _draw_paths(ax: Axes, paths: Mapping[str, tuple[np.ndarray, np.ndarray]], groups: list[list[str]]) -> None:
    """Each path in its style; the paths of each group of ``groups`` (labels that coincide at the map's scale)
    stacked, the first widest, each with a marker of its own (:func:`plot_paths`)."""
    checked = paths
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


def _paths_legend(ax: Axes, figure: Figure, land, groups: list[list[str]], tolerance: float, wide: bool) -> None:
    """The legend of :func:`plot_paths`: every drawn path, the start and goal, land when shown, a title saying
    which paths are stacked; under the map when the view is a strip (``wide``)."""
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
