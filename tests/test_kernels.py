"""The compiled kernels against the numpy reference: every field kernel, the autopilot, the control step.

The numpy and compiled twins these tests keep equal: the field kernels (``compiled.fields.field_at``) and the
fields' numpy methods, the control-step loop (``compiled.control``) and ``simulation.advance``.
"""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from auv_current_env import currents as cur
from auv_current_env.autopilot import PIDGains, pid_command, wrap_angle
from auv_current_env.compiled import control, fields, support
from auv_current_env.config import EnvConfig
from auv_current_env.currents import kernel_components
from auv_current_env.engine import EngineSpec
from auv_current_env.engine.compiled import CompiledEngine
from auv_current_env.scenarios import make_scenario
from auv_current_env.simulation import ACTION_MODES, action_to_command, advance, initial_autopilot_state, observe
from auv_current_env.vehicle import R2D4Params, cruise_state

RTOL, ATOL = 1e-12, 1e-13


def grid_data(nt=None):
    x = np.linspace(-300.0, 300.0, 13)
    y = np.array([-250.0, -200.0, -120.0, -60.0, 0.0, 40.0, 130.0, 250.0])  # uneven: binary-search cells
    ts = None if nt is None else np.linspace(0.0, 600.0, nt)
    X, Y = np.meshgrid(x, y)
    base_u, base_v = 0.4 * np.sin(X / 90.0) * np.cos(Y / 70.0), 0.3 * np.cos(X / 110.0 + Y / 80.0)
    if ts is None:
        return x, y, base_u, base_v, None
    phase = np.cos(ts / 200.0)[:, None, None]
    return x, y, base_u * phase, base_v * (1.0 + 0.5 * phase), ts


FIELDS = {
    "uniform": cur.UniformCurrent(0.3, -0.2),
    "linear": cur.LinearCurrent(v0=(0.1, -0.2), A=((1e-3, -2e-3), (3e-3, 4e-4)), r0=(10.0, -20.0)),
    "shear": cur.shear_current(1.544, 100.0),
    "vortical": cur.VorticalSource(20.0, -30.0, m=-20.0, K=25.0, speed_limit=0.8),
    "vortical-core": cur.VorticalSource(0.0, 0.0, m=5.0, K=-3.0, core_radius=400.0),  # the series branch
    "zero-source": cur.VorticalSource(0.0, 0.0, m=0.0, K=0.0),
    "rankine": cur.RankineVortex(-40.0, 60.0, circulation=300.0, core_radius=80.0),
    "double-gyre": cur.DoubleGyre(0.6, 400.0, epsilon=0.25, omega=2 * math.pi / 500.0, x0=-400.0, y0=-200.0),
    "tidal": cur.TidalCurrent(mean=(0.1, 0.0), amplitude=(0.4, -0.2), period=900.0, phase=0.3),
    "gridded-hold": cur.GriddedField(*grid_data()[:4]),
    "gridded-zero": cur.GriddedField(*grid_data()[:4], outside="zero"),
    "gridded-nan": cur.GriddedField(*grid_data()[:4], outside="nan"),
    "gridded-time": cur.GriddedField(*grid_data(nt=4)),
    "gridded-one-slice": cur.GriddedField(*grid_data(nt=1)),
    "sum": cur.VorticalSource.paper_table_iv(1, -40, 60) + cur.VorticalSource.paper_table_iv(2, 40, -60)
    + cur.UniformCurrent(0.1, 0.05),
}


def kernel_field(field, x, y, t):
    table = fields.FieldTable(1)
    assert table.set(0, field)
    x, y, t = (np.ascontiguousarray(np.broadcast_to(np.asarray(a, float), np.shape(x)).ravel()) for a in (x, y, t))
    out = np.zeros((6, x.size))
    fields.field_eval(table.kinds[0], table.params[0], table.counts[0], table.blob, x, y, t, out)
    return out


def numpy_field(field, x, y, t):
    u, v = field.velocity(x, y, t)
    return np.vstack([np.ravel(u), np.ravel(v), *(np.ravel(g) for g in field.gradient(x, y, t))])


@pytest.mark.parametrize("name", FIELDS)
def test_field_kernel_matches_numpy_velocity_and_gradient(name):
    field = FIELDS[name]
    rng = np.random.default_rng(len(name))
    x = rng.uniform(-420.0, 420.0, 400)   # beyond the grids' edges too
    y = rng.uniform(-320.0, 320.0, 400)
    t = rng.uniform(-100.0, 800.0, 400)   # before and after the gridded time range too
    x[:3], y[:3] = [20.0, -300.0, 300.0], [-30.0, -250.0, 40.0]   # a centre and grid nodes
    expected = numpy_field(field, x, y, t)
    got = kernel_field(field, x, y, t)
    np.testing.assert_allclose(got, expected, rtol=RTOL, atol=ATOL * max(1.0, np.nanmax(np.abs(expected))))
    assert np.array_equal(np.isnan(got), np.isnan(expected))


@settings(max_examples=60, deadline=None)
@given(st.floats(-1000.0, 1000.0), st.floats(-1000.0, 1000.0), st.floats(0.5, 200.0), st.floats(-40.0, 40.0),
       st.floats(-40.0, 40.0))
def test_vortical_kernel_matches_numpy_at_any_distance(x, y, core, m, K_):
    field = cur.VorticalSource(0.0, 0.0, m=m, K=K_, core_radius=core)
    expected = numpy_field(field, np.array([x]), np.array([y]), np.array([0.0]))
    got = kernel_field(field, np.array([x]), np.array([y]), np.array([0.0]))
    # the kernel's exp(-a) - 1 for expm1(-a) (a >= 1) moves the result by a few ulp of the largest term
    scale = np.abs(expected).max() + abs(m) / core**2 + abs(K_) / core**2
    np.testing.assert_allclose(got, expected, rtol=1e-12, atol=1e-14 * scale)


def test_fields_without_a_kernel_are_reported_as_such():
    assert kernel_components(cur.FunctionField(lambda x, y, t: (x * 0, y * 0))) is None
    assert kernel_components(cur.VorticalSource(0, 0, m=1.0, K=1.0)) is None  # singular: raises at its centre
    assert kernel_components(cur.GriddedField(*grid_data()[:4], outside="raise")) is None
    assert kernel_components(cur.UniformCurrent(0.1, 0) + cur.FunctionField(lambda x, y, t: (x, y))) is None

    class Protocolled:
        def velocity(self, x, y, t=0.0):
            return np.zeros_like(x), np.zeros_like(x)

        def gradient(self, x, y, t=0.0):
            return (np.zeros_like(x),) * 4

    assert kernel_components(Protocolled()) is None
    assert not fields.FieldTable(1).set(0, Protocolled())


def test_field_table_pads_grows_and_keeps_its_blob_bounded():
    table = fields.FieldTable(3, capacity=1)
    rng = np.random.default_rng(0)
    for _ in range(5):
        table.set(0, make_scenario("random-eddies", rng).field)
    assert table.kinds.shape[1] >= 3
    grid = FIELDS["gridded-hold"]
    table.set(1, grid)
    table.set(2, FIELDS["gridded-time"])
    size = table.blob.size
    for _ in range(3):  # a field already in the blob adds nothing
        table.set(1, grid)
    assert table.blob.size == size
    table.set(2, FIELDS["uniform"])   # replaced: the next rebuild drops its data
    table.set(0, FIELDS["gridded-nan"])
    assert table.blob.size < size + FIELDS["gridded-nan"]._nodal.size
    x, y, t = np.array([10.0, -290.0]), np.array([5.0, 200.0]), np.array([0.0, 0.0])
    for i, field in ((0, FIELDS["gridded-nan"]), (1, grid), (2, FIELDS["uniform"])):
        out = np.zeros((6, 2))
        fields.field_eval(table.kinds[i], table.params[i], table.counts[i], table.blob, x, y, t, out)
        np.testing.assert_allclose(out, numpy_field(field, x, y, t), rtol=RTOL, atol=ATOL)


@settings(max_examples=200, deadline=None)
@given(st.floats(-10.0, 10.0), st.floats(-10.0, 10.0), st.floats(-0.1, 0.1), st.floats(-1.0, 1.0),
       st.one_of(st.none(), st.floats(-4.0, 4.0)))
def test_compiled_autopilot_is_the_numpy_autopilot(cmd, heading, rate, integral, reference):
    gains = PIDGains()
    ref = np.nan if reference is None else reference
    expected = pid_command(cmd, heading, rate, integral, ref, 0.1, gains)
    got = control.pid_command(cmd, heading, rate, integral, ref, 0.1,
                              control.Gains(gains.kp, gains.ki, gains.kd, gains.setpoint_weight, gains.max_deflection))
    assert [float(v) for v in got] == [float(v) for v in expected]
    assert control.wrap_angle(heading * 3) == float(wrap_angle(heading * 3))


@pytest.mark.parametrize("mode", ACTION_MODES)
def test_compiled_action_scaling_is_the_numpy_one(mode):
    state = cruise_state(120.0, -40.0, 0.3)
    goal = np.array([-300.0, 500.0])
    for a in np.linspace(-1, 1, 11):
        expected = float(action_to_command(a, mode, state, goal, math.radians(20)))
        got = control.command_from_action(a, ACTION_MODES.index(mode), state[0], state[1], goal[0], goal[1],
                                    math.radians(20))
        assert got == expected


@pytest.mark.parametrize(("scenario", "mode", "patch"), [
    ("vortex-pair-3", "deflection", 0),
    ("shear", "heading", 0),
    ("arbitrary", "heading-los", 3),
    ("double-gyre", "heading", 2),
])
def test_control_step_kernel_matches_simulation_advance_and_observe(scenario, mode, patch):
    s = make_scenario(scenario)
    spec = EngineSpec.from_config(EnvConfig(action_mode=mode, current_patch=patch))
    params, gains, dt, low, high = spec.params, spec.gains, spec.physics_dt, spec.obs_low, spec.obs_high
    n = 6
    rng = np.random.default_rng(1)
    engine = CompiledEngine(n, spec)
    starts = s.start + rng.normal(0.0, 30.0, (n, 2))
    # one vehicle starts next to the goal, so arrival with its interpolated time is exercised
    goal_dir = (s.start - s.goal) / np.linalg.norm(s.start - s.goal)
    starts[0] = s.goal + 6.0 * goal_dir
    headings = np.arctan2(s.goal[1] - starts[:, 1], s.goal[0] - starts[:, 0]) + rng.normal(0, 0.3, n)
    state = cruise_state(starts[:, 0], starts[:, 1], headings, params)
    for i in range(n):
        engine.load(i, s.field, s.goal, s.bounds, s.time_limit)
        engine.start(i, state[i])
    integral, reference = initial_autopilot_state(n)
    t = np.zeros(n)
    obs = np.zeros((n, low.size), np.float32)
    arrived_any = False
    for step in range(25):
        actions = rng.uniform(-1, 1, n)
        n_sub = 10 if step % 5 else 7   # partial steps too
        command = action_to_command(actions, mode, state, s.goal, params.max_deflection)
        result = advance(state, integral, reference, command, mode, s.field, t, n_sub * dt, dt,
                         params.constants(), gains, s.goal, spec.goal_radius, s.bounds)
        flags = engine.step(actions, np.full(n, n_sub), obs)
        sim = engine.sim
        np.testing.assert_allclose(sim[:, :7], result.state, rtol=1e-11, atol=1e-11)
        np.testing.assert_allclose(sim[:, 7], result.integral, rtol=1e-11, atol=1e-12)
        np.testing.assert_allclose(sim[:, 10], result.elapsed, rtol=1e-11, atol=1e-12)
        np.testing.assert_array_equal(flags & 1 == 1, result.arrived)
        np.testing.assert_array_equal(flags & 2 == 2, result.left_domain)
        arrived_any |= bool(result.arrived.any())
        state, integral, reference = result.state, result.integral, result.reference
        t = t + result.elapsed
        expected_obs = np.clip(observe(state, t, s.goal, s.field, s.bounds, s.time_limit, params.design_speed,
                                       params.max_deflection, patch, spec.patch_spacing), low, high).astype(np.float32)
        np.testing.assert_allclose(obs, expected_obs, rtol=1e-5, atol=1e-6)
        # a finished vehicle is not stepped again
        done = result.arrived | result.left_domain
        if done.any():
            keep = ~done
            state, integral, reference, t = state[keep], integral[keep], reference[keep], t[keep]
            sim_keep = engine.sim[keep].copy()
            n = int(keep.sum())
            engine = CompiledEngine(n, spec)
            for i in range(n):
                engine.load(i, s.field, s.goal, s.bounds, s.time_limit)
            engine.sim[:] = sim_keep
            obs = np.zeros((n, low.size), np.float32)
            if n == 0:
                break
    assert arrived_any


def test_more_crossflow_strips_run_the_array_kernel():
    params = R2D4Params(crossflow_nodes=12)
    s = make_scenario("vortex-pair-3")
    engine = CompiledEngine(1, EngineSpec.from_config(EnvConfig(vehicle=params)))
    assert engine.kernel is control.step_batch_wide
    state = cruise_state(*s.start, s.initial_heading, params)
    engine.load(0, s.field, s.goal, s.bounds, s.time_limit)
    engine.start(0, state)
    obs = np.zeros((1, 14), np.float32)
    engine.step(np.array([0.7]), np.array([10]), obs)
    integral, reference = initial_autopilot_state()
    result = advance(state, integral, reference, 0.7 * params.max_deflection, "deflection", s.field, 0.0, 1.0,
                     0.1, params.constants(), PIDGains(), s.goal, 5.0, s.bounds)
    np.testing.assert_allclose(engine.sim[0, :7], result.state, rtol=1e-12, atol=1e-12)


def test_kernel_cache_is_keyed_on_every_kernel_source():
    locator = support.KernelCacheLocator.from_function(control.step_batch.py_func, control.__file__)
    assert locator is not None and locator.get_source_stamp() == support.sources_stamp(support.KERNEL_SOURCES)
    names = {p.replace("\\", "/").split("auv_current_env/")[-1] for p in support.KERNEL_SOURCES}
    assert {"compiled/control.py", "compiled/fields.py", "compiled/support.py", "layout.py", "vehicle.py",
            "autopilot.py", "simulation.py"} <= names
    assert any(name.startswith("currents") for name in names)
    # the compiled clones of the project's sources (vehicle.rhs, ...) are keyed alike
    rhs_file = control.rhs.py_func.__code__.co_filename
    rhs_locator = support.KernelCacheLocator.from_function(control.rhs.py_func, rhs_file)
    assert rhs_locator.get_source_stamp() == locator.get_source_stamp()
    assert support.KernelCacheLocator.from_function(test_kernel_cache_is_keyed_on_every_kernel_source, __file__) is None


def test_another_package_registers_its_kernel_module(tmp_path):
    module = tmp_path / "solver_kernels.py"
    module.write_text("# a kernel module of another package\n")
    extra = tmp_path / "helper.py"
    extra.write_text("X = 1\n")
    stamp = support.register_kernel_module(str(module), [str(extra)])
    assert stamp == support.registered_stamp(str(module))
    assert stamp == support.sources_stamp([*support.KERNEL_SOURCES, str(module), str(extra)])
    assert stamp != support.registered_stamp(control.__file__)   # its own file and extras count
    locator = support.KernelCacheLocator.from_function(test_another_package_registers_its_kernel_module, str(module))
    assert locator is not None and locator.get_source_stamp() == stamp
    extra.write_text("X = 2\n")   # editing a source it names changes its key
    assert support.register_kernel_module(str(module), [str(extra)]) != stamp


def test_kernels_switch_and_numba_guard(monkeypatch):
    import warnings

    import auv_current_env.compiled as compiled

    assert compiled.numba_problem() is None and compiled.kernels_enabled()
    monkeypatch.setenv("AUV_CURRENT_ENV_NUMPY", "1")
    assert not compiled.kernels_enabled()
    monkeypatch.delenv("AUV_CURRENT_ENV_NUMPY")
    real_version = compiled._numba_version
    monkeypatch.setattr(compiled, "_numba_version", lambda: "0.58.1")
    compiled.numba_problem.cache_clear()
    compiled._warn_unavailable.cache_clear()
    try:
        assert "older than the 0.59" in compiled.numba_problem()
        with pytest.warns(RuntimeWarning, match="numpy path"):
            assert not compiled.kernels_enabled()
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            assert not compiled.kernels_enabled()   # one warning per process
        from auv_current_env.env import AUVCurrentEnv

        env = AUVCurrentEnv(scenario="vortex-pair-3")
        env.reset(seed=0)
        env.step(np.zeros(1))
        assert not env._compiled
    finally:
        monkeypatch.setattr(compiled, "_numba_version", real_version)
        compiled.numba_problem.cache_clear()
        compiled._warn_unavailable.cache_clear()
    assert compiled.numba_problem() is None


def test_borrowed_views_share_the_data_and_leave_reference_counts_alone():
    # borrow makes a view with a null meminfo for the hot loops: it must write through to the caller's array,
    # read its values and strides, and neither take nor drop a reference on it (a dropped one would free it).
    import sys

    from numba import njit

    @njit
    def scale_rows(a):
        b = support.borrow(a)
        total = 0.0
        for i in range(b.shape[0]):
            row = b[i]
            for j in range(row.shape[0]):
                row[j] *= 2.0
                total += row[j]
        return total

    base = np.arange(12.0).reshape(4, 3)
    view = base[::2]                       # strided: rows 0 and 2
    before = sys.getrefcount(base), sys.getrefcount(view)
    for _ in range(1000):
        view[:] = base[::2] * 0.0 + np.array([[0.0, 1.0, 2.0], [6.0, 7.0, 8.0]])
        total = scale_rows(view)
    assert total == 2.0 * (0 + 1 + 2 + 6 + 7 + 8)
    np.testing.assert_array_equal(base, [[0, 2, 4], [3, 4, 5], [12, 14, 16], [9, 10, 11]])
    assert (sys.getrefcount(base), sys.getrefcount(view)) == before
