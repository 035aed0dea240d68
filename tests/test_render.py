"""The environment's renderer (rgb_array and headless human mode) and the report figure helpers."""

import math
import warnings

import gymnasium as gym
import numpy as np
import pytest
from matplotlib.collections import LineCollection
from matplotlib.figure import Figure
from matplotlib.patches import Circle

import auv_current_env  # noqa: F401  (registers the ids)
from auv_current_env.currents import UniformCurrent
from auv_current_env.render import (
    UNSTEADY_BACKGROUND_INTERVAL,
    VEHICLE_GLYPH,
    EnvRenderer,
    coinciding_paths,
    paths_view,
    plot_field,
    plot_paths,
    plot_time_series,
    save_figure,
)
from auv_current_env.render.frames import vehicle_outline
from auv_current_env.scenarios import make_scenario

VORTEX_ID = "auv_current_env/R2D4-VortexPair3-v0"
GYRE_ID = "auv_current_env/R2D4-DoubleGyre-v0"
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


@pytest.fixture
def vortex_env():
    env = gym.make(VORTEX_ID, render_mode="rgb_array")
    yield env
    env.close()


@pytest.fixture
def background_calls(monkeypatch):
    """Counts EnvRenderer._draw_background calls (the full, static redraw)."""
    calls = []
    original = EnvRenderer._draw_background

    def spy(self, env):
        calls.append(env.time)
        return original(self, env)

    monkeypatch.setattr(EnvRenderer, "_draw_background", spy)
    return calls


def _pixel(frame: np.ndarray, renderer: EnvRenderer, x: float, y: float) -> np.ndarray:
    """The frame's RGB at the data point (x, y) [m] (display y counts up, image rows down)."""
    px, py = renderer._axes.transData.transform((x, y))
    return frame[frame.shape[0] - 1 - int(round(py)), int(round(px))].astype(int)


def test_rgb_frame_is_uint8_height_width_3(vortex_env):
    vortex_env.reset(seed=0)
    frame = vortex_env.render()
    assert isinstance(frame, np.ndarray)
    assert frame.shape == (640, 640, 3)
    assert frame.dtype == np.uint8
    assert len(np.unique(frame.reshape(-1, 3), axis=0)) > 100  # a picture, not a blank canvas


def test_frames_change_as_the_vehicle_moves_and_reset_clears_the_trajectory(vortex_env):
    vortex_env.reset(seed=0)
    first = vortex_env.render()
    for _ in range(40):
        vortex_env.step(np.array([0.5], dtype=np.float32))
    last = vortex_env.render()
    assert np.count_nonzero(np.any(first != last, axis=2)) > 200
    vortex_env.reset(seed=0)
    after_reset = vortex_env.render()
    assert not np.array_equal(after_reset, last)
    # Same start, same background: the new episode's first frame is the old one's, with no trajectory left.
    np.testing.assert_array_equal(after_reset, first)


def test_steady_background_is_drawn_once_per_episode(vortex_env, background_calls):
    for _episode in range(2):
        vortex_env.reset(seed=0)
        vortex_env.render()
        for _ in range(6):
            vortex_env.step(np.array([0.2], dtype=np.float32))
            vortex_env.render()
    assert vortex_env.unwrapped.scenario.field.steady
    assert len(background_calls) == 2
    assert background_calls == [0.0, 0.0]


def test_vehicle_glyph_points_along_heading_counter_clockwise_from_x(vortex_env):
    heading = 2.0  # rad: up and to the left
    vortex_env.reset(seed=0, options={"start_heading": heading})
    frame = vortex_env.render()
    env = vortex_env.unwrapped
    renderer = env._renderer
    x, y = env.state[:2]
    nose, centre = renderer._axes.transData.transform([renderer._vehicle.get_xy()[0], (x, y)])
    assert math.atan2(nose[1] - centre[1], nose[0] - centre[0]) == pytest.approx(heading, abs=1e-6)
    # In the pixels: the glyph's red fills the point ahead of the vehicle, not the notch behind it.
    length = renderer._vehicle_length
    ahead = _pixel(frame, renderer, x + 0.3 * length * math.cos(heading), y + 0.3 * length * math.sin(heading))
    behind = _pixel(frame, renderer, x - 0.3 * length * math.cos(heading), y - 0.3 * length * math.sin(heading))
    assert ahead[0] > 200 and ahead[1] < 100 and ahead[2] < 100
    assert not (behind[0] > 200 and behind[1] < 100 and behind[2] < 100)
    # The goal star (gold) is visible although the 5 m goal circle is a dot at this scale.
    gold = _pixel(frame, renderer, *env.scenario.goal)
    assert gold[0] > 200 and gold[1] > 170 and gold[2] < 80


@pytest.mark.parametrize("heading", [0.0, 0.7, math.pi / 2, 3.0, -2.2])
def test_vehicle_outline_nose_is_along_heading(heading):
    corners = vehicle_outline(10.0, -5.0, heading, 40.0)
    assert corners.shape == VEHICLE_GLYPH.shape
    nose = corners[0] - (10.0, -5.0)
    assert math.hypot(*nose) == pytest.approx(0.6 * 40.0)
    assert math.atan2(nose[1], nose[0]) == pytest.approx(math.atan2(math.sin(heading), math.cos(heading)))


def test_unsteady_field_renders_and_refreshes_its_background_every_interval(background_calls):
    env = gym.make(GYRE_ID, render_mode="rgb_array")
    try:
        env.reset(seed=0)
        assert env.unwrapped.scenario.field.steady is False
        first = env.render()
        renderer = env.unwrapped._renderer
        snapshot = renderer._image.get_array().copy()
        scale = renderer._norm.vmax
        refreshes = []
        original = renderer._refresh_current
        renderer._refresh_current = lambda e: (refreshes.append(e.time), original(e))
        steps = int(2 * UNSTEADY_BACKGROUND_INTERVAL) + 5
        for _ in range(steps):
            env.step(np.array([0.0], dtype=np.float32))
            frame = env.render()
        assert frame.shape == first.shape and frame.dtype == np.uint8
        assert len(background_calls) == 1
        assert len(refreshes) == 2  # not one per frame
        assert np.all(np.diff([0.0, *refreshes]) >= UNSTEADY_BACKGROUND_INTERVAL - 1e-9)
        assert not np.allclose(renderer._image.get_array(), snapshot)  # the field moved
        assert renderer._norm.vmax == scale  # colours compare between snapshots
        assert f"t = {refreshes[-1]:.0f} s" in renderer._title.get_text()
    finally:
        env.close()


def test_renderer_used_directly_draws_lazily_and_reopens_after_close():
    env = gym.make(GYRE_ID).unwrapped
    env.reset(seed=0)
    renderer = EnvRenderer("rgb_array", width=320, height=240, background_interval=5.0)
    frame = renderer.draw(env)  # no reset(env) first
    assert frame.shape == (240, 320, 3)
    renderer.close()
    assert renderer._figure is None
    assert renderer.draw(env).shape == (240, 320, 3)
    renderer.close()
    with pytest.raises(ValueError, match="render_mode"):
        EnvRenderer("ansi")
    with pytest.raises(ValueError, match="background_interval"):
        EnvRenderer("rgb_array", background_interval=0.0)


def test_random_scenario_gets_a_new_background_at_each_reset(background_calls):
    env = gym.make("auv_current_env/R2D4-RandomEddies-v0", render_mode="rgb_array")
    try:
        env.reset(seed=1)
        a = env.render()
        env.reset(seed=2)
        b = env.render()
        assert len(background_calls) == 2
        assert np.count_nonzero(np.any(a != b, axis=2)) > 5000  # another field, start and goal
    finally:
        env.close()


def test_human_mode_headless_draws_warns_once_and_closes_its_window():
    plt = pytest.importorskip("matplotlib.pyplot")
    previous = plt.get_backend()
    plt.switch_backend("agg")  # no display here; an interactive backend would open a window
    try:
        env = gym.make(VORTEX_ID, render_mode="human")
        with pytest.warns(UserWarning, match="non-interactive"):
            env.reset(seed=0)  # human mode renders at reset
        renderer = env.unwrapped._renderer
        number = renderer._figure.number
        assert plt.fignum_exists(number)
        before = np.asarray(renderer._canvas.buffer_rgba())[:, :, :3].copy()
        with warnings.catch_warnings():
            warnings.simplefilter("error")  # the warning is not repeated per frame
            for _ in range(20):
                env.step(np.array([0.5], dtype=np.float32))
            assert env.render() is None
        after = np.asarray(renderer._canvas.buffer_rgba())[:, :, :3]
        assert np.count_nonzero(np.any(before != after, axis=2)) > 100
        env.close()
        assert not plt.fignum_exists(number)
    finally:
        plt.switch_backend(previous)


def test_plot_field_shows_speed_with_equal_aspect_and_streamlines_on_request():
    field, bounds = UniformCurrent(0.3, 0.4), (-100.0, 300.0, 0.0, 200.0)
    fig = Figure()
    ax = fig.add_subplot()
    image = plot_field(ax, field, bounds, resolution=40)
    np.testing.assert_allclose(image.get_array(), 0.5)
    assert image.get_array().shape == (20, 40)  # square cells on a 2:1 domain
    assert ax.get_aspect() == 1.0
    assert ax.get_xlim() == (-100.0, 300.0) and ax.get_ylim() == (0.0, 200.0)
    assert "(m)" in ax.get_xlabel() and "(m)" in ax.get_ylabel()
    assert any(isinstance(c, LineCollection) for c in ax.collections)
    bare = Figure().add_subplot()
    plot_field(bare, field, bounds, resolution=40, streamlines=False)
    assert not any(isinstance(c, LineCollection) for c in bare.collections)
    with pytest.raises(ValueError, match="bounds"):
        plot_field(bare, field, (1.0, 0.0, 0.0, 1.0))


def test_plot_paths_and_time_series_are_saved_as_png(tmp_path):
    scenario = make_scenario("vortex-pair-3")
    xs = np.linspace(-400.0, 400.0, 50)
    paths = {"PN": (xs, 100 * np.sin(np.pi * (xs + 400) / 800)), "Tracking": (xs, 0 * xs),
             "Optimal": (xs, -120 * np.sin(np.pi * (xs + 400) / 800)), "Optimal (reference)": (xs, -118 * np.sin(
                 np.pi * (xs + 400) / 800))}
    fig = plot_paths(scenario.field, scenario.bounds, paths, start=scenario.start, goal=scenario.goal,
                     title="Fig. 9c")
    assert isinstance(fig, Figure) and fig.canvas.manager is None  # not a pyplot figure
    ax = fig.axes[0]
    legend = [text.get_text() for text in ax.get_legend().get_texts()]
    assert legend[:4] == list(paths) and "start" in legend and any("goal" in label for label in legend)
    drawn = {line.get_label(): line for line in ax.get_lines()}
    np.testing.assert_array_equal(drawn["Optimal"].get_ydata(), paths["Optimal"][1])
    assert len({drawn[label].get_color() for label in paths}) == 4  # each path its own colour
    assert any(isinstance(p, Circle) and p.get_radius() == 5.0 for p in ax.patches)
    assert ax.get_title() == "Fig. 9c"

    t = np.linspace(0.0, 500.0, 60)
    series = {"PN": (t, 5 * np.sin(t / 40)), "Optimal": (t, 7.3 * np.cos(t / 90))}
    fig2 = plot_time_series(series, ylabel="deflection (deg)", title="Fig. 12",
                            hlines={"+20° limit": 20.0, "-20° limit": -20.0})
    ax2 = fig2.axes[0]
    assert [text.get_text() for text in ax2.get_legend().get_texts()] == ["PN", "Optimal", "+20° limit",
                                                                          "-20° limit"]
    low, high = ax2.get_ylim()
    assert low <= -20.0 and high >= 20.0  # the limits are in view
    assert ax2.get_xlabel() == "time (s)" and ax2.get_ylabel() == "deflection (deg)"

    paths_png = save_figure(fig, tmp_path / "figures" / "nested" / "paths.png")
    series_png = save_figure(fig2, tmp_path / "figures" / "series.png", dpi=80)
    assert paths_png.read_bytes()[:8] == PNG_MAGIC
    assert series_png.read_bytes()[:8] == PNG_MAGIC
    assert sorted(p.name for p in (tmp_path / "figures").rglob("*") if p.is_file()) == ["paths.png", "series.png"]


def test_plot_helpers_reject_malformed_input():
    scenario = make_scenario("uniform")
    with pytest.raises(ValueError, match="differ in length"):
        plot_paths(scenario.field, scenario.bounds, {"PN": ([0.0, 1.0], [0.0])}, start=scenario.start,
                   goal=scenario.goal)
    with pytest.raises(ValueError, match="pair"):
        plot_time_series({"PN": np.zeros(3)}, ylabel="heading (deg)")


def test_save_figure_formats_from_suffix_and_writes_atomically(tmp_path, monkeypatch):
    fig = plot_time_series({"a": ([0.0, 1.0], [0.0, 1.0])}, ylabel="y")
    assert save_figure(fig, tmp_path / "f.pdf").read_bytes()[:5] == b"%PDF-"
    assert b"<svg" in save_figure(fig, tmp_path / "f.SVG").read_bytes()[:2000]
    with pytest.raises(ValueError, match="suffix"):
        save_figure(fig, tmp_path / "f.bmp")
    target = tmp_path / "f.png"
    save_figure(fig, target)
    good = target.read_bytes()

    def broken_savefig(stream, **kwargs):
        stream.write(b"partial")
        raise RuntimeError("disk full")

    monkeypatch.setattr(fig, "savefig", broken_savefig)
    with pytest.raises(RuntimeError, match="disk full"):
        save_figure(fig, target)
    assert target.read_bytes() == good  # the previous file is untouched
    assert sorted(p.name for p in tmp_path.iterdir()) == ["f.SVG", "f.pdf", "f.png"]  # no temporary left


# ---- figures a user reads --------------------------------------------------------------------------------------

def _shear_like_paths():
    """Four paths that coincide to within 3 m (the shear figure's optimal, re-plan, analytic and numerical), and
    PN 100 m away."""
    s = np.linspace(0.0, 1.0, 200)
    x, y = -200.0 + 300.0 * np.sin(np.pi * s), 400.0 * (1.0 - s)
    return {"pn": (x - 100.0, y), "optimal": (x, y), "optimal-replan": (x + 3.0, y),
            "optimal, analytic (5.2)": (x, y + 1.0), "optimal, numerical": (x, y)}


def test_coinciding_paths_get_distinct_stacked_styles_and_a_legend_note():
    scenario = make_scenario("shear")
    paths = _shear_like_paths()
    fig = plot_paths(scenario.field, scenario.bounds, paths, start=(-200.0, 400.0), goal=(-200.0, 0.0))
    ax = fig.axes[0]
    lines = {line.get_label(): line for line in ax.get_lines()}
    group = ["optimal", "optimal-replan", "optimal, analytic (5.2)", "optimal, numerical"]
    looks = {(lines[label].get_linewidth(), lines[label].get_marker(), str(lines[label].get_linestyle()),
              lines[label].get_color()) for label in group}
    assert len(looks) == 4  # no two alike
    widths = [lines[label].get_linewidth() for label in group]
    assert widths == sorted(widths, reverse=True) and len(set(widths)) == 4  # stacked: the first drawn widest
    assert widths[-1] == pytest.approx(2.0) and widths[0] == pytest.approx(2.0 + 3 * 1.5)
    markers = [lines[label].get_marker() for label in group]
    assert len(set(markers)) == 4 and "None" not in markers and None not in markers
    assert lines["pn"].get_marker() in ("None", None, "") and lines["pn"].get_linewidth() == pytest.approx(2.0)
    # every member of the group is drawn above the previous one, so each colour shows as a band
    assert [lines[label].get_zorder() for label in group] == sorted(lines[label].get_zorder() for label in group)
    title = ax.get_legend().get_title().get_text()
    assert "widest drawn first" in title


def test_paths_that_do_not_coincide_keep_the_plain_style_and_no_note():
    scenario = make_scenario("shear")
    paths = {k: v for k, v in _shear_like_paths().items() if k in ("pn", "optimal")}
    ax = plot_paths(scenario.field, scenario.bounds, paths, start=(-200.0, 400.0), goal=(-200.0, 0.0)).axes[0]
    assert {line.get_linewidth() for line in ax.get_lines() if line.get_label() in paths} == {2.0}
    assert ax.get_legend().get_title().get_text() == ""


def test_coinciding_paths_groups_by_hausdorff_distance():
    x = np.linspace(0.0, 100.0, 11)
    paths = {"a": (x, 0 * x), "b": (x, 0 * x + 4.0), "c": (x, 0 * x + 8.0), "d": (x, 0 * x + 50.0)}
    assert coinciding_paths(paths, 5.0) == [["a", "b", "c"]]  # a-b and b-c within 5 m: chained
    assert coinciding_paths(paths, 3.0) == []
    # a path that follows another but stops 30 m short does not coincide with it at 5 m
    assert coinciding_paths({"a": (x, 0 * x), "short": (x[:8], 0 * x[:8])}, 5.0) == []
    with pytest.raises(ValueError, match="tolerance"):
        coinciding_paths(paths, 0.0)


def test_vortex_pair_paths_view_is_the_paths_box_with_margin_not_the_domain():
    scenario = make_scenario("vortex-pair-3")
    xs = np.arange(-400.0, 401.0, 20.0)   # holds 0 exactly: the optimal path's apex is y = 100 m
    paths = {"pn": (xs, 20.0 - np.abs(xs) / 20.0), "optimal": (xs, 100.0 - np.abs(xs) / 4.0)}
    fig = plot_paths(scenario.field, scenario.bounds, paths, start=scenario.start, goal=scenario.goal)
    ax = fig.axes[0]
    # box of paths, start (-400, 0) and goal (400, 0): x -400..400, y 0..100; margin 8 % of 800 m = 64 m
    assert ax.get_xlim() == pytest.approx((-464.0, 464.0))
    assert ax.get_ylim() == pytest.approx((-64.0, 164.0))
    assert paths_view(paths, scenario.start, scenario.goal, scenario.bounds) == pytest.approx((-464, 464, -64, 164))
    assert tuple(scenario.bounds) == (-800.0, 800.0, -800.0, 800.0)  # the domain, 7x wider than the view
    # the field image covers the view, not the domain, so the zoom has the field's detail
    assert fig.axes[0].get_images()[0].get_extent() == pytest.approx([-464.0, 464.0, -64.0, 164.0])
    # no paths, or paths over most of the domain: the whole domain
    assert paths_view({}, scenario.start, scenario.goal, scenario.bounds) == (-800.0, 800.0, -800.0, 800.0)
    wide = {"loop": ([-780.0, 780.0, 780.0, -780.0], [-780.0, -780.0, 780.0, 780.0])}
    assert paths_view(wide, scenario.start, scenario.goal, scenario.bounds) == (-800.0, 800.0, -800.0, 800.0)
    # the margin is clipped to the domain
    edge = {"edge": ([-790.0, 0.0], [0.0, 10.0])}
    assert paths_view(edge, scenario.start, scenario.goal, scenario.bounds)[0] == -800.0


def test_ocean_plot_names_the_projection_origin_and_gives_land_a_legend_entry():
    scenario = make_scenario("ocean-sample")
    lon, lat = scenario.field.metadata["origin"]
    fig = plot_paths(scenario.field, scenario.bounds, {}, start=scenario.start, goal=scenario.goal)
    ax = fig.axes[0]
    assert f"{lon:.4f}° E" in ax.get_xlabel() and f"{lat:.4f}° N" in ax.get_ylabel()
    assert any(f"{lon:.4f}° E, {lat:.4f}° N" in text.get_text() for text in ax.texts)
    assert "land" in [text.get_text() for text in ax.get_legend().get_texts()]
    # a field without land or projection: plain labels, no land entry
    plain = make_scenario("vortex-pair-3")
    ax2 = plot_paths(plain.field, plain.bounds, {}, start=plain.start, goal=plain.goal).axes[0]
    assert (ax2.get_xlabel(), ax2.get_ylabel()) == ("x (m)", "y (m)")
    assert "land" not in [text.get_text() for text in ax2.get_legend().get_texts()]


@pytest.mark.parametrize("control_period", [1.0, 10.0, 30.0])
def test_render_fps_follows_the_control_period(control_period):
    """One frame a control step, played at 10 s of simulated time per second: 10 / control_period frames/s."""
    env = gym.make(VORTEX_ID, render_mode="rgb_array", control_period=control_period)
    try:
        assert env.metadata["render_fps"] == pytest.approx(10.0 / control_period)
        assert env.unwrapped.metadata["render_fps"] == pytest.approx(10.0 / control_period)
        assert type(env.unwrapped).metadata["render_fps"] == pytest.approx(10.0)  # the class keeps the default's
    finally:
        env.close()


def test_record_video_plays_at_the_envs_fps(tmp_path):
    pytest.importorskip("moviepy")
    from gymnasium.wrappers import RecordVideo

    env = gym.make(VORTEX_ID, render_mode="rgb_array", control_period=5.0, max_episode_steps=6)
    env = RecordVideo(env, str(tmp_path / "videos"), episode_trigger=lambda episode: True, disable_logger=True)
    try:
        assert env.frames_per_sec == pytest.approx(2.0)
        env.reset(seed=0)
        done = False
        while not done:
            *_, terminated, truncated, _ = env.step(np.zeros(1, dtype=np.float32))
            done = terminated or truncated
    finally:
        env.close()
    assert [p.suffix for p in (tmp_path / "videos").iterdir()] == [".mp4"]


def test_frames_draw_no_matplotlib_text(vortex_env, monkeypatch):
    """The text box is blended from cached glyphs: a frame lays out and rasterises no text (3-4 ms a frame)."""
    from matplotlib.text import Text

    vortex_env.reset(seed=0)
    vortex_env.render()
    calls = []
    original = Text.draw
    monkeypatch.setattr(Text, "draw", lambda self, renderer: (calls.append(self.get_text()), original(self, renderer)))
    for _ in range(5):
        vortex_env.step(np.array([0.3], dtype=np.float32))
        vortex_env.render()
    assert calls == []


def test_readout_glyphs_are_matplotlibs_own_rasterisation():
    """A value blended from the glyph cache has the pixels matplotlib draws for the same string at the same
    whole-pixel pen (monospaced font: one advance a character)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.font_manager import FontProperties

    from auv_current_env.render.frames import Readout
    from auv_current_env.render.style import READOUT_FONT_SIZE

    font = FontProperties(family="DejaVu Sans Mono", size=READOUT_FONT_SIZE)
    readout = Readout(font, 100.0)
    values = ("123.4", "98.7", "211.6", "-5.0")
    ours = np.full((readout.height + 20, readout.width + 20, 4), 255, dtype=np.uint8)
    readout.paint(ours, 10, 10, values)
    # matplotlib's own drawing of the same rows: the box's background, then the labels and values as Text
    theirs_figure = Figure(figsize=(ours.shape[1] / 100, ours.shape[0] / 100), dpi=100)
    canvas = FigureCanvasAgg(theirs_figure)
    canvas.draw()
    theirs = np.asarray(canvas.buffer_rgba()).copy()
    readout.paint(theirs, 10, 10, ("", "", "", ""))  # the box with labels only, from the same cache
    theirs_figure.clear()
    theirs_figure.figimage(theirs, 0, 0, origin="upper")
    height = ours.shape[0]
    end = readout.pad + (8 + 8) * readout.advance
    for row, text in enumerate(values):
        baseline = 10 + readout.pad + readout.ascent + row * readout.line   # first buffer row below the baseline
        x = 10 + end - len(text) * readout.advance
        theirs_figure.text(x / ours.shape[1], (height - baseline) / height, text, fontproperties=font,
                           ha="left", va="baseline", color="black")
    canvas.draw()
    theirs = np.asarray(canvas.buffer_rgba())[:, :, :3].astype(int)
    difference = np.abs(theirs - ours[:, :, :3].astype(int))
    assert difference.max() <= 2  # rounding of the blend only
    assert np.count_nonzero(ours[:, :, :3] < 100) > 40  # there is ink
