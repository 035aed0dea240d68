"""Learning curves of training runs from their evaluation logs (``RUN/evaluations.csv``).

::

    python -m agents.plot runs/vp3-ppo-s0 [runs/vp3-sac-s0 ...] --out docs/figures/vp3-learning.png \\
        [--baseline pn=1.131 --baseline tracking=1.110] [--target 1.05]

Two panels against environment steps: the evaluation success rate and the mean t / t* of the successes,
with optional horizontal lines for baselines and the target.
"""

from __future__ import annotations

import argparse
import csv
import sys
from pathlib import Path

__all__ = ["read_log", "plot_runs", "main"]


def read_log(run: str | Path) -> dict[str, list[float]]:
    """Columns of ``RUN/evaluations.csv`` as floats (NaN where empty), sorted by step."""
    with open(Path(run) / "evaluations.csv", encoding="utf-8", newline="") as fh:
        rows = list(csv.DictReader(fh))
    rows.sort(key=lambda r: int(r["timesteps"]))
    out: dict[str, list[float]] = {}
    for key in ("timesteps", "wall_time_s", "success_rate", "mean_t_ratio", "worst_t_ratio"):
        out[key] = [float(r[key]) if r[key] not in ("", None) else float("nan") for r in rows]
    return out


def plot_runs(runs: list[str | Path], out: str | Path, baselines: dict[str, float] | None = None,
              target: float | None = None, title: str | None = None) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from auv_current_env.render import save_figure

    fig, (ax_s, ax_t) = plt.subplots(1, 2, figsize=(10, 3.8), constrained_layout=True)
    for run in runs:
        log = read_log(run)
        label = Path(run).name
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


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m agents.plot", description=__doc__.splitlines()[0])
    p.add_argument("runs", nargs="+", help="run folders")
    p.add_argument("--out", required=True, help="PNG to write")
    p.add_argument("--baseline", type=_baseline, action="append", default=[], help="name=t/t* line")
    p.add_argument("--target", type=float, help="target t/t* line")
    p.add_argument("--title")
    args = p.parse_args(argv)
    print(plot_runs(args.runs, args.out, dict(args.baseline), args.target, args.title))
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
