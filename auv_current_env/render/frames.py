"""The environment's renderer behind ``AUVCurrentEnv.render()``: frames as ``rgb_array`` or in a ``human`` window.

Each episode :class:`EnvRenderer` draws a static background once (current speed as a colour map with a colour
bar, streamlines, domain bounds, start, goal and goal circle, title) and caches it as a pixel buffer; every frame
restores that buffer and draws only the dynamic artists on top (trajectory, vehicle glyph, text box).
``"rgb_array"`` renders off-screen on a :class:`~matplotlib.figure.Figure` with an Agg canvas (headless, no
pyplot); ``"human"`` opens a pyplot window and paces it with ``plt.pause(1 / render_fps)``.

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
masks (:class:`Readout`) and copying the RGB planes; measured in ``docs/benchmarks.md`` ("Recording an
episode").

Unsteady fields
---------------
The background of a steady field (``field.steady`` True) is drawn once per episode, with streamlines. An
unsteady field (``steady`` False or missing) is shown at one instant, named in the title, with arrows of the
instantaneous current instead of streamlines (streamlines of a snapshot are not the paths water follows, and
integrating them at every redraw would cost more than the frame). When the simulated time has moved
``background_interval`` (:data:`~auv_current_env.render.style.UNSTEADY_BACKGROUND_INTERVAL`, 20 s, by default)
past that instant, the next frame first refreshes the speed image, the arrows and the title and re-caches the
layer (one full canvas draw): at the default control period of 1 s that is once every 20 frames, not every
frame. The colour scale and the arrow scale stay fixed for the episode, from the speeds sampled at nine instants
over the scenario's time limit, so snapshots compare.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Sequence

import numpy as np
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.colors import Normalize
from matplotlib.figure import Figure
from matplotlib.font_manager import FontProperties
from matplotlib.lines import Line2D
from matplotlib.patches import Polygon, Rectangle
from mpl_toolkits.axes_grid1 import make_axes_locatable

from auv_current_env.checks import integer, positive
from auv_current_env.render.field import (
    check_bounds,
    draw_field,
    field_grid,
    sample_velocity,
    speed_scale,
)
from auv_current_env.render.figures import draw_start_goal
from auv_current_env.render.style import (
    ARROW_COLOR,
    OUTSIDE_COLOR,
    READOUT_BOX_ALPHA,
    READOUT_EDGE_GREY,
    READOUT_FIGURES,
    READOUT_FONT_SIZE,
    READOUT_LABEL_CHARS,
    READOUT_LINE_SPACING,
    READOUT_PAD,
    READOUT_ROWS,
    READOUT_VALUE_CHARS,
    RENDER_MODES,
    SPEED_LABEL,
    TRAJECTORY_COLOR,
    UNSTEADY_ARROWS,
    UNSTEADY_BACKGROUND_INTERVAL,
    UNSTEADY_COLOUR_SAMPLES,
    VEHICLE_COLOR,
    VEHICLE_GLYPH,
    VEHICLE_GLYPH_FRACTION,
)

__all__ = ["EnvRenderer", "Readout", "vehicle_outline"]


def vehicle_outline(x: float, y: float, heading: float, length: float) -> np.ndarray:
    """Corners [m] of the vehicle glyph at ``(x, y)`` [m], nose along ``heading`` [rad, counter-clockwise from +x]."""
    c, s = math.cos(heading), math.sin(heading)
    forward, port = VEHICLE_GLYPH[:, 0] * length, VEHICLE_GLYPH[:, 1] * length
    return np.column_stack([x + c * forward - s * port, y + s * forward + c * port])


class Readout:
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
    """A contiguous ``(H, W, 3)`` copy of an RGBA buffer, channel by channel: cheaper than copying the strided
    ``rgba[:, :, :3]`` view in one go (``docs/benchmarks.md``)."""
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
            integer(name, value, at_least=16, at_most=10000)
        positive("dpi", dpi, "dots per inch")
        interval = positive("background_interval", background_interval, "s")
        field_grid((0.0, 1.0, 0.0, 1.0), resolution)  # validates resolution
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
        x, y = field_grid(check_bounds(scenario.bounds), self.resolution)
        if self._steady:
            times = [0.0]
        else:
            times = np.linspace(0.0, float(scenario.time_limit), UNSTEADY_COLOUR_SAMPLES) + float(env.time)
        speeds = np.stack([np.hypot(*sample_velocity(field, x, y, float(t))) for t in times])
        self._norm, self._extend = speed_scale(speeds)
        self._draw_background(env)

    def _draw_background(self, env) -> None:
        """Build the whole figure: the static layer (field, bounds, markers, title) and the dynamic artists.

        A steady field gets streamlines; an unsteady one gets arrows of the current at ``env.time``, which
        :meth:`_refresh_current` updates cheaply.
        """
        scenario = env.scenario
        bounds = check_bounds(scenario.bounds)
        xmin, xmax, ymin, ymax = bounds
        snapshot = 0.0 if self._steady else float(env.time)
        figure = self._figure
        figure.clear()
        figure.subplots_adjust(left=0.12, right=0.9, bottom=0.08, top=0.95)
        ax = figure.add_subplot()
        self._axes = ax
        self._image, _, _, land = draw_field(ax, scenario.field, bounds, snapshot, self.resolution,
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
        markers = draw_start_goal(ax, start, goal, float(env.config.goal_radius))
        self._title = ax.set_title(self._title_text(scenario.name, snapshot), fontsize=11)
        # Dynamic artists: animated, so a full draw leaves them out of the cached background.
        self._vehicle_length = VEHICLE_GLYPH_FRACTION * max(xmax - xmin, ymax - ymin)
        self._trail = Line2D([], [], color=TRAJECTORY_COLOR, linewidth=1.8, label="trajectory", zorder=7,
                             animated=self._blit)
        ax.add_line(self._trail)
        self._vehicle = Polygon(vehicle_outline(start[0], start[1], 0.0, self._vehicle_length), closed=True,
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
        x, y = field_grid(bounds, UNSTEADY_ARROWS)
        u, v = sample_velocity(field, x, y, t)
        cell = max(bounds[1] - bounds[0], bounds[3] - bounds[2]) / UNSTEADY_ARROWS
        return ax.quiver(x, y, np.ma.masked_invalid(u), np.ma.masked_invalid(v), color=ARROW_COLOR, angles="xy",
                         scale_units="xy", scale=self._norm.vmax / (0.9 * cell), width=0.0028, zorder=1)

    def _refresh_current(self, env) -> None:
        """Show an unsteady field at ``env.time``: new speed image, arrows and title, then re-cache the layer."""
        scenario = env.scenario
        bounds = check_bounds(scenario.bounds)
        snapshot = float(env.time)
        x, y = field_grid(bounds, self.resolution)
        self._image.set_data(np.ma.masked_invalid(np.hypot(*sample_velocity(scenario.field, x, y, snapshot))))
        ax, ay = field_grid(bounds, UNSTEADY_ARROWS)
        u, v = sample_velocity(scenario.field, ax, ay, snapshot)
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
        """Prepare the text box (see :class:`Readout`), at the canvas's dpi, and place it.

        Blitting canvases get it blended into the pixel buffer each frame; others get an image artist that
        the full redraw draws.
        """
        font = FontProperties(family="DejaVu Sans Mono", size=READOUT_FONT_SIZE)
        dpi = float(self._figure.dpi)
        if self._readout is None or self._readout.dpi != dpi:
            self._readout = Readout(font, dpi)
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
            self._readout = Readout(self._readout.font, dpi)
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
        self._vehicle.set_xy(vehicle_outline(x, y, heading, self._vehicle_length))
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
