"""Fixed guidance policies and an adapter for saved stable-baselines3 models, behind one small protocol.

A policy is prepared for an episode, then asked for actions in the env's own action space::

    base = env.unwrapped
    options = policy.reset_options(base.scenario, base.params)   # e.g. the optimal initial heading
    obs, info = env.reset(seed=seed, options=options)
    policy.reset(env.unwrapped)
    while not done:
        obs, reward, terminated, truncated, info = env.step(policy.act(obs, info))

The fixed policies compute a heading command and express it in the env's action mode: in the heading modes the
env's autopilot flies it at every physics substep (what the paper does, and what :attr:`env_overrides` asks
for); in ``"deflection"`` mode the policy runs the same PID autopilot itself, once per control period.

Fixed policies may read the scenario's field: the paper assumes the current is known a priori. Learned agents
see only observations.
"""

from __future__ import annotations

import json
import math
import os
import types
from pathlib import Path
from typing import Any, Protocol, runtime_checkable

import numpy as np

from auv_current_env import checks
from auv_current_env.autopilot import pid_command, wrap_angle
from auv_current_env.io import unknown_name_error
from auv_current_env.scenarios import Scenario
from auv_current_env.vehicle import R2D4Params
from baselines.guidance import intercept_heading, pn_heading, tracking_heading
from baselines.optimal import OptimalSolution, refine_extremal, solve_min_time
from baselines.reference import PLAN_CLEARANCE, clearance_water, plan_for, water_mask

__all__ = ["Policy", "HeadingPolicy", "PNPolicy", "TrackingPolicy", "OptimalPolicy", "OptimalReplanPolicy",
           "ModelPolicy", "make_policy", "normalize_observation", "POLICY_NAMES"]

POLICY_NAMES = ("pn", "tracking", "optimal", "optimal-replan")


@runtime_checkable
class Policy(Protocol):
    """What the evaluator needs of a policy."""

    name: str
    env_overrides: dict[str, Any]   # env options this policy is meant to fly with (e.g. its action mode)

    def reset_options(self, scenario: Scenario, params: R2D4Params) -> dict[str, Any]:
        """Options for ``env.reset`` of an episode of ``scenario`` flown by a vehicle with ``params`` (e.g. a
        start heading planned at its ``design_speed``); usually empty."""
        ...

    def reset(self, env) -> None:
        """Prepare for an episode of the (unwrapped) ``env`` after it was reset."""
        ...

    def act(self, obs: np.ndarray, info: dict[str, Any]) -> np.ndarray:
        """The action for this observation, in ``env.action_space``."""
        ...


class HeadingPolicy:
    """Base of the fixed policies: a heading command, turned into the env's action."""

    name = "heading"
    env_overrides: dict[str, Any] = {"action_mode": "heading"}

    def __init__(self) -> None:
        self.env = None
        self._integral = np.zeros(())
        self._reference = np.full((), np.nan)

    def reset_options(self, scenario: Scenario, params: R2D4Params) -> dict[str, Any]:
        return {}

    def reset(self, env) -> None:
        self.env = env
        self._integral = np.zeros(())
        self._reference = np.full((), np.nan)

    def heading_command(self, obs: np.ndarray, info: dict[str, Any]) -> float:  # pragma: no cover - abstract
        raise NotImplementedError

    def act(self, obs: np.ndarray, info: dict[str, Any]) -> np.ndarray:
        if self.env is None:
            raise RuntimeError(f"{self.name}: call reset(env) before act()")
        psi_cmd = float(self.heading_command(obs, info))
        env = self.env
        mode = env.config.action_mode
        if mode == "heading":
            a = wrap_angle(psi_cmd) / math.pi
        elif mode == "heading-los":
            x, y = info["position"]
            goal = env.scenario.goal
            a = wrap_angle(psi_cmd - math.atan2(goal[1] - y, goal[0] - x)) / math.pi
        else:  # deflection: the policy runs the autopilot once per control period
            state = env.state
            cmd, self._integral, self._reference = pid_command(
                psi_cmd, state[2], state[5], self._integral, self._reference, env.config.control_period,
                env.gains)
            a = float(cmd) / env.params.max_deflection
        return np.array([np.clip(a, -1.0, 1.0)], dtype=np.float32)


class PNPolicy(HeadingPolicy):
    """Proportional navigation as the paper flies it: head for the goal (pure pursuit)."""

    name = "pn"

    def heading_command(self, obs, info):
        x, y = info["position"]
        return float(pn_heading(x, y, self.env.scenario.goal))


class TrackingPolicy(HeadingPolicy):
    """Straight-line tracking (paper Fig. 7): PN corrected to cancel the current normal to the start-goal line."""

    name = "tracking"

    def __init__(self, max_correction: float = math.pi / 2) -> None:
        super().__init__()
        if not (checks.is_real(max_correction) and 0.0 <= max_correction <= math.pi / 2):
            raise ValueError(f"max_correction must lie in [0, pi/2] rad, got {max_correction!r}")
        self.max_correction = float(max_correction)

    def heading_command(self, obs, info):
        x, y = info["position"]
        s = self.env.scenario
        u, v = info["current"]
        return float(tracking_heading(x, y, s.start, s.goal, u, v, self.env.params.design_speed,
                                      self.max_correction))


def _check_clearance(clearance) -> None:
    if not (checks.is_finite_real(clearance) and clearance >= 0):
        raise ValueError(f"clearance must be a non-negative number of metres (0: plan on the exact coast), "
                         f"got {clearance!r}")


class OptimalPolicy(HeadingPolicy):
    """The paper's optimal guidance: open-loop tracking of the optimal heading series psi*(t).

    The series comes from :func:`baselines.optimal.solve_min_time` on the scenario's field (known a priori,
    as the paper assumes); the episode starts on the optimal initial heading. Two details make a real
    vehicle fly it:

    * ``lead`` [s]: the command is the series ``lead`` seconds ahead, ``psi*(t + lead)``. The autopilot lags a
      ramped heading command by several seconds (``docs/benchmarks.md``), and without the lead the vehicle
      ends the series metres from the goal in the vortex-pair and arbitrary scenarios, misses the goal circle
      and loops back;
    * ``homing_distance`` [m]: within it of the goal, or once the series is used up, it homes on the
      current-compensated line of sight (:func:`baselines.guidance.intercept_heading`: straight-line tracking on
      the line from where the vehicle is, the optimal law where the current is locally uniform (5.4), which
      keeps the optimum's crab). Tracking the start-goal line instead, or pure pursuit, lets a cross current
      curve the ground track into the goal until the turn it needs exceeds the vehicle's, and the vehicle
      passes the 5 m circle and loops round it.
    """

    name = "optimal"

    def __init__(self, lead: float = 6.0, homing_distance: float = 50.0, clearance: float = PLAN_CLEARANCE,
                 **solver_options) -> None:
        super().__init__()
        if not (math.isfinite(lead) and lead >= 0):
            raise ValueError(f"lead must be a non-negative number of seconds, got {lead!r}")
        if not (math.isfinite(homing_distance) and homing_distance >= 0):
            raise ValueError(f"homing_distance must be >= 0 m, got {homing_distance!r}")
        _check_clearance(clearance)
        self.lead = lead
        self.homing_distance = homing_distance
        self.clearance = float(clearance)
        self.solver_options = solver_options
        self.solution: OptimalSolution | None = None

    def reset_options(self, scenario: Scenario, params: R2D4Params) -> dict[str, Any]:
        sol = plan_for(scenario, params.design_speed, self.clearance, **self.solver_options)
        return {"start_heading": float(sol.initial_heading)} if sol.has_path else {}

    def reset(self, env) -> None:
        super().reset(env)
        self.solution = plan_for(env.scenario, env.params.design_speed, self.clearance, **self.solver_options)

    def heading_command(self, obs, info):
        sol = self.solution
        t = info["elapsed_time"] + self.lead
        if sol is None or not sol.has_path or t >= sol.time or info["distance_to_goal"] <= self.homing_distance:
            x, y = info["position"]
            u, v = info["current"]
            return float(intercept_heading(x, y, self.env.scenario.goal, u, v, self.env.params.design_speed))
        return float(sol.heading_at(t))


#: A re-solve slower than finishing the present plan by more than this fraction is not adopted.
REPLAN_SLOWER = 1e-3


class OptimalReplanPolicy(HeadingPolicy):
    """Optimal guidance re-solved from the present position every ``replan_interval`` seconds.

    What one would fly on a real vehicle whose dynamics lag the kinematic optimum: each re-solve starts from
    where the vehicle really is (and at the present time, for time-varying fields): a warm start from the
    present plan (:func:`baselines.optimal.refine_extremal`) when it converges, the full sweep otherwise.
    Within ``terminal_distance`` of the goal it flies the current-compensated line of sight
    (:func:`baselines.guidance.intercept_heading`), where the optimum is a straight crab to the goal; pure pursuit
    there missed the 5 m circle in a cross current and looped round the goal. A full re-solve slower than
    finishing the present plan is not adopted (:meth:`_replan`).
    """

    name = "optimal-replan"

    def __init__(self, replan_interval: float = 30.0, terminal_distance: float = 30.0,
                 clearance: float = PLAN_CLEARANCE, **solver_options) -> None:
        super().__init__()
        if not (checks.is_finite_real(replan_interval) and replan_interval > 0):
            raise ValueError(f"replan_interval must be a positive number of seconds, got {replan_interval!r}")
        if not (checks.is_finite_real(terminal_distance) and terminal_distance >= 0):
            raise ValueError(f"terminal_distance must be >= 0 m, got {terminal_distance!r}")
        _check_clearance(clearance)
        self.replan_interval = replan_interval
        self.terminal_distance = terminal_distance
        self.clearance = float(clearance)
        self.solver_options = solver_options
        self.plan: OptimalSolution | None = None
        self._plan_time = -math.inf
        self._attempt_time = -math.inf  # the last re-solve, successful or not
        self._water = None  # the scenario's water at the clearance (None in open water)
        self.replans = 0

    def reset_options(self, scenario: Scenario, params: R2D4Params) -> dict[str, Any]:
        sol = plan_for(scenario, params.design_speed, self.clearance, **self.solver_options)
        return {"start_heading": float(sol.initial_heading)} if sol.has_path else {}

    def reset(self, env) -> None:
        super().reset(env)
        self.plan = plan_for(env.scenario, env.params.design_speed, self.clearance, **self.solver_options)
        self._water = (clearance_water(env.scenario, self.clearance) if self.clearance > 0 else None) \
            if env.scenario.land is not None else None
        self._plan_time = self._attempt_time = 0.0
        self.replans = 0

    def _replan(self, x: float, y: float, goal, t: float) -> OptimalSolution | None:
        """Re-solve from the present position: first a warm start from the present plan (the Newton polish
        of its heading now and its remaining time, cheap), else the full sweep -- adopted only when it is no
        slower than finishing the present plan by more than :data:`REPLAN_SLOWER` (a sweep can miss the bundle
        the plan is on, and switching to a slower extremal throws away the faster route the vehicle is
        flying). None: keep the present plan."""
        field_ = self.env.scenario.field
        speed = self.env.params.design_speed
        plan = self.plan
        remaining = math.inf
        if plan is not None and plan.has_path:
            elapsed = t - self._plan_time
            remaining = plan.time - elapsed
            if remaining > 1.0:
                try:
                    warm = refine_extremal(field_, (x, y), goal, speed, float(plan.heading_at(elapsed)), remaining,
                                           t0=t)
                except ValueError:
                    warm = None
                water = self._valid((x, y))
                if warm is not None and (water is None or np.all(water(warm.x, warm.y))):
                    return warm
        try:
            new = solve_min_time(field_, (x, y), goal, speed, t0=t,
                                 **{"valid": self._valid((x, y)), **self.solver_options})
        except ValueError:
            return None
        if new.has_path and remaining > 1.0 and new.time > remaining * (1.0 + REPLAN_SLOWER):
            return None
        return new

    def _valid(self, position):
        """The water a re-plan from ``position`` may use: the clearance water from there, the exact water
        (clearance 0), or None in open water."""
        if self._water is not None:
            return self._water.from_start(position)
        return water_mask(self.env.scenario)

    def _land_replan(self, x: float, y: float, goal, t: float) -> bool:
        """With land: a warm start from the present plan when it is no slower than the rest of the plan and
        stays in the clearance water; else, while the vehicle is within half the clearance of the plan, the
        plan re-synchronised to the vehicle (its clock set to the nearest plan point), no re-solve; else a
        full re-solve. Whether the plan changed."""
        plan = self.plan
        if plan is not None and plan.has_path:
            tau, off = _nearest_on_path(plan, x, y, t - self._plan_time, 2.0 * self.replan_interval)
            remaining = plan.time - tau
            if remaining > 1.0:
                try:
                    warm = refine_extremal(self.env.scenario.field, (x, y), goal, self.env.params.design_speed,
                                           float(plan.heading_at(tau)), remaining, t0=t)
                except ValueError:
                    warm = None
                water = self._valid((x, y))
                if warm is not None and warm.time <= remaining * (1.0 + 1e-3) \
                        and (water is None or np.all(water(warm.x, warm.y))):
                    self.plan, self._plan_time = warm, t
                    return True
                if off <= max(0.5 * self.clearance, 2.0):
                    self._plan_time = t - tau
                    return False
        new = self._replan(x, y, goal, t)
        if new is not None and new.has_path:
            self.plan, self._plan_time = new, t
            return True
        return False

    def heading_command(self, obs, info):
        x, y = info["position"]
        goal = self.env.scenario.goal
        t = info["elapsed_time"]
        if info["distance_to_goal"] <= self.terminal_distance:
            u, v = info["current"]
            return float(intercept_heading(x, y, goal, u, v, self.env.params.design_speed))
        # a failed re-solve (no path from here) is retried one interval later, not at every step
        if t - max(self._plan_time, self._attempt_time) >= self.replan_interval - 1e-9:
            self._attempt_time = t
            if self._water is not None:
                self.replans += int(self._land_replan(x, y, goal, t))
            else:
                new = self._replan(x, y, goal, t)
                if new is not None and new.has_path:
                    self.plan, self._plan_time = new, t
                    self.replans += 1
        plan = self.plan
        if plan is None or not plan.has_path or t - self._plan_time >= plan.time:
            return float(pn_heading(x, y, goal))
        return float(plan.heading_at(t - self._plan_time))


def _nearest_on_path(plan: OptimalSolution, x: float, y: float, tau: float, window: float) -> tuple[float, float]:
    """The plan time of the point of ``plan``'s path nearest to ``(x, y)`` among its segments within ``window``
    seconds of plan time ``tau``, and the distance [m] to it."""
    t, px, py = plan.t, plan.x, plan.y
    lo = max(int(np.searchsorted(t, tau - window)) - 1, 0)
    hi = min(int(np.searchsorted(t, tau + window)) + 1, t.size - 1)
    if hi <= lo:
        return float(min(max(tau, t[0]), t[-1])), float(np.hypot(px[-1] - x, py[-1] - y))
    ax, ay, bx, by = px[lo:hi], py[lo:hi], px[lo + 1:hi + 1], py[lo + 1:hi + 1]
    dx, dy = bx - ax, by - ay
    L2 = dx * dx + dy * dy
    u = np.clip(((x - ax) * dx + (y - ay) * dy) / np.where(L2 > 0, L2, 1.0), 0.0, 1.0)
    d = np.hypot(ax + u * dx - x, ay + u * dy - y)
    k = int(np.argmin(d))
    return float(t[lo + k] + u[k] * (t[lo + k + 1] - t[lo + k])), float(d[k])


class ModelPolicy:
    """A saved stable-baselines3 model run through the :class:`Policy` protocol, with the env options it was
    trained with (its :attr:`env_overrides`) and its observation normalisation.

    ``path`` is a model ``.zip`` or a run folder holding one:

    * an ``auv-train`` run folder (or an export of one, or a checkpoint folder): ``best_model.zip`` preferred,
      then ``final_model.zip``, then ``model.zip``; the algorithm and env options are read from the
      ``config.json`` beside the model (or one folder up), the statistics from ``vecnormalize.pkl`` beside it;
    * an rl-zoo3 run folder (``logs/<algo>/<EnvId>_<n>/``): ``<EnvId>.zip`` (the final model, whose statistics
      the zoo saves) preferred, then ``best_model.zip``; the algorithm and env id from ``<EnvId>/args.yml``,
      the env options from ``<EnvId>/config.yml``'s ``env_kwargs`` (else the ``--env-kwargs`` recorded in
      ``args.yml``) over the env id's registered ones, the statistics from ``<EnvId>/vecnormalize.pkl``.

    A model whose env options cannot be found is an error, not a model flown with the env's defaults (which
    is silently wrong when it was trained with another action mode or control period): ``env_kwargs`` gives
    them explicitly (laid over any found). A run that normalised observations but has no ``vecnormalize.pkl``
    is an error too.

    Loading a model unpickles code: load only files you trust.
    """

    env_overrides: dict[str, Any]

    def __init__(self, path: str | os.PathLike, deterministic: bool = True,
                 env_kwargs: dict[str, Any] | None = None) -> None:
        try:
            import stable_baselines3 as sb3
        except ImportError as exc:  # pragma: no cover - depends on the install
            raise ImportError("model policies need stable-baselines3: pip install 'auv-current-env[rl]'") from exc
        if env_kwargs is not None and not isinstance(env_kwargs, dict):
            raise ValueError(f"env_kwargs must be a dict of env options or None, got {type(env_kwargs).__name__}")
        path = Path(path)
        zoo_dir = _zoo_params_dir(path if path.is_dir() else path.parent)
        if path.is_dir():
            names = ((f"{zoo_dir.name}.zip", "best_model.zip") if zoo_dir is not None
                     else ("best_model.zip", "final_model.zip", "model.zip"))
            for candidate in names:
                if (path / candidate).exists():
                    path = path / candidate
                    break
            else:
                hint = "" if zoo_dir is not None else " (nor an rl-zoo3 run's <EnvId>/config.yml and <EnvId>.zip)"
                if (path / "checkpoints").is_dir():
                    hint += "; a run stopped before its end: name a checkpoint, model:RUN/checkpoints/<steps>"
                raise ValueError(f"model folder {str(path)!r} holds no {', '.join(names[:-1])} or {names[-1]}{hint}")
        if not path.exists():
            raise ValueError(f"model file {str(path)!r} does not exist")
        self.path = path
        self.name = f"model:{path.parent.name}/{path.stem}" if path.parent.name else f"model:{path.stem}"
        config: dict[str, Any] | None = None
        stats = path.parent / "vecnormalize.pkl"
        for folder in (path.parent, path.parent.parent):
            cfg_file = folder / "config.json"
            if cfg_file.exists():
                config = _read_run_config(cfg_file)
                break
        if config is None and zoo_dir is not None:
            config = _read_zoo_config(zoo_dir)
            stats = zoo_dir / "vecnormalize.pkl"
        self.config = config or {}
        algo_name = str(self.config.get("algo", "")).upper()
        # Before anything is unpickled: a pickle that imports or calls what no model needs is refused unrun.
        check_model_pickles(path, stats if stats.exists() else None)
        self.model, self.algo = _load_model(sb3, path, algo_name)
        if config is None and env_kwargs is None:
            raise ValueError(
                f"model file {str(path)!r}: the env options it was trained with are unknown (no config.json "
                f"beside it, as auv-train writes, and no <EnvId>/config.yml, as rl-zoo3 writes); flying it with "
                f"the env's defaults would be silently wrong. Pass them: ModelPolicy(path, env_kwargs={{...}}) "
                f"(env_kwargs={{}} if it was trained with the defaults), or write a config.json beside the model: "
                f'{{"env_kwargs": {{"action_mode": "heading-los", "control_period": 10.0}}}}')
        self.env_overrides = {**self.config.get("env_kwargs", {}), **(env_kwargs or {})}
        self.env_overrides.pop("scenario", None)   # the evaluated scenario is the evaluator's
        self.obs_rms = None
        if stats.exists():
            import pickle

            with open(stats, "rb") as fh:
                vecnorm = pickle.load(fh)  # noqa: S301 - same trust as the model itself (documented)
            if getattr(vecnorm, "norm_obs", True):
                self.obs_rms = vecnorm.obs_rms
                self.clip_obs = vecnorm.clip_obs
                self.epsilon = vecnorm.epsilon
        elif _normalizes_obs(self.config):
            raise ValueError(f"model {str(path)!r} was trained on normalised observations "
                             f"({self.config.get('config_file', 'config.json')} says normalize), but "
                             f"{str(stats)!r} with its statistics does not exist")
        self.deterministic = deterministic
        self._warned_fingerprints: set[str] = set()

    def reset_options(self, scenario: Scenario, params: R2D4Params) -> dict[str, Any]:
        self.check_scenario(scenario)
        return {}

    def check_scenario(self, scenario: Scenario) -> bool:
        """Whether ``scenario`` is the one the model was trained on, by the fingerprint its run recorded
        (``scenario_fingerprint``: field, geometry and limits by value); a different one gets a ``UserWarning``
        (once per scenario), as the model is then scored on a task it never saw. True when nothing was recorded
        (a random training scenario, an older run)."""
        recorded = self.config.get("scenario_fingerprint")
        if not recorded or self.config.get("randomized_scenario"):
            return True
        from baselines.reference import field_fingerprint

        current = field_fingerprint(scenario.nominal)   # an episode's start jitter is not another scenario
        if current == recorded:
            return True
        if current not in self._warned_fingerprints:
            self._warned_fingerprints.add(current)
            import warnings

            if len(str(recorded)) != len(current):
                # a SHA-1 of the sampled floats' bits, which differ between CPUs: it cannot be compared
                warnings.warn(f"{self.name}'s run records a scenario fingerprint of another form "
                              f"({str(recorded)[:12]}..., {len(str(recorded))} hex digits, not {len(current)}), "
                              f"so whether {scenario.name!r} is its training scenario "
                              f"{self.config.get('scenario')!r} is not checked: record today's with "
                              "baselines.reference.field_fingerprint in its config.json", UserWarning, stacklevel=3)
                return True
            warnings.warn(f"{self.name} was trained on scenario {self.config.get('scenario')!r} (fingerprint "
                          f"{str(recorded)[:12]}) and is scored on {scenario.name!r} (fingerprint {current[:12]}), "
                          "a different field or geometry: its score says how it generalises, not how it does on "
                          "its own task", UserWarning, stacklevel=3)
        return False

    def reset(self, env) -> None:
        self.env = env

    def act(self, obs: np.ndarray, info: dict[str, Any]) -> np.ndarray:
        if self.obs_rms is not None:
            obs = normalize_observation(obs, self.obs_rms.mean, self.obs_rms.var, self.epsilon, self.clip_obs)
        action, _ = self.model.predict(obs, deterministic=self.deterministic)
        return np.asarray(action, dtype=np.float32).reshape(1)


def normalize_observation(obs: np.ndarray, mean: np.ndarray, var: np.ndarray, epsilon: float,
                          clip: float) -> np.ndarray:
    """``obs`` normalised as stable-baselines3's ``VecNormalize`` does it: ``(obs - mean) / sqrt(var + epsilon)``
    clipped to ``[-clip, clip]``, as float32 (the same expression in the same order, so a model flies on the
    observations it was trained on, bit for bit)."""
    return np.clip((obs - mean) / np.sqrt(var + epsilon), -clip, clip).astype(np.float32)


def _read_run_config(cfg_file: Path) -> dict[str, Any]:
    """An auv-train ``config.json`` (it must hold the env options as ``env_kwargs``)."""
    try:
        config = json.loads(cfg_file.read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise ValueError(f"cannot read the model's run configuration {str(cfg_file)!r}: {exc}") from exc
    if not isinstance(config, dict):
        raise ValueError(f"the model's run configuration {str(cfg_file)!r} must hold a JSON object, "
                         f"got {type(config).__name__}")
    if not isinstance(config.get("env_kwargs"), dict):
        raise ValueError(f"the model's run configuration {str(cfg_file)!r} has no env_kwargs (the env options the "
                         f"model was trained with, a JSON object; {{}} for the env's defaults)")
    config.setdefault("config_file", str(cfg_file))
    return config


def _zoo_params_dir(folder: Path) -> Path | None:
    """The ``<EnvId>/`` folder of an rl-zoo3 run folder (it holds ``config.yml`` and ``args.yml``), or None."""
    if not folder.is_dir():
        return None
    found = sorted(d for d in folder.iterdir() if d.is_dir() and (d / "config.yml").is_file()
                   and (d / "args.yml").is_file())
    if len(found) > 1:
        raise ValueError(f"{str(folder)!r} holds {len(found)} rl-zoo3 parameter folders "
                         f"({', '.join(d.name for d in found)}); name the model file")
    return found[0] if found else None


def _zoo_yaml(path: Path) -> Any:
    """A YAML file rl-zoo3 wrote: its ``OrderedDict`` and tuple tags read as dict and list, nothing else
    constructed (``yaml.safe_load`` refuses those tags, and the zoo's own unsafe loader runs any tag)."""
    import yaml

    class Loader(yaml.SafeLoader):
        pass

    def ordered_dict(loader, node):
        if isinstance(node, yaml.SequenceNode):
            args = loader.construct_sequence(node, deep=True)
        else:
            args = loader.construct_mapping(node, deep=True).get("args", [])
        return dict(args[0]) if args else {}

    Loader.add_constructor("tag:yaml.org,2002:python/object/apply:collections.OrderedDict", ordered_dict)
    Loader.add_constructor("tag:yaml.org,2002:python/tuple",
                           lambda loader, node: loader.construct_sequence(node, deep=True))
    try:
        with open(path, encoding="utf-8") as fh:
            loader = Loader(fh)  # a SafeLoader with two data-only constructors
            try:
                return loader.get_single_data()
            finally:
                loader.dispose()
    except (OSError, yaml.YAMLError) as exc:
        raise ValueError(f"cannot read the rl-zoo3 run file {str(path)!r}: {exc}") from exc


def _read_zoo_config(zoo_dir: Path) -> dict[str, Any]:
    """Algorithm, env id, scenario and env options of an rl-zoo3 run, from ``<EnvId>/args.yml`` and ``config.yml``."""
    import gymnasium as gym

    import auv_current_env  # noqa: F401  (registers the ids)

    hp, args = _zoo_yaml(zoo_dir / "config.yml"), _zoo_yaml(zoo_dir / "args.yml")
    for file, value in (("config.yml", hp), ("args.yml", args)):
        if not isinstance(value, dict):
            raise ValueError(f"the rl-zoo3 run file {str(zoo_dir / file)!r} must hold a mapping, "
                             f"got {type(value).__name__}")
    env_id = args.get("env")
    if not isinstance(env_id, str):
        raise ValueError(f"the rl-zoo3 run file {str(zoo_dir / 'args.yml')!r} names no env (its 'env' entry)")
    if "env_kwargs" in hp:
        source, options = zoo_dir / "config.yml", hp["env_kwargs"]
    else:
        source, options = zoo_dir / "args.yml", args.get("env_kwargs")
    options = {} if options is None else options
    if not isinstance(options, dict):
        raise ValueError(f"{str(source)!r}: env_kwargs must be a mapping of env options, got {options!r}")
    try:
        registered = dict(gym.spec(env_id).kwargs)
    except gym.error.Error as exc:
        raise ValueError(f"{str(zoo_dir / 'args.yml')!r}: env {env_id!r} is not registered: {exc}") from exc
    env_kwargs = {**registered, **options}
    return {"algo": str(args.get("algo", "")), "env_id": env_id, "scenario": env_kwargs.pop("scenario", None),
            "env_kwargs": env_kwargs, "hyperparameters": hp, "config_file": str(zoo_dir / "config.yml"),
            "source": "rl-zoo3"}


def _normalizes_obs(config: dict[str, Any]) -> bool:
    norm = (config.get("hyperparameters") or {}).get("normalize", False)
    if isinstance(norm, str):   # the zoo's "dict(norm_obs=..., ...)" form: read, never evaluated
        return "norm_obs=False" not in norm.replace(" ", "")
    if isinstance(norm, dict):
        return bool(norm.get("norm_obs", True))
    return bool(norm)


# What the pickled parts of a stable-baselines3 model and of VecNormalize statistics import: modules by prefix,
# and a few builtins. cloudpickle's dynamic classes (_make_skeleton_class) are not among them: their methods
# would run on loading.
_PICKLE_MODULES = ("numpy", "gymnasium", "gym", "torch", "stable_baselines3", "sb3_contrib", "collections",
                   "copyreg", "_codecs", "functools", "rl_zoo3", "agents.config", "auv_current_env")
_PICKLE_CLOUDPICKLE = {"_make_function", "_builtin_type", "_make_empty_cell", "_make_cell", "_function_setstate",
                       "subimport", "_create_parametrized_type_hint"}
_PICKLE_BUILTINS = {"set", "frozenset", "list", "dict", "tuple", "slice", "range", "complex", "bytearray", "bytes",
                    "int", "float", "str", "bool", "object", "getattr"}


_BUILD_ONLY_TYPES = (types.CodeType, types.FunctionType, types.CellType)


class UnsafePickleError(ValueError):
    """A pickle inside a model file imports or calls something no stable-baselines3 model needs (refused before
    anything in it ran)."""


def _restricted_unpickler():
    import io
    import pickle

    class Restricted(pickle._Unpickler):  # the pure-Python unpickler: its REDUCE can be checked
        def __init__(self, data: bytes, where: str) -> None:
            super().__init__(io.BytesIO(data))
            self.where = where
            self.callables: list[Any] = []

        def find_class(self, module: str, name: str):
            allowed = (module.startswith(tuple(p + "." for p in _PICKLE_MODULES)) or module in _PICKLE_MODULES
                       or (module == "builtins" and name in _PICKLE_BUILTINS and name != "getattr")
                       or (module.startswith("cloudpickle") and name in _PICKLE_CLOUDPICKLE))
            if not allowed:
                raise UnsafePickleError(f"{self.where} holds a pickle that imports {module}.{name}, which no "
                                        "stable-baselines3 model needs: not loaded (nothing in the file has run); "
                                        "it may be an attack, do not load it elsewhere either")
            found = super().find_class(module, name)
            self.callables.append(found)
            return found

        def load_reduce(self):
            func = self.stack[-2]
            # cloudpickle rebuilds a function from the types _builtin_type names: building one runs nothing.
            if not any(func is c for c in self.callables) and func not in _BUILD_ONLY_TYPES:
                raise UnsafePickleError(f"{self.where} holds a pickle that calls {type(func).__name__} "
                                        f"{getattr(func, '__qualname__', '?')!r} built inside the pickle, which no "
                                        "stable-baselines3 model does: not loaded (nothing in the file has run)")
            return super().load_reduce()

        pickle._Unpickler.dispatch  # noqa: B018 - the table the override below joins
        dispatch = dict(pickle._Unpickler.dispatch)
        dispatch[pickle.REDUCE[0]] = load_reduce

    return Restricted


def check_model_pickles(path: Path, stats: Path | None = None) -> None:
    """Unpickle the pickled parts of a model ``.zip`` (the ``:serialized:`` entries of its ``data``) and of its
    ``vecnormalize.pkl`` with a restricted unpickler, which imports only numpy, gymnasium, torch, rl-zoo3,
    stable-baselines3, collections and cloudpickle's function builders and calls only what it imported: a
    payload (``os.system``, ``subprocess``, ``eval``, a class or function built inside the pickle and then
    called) is an :class:`UnsafePickleError` before any of it has run. The ``.pth`` tensors are loaded by torch
    with ``weights_only=True``. This narrows what a hostile file can do; it does not make loading untrusted
    files safe."""
    import base64
    import zipfile

    restricted = _restricted_unpickler()

    def scan(value, where: str, depth: int = 0) -> None:
        if isinstance(value, dict) and depth < 8:
            if isinstance(value.get(":serialized:"), str):
                try:
                    blob = base64.b64decode(value[":serialized:"])
                except ValueError:
                    return  # SB3 skips what it cannot decode
                try:
                    restricted(blob, where).load()
                except UnsafePickleError:
                    raise
                except Exception:  # noqa: BLE001 - a damaged entry: SB3 reports it when loading
                    pass
            for item in value.values():
                scan(item, where, depth + 1)

    try:
        with zipfile.ZipFile(path) as archive:
            data = json.loads(archive.read("data")) if "data" in archive.namelist() else None
    except (OSError, zipfile.BadZipFile, ValueError, KeyError):
        data = None  # not a model archive: the load reports it
    if isinstance(data, dict):
        scan(data, f"model file {str(path)!r}")
    if stats is not None:
        try:
            restricted(stats.read_bytes(), f"statistics file {str(stats)!r}").load()
        except UnsafePickleError:
            raise
        except Exception:  # noqa: BLE001 - a damaged file: the real load below reports it
            pass


def _load_model(sb3, path: Path, algo_name: str):
    """``(model, ALGO)``: the model loaded with its recorded algorithm (sb3, then sb3-contrib), else each known one."""
    algos = {name: getattr(sb3, name) for name in ("PPO", "SAC", "TD3", "A2C", "DDPG")}
    if algo_name and algo_name not in algos:
        try:
            import sb3_contrib

            if hasattr(sb3_contrib, algo_name):
                algos = {algo_name: getattr(sb3_contrib, algo_name), **algos}
        except ImportError:
            pass
    order = [algo_name] if algo_name in algos else list(algos)
    last_error: Exception | None = None
    for name in order:
        try:
            return algos[name].load(str(path), device="cpu"), name
        except Exception as exc:  # noqa: BLE001 - try the next algorithm class
            last_error = exc
    raise ValueError(f"cannot load {str(path)!r} as a stable-baselines3 model: {last_error} (its pickled parts "
                     "passed the import check, so what ran while trying was numpy, gymnasium, torch and "
                     "stable-baselines3 code only)")


def make_policy(spec: str) -> Policy:
    """A policy from its name: ``pn``, ``tracking``, ``optimal``, ``optimal-replan``, ``model:PATH`` or
    ``rllib:PATH`` (an RLlib checkpoint, :class:`baselines.rllib_policy.RLlibPolicy`; the ``rllib`` extra)."""
    if spec.startswith("model:"):
        return ModelPolicy(spec[len("model:"):])
    if spec.startswith("rllib:"):
        from baselines.rllib_policy import RLlibPolicy

        return RLlibPolicy(spec[len("rllib:"):])
    builders = {"pn": PNPolicy, "tracking": TrackingPolicy, "optimal": OptimalPolicy,
                "optimal-replan": OptimalReplanPolicy}
    if spec not in builders:
        raise unknown_name_error(spec, list(builders), "policy", cutoff=0.5, label="known",
                                 listed=f"{', '.join(POLICY_NAMES)}, model:PATH")
    return builders[spec]()
