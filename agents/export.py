"""Export a run's best model as a small self-contained folder (what ships in ``agents/pretrained/``).

::

    python -m agents.export runs/vp3-ppo-s0 agents/pretrained/vortex-pair-3 [--drop physics_dt] [--test-seed S]

The folder holds ``best_model.zip``, ``vecnormalize.pkl`` (when the run normalised observations) and a
``config.json`` with the run's configuration, so ``auv-eval evaluate --policies model:FOLDER`` flies it with
the env options it was trained with. ``--drop NAME`` removes a training-only env option from what evaluation
uses (e.g. ``physics_dt``, when the run trained on a coarser physics step than the default); the option stays
recorded under ``training_env_kwargs``.
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
from pathlib import Path

from auv_current_env.io import atomic_path, atomic_write_text
from baselines.run_config import RunConfig

__all__ = ["export_run", "main"]


def export_run(run: str | Path, out: str | Path, drop: tuple[str, ...] = (), test_seed: int | None = None) -> Path:
    run, out = Path(run), Path(out)
    config = RunConfig.from_json(json.loads((run / "config.json").read_text(encoding="utf-8")),
                                 str(run / "config.json"))
    if not (run / "best_model.zip").exists():
        raise ValueError(f"{str(run)!r} has no best_model.zip")
    unknown = [k for k in drop if k not in config.env_kwargs]
    if unknown:
        raise ValueError(f"--drop {unknown}: not among the run's env_kwargs {sorted(config.env_kwargs)}")
    out.mkdir(parents=True, exist_ok=True)
    for name in ("best_model.zip", "vecnormalize.pkl"):
        if (run / name).exists():
            with atomic_path(out / name) as tmp:
                shutil.copyfile(run / name, tmp)
    changes = {"env_kwargs": {k: v for k, v in config.env_kwargs.items() if k not in drop},
               "training_env_kwargs": dict(config.env_kwargs), "exported_from": str(run)}
    if not config.randomized_scenario and not config.scenario_fingerprint:
        # Runs made before auv-train recorded it: the scenario as it is at export time.
        import gymnasium as gym

        import auv_current_env
        from baselines.reference import field_fingerprint

        env = gym.make(auv_current_env.GENERIC_ENV_ID, scenario=config.scenario)
        changes["scenario_fingerprint"] = field_fingerprint(env.unwrapped.scenario)
        env.close()
    if test_seed is not None:
        changes["test_seed"] = int(test_seed)
    log = run / "evaluations.json"
    if log.exists():
        rows = json.loads(log.read_text(encoding="utf-8"))["evaluations"]
        best = [r for r in rows if r.get("is_best")]
        if best:
            changes["best_evaluation"] = best[-1]
    exported = config.replace(**changes).to_json()
    atomic_write_text(out / "config.json", json.dumps(exported, indent=2, default=str) + "\n")
    return out


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m agents.export", description=__doc__.splitlines()[0])
    p.add_argument("run", help="run folder (holds config.json and best_model.zip)")
    p.add_argument("out", help="folder to write")
    p.add_argument("--drop", nargs="*", default=[], metavar="NAME", help="training-only env options to drop")
    p.add_argument("--test-seed", type=int, help="seed of the episode the shipped-model test flies")
    args = p.parse_args(argv)
    try:
        path = export_run(args.run, args.out, tuple(args.drop), args.test_seed)
    except (ValueError, OSError) as exc:
        print(f"export: error: {exc}", file=sys.stderr)
        return 2
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
