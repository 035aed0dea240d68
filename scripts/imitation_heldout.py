"""How well an imitation data set's expert headings generalise to fields the fit never saw (docs/benchmark.md,
"Where the targets are not reached").

``agents.imitate`` writes every labelled state of a run to ``RUN/dataset.npz`` in the order flown, episode after
episode, round after round. This script holds out the last ``--holdout`` share (later episodes: fields that are
not in the rest) and fits, on the rest, networks that differ in what could limit the imitation:

* ``mse-256x2-tanh``: the imitation's own fit (the mean of the action, mean-squared error, 256 x 256 tanh);
* ``mse-512x3-relu``: more capacity;
* ``bins72-*``: a classifier over 72 heading bins (cross-entropy, the most likely bin flown): a head that keeps
  two branches of the optimal heading apart instead of averaging them;
* ``data-<share>``: the imitation's fit on the first 25 %, 50 % and 100 % of the training part, at the same number
  of gradient steps: how the held-out error falls with data.

It prints, per fit, the held-out heading error (the action is ``(psi - los) / pi``, so the error in degrees is
``180 |a - a*|`` wrapped): rms, median, 90th percentile and the share above 30 degrees, as JSON lines. One torch
thread and fixed seeds, so a run is reproducible::

    python scripts/imitation_heldout.py runs/strong-dagger-s0/dataset.npz
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

import numpy as np

BINS = 72
EPOCHS = 30
BATCH = 256


def heading_errors(predicted: np.ndarray, labels: np.ndarray) -> dict[str, float]:
    """The heading error statistics of ``predicted`` against ``labels`` (both ``(psi - los) / pi``) in degrees."""
    err = np.abs((predicted - labels + 1.0) % 2.0 - 1.0) * 180.0
    return {"rms": float(np.sqrt(np.mean(err ** 2))), "median": float(np.median(err)),
            "p90": float(np.percentile(err, 90)), "over30": float(np.mean(err > 30.0))}


def _net(torch, inputs: int, widths: list[int], act, outputs: int):
    layers, k = [], inputs
    for w in widths:
        layers += [torch.nn.Linear(k, w), act()]
        k = w
    return torch.nn.Sequential(*layers, torch.nn.Linear(k, outputs))


def _train(torch, model, loss, n: int, epochs: int) -> None:
    opt = torch.optim.Adam(model.parameters(), lr=1e-3)
    gen = torch.Generator().manual_seed(0)
    for _ in range(epochs):
        for idx in torch.randperm(n, generator=gen).split(BATCH):
            value = loss(idx)
            opt.zero_grad()
            value.backward()
            opt.step()


def run(path: Path, holdout: float, epochs: int = EPOCHS) -> list[dict[str, float]]:
    import torch

    torch.set_num_threads(1)
    torch.manual_seed(0)
    with np.load(path) as data:
        x, y = data["observations"].astype(np.float32), data["labels"].astype(np.float32)
    cut = int(round((1.0 - holdout) * y.size))
    mean, std = x[:cut].mean(axis=0), x[:cut].std(axis=0) + 1e-8
    x = np.clip((x - mean) / std, -10.0, 10.0)
    xt, yt, xv = (torch.as_tensor(a) for a in (x[:cut], y[:cut], x[cut:]))
    yv = y[cut:]
    rows = []

    def report(name, predicted):
        row = {"fit": name, "train_samples": cut, "heldout_samples": int(yv.size), **heading_errors(predicted, yv)}
        print(json.dumps(row), flush=True)
        rows.append(row)

    shapes = {"256x2-tanh": ([256, 256], torch.nn.Tanh), "512x3-relu": ([512, 512, 512], torch.nn.ReLU)}
    for name, (widths, act) in shapes.items():
        model = _net(torch, x.shape[1], widths, act, 1)
        _train(torch, model, lambda idx, m=model: torch.mean((m(xt[idx]).squeeze(1) - yt[idx]) ** 2), cut, epochs)
        with torch.no_grad():
            report(f"mse-{name}", model(xv).squeeze(1).clamp(-1, 1).numpy())
    centres = -1.0 + (np.arange(BINS) + 0.5) * 2.0 / BINS
    classes = torch.as_tensor(np.clip(((y[:cut] + 1.0) / 2.0 * BINS).astype(np.int64), 0, BINS - 1))
    for name, (widths, act) in shapes.items():
        model = _net(torch, x.shape[1], widths, act, BINS)
        _train(torch, model, lambda idx, m=model: torch.nn.functional.cross_entropy(m(xt[idx]), classes[idx]), cut,
               epochs)
        with torch.no_grad():
            report(f"bins{BINS}-{name}", centres[model(xv).argmax(dim=1).numpy()])
    for share in (0.25, 0.5, 1.0):
        n = int(share * cut)
        model = _net(torch, x.shape[1], [256, 256], torch.nn.Tanh, 1)
        _train(torch, model, lambda idx, m=model: torch.mean((m(xt[idx]).squeeze(1) - yt[idx]) ** 2), n,
               int(round(epochs / share)))
        with torch.no_grad():
            report(f"data-{share:g}", model(xv).squeeze(1).clamp(-1, 1).numpy())
    return rows


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python scripts/imitation_heldout.py", description=__doc__.splitlines()[0])
    parser.add_argument("dataset", help="an imitation run's dataset.npz")
    parser.add_argument("--holdout", type=float, default=0.2, help="the held-out share at the end (default 0.2)")
    args = parser.parse_args(argv)
    if not (isinstance(args.holdout, float) and math.isfinite(args.holdout) and 0.05 <= args.holdout <= 0.5):
        parser.error(f"--holdout must be a share in [0.05, 0.5], got {args.holdout!r}")
    path = Path(args.dataset)
    if not path.is_file():
        parser.error(f"dataset {str(path)!r} does not exist (an agents.imitate run writes RUN/dataset.npz)")
    run(path, args.holdout)
    return 0


if __name__ == "__main__":
    sys.exit(main())
