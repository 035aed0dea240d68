"""The look of every figure: colours, markers, line widths, the text box and the path styles.

Units: sizes in points, opacities and grey levels in [0, 1], times in seconds of simulated time.
"""

from __future__ import annotations

from typing import Any

import numpy as np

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
