"""The cheaper random-eddies reset gives the bits of the code before it (issue 26).

A reset draws a layout (:func:`draw_eddy_layout`: eddies, their measured peak, start and goal), scales it
(:func:`scaled_field`) and checks the field at the start and the goal (``config.check_scenario``). The numpy
evaluation of the eddies now evaluates each branch of the core profile only where it is taken, skips the
derivative where only the velocity is asked for, and evaluates all eddies of a sum in one batch
(:class:`VorticalSum`). This file keeps a private copy of the code before (``_Old*``, ``_old_*``: the functions
as they were, with the input checks left out) and compares the bits: of the drawn layouts over 300 seeds, of
the scaled fields at the start, goal and peak samples, and of single sources on the points where the branches
and the shapes differ (centre, series range, scalars, broadcasting).
"""

from __future__ import annotations

import math
import pickle
import types

import numpy as np
import pytest

from auv_current_env import currents as cur
from auv_current_env.config import EnvConfig, check_scenario
from auv_current_env.currents import (
    DPHI_SERIES,
    PHI_SERIES,
    SERIES_BELOW,
    FunctionField,
    LinearCurrent,
    SumField,
    UniformCurrent,
    VorticalSource,
    VorticalSum,
    is_current_field,
)
from auv_current_env.currents.vortices import BATCH_VALUES
from auv_current_env.scenarios import Scenario, make_scenario
from auv_current_env.scenarios.random_eddies import draw_eddy_layout, scaled_field
from auv_current_env.vehicle import RK4_REAL_LIMIT

# -- the code before, copied (numpy evaluation of VorticalSource and SumField, draw_eddy_layout) ------------------


def _old_broadcast(x, y, t):
    return np.broadcast_arrays(np.asarray(x, dtype=float), np.asarray(y, dtype=float), np.asarray(t, dtype=float))


def _old_horner(coefficients, a):
    out = np.full_like(a, coefficients[-1])
    for c in coefficients[-2::-1]:
        out = out * a + c
    return out


def _old_core_profile(a):
    small = a < SERIES_BELOW
    a_series = np.where(small, a, 0.0)
    a_closed = np.where(small, 1.0, a)  # keeps the untaken branch away from 0/0
    exp_m1 = np.expm1(-a_closed)
    phi = np.where(small, _old_horner(PHI_SERIES, a_series), -exp_m1 / a_closed)
    dphi = np.where(small, _old_horner(DPHI_SERIES, a_series),
                    (exp_m1 + a_closed * np.exp(-a_closed)) / (a_closed * a_closed))
    return phi, dphi


#: s* (the peak radius over the core radius), read from the class: the property is not part of the change.
_PEAK_S = VorticalSource(0.0, 0.0, 0.0, 1.0, core_radius=1.0).peak_radius


class _OldVorticalSource:
    def __init__(self, x0, y0, m, K, core_radius=None):
        self.x0, self.y0, self.m, self.K = float(x0), float(y0), float(m), float(K)
        self._core_radius = None if core_radius is None else float(core_radius)

    @property
    def strength(self):
        return math.hypot(self.m, self.K)

    @property
    def peak_radius(self):
        return _PEAK_S * self._core_radius

    def _radial_factor(self, q):
        if self.strength == 0.0:
            return np.zeros_like(q), np.zeros_like(q)
        rc = self._core_radius
        if rc is None:
            inverse = 1.0 / q
            return inverse, -inverse * inverse
        phi, dphi = _old_core_profile(q / (rc * rc))
        return phi / (rc * rc), dphi / (rc * rc) ** 2

    def velocity(self, x, y, t=0.0):
        x, y, _ = _old_broadcast(x, y, t)
        dx, dy = x - self.x0, y - self.y0
        h, _ = self._radial_factor(dx * dx + dy * dy)
        return (self.m * dx - self.K * dy) * h, (self.m * dy + self.K * dx) * h

    def gradient(self, x, y, t=0.0):
        x, y, _ = _old_broadcast(x, y, t)
        dx, dy = x - self.x0, y - self.y0
        h, dh = self._radial_factor(dx * dx + dy * dy)
        u_num = (self.m * dx - self.K * dy) * 2.0 * dh
        v_num = (self.m * dy + self.K * dx) * 2.0 * dh
        return (self.m * h + u_num * dx, -self.K * h + u_num * dy,
                self.K * h + v_num * dx, self.m * h + v_num * dy)


class _OldSumField:
    def __init__(self, parts):
        self.parts = tuple(parts)

    def velocity(self, x, y, t=0.0):
        u, v = self.parts[0].velocity(x, y, t)
        u, v = np.array(u, dtype=float), np.array(v, dtype=float)
        for part in self.parts[1:]:
            du, dv = part.velocity(x, y, t)
            u = u + du
            v = v + dv
        return u, v

    def gradient(self, x, y, t=0.0):
        g = [np.array(c, dtype=float) for c in self.parts[0].gradient(x, y, t)]
        for part in self.parts[1:]:
            g = [a + b for a, b in zip(g, part.gradient(x, y, t), strict=True)]
        return tuple(g)

    def speed(self, x, y, t=0.0):
        u, v = self.velocity(x, y, t)
        return np.hypot(u, v)


def _old_draw_eddy_layout(rng, n_eddies=None, size=1200.0):
    """draw_eddy_layout before the change (its checks left out): (eddies, peak, start, goal)."""
    half = 0.5 * size
    if n_eddies is None:
        n_eddies = int(rng.integers(3, 9))
    centres = rng.uniform(-half, half, size=(n_eddies, 2))
    cores = rng.uniform(0.06, 0.18, size=n_eddies) * size
    signs = rng.choice([-1.0, 1.0], size=n_eddies)
    weights = rng.uniform(0.5, 1.0, size=n_eddies)
    unit_peak = VorticalSource(0.0, 0.0, 0.0, 1.0, core_radius=1.0).peak_speed
    strengths = signs * weights * cores / unit_peak
    eddies = [_OldVorticalSource(cx, cy, 0.0, k, core_radius=rc)
              for (cx, cy), k, rc in zip(centres, strengths, cores, strict=True)]
    raw = _OldSumField(eddies)
    grid = np.linspace(-half - 0.1 * size, half + 0.1 * size, 97)
    gx, gy = np.meshgrid(grid, grid)
    ring = np.linspace(0, 2 * np.pi, 24, endpoint=False)
    radii = np.array([e.peak_radius for e in eddies])[:, None]
    px = np.concatenate([gx.ravel(), (centres[:, :1] + radii * np.cos(ring)).ravel()])
    py = np.concatenate([gy.ravel(), (centres[:, 1:] + radii * np.sin(ring)).ravel()])
    peak = float(np.max(raw.speed(px, py)))
    while True:
        start = rng.uniform(-0.85 * half, 0.85 * half, size=2)
        goal = rng.uniform(-0.85 * half, 0.85 * half, size=2)
        if np.hypot(*(goal - start)) >= 0.6 * size:
            break
    return eddies, peak, start, goal


# -- helpers ------------------------------------------------------------------------------------------------------

def _same_bits(new, old) -> bool:
    """Same type (numpy scalar or array), shape, dtype and bytes: -0.0 and +0.0 differ, NaNs compare by bits."""
    if type(new) is not type(old):
        return False
    new, old = np.asarray(new), np.asarray(old)
    return new.shape == old.shape and new.dtype == old.dtype and new.tobytes() == old.tobytes()


def _all_same_bits(new, old) -> bool:
    return len(new) == len(old) and all(_same_bits(a, b) for a, b in zip(new, old, strict=True))


def _old_twin(field_):
    return _OldSumField([_OldVorticalSource(p.x0, p.y0, p.m, p.K, p.core_radius) for p in field_.parts])


def _peak_samples(parts, size=1200.0):
    """The points draw_eddy_layout measures the peak on (the grid and every eddy's ring)."""
    half = 0.5 * size
    grid = np.linspace(-half - 0.1 * size, half + 0.1 * size, 97)
    gx, gy = np.meshgrid(grid, grid)
    ring = np.linspace(0, 2 * np.pi, 24, endpoint=False)
    xs = [gx.ravel()] + [p.x0 + p.peak_radius * np.cos(ring) for p in parts]
    ys = [gy.ravel()] + [p.y0 + p.peak_radius * np.sin(ring) for p in parts]
    return np.concatenate(xs), np.concatenate(ys)


# -- the drawn layouts --------------------------------------------------------------------------------------------

@pytest.mark.parametrize(("seeds", "n_eddies", "size"), [
    (range(300), None, 1200.0),          # the random-eddies draw: 3 to 8 eddies
    (range(300, 310), 1, 200.0),         # the smallest domain, one eddy
    (range(310, 316), 13, 1e5),          # the largest domain, 13 eddies
    (range(316, 319), 64, 3000.0),       # the most eddies
])
def test_drawn_layouts_are_the_bits_of_the_code_before(seeds, n_eddies, size):
    for seed in seeds:
        rng, old_rng = np.random.default_rng(seed), np.random.default_rng(seed)
        layout = draw_eddy_layout(rng, n_eddies, size)
        eddies, peak, start, goal = _old_draw_eddy_layout(old_rng, n_eddies, size)
        assert len(layout.eddies) == len(eddies)
        for new, old in zip(layout.eddies, eddies, strict=True):
            assert (new.x0, new.y0, new.m, new.K, new.core_radius) == (old.x0, old.y0, old.m, old.K,
                                                                        old._core_radius)
            assert np.float64(new.K).tobytes() == np.float64(old.K).tobytes()
        assert np.float64(layout.peak).tobytes() == np.float64(peak).tobytes(), seed
        assert _same_bits(layout.start, start) and _same_bits(layout.goal, goal)
        assert rng.random() == old_rng.random()  # the same draws from the generator, in number too


def test_the_peak_grid_is_evaluated_source_by_source_and_a_start_and_goal_in_one_batch():
    # the layouts' peak samples (97 x 97 grid and the rings) are beyond the batch, start and goal well within it
    assert 2 * 13 <= BATCH_VALUES < 1 * (97 * 97 + 24)


@pytest.mark.parametrize("scenario_name", ["random-eddies", "random-eddies-strong"])
def test_scaled_fields_at_start_goal_and_peak_samples_are_the_bits_of_the_code_before(scenario_name):
    for seed in range(40):
        scenario = make_scenario(scenario_name, np.random.default_rng(seed))
        assert isinstance(scenario.field, VorticalSum) and isinstance(scenario.field, SumField)
        old = _old_twin(scenario.field)
        # What check_scenario evaluates: start and goal in one call.
        x = np.array([scenario.start[0], scenario.goal[0]])
        y = np.array([scenario.start[1], scenario.goal[1]])
        assert _all_same_bits(scenario.field.velocity(x, y, 0.0), old.velocity(x, y, 0.0))
        assert _all_same_bits(scenario.field.gradient(x, y, 0.0), old.gradient(x, y, 0.0))
        if seed < 10:
            px, py = _peak_samples(scenario.field.parts)
            assert _all_same_bits(scenario.field.velocity(px, py), old.velocity(px, py))
            assert _all_same_bits(scenario.field.gradient(px, py), old.gradient(px, py))
            assert _same_bits(scenario.field.speed(px, py), old.speed(px, py))


def test_scaled_field_is_a_vortical_sum_of_the_scaled_eddies():
    layout = draw_eddy_layout(np.random.default_rng(4))
    field_ = scaled_field(layout, 0.7)
    assert [(p.x0, p.y0, p.core_radius) for p in field_.parts] == [(e.x0, e.y0, e.core_radius)
                                                                   for e in layout.eddies]
    assert cur.kernel_components(field_) == cur.kernel_components(SumField(list(field_.parts)))
    assert repr(field_) == repr(SumField(list(field_.parts)))
    again = pickle.loads(pickle.dumps(field_))
    x, y = _peak_samples(field_.parts)
    assert _all_same_bits(again.velocity(x, y), field_.velocity(x, y))


# -- single sources and sums on the points where the branches and the shapes differ -------------------------------

def _awkward_points(x0, y0, rc):
    """The centre itself, points in the series range (a < 1e-2) and at its edge, the core, far away."""
    r = rc * np.array([0.0, 1e-300, 1e-9, 1e-3, 0.0999, 0.09999999999, 0.1, 0.1000000001, 0.5, 1.12, 3.0, 40.0,
                       1e4])
    angle = np.linspace(0.0, 2.0 * np.pi, r.size, endpoint=False) + 0.3
    return x0 + r * np.cos(angle), y0 + r * np.sin(angle)


_SOURCES = [
    dict(x0=10.0, y0=-20.0, m=0.0, K=35.0, core_radius=80.0),
    dict(x0=-3.0, y0=7.0, m=-20.0, K=-25.0, core_radius=25.527),
    dict(x0=0.0, y0=0.0, m=4.0, K=0.0, core_radius=1e-3),
    dict(x0=0.5, y0=0.25, m=0.0, K=0.0, core_radius=5.0),        # zero strength: the zero field
    dict(x0=0.5, y0=0.25, m=-0.0, K=0.0, core_radius=5.0),
]


@pytest.mark.parametrize("params", _SOURCES)
def test_a_source_gives_the_bits_of_the_code_before(params):
    new, old = VorticalSource(**params), _OldVorticalSource(**params)
    x, y = _awkward_points(params["x0"], params["y0"], params["core_radius"])
    shapes = [
        (x, y, 0.0),                                          # 1-D
        (x.reshape(13, 1), y.reshape(1, 13), 0.0),            # broadcast to 2-D
        (x, y[3], np.linspace(0.0, 1.0, 13)),                 # a scalar y and times
        (float(x[4]), float(y[4]), 0.0),                      # scalars in the series range
        (float(x[9]), float(y[9]), 0.0),                      # scalars in the closed forms
        (x0 := params["x0"], params["y0"], 0.0),              # the centre, a scalar
        (np.asfortranarray(np.tile(x, (3, 1))), np.tile(y, (3, 1)), 0.0),
        (np.zeros((0,)), np.zeros((0,)), 0.0),                # no points
    ]
    for a, b, t in shapes:
        assert _all_same_bits(new.velocity(a, b, t), old.velocity(a, b, t)), (a, b, t)
        assert _all_same_bits(new.gradient(a, b, t), old.gradient(a, b, t)), (a, b, t)
    assert x0 == params["x0"]


def test_a_singular_source_gives_the_bits_of_the_code_before():
    new, old = VorticalSource(1.0, 2.0, -3.0, 4.0), _OldVorticalSource(1.0, 2.0, -3.0, 4.0)
    x, y = _awkward_points(1.0, 2.0, 10.0)
    x, y = x[2:], y[2:]  # not the centre (nor 1e-300 off it, whose r^2 is 0), where it raises
    assert _all_same_bits(new.velocity(x, y), old.velocity(x, y))
    assert _all_same_bits(new.gradient(x, y), old.gradient(x, y))
    with pytest.raises(ValueError, match="undefined at its centre"):
        new.velocity(np.array([1.0]), np.array([2.0]))


@pytest.mark.parametrize("count", [1, 2, 5])
def test_a_vortical_sum_gives_the_bits_of_a_sum_field_batched_or_not(count):
    rng = np.random.default_rng(count)
    sources = [VorticalSource(*rng.uniform(-50, 50, 2), *rng.uniform(-30, 30, 2),
                              core_radius=float(rng.uniform(5, 40))) for _ in range(count)]
    batched, plain = VorticalSum(sources), _OldSumField([_OldVorticalSource(s.x0, s.y0, s.m, s.K, s.core_radius)
                                                          for s in sources])
    points = [_awkward_points(s.x0, s.y0, s.core_radius) for s in sources]
    x, y = np.concatenate([p[0] for p in points]), np.concatenate([p[1] for p in points])
    many = np.linspace(-100.0, 100.0, BATCH_VALUES // count + 7)  # beyond BATCH_VALUES: source by source
    for a, b, t in [(x, y, 0.0), (x[:, None], y[None, :], 0.0), (float(x[1]), float(y[1]), 0.0),
                    (x, y, np.arange(x.size, dtype=float)), (many, many[::-1], 0.0)]:
        assert _all_same_bits(batched.velocity(a, b, t), plain.velocity(a, b, t))
        assert _all_same_bits(batched.gradient(a, b, t), plain.gradient(a, b, t))


def test_a_vortical_sum_with_a_zero_source_is_evaluated_source_by_source_with_the_same_bits():
    sources = [VorticalSource(0.0, 0.0, 0.0, 5.0, core_radius=3.0), VorticalSource(1.0, 1.0, 0.0, 0.0, core_radius=2.0)]
    field_ = VorticalSum(sources)
    old = _OldSumField([_OldVorticalSource(s.x0, s.y0, s.m, s.K, s.core_radius) for s in sources])
    x, y = _awkward_points(1.0, 1.0, 2.0)
    assert _all_same_bits(field_.velocity(x, y), old.velocity(x, y))
    assert _all_same_bits(field_.gradient(x, y), old.gradient(x, y))


@pytest.mark.parametrize("part", [VorticalSource(0.0, 0.0, 1.0, 2.0), UniformCurrent(0.1, 0.0),
                                  cur.RankineVortex(0.0, 0.0, 5.0, 2.0)])
def test_a_vortical_sum_holds_cored_sources_only(part):
    with pytest.raises(ValueError, match="VorticalSum holds cored VorticalSource"):
        VorticalSum([VorticalSource(0.0, 0.0, 0.0, 5.0, core_radius=3.0), part])


def test_adding_to_a_vortical_sum_gives_a_plain_sum_of_the_parts():
    eddies = VorticalSum([VorticalSource(0.0, 0.0, 0.0, 5.0, core_radius=3.0)])
    total = eddies + UniformCurrent(0.1, 0.0)
    assert type(total) is SumField and len(total.parts) == 2


# -- the protocol check -------------------------------------------------------------------------------------------

class _Duck:
    def velocity(self, x, y, t=0.0):
        return x, y

    def gradient(self, x, y, t=0.0):
        return x, x, y, y


class _HalfDuck:
    def velocity(self, x, y, t=0.0):
        return x, y


class _NoneVelocity(_Duck):
    velocity = None


def _attribute_duck():
    duck = types.SimpleNamespace()
    duck.velocity, duck.gradient = _Duck().velocity, _Duck().gradient
    return duck


@pytest.mark.parametrize("obj", [UniformCurrent(0.1, 0.2), VorticalSum([VorticalSource(0, 0, 0, 1, core_radius=1)]),
                                 FunctionField(lambda x, y, t: (x, y), lambda x, y, t: (x, x, y, y)),
                                 _Duck(), _HalfDuck(), _NoneVelocity(), _attribute_duck(), types.SimpleNamespace(),
                                 None, 3.0, "field", _Duck])
def test_is_current_field_answers_as_isinstance(obj):
    assert is_current_field(obj) == isinstance(obj, cur.CurrentField)


# -- check_scenario's gradient bound: the same answers as the spectral norm alone ----------------------------------

def _linear_scenario(matrix) -> Scenario:
    (a, b), (c, d) = matrix
    return Scenario(name="linear", field=LinearCurrent(A=((a, b), (c, d))), start=np.array([0.0, 0.0]),
                    goal=np.array([100.0, 0.0]), bounds=(-200.0, 200.0, -200.0, 200.0), time_limit=500.0)


@pytest.mark.parametrize("shape", [[[1.0, 0.0], [0.0, 0.0]], [[0.6, 0.8], [0.8, -0.6]], [[1.0, 1.0], [1.0, 1.0]],
                                   [[0.3, -2.0], [1.5, 0.2]]])
def test_the_gradient_check_accepts_and_refuses_where_the_spectral_norm_says(shape):
    config = EnvConfig(physics_dt=0.1)
    matrix = np.array(shape)
    spectral = float(np.linalg.norm(matrix, 2))
    for factor in (0.5, 1.0 - 1e-12, 1.0 - 1e-15, 1.0, 1.0 + 1e-15, 1.0 + 1e-12, 2.0):
        scaled = matrix * (factor * RK4_REAL_LIMIT / config.physics_dt / spectral)
        norm = float(np.linalg.norm(np.array(_linear_scenario(scaled).field.gradient(0.0, 0.0)).reshape(2, 2), 2))
        passes = norm * config.physics_dt <= RK4_REAL_LIMIT  # the rule, as check_scenario states it
        if passes:
            check_scenario(_linear_scenario(scaled), config)
        else:
            with pytest.raises(ValueError, match="RK4 step of physics_dt"):
                check_scenario(_linear_scenario(scaled), config)
