"""Learning curves of training runs from their evaluation logs (``RUN/evaluations.csv``).

::

    python -m agents.plot runs/vp3-ppo-s0 [runs/vp3-sac-s0 ...] --out docs/figures/vp3-learning.png \\
        [--baseline pn=1.131 --baseline tracking=1.110] [--target 1.05]

Two panels against environment steps: the evaluation success rate and the mean t / t* of the successes,
with optional horizontal lines for baselines and the target. Each run is labelled in words from its
``config.json`` (algorithm, control period, start jitter, state-dependent exploration), e.g. "PPO, control
period 30 s, start jitter"; ``--label RUN=TEXT`` overrides a label.
"""

from __future__ import annotations

import argparse
import csv
import json
import re
import sys
from pathlib import Path
from typing import Any

__all__ = ["read_log", "run_label", "plot_runs", "main"]

# Run-folder name tokens spelled out, for runs without a config.json (names like "vp3-ppo-cp30-s0").
NAME_WORDS = {"sde": "state-dependent exploration (gSDE)", "robust": "start jitter", "nominal": "nominal start"}
SCENARIO_PREFIXES = ("vp3", "re")


def read_log(run: str | Path) -> dict[str, list[float]]:
    """Columns of ``RUN/evaluations.csv`` as floats (NaN where empty), sorted by step."""
    with open(Path(run) / "evaluations.csv", encoding="utf-8", newline="") as fh:
        rows = list(csv.DictReader(fh))
    rows.sort(key=lambda r: int(r["timesteps"]))
    out: dict[str, list[float]] = {}
    for key in ("timesteps", "wall_time_s", "success_rate", "mean_t_ratio", "worst_t_ratio"):
        out[key] = [float(r[key]) if r[key] not in ("", None) else float("nan") for r in rows]
    return out


def _config_words(config: dict[str, Any]) -> list[str]:
    env = {**(config.get("env_kwargs") or {}), **(config.get("training_env_kwargs") or {})}
    hyper = config.get("hyperparameters") or {}
    words = [str(config.get("algo", "agent")).upper()]
    if "control_period" in env:
        words.append(f"control period {float(env['control_period']):g} s")
    if env.get("start_position_noise") or env.get("start_heading_noise"):
        words.append("start jitter")
    if hyper.get("use_sde"):
        words.append("state-dependent exploration (gSDE)")
    return words


def _name_words(name: str) -> list[str]:
    words = []
    for token in name.lower().split("-"):
        if token in SCENARIO_PREFIXES:
            continue
        if token in ("ppo", "sac", "td3", "a2c", "dqn"):
            words.append(token.upper())
        elif re.fullmatch(r"cp\d+(\.\d+)?", token):
            words.append(f"control period {float(token[2:]):g} s")
        elif re.fullmatch(r"s\d+", token):
            words.append(f"seed {int(token[1:])}")
        else:
            words.append(NAME_WORDS.get(token, token))
    return words


def run_label(run: str | Path) -> str:
    """A run's label in words: from ``RUN/config.json`` (algorithm, control period, start jitter, gSDE) when it
    exists, else from the folder name's tokens (``cp30`` -> "control period 30 s", ``sde`` -> "state-dependent
    exploration (gSDE)", ``robust`` -> "start jitter", ``s0`` -> "seed 0")."""
    folder = Path(run)
    config_file = folder / "config.json"
    if config_file.is_file():
        with open(config_file, encoding="utf-8") as fh:
            return ", ".join(_config_words(json.load(fh)))
    return ", ".join(_name_words(folder.name)) or folder.name


def plot_runs(runs: list[str | Path], out: str | Path, baselines: dict[str, float] | None = None,
              target: float | None = None, title: str | None = None,
              labels: dict[str, str] | None = None) -> Path:
    """Draw the learning curves of ``runs`` to ``out`` (PNG, PDF or SVG, written atomically); returns ``out``.

    ``baselines`` maps a name to a t / t* drawn as a dashed line, ``target`` a dotted one; ``labels`` maps a
    run (as given) to its legend label, default :func:`run_label`.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from auv_current_env.render import save_figure

    fig, (ax_s, ax_t) = plt.subplots(1, 2, figsize=(10, 3.8), constrained_layout=True)
    for run in runs:
        log = read_log(run)
        label = (labels or {}).get(str(run)) or run_label(run)
        ax_s.plot(log["timesteps"], [100 * s for s in log["success_rate"]], marker=".", label=label)
        ax_t.plot(log["timesteps"], log["mean_t_ratio"], marker=".", label=label)
    for name, value in (baselines or {}).items():
        ax_t.axhline(value, ls="--", lw=1, color="grey")
        ax_t.annotate(name, (0.0, value), xycoords=("axes fraction", "data"), fontsize=8, va="bottom")
    if target is not None:
        ax_t.axhline(target, ls=":", lw=1.2, color="tab:red")
        ax_t.annotate(f"target {target:g}", (1.0, target), xycoords=("axes fraction", "data"), fontsize=8,
                      ha="right", va="bottom", color="tab:red")
    ax_s.set(xlabel="environment steps", ylabel="evaluation success (%)", ylim=(-5, 105))
    ax_t.set(xlabel="environment steps", ylabel="mean t / t* (successes)")
    ax_t.legend(fontsize=8)
    for ax in (ax_s, ax_t):
        ax.grid(alpha=0.3)
    if title:
        fig.suptitle(title)
    out = Path(out)
    save_figure(fig, out)
    plt.close(fig)
    return out


def _baseline(text: str) -> tuple[str, float]:
    name, _, value = text.partition("=")
    try:
        return name, float(value)
    except ValueError:
        raise argparse.ArgumentTypeError(f"--baseline must look like name=1.13, got {text!r}") from None


def _run_label_option(text: str) -> tuple[str, str]:
    run, sep, label = text.partition("=")
    if not sep or not run or not label:
        raise argparse.ArgumentTypeError(f"--label must look like RUN=TEXT, got {text!r}")
    return run, label


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m agents.plot", description=__doc__.splitlines()[0])
    p.add_argument("runs", nargs="+", help="run folders")
    p.add_argument("--out", required=True, help="PNG to write")
    p.add_argument("--baseline", type=_baseline, action="append", default=[], help="name=t/t* line")
    p.add_argument("--target", type=float, help="target t/t* line")
    p.add_argument("--title")
    p.add_argument("--label", type=_run_label_option, action="append", default=[],
                   help="RUN=TEXT: the legend label of a run (default: from its config.json, in words)")
    args = p.parse_args(argv)
    print(plot_runs(args.runs, args.out, dict(args.baseline), args.target, args.title, dict(args.label)))
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
