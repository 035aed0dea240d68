"""How far re-flown benchmark rows lie from the shipped score files, by kind of result.

The shipped score files (``baselines/scores/<task>/``) were made on another machine. This script re-flies the
first ``--fields`` test fields of every file of every task (each fixed policy, each shipped learned model from
its run folder) and prints, per kind of result, the largest deviation of each number and whether every row
lies within its tolerance (:func:`baselines.reproducibility.compare_rows`). Run it also with the CPU-dependent
code paths forced elsewhere (``.ci/elsewhere.env``, as ``.ci/run``'s second pass does), to see what another
machine can expect::

    python scripts/cross_machine_deviation.py --fields 3
    (set -a; . .ci/elsewhere.env; python scripts/cross_machine_deviation.py --fields 3)

``--json PATH`` writes the table as JSON too (atomically). The kinds: ``fixed`` (PN, tracking, optimal,
optimal-replan: float64 throughout; tolerance ``FLOAT64_POLICY``), ``learned`` (a float32 torch policy in the
loop; ``LEARNED_POLICY``). Deviations are relative, the final miss's in metres. Exit 1 when a row lies outside
its tolerance.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from auv_current_env import io  # noqa: E402
from baselines import benchmark as bm  # noqa: E402
from baselines.reproducibility import (  # noqa: E402
    CLOSE_KEYS,
    FLOAT64_POLICY,
    LEARNED_POLICY,
    RowComparison,
    compare_rows,
)

KINDS = {"fixed": FLOAT64_POLICY, "learned": LEARNED_POLICY}


def compare_shipped(fields: int, progress: bool) -> dict[str, RowComparison]:
    """``{kind: the comparison of every shipped file of that kind}``, each within its kind's tolerance."""
    from baselines.model_policy import ModelPolicy

    results: dict[str, list[RowComparison]] = {kind: [] for kind in KINDS}
    for task in bm.TASKS.values():
        folder = bm.shipped_scores(task)
        if not folder.is_dir():
            continue
        root = folder.parent.parent.parent
        for method, files in bm.read_scores(folder, task).items():
            for data in files:
                kind = "fixed" if method in bm.FIXED_POLICIES else "learned"
                policy = method if kind == "fixed" else ModelPolicy(root / data["model"])
                ev = bm.fly(task, [policy], fields=fields, progress=False)
                name = policy if isinstance(policy, str) else policy.name
                new = json.loads(json.dumps(io.json_ready(bm.score_rows(ev, name))))
                label = f"{task.name}/{data['label']}"
                results[kind].append(compare_rows(data["rows"][:fields], new, KINDS[kind], label=label))
                if progress:
                    print(f"  {label}: {results[kind][-1].summary()}", file=sys.stderr)
    return {kind: RowComparison.merge(r, KINDS[kind]) for kind, r in results.items()}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--fields", type=int, default=3, help="test fields per score file (default 3)")
    parser.add_argument("--json", default=None, metavar="PATH", help="also write the table as JSON")
    parser.add_argument("--no-progress", action="store_true", help="no per-file progress lines")
    args = parser.parse_args(argv)
    table = compare_shipped(args.fields, not args.no_progress)
    print(f"| kind | rows | within tolerance | {' | '.join(CLOSE_KEYS)} (m) |")
    print(f"|---|---|---|{'---|' * len(CLOSE_KEYS)}")
    for kind, r in table.items():
        cells = " | ".join(f"{r.largest.get(k, 0.0):.2g}" for k in CLOSE_KEYS)
        print(f"| {kind} | {r.rows} | {'yes' if r.ok else f'NO ({len(r.problems)})'} | {cells} |")
    for r in table.values():
        for p in r.problems:
            print(p)
    if args.json:
        data = {kind: {"rows": r.rows, "ok": r.ok, "largest": r.largest, "problems": list(r.problems)}
                for kind, r in table.items()}
        io.atomic_write_text(Path(args.json), json.dumps(data, indent=1) + "\n")
    return 0 if all(r.ok for r in table.values()) else 1


if __name__ == "__main__":
    raise SystemExit(main())
