"""Evaluation campaigns on Ray: every episode and every reference solve a Ray task.

:func:`evaluate_on_ray` is :func:`baselines.evaluate.evaluate` with the loops turned into tasks, and returns
the same :class:`~baselines.evaluate.Evaluation`: the same rows in the same order, the same references and
scenarios, so ``write_evaluation`` writes byte-identical ``episodes.csv`` and ``evaluation.json`` (when every
node runs the same build of the package and its dependencies on the same kind of CPU: the compiled kernels are
deterministic, not portable across instruction sets). Episode ``k`` of every policy is seeded ``seed + k``; the
reference of episode ``k`` is solved once, in a task of its own, on the scenario the first policy's env draws
for that seed (as the serial loop does), and the episodes of that index wait for it.

Each task builds its env afresh from the scenario and the options; a policy travels to the workers pickled
once (``ray.put``), so a ``model:PATH`` policy's network goes with it and the workers need not see the file.
Ray is imported only here, and only when a campaign runs (the ``ray`` extra). ``address``: ``""`` or None
uses ``RAY_ADDRESS`` when it is set, else starts a Ray on this machine for the campaign; any other value is
the address of a running cluster (``ray start --head`` prints it; ``"auto"`` finds one on this machine).
Before ``ray.init`` is given an address (or ``RAY_ADDRESS``), :func:`check_ray_address` checks its ``host:port``
form and probes the port, so that an address nothing answers at fails in seconds (``ray.init`` waits ~120 s).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import auv_current_env
from baselines.episodes import EpisodeResult, Evaluation, run_episode
from baselines.optimal import OptimalSolution
from baselines.policies import Policy
from baselines.reference import reference_for

__all__ = ["evaluate_on_ray", "solve_references", "ray_session", "check_ray_address", "RAY_PROBE_TIMEOUT"]

#: Seconds :func:`check_ray_address` waits for the cluster's port to accept a TCP connection.
RAY_PROBE_TIMEOUT = 3.0


def _make_env(scenario, env_kwargs: Mapping[str, Any], overrides: Mapping[str, Any]):
    import gymnasium as gym

    return gym.make(auv_current_env.GENERIC_ENV_ID, scenario=scenario, **{**env_kwargs, **overrides})


def _scenario_and_reference(scenario, env_kwargs: Mapping[str, Any], overrides: Mapping[str, Any], seed: int,
                            solve: bool) -> tuple[Any, OptimalSolution | None]:
    """The scenario an env with these options draws for ``seed``, and its minimum-time reference (if ``solve``)."""
    env = _make_env(scenario, env_kwargs, overrides)
    try:
        env.reset(seed=seed)
        drawn = env.unwrapped.scenario
        return drawn, (reference_for(drawn, env.unwrapped.params.design_speed) if solve else None)
    finally:
        env.close()


def _episode(scenario, env_kwargs: Mapping[str, Any], policy: Policy, seed: int, episode: int,
             scenario_and_reference: tuple[Any, OptimalSolution | None]) -> EpisodeResult:
    env = _make_env(scenario, env_kwargs, policy.env_overrides)
    try:
        return run_episode(env, policy, seed, episode, scenario_and_reference[1])
    finally:
        env.close()


def check_ray_address(address: str | None, what: str = "the Ray address") -> str | None:
    """The address ``ray.init`` is to join: ``address``, else ``RAY_ADDRESS`` when ``address`` is None or ``""``
    (None when neither is set: Ray is started here), checked first. ``"auto"`` and ``"local"`` are passed as they
    are; anything else must be ``HOST:PORT`` (or ``ray://HOST:PORT``), the port an integer in [1, 65535], and the
    port must accept a TCP connection within :data:`RAY_PROBE_TIMEOUT` seconds. Otherwise a ``ValueError`` naming
    the address (and ``RAY_ADDRESS`` when it came from there) and what is allowed; ``what`` names the option in it
    (e.g. ``"--ray"``)."""
    import os
    import socket

    from auv_current_env.io import short_repr

    if address is not None and not isinstance(address, str):
        raise ValueError(f"{what} must be a Ray address string (or '' / None for the default), got "
                         f"{short_repr(address)}")
    source = what
    if not address:
        address = os.environ.get("RAY_ADDRESS") or None
        source = "RAY_ADDRESS"
        if address is None:
            return None
    if address in ("auto", "local"):
        return address
    shown = f"{source} {short_repr(address)}"
    rest = address[len("ray://"):] if address.startswith("ray://") else address
    host, sep, port_text = rest.rpartition(":")
    host = host[1:-1] if host.startswith("[") and host.endswith("]") else host   # [::1]:6379
    if not sep or not host or not port_text.isascii() or not port_text.isdigit():
        raise ValueError(f"{shown} must be HOST:PORT (e.g. 127.0.0.1:6379, as ray start --head prints it), "
                         "ray://HOST:PORT, or auto")
    port = int(port_text)
    if not 1 <= port <= 65535:
        raise ValueError(f"{shown}: the port must be an integer in [1, 65535], got {port}")
    try:
        socket.create_connection((host, port), timeout=RAY_PROBE_TIMEOUT).close()
    except OSError as exc:
        reason = "no answer" if isinstance(exc, TimeoutError) else (exc.strerror or type(exc).__name__)
        raise ValueError(f"{shown}: nothing accepts a connection at {host}:{port} within {RAY_PROBE_TIMEOUT:g} s "
                         f"({reason}); start the cluster (ray start --head) or give the address it prints") from None
    return address


class ray_session:
    """Context manager: Ray connected for the block (``address`` as in the module docstring); a Ray that this
    process had already initialised is used as it is and left running, one started here is shut down."""

    def __init__(self, address: str | None = None) -> None:
        if address is not None and not isinstance(address, str):
            raise ValueError(f"address must be a Ray address string (or '' / None for the default), got {address!r}")
        self.address = address
        self.started = False

    def __enter__(self):
        import ray

        if not ray.is_initialized():
            address = check_ray_address(self.address, "the Ray address")
            if address is not None:
                ray.init(address=address, logging_level="WARNING")
            else:
                ray.init(include_dashboard=False, logging_level="WARNING")
            self.started = True
        return ray

    def __exit__(self, *exc) -> None:
        if self.started:
            import ray

            ray.shutdown()


def solve_references(scenario, seeds: Sequence[int], env_kwargs: Mapping[str, Any] | None = None, *,
                     address: str | None = None) -> list[tuple[Any, OptimalSolution]]:
    """``[(scenario drawn for seed, its minimum-time reference), ...]`` for each seed, solved in Ray tasks."""
    with ray_session(address) as ray:
        task = ray.remote(num_cpus=1)(_scenario_and_reference)
        return ray.get([task.remote(scenario, dict(env_kwargs or {}), {}, int(s), True) for s in seeds])


def evaluate_on_ray(scenario, policies: Sequence[Policy], *, episodes: int, seed: int,
                    env_kwargs: Mapping[str, Any], with_reference: bool = True, address: str | None = None,
                    progress: bool = False) -> Evaluation:
    """What :func:`baselines.evaluate.evaluate` returns for these resolved arguments (``scenario`` a name, a
    YAML path or a :class:`~auv_current_env.scenarios.Scenario`; ``policies`` built; ``env_kwargs`` merged),
    computed in Ray tasks: one per reference (episode index) and one per (policy, episode)."""
    env_kwargs = dict(env_kwargs)
    radii: list[float] = []
    for policy in policies:
        probe = _make_env(scenario, env_kwargs, policy.env_overrides)
        if probe.unwrapped.config.goal_radius not in radii:
            radii.append(probe.unwrapped.config.goal_radius)
        probe.close()
    with ray_session(address) as ray:
        reference_task = ray.remote(num_cpus=1)(_scenario_and_reference)
        episode_task = ray.remote(num_cpus=1)(_episode)
        first = policies[0].env_overrides
        solved = [reference_task.remote(scenario, env_kwargs, first, seed + k, with_reference)
                  for k in range(episodes)]
        refs = []
        for policy in policies:
            shipped = ray.put(policy)
            refs += [episode_task.remote(scenario, env_kwargs, shipped, seed + k, k, solved[k])
                     for k in range(episodes)]
        if progress:
            from tqdm.auto import tqdm

            pending = list(refs)
            with tqdm(total=len(refs), desc="episodes (ray)", unit="ep", leave=False) as bar:
                while pending:
                    ready, pending = ray.wait(pending, num_returns=1)
                    bar.update(len(ready))
        results: list[EpisodeResult] = ray.get(refs)
        drawn = ray.get(solved)
    references = {k: ref for k, (_, ref) in enumerate(drawn) if with_reference}
    scenarios = {k: sc for k, (sc, _) in enumerate(drawn)}
    name = scenario if isinstance(scenario, str) else scenario.name
    return Evaluation(scenario=name, episodes=results, references=references, scenarios=scenarios,
                      env_kwargs=env_kwargs, policy_options={p.name: dict(p.env_overrides) for p in policies},
                      goal_radii=radii)
