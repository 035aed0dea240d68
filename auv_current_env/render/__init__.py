"""Drawing the environment and the report figures, with matplotlib only.

One module a concern:

* :mod:`~auv_current_env.render.frames`: :class:`EnvRenderer`, behind ``AUVCurrentEnv.render()``: frames as
  ``rgb_array`` (off-screen, Agg canvas, no pyplot) or in a ``human`` window, the background cached once an
  episode;
* :mod:`~auv_current_env.render.figures`: report helpers for the evaluation CLI, in the layout of the seed paper's
  figures: :func:`plot_paths` (trajectories over the field, Figs. 8-10), :func:`plot_time_series` (headings,
  Fig. 11, and thruster deflections, Fig. 12) and :func:`save_figure` (atomic write); plain
  :class:`~matplotlib.figure.Figure` objects, never pyplot ones, so they work headless and leak nothing;
* :mod:`~auv_current_env.render.field`: the current field on a map (:func:`plot_field`), shared by both;
* :mod:`~auv_current_env.render.style`: the colours, markers, line widths and text-box layout.

Units: positions in metres, speeds in m/s, times in seconds; headings and deflections are read in radians
and shown in degrees.
"""

from auv_current_env.render.field import LAND_RGBA, plot_field
from auv_current_env.render.figures import coinciding_paths, paths_view, plot_paths, plot_time_series, save_figure
from auv_current_env.render.frames import EnvRenderer, Readout
from auv_current_env.render.style import (
    ARROW_COLOR,
    COINCIDE_FRACTION,
    FALLBACK_STYLES,
    GOAL_STYLE,
    LEGEND_DROP,
    OUTSIDE_COLOR,
    PATH_STYLES,
    PATH_VIEW_MARGIN,
    PATH_WIDTH,
    PATH_ZOOM_AREA,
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
    SAVE_FORMATS,
    SPEED_LABEL,
    STACK_MARKERS,
    STACK_STEP,
    STACK_WIDEST,
    START_STYLE,
    STREAMLINE_COLOR,
    STREAMLINE_DENSITY,
    TRAJECTORY_COLOR,
    UNSTEADY_ARROWS,
    UNSTEADY_BACKGROUND_INTERVAL,
    UNSTEADY_COLOUR_SAMPLES,
    VEHICLE_COLOR,
    VEHICLE_GLYPH,
    VEHICLE_GLYPH_FRACTION,
)

__all__ = [
    "EnvRenderer",
    "UNSTEADY_BACKGROUND_INTERVAL",
    "coinciding_paths",
    "paths_view",
    "plot_field",
    "plot_paths",
    "plot_time_series",
    "save_figure",
    # the text box and the style constants
    "Readout",
    "LAND_RGBA",
    "ARROW_COLOR",
    "COINCIDE_FRACTION",
    "FALLBACK_STYLES",
    "GOAL_STYLE",
    "LEGEND_DROP",
    "OUTSIDE_COLOR",
    "PATH_STYLES",
    "PATH_VIEW_MARGIN",
    "PATH_WIDTH",
    "PATH_ZOOM_AREA",
    "READOUT_BOX_ALPHA",
    "READOUT_EDGE_GREY",
    "READOUT_FIGURES",
    "READOUT_FONT_SIZE",
    "READOUT_LABEL_CHARS",
    "READOUT_LINE_SPACING",
    "READOUT_PAD",
    "READOUT_ROWS",
    "READOUT_VALUE_CHARS",
    "RENDER_MODES",
    "SAVE_FORMATS",
    "SPEED_LABEL",
    "STACK_MARKERS",
    "STACK_STEP",
    "STACK_WIDEST",
    "START_STYLE",
    "STREAMLINE_COLOR",
    "STREAMLINE_DENSITY",
    "TRAJECTORY_COLOR",
    "UNSTEADY_ARROWS",
    "UNSTEADY_COLOUR_SAMPLES",
    "VEHICLE_COLOR",
    "VEHICLE_GLYPH",
    "VEHICLE_GLYPH_FRACTION",
]
