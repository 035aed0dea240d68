"""Saved stable-baselines3 models behind the :class:`baselines.policies.Policy` protocol, and the readers of the
folders they come in: ``auv-train`` and ``agents.imitate`` run folders (their ``config.json``), exports of them,
checkpoint folders, and rl-zoo3 run folders.

:class:`SB3Policy` is the action of an SB3 model for one observation, shared by :class:`ModelPolicy` (a model
loaded from a file) and the model being trained (``agents.callbacks.LivePolicy``). Loading a model unpickles
code; its pickled parts pass :func:`baselines.safe_pickle.check_model_pickles` first.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import numpy as np

from auv_current_env.config import evaluation_env_kwargs
from auv_current_env.io import MAX_MODEL_BYTES, MAX_YAML_BYTES, read_regular_file, short_repr
from auv_current_env.scenarios import Scenario
from auv_current_env.vehicle import R2D4Params
from baselines.run_config import RunConfig
from baselines.safe_pickle import check_model_pickles

__all__ = ["SB3Policy", "ModelPolicy", "normalize_observation"]


class SB3Policy:
    """A stable-baselines3 ``model`` as a policy: :meth:`normalize` the observation (here: as it is), then the
    model's action (``deterministic`` or sampled) as the env takes it, float32 of shape ``(1,)``. Subclasses
    normalise as the model's training env did."""

    name = "agent"
    env_overrides: dict[str, Any] = {}

    def __init__(self, model, deterministic: bool = True) -> None:
        self.model = model
        self.deterministic = deterministic

    def reset_options(self, scenario: Scenario, params: R2D4Params) -> dict[str, Any]:
        return {}

    def reset(self, env) -> None:
        pass

    def normalize(self, obs: np.ndarray) -> np.ndarray:
        return obs

    def act(self, obs: np.ndarray, info: dict[str, Any]) -> np.ndarray:
        action, _ = self.model.predict(self.normalize(obs), deterministic=self.deterministic)
        return np.asarray(action, dtype=np.float32).reshape(1)


class ModelPolicy(SB3Policy):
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
        config: RunConfig | None = None
        stats = path.parent / "vecnormalize.pkl"
        for folder in (path.parent, path.parent.parent):
            cfg_file = folder / "config.json"
            if cfg_file.exists():
                config = _read_run_config(cfg_file)
                break
        if config is None and zoo_dir is not None:
            config = _read_zoo_config(zoo_dir)
            cfg_file = zoo_dir / "config.yml"
            stats = zoo_dir / "vecnormalize.pkl"
        #: the run configuration the model came with (the env options passed as ``env_kwargs`` without one)
        self.config = config if config is not None else RunConfig(env_kwargs={})
        self.config_file = str(cfg_file) if config is not None else None
        algo_name = (self.config.algo or "").upper()
        # Read once, as bounded regular files (a FIFO, a device such as /dev/zero or a huge file is refused), and
        # loaded from these bytes: what is checked is what is loaded.
        model_bytes = read_regular_file(path, "model file", max_bytes=MAX_MODEL_BYTES)
        stats_bytes = (read_regular_file(stats, "statistics file", max_bytes=MAX_MODEL_BYTES)
                       if stats.exists() else None)
        # Before anything is unpickled: a pickle that imports or calls what no model needs is refused unrun.
        check_model_pickles(model_bytes, f"model file {str(path)!r}", stats_bytes, f"statistics file {str(stats)!r}")
        model, self.algo = _load_model(sb3, path, model_bytes, algo_name)
        super().__init__(model, deterministic)
        if config is None and env_kwargs is None:
            raise ValueError(
                f"model file {str(path)!r}: the env options it was trained with are unknown (no config.json "
                f"beside it, as auv-train writes, and no <EnvId>/config.yml, as rl-zoo3 writes); flying it with "
                f"the env's defaults would be silently wrong. Pass them: ModelPolicy(path, env_kwargs={{...}}) "
                f"(env_kwargs={{}} if it was trained with the defaults), or write a config.json beside the model: "
                f'{{"env_kwargs": {{"action_mode": "heading-los", "control_period": 10.0}}}}')
        # the model's training-only options (a faster integrator) are not flown: the evaluation's physics is the env's
        self.env_overrides = {**evaluation_env_kwargs(self.config.env_kwargs), **(env_kwargs or {})}
        self.env_overrides.pop("scenario", None)   # the evaluated scenario is the evaluator's
        self.obs_rms = None
        if stats_bytes is not None:
            self._read_statistics(stats, stats_bytes)
        elif _normalizes_obs(self.config):
            raise ValueError(f"model {str(path)!r} was trained on normalised observations "
                             f"({self.config_file} says normalize), but "
                             f"{str(stats)!r} with its statistics does not exist")
        self._warned_fingerprints: set[str] = set()

    def _read_statistics(self, stats: Path, data: bytes) -> None:
        """The observation statistics of the ``VecNormalize`` pickled in ``data`` (the bytes of ``stats``); a file
        that is truncated or holds no such statistics is a ``ValueError`` naming it."""
        import pickle

        try:
            vecnorm = pickle.loads(data)  # noqa: S301 - same trust as the model itself (documented)
            if getattr(vecnorm, "norm_obs", True):
                self.obs_rms = vecnorm.obs_rms
                self.clip_obs = float(vecnorm.clip_obs)
                self.epsilon = float(vecnorm.epsilon)
                np.broadcast_shapes(np.shape(self.obs_rms.mean), np.shape(self.obs_rms.var))
        except Exception as exc:  # noqa: BLE001 - whatever a damaged pickle raises, said in one line
            raise ValueError(f"cannot read the observation statistics {str(stats)!r}: it is truncated or holds no "
                             f"VecNormalize statistics ({type(exc).__name__}: {short_repr(str(exc))})") from None

    def reset_options(self, scenario: Scenario, params: R2D4Params) -> dict[str, Any]:
        self.check_scenario(scenario)
        return {}

    def check_scenario(self, scenario: Scenario) -> bool:
        """Whether ``scenario`` is the one the model was trained on, by the fingerprint its run recorded
        (``scenario_fingerprint``: field, geometry and limits by value); a different one gets a ``UserWarning``
        (once per scenario), as the model is then scored on a task it never saw. True when nothing was recorded
        (a random training scenario, an older run)."""
        recorded = self.config.scenario_fingerprint
        if not recorded or self.config.randomized_scenario:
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
                              f"{self.config.scenario!r} is not checked: record today's with "
                              "baselines.reference.field_fingerprint in its config.json", UserWarning, stacklevel=3)
                return True
            warnings.warn(f"{self.name} was trained on scenario {self.config.scenario!r} (fingerprint "
                          f"{str(recorded)[:12]}) and is scored on {scenario.name!r} (fingerprint {current[:12]}), "
                          "a different field or geometry: its score says how it generalises, not how it does on "
                          "its own task", UserWarning, stacklevel=3)
        return False

    def normalize(self, obs: np.ndarray) -> np.ndarray:
        if self.obs_rms is None:
            return obs
        return normalize_observation(obs, self.obs_rms.mean, self.obs_rms.var, self.epsilon, self.clip_obs)


def normalize_observation(obs: np.ndarray, mean: np.ndarray, var: np.ndarray, epsilon: float,
                          clip: float) -> np.ndarray:
    """``obs`` normalised as stable-baselines3's ``VecNormalize`` does it: ``(obs - mean) / sqrt(var + epsilon)``
    clipped to ``[-clip, clip]``, as float32 (the same expression in the same order, so a model flies on the
    observations it was trained on, bit for bit)."""
    return np.clip((obs - mean) / np.sqrt(var + epsilon), -clip, clip).astype(np.float32)


def _read_run_config(cfg_file: Path) -> RunConfig:
    """The :class:`~baselines.run_config.RunConfig` in an auv-train or imitation run's ``config.json``."""
    raw = read_regular_file(cfg_file, "the model's run configuration")   # its errors name the file
    try:
        data = json.loads(raw.decode("utf-8"))
    except ValueError as exc:
        raise ValueError(f"cannot read the model's run configuration {str(cfg_file)!r}: {exc}") from exc
    return RunConfig.from_json(data, str(cfg_file))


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
        loader = Loader(read_regular_file(path, "rl-zoo3 run file", max_bytes=MAX_YAML_BYTES).decode("utf-8"))
        try:   # a SafeLoader with two data-only constructors
            return loader.get_single_data()
        finally:
            loader.dispose()
    except (ValueError, yaml.YAMLError) as exc:
        raise ValueError(f"cannot read the rl-zoo3 run file {str(path)!r}: {exc}") from exc


def _read_zoo_config(zoo_dir: Path) -> RunConfig:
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
    return RunConfig(algo=str(args.get("algo", "")), env_id=env_id, scenario=env_kwargs.pop("scenario", None),
                     env_kwargs=env_kwargs, hyperparameters=hp, extra={"source": "rl-zoo3"})


def _normalizes_obs(config: RunConfig) -> bool:
    norm = (config.hyperparameters or {}).get("normalize", False)
    if isinstance(norm, str):   # the zoo's "dict(norm_obs=..., ...)" form: read, never evaluated
        return "norm_obs=False" not in norm.replace(" ", "")
    if isinstance(norm, dict):
        return bool(norm.get("norm_obs", True))
    return bool(norm)


def _load_model(sb3, path: Path, data: bytes, algo_name: str):
    """``(model, ALGO)``: the model in ``data`` (the bytes of ``path``) loaded with its recorded algorithm (sb3, then
    sb3-contrib), else each known one."""
    import io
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
            return algos[name].load(io.BytesIO(data), device="cpu"), name
        except Exception as exc:  # noqa: BLE001 - try the next algorithm class
            last_error = exc
    raise ValueError(f"cannot load {str(path)!r} as a stable-baselines3 model: {last_error} (its pickled parts "
                     "passed the import check, so what ran while trying was numpy, gymnasium, torch and "
                     "stable-baselines3 code only)")

