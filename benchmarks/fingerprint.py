"""Behaviour fingerprint: SHA-256 digests of seeded trajectories, solver outputs and evaluation numbers.

Run it before and after a change that must not alter behaviour, and compare the two JSON files::

    python benchmarks/fingerprint.py > before.json
    ...                                               # the change
    python benchmarks/fingerprint.py > after.json
    python benchmarks/fingerprint.py --compare before.json after.json

Every digest is of the exact bytes (float64 / float32 arrays, ``repr`` of floats), so "equal" means bit for bit.
Covered: every registered env id stepped with seeded random actions on the compiled path and on the numpy path
(observations, rewards, flags, reasons, infos' numbers), the native vector env of the same ids in both autoreset
modes, the solver on the paper scenarios, random-eddies fields and a land scenario (times, headings, paths,
status), and ``evaluate`` of every baseline policy on the paper scenarios (times, energies, paths).
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))


def _digest(*parts) -> str:
    h = hashlib.sha256()
    for p in parts:
        if isinstance(p, np.ndarray):
            h.update(str(p.dtype).encode())
            h.update(np.ascontiguousarray(p).tobytes())
        elif isinstance(p, float):
            h.update(repr(p).encode())
        else:
            h.update(repr(p).encode())
    return h.hexdigest()[:24]


def _info_numbers(info: dict) -> list:
    out = []
    for key in sorted(info):
        value = info[key]
        if isinstance(value, (int, float, np.floating, np.integer, str, bool, np.bool_)):
            out.append((key, repr(value)))
        elif isinstance(value, (tuple, list, np.ndarray)):
            out.append((key, np.asarray(value, dtype=float).tobytes().hex() if np.asarray(value).dtype != object
                        else repr(value)))
    return out


def single_envs(steps: int) -> dict[str, str]:
    import gymnasium as gym

    import auv_current_env  # noqa: F401

    ids = sorted(i for i in gym.registry if i.startswith("auv_current_env/R2D4-") and i != "auv_current_env/R2D4-v0")
    out = {}
    for numpy_path in (False, True):
        if numpy_path:
            os.environ["AUV_CURRENT_ENV_NUMPY"] = "1"
        try:
            for env_id in ids:
                for kwargs in ({}, {"action_mode": "deflection", "control_period": 3.0},
                               {"start_position_noise": 50.0, "reward": "energy"}):
                    env = gym.make(env_id, **kwargs)
                    obs, info = env.reset(seed=7)
                    env.action_space.seed(11)
                    parts = [obs, _info_numbers(info)]
                    for _ in range(steps):
                        obs, r, te, tr, info = env.step(env.action_space.sample())
                        parts += [obs, float(r), bool(te), bool(tr), _info_numbers(info)]
                        if te or tr:
                            obs, info = env.reset()
                            parts += [obs]
                    key = f"single {'numpy' if numpy_path else 'compiled'} {env_id} {sorted(kwargs.items())}"
                    out[key] = _digest(*parts)
                    env.close()
        finally:
            os.environ.pop("AUV_CURRENT_ENV_NUMPY", None)
    return out


def vector_envs(steps: int) -> dict[str, str]:
    import gymnasium as gym
    from gymnasium.vector import AutoresetMode

    import auv_current_env  # noqa: F401

    out = {}
    for env_id in ("auv_current_env/R2D4-VortexPair3-v0", "auv_current_env/R2D4-RandomEddies-v0",
                   "auv_current_env/R2D4-Shear-v0"):
        for mode in (AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP):
            env = gym.make_vec(env_id, num_envs=5, vectorization_mode="vector_entry_point",
                               autoreset_mode=mode, start_position_noise=30.0)
            obs, info = env.reset(seed=3)
            env.action_space.seed(5)
            parts = [obs]
            for _ in range(steps):
                obs, r, te, tr, info = env.step(env.action_space.sample())
                parts += [obs, np.asarray(r), np.asarray(te), np.asarray(tr), repr(list(info.get("reason", [])))]
            out[f"vector {env_id} {mode.value}"] = _digest(*parts)
            env.close()
    return out


def _solution_digest(sol) -> str:
    arrays = [np.asarray(a, dtype=float) for a in (sol.t, sol.x, sol.y, sol.psi) if a is not None]
    return _digest(float(sol.time), float(sol.initial_heading), float(sol.final_heading), sol.status,
                   float(sol.miss), float(sol.horizon), sol.horizon_source, [float(c.time) for c in sol.candidates],
                   *arrays)


def solver() -> dict[str, str]:
    from auv_current_env.scenarios import make_scenario
    from baselines.optimal import solve_min_time
    from baselines.reference import reference_for

    out = {}
    problems = [("shear", {}), ("vortex-pair-1", {}), ("vortex-pair-2", {}), ("vortex-pair-3", {}), ("arbitrary", {})]
    problems += [("random-eddies", {"seed": s}) for s in (0, 1, 2, 17)]
    for name, kw in problems:
        seed = kw.get("seed")
        sc = make_scenario(name, rng=np.random.default_rng(seed)) if seed is not None else make_scenario(name)
        for speed in (1.544, 1.2):
            sol = solve_min_time(sc.field, sc.start, sc.goal, speed)
            out[f"solve {name} {kw} {speed}"] = _solution_digest(sol)
    root = Path(__file__).resolve().parent.parent / "auv_current_env" / "scenarios"
    for name in (str(root / "harbour.yml"), str(root / "island.yml"), "ocean-sample"):
        try:
            sc = make_scenario(name)
        except Exception as exc:  # noqa: BLE001 - a scenario missing is part of the fingerprint
            out[f"reference {Path(name).stem}"] = f"error {type(exc).__name__}"
            continue
        sol = reference_for(sc, 1.544)
        out[f"reference {Path(name).stem}"] = _solution_digest(sol)
    return out


def evaluations() -> dict[str, str]:
    from baselines.evaluate import evaluate

    out = {}
    for name in ("shear", "vortex-pair-1", "vortex-pair-3", "arbitrary"):
        ev = evaluate(name, ["pn", "tracking", "optimal", "optimal-replan"], episodes=1, seed=0, progress=False)
        for ep in ev.episodes:
            series = [np.asarray(ep.series[k], dtype=float) for k in sorted(ep.series)]
            out[f"evaluate {name} {ep.policy}"] = _digest(float(ep.time), float(ep.energy_kj), ep.reason,
                                                         float(ep.t_star), *series)
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--compare", nargs=2, metavar=("BEFORE", "AFTER"), help="compare two fingerprint files")
    parser.add_argument("--steps", type=int, default=120, help="steps per env (default 120)")
    args = parser.parse_args(argv)
    if args.compare:
        a, b = (json.loads(Path(p).read_text()) for p in args.compare)
        differ = sorted(k for k in set(a) | set(b) if a.get(k) != b.get(k))
        for k in differ:
            print(f"DIFFERS {k}: {a.get(k)} -> {b.get(k)}")
        print(f"{len(set(a) | set(b)) - len(differ)} equal, {len(differ)} differ")
        return 1 if differ else 0
    result = {}
    for part in (single_envs(args.steps), vector_envs(args.steps), solver(), evaluations()):
        result.update(part)
    json.dump(result, sys.stdout, indent=1, sort_keys=True)
    print()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
