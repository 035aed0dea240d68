"""Sweeps on Ray Tune (agents.sweep), distributed evaluation (baselines.distributed): on real Ray clusters.

Every cluster is started here (``agents.ray_local.LocalCluster``: ``ray start --block`` processes, 127.0.0.1,
free ports, one CPU a node, no dashboard, a 100 MB object store) and stopped by its fixture, also when a test
fails. The statistics of the sweep summary are checked against hand-computed values first (no cluster).
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

# The clusters here run on 127.0.0.1 without Ray's token authentication (Ray 2.61 would otherwise write a token
# to ~/.ray); this process must agree before Ray reads its configuration, i.e. before the import.
os.environ.setdefault("RAY_AUTH_MODE", "disabled")
ray = pytest.importorskip("ray", reason="the ray extra (pip install -e '.[ray]')")

from conftest import load_script  # noqa: E402

from agents.ray_local import TINY_PPO, LocalCluster, children  # noqa: E402
from agents.sweep import (  # noqa: E402
    SweepError,
    aggregate,
    configurations,
    parse_values,
    summary_markdown,
    tune_score,
)
from baselines.benchmark import rank_key  # noqa: E402

ENV_ID = "auv_current_env/R2D4-VortexPair3-v0"
# A few hundred env steps a trial: 64-step rollouts, one epoch, a 16-unit network, evaluated every rollout.
STEPS, EVAL_FREQ = 512, 64


# -- statistics and the search space (no cluster) ---------------------------------------------------------------
def _success_stats(rates):
    """The success statistics aggregate() gives one configuration whose seeds ended with ``rates``."""
    trials = [{"config_id": 0, "seed": k, "hyperparameters": {}, "final": {"success_rate": r, "mean_t_ratio": 1.0,
                                                                          "timesteps": 1}}
              for k, r in enumerate(rates)]
    [row] = aggregate(trials)
    return row["success_rate"]


def test_the_statistics_across_seeds_are_the_benchmarks():
    # IQM: a quarter cut from each end (under 4 values: the mean)
    assert _success_stats([1, 2, 3, 4, 5, 6, 7, 100])["iqm"] == pytest.approx(4.5)     # mean of 3, 4, 5, 6
    assert _success_stats([0.2, 0.4, 0.9])["iqm"] == pytest.approx(0.5)
    # The bootstrap of the mean over seeds, closed forms: with 0 and 1 a resample's mean is 0, 1/2 or 1 with
    # probabilities 1/4, 1/2, 1/4, so the 2.5 % and 97.5 % quantiles of 2000 resampled means are 0 and 1.
    two = _success_stats([0.0, 1.0])
    assert (two["ci_low"], two["ci_high"]) == (0.0, 1.0)
    same = _success_stats([0.7, 0.7, 0.7])
    assert (same["ci_low"], same["ci_high"]) == pytest.approx((0.7, 0.7))
    one = _success_stats([0.3])
    assert (one["mean"], one["ci_low"], one["ci_high"]) == (0.3, 0.3, 0.3)
    rare = _success_stats([0.0] * 9 + [1.0])
    assert rare["ci_low"] == 0.0 and 0.2 <= rare["ci_high"] <= 0.4     # Binomial(10, 0.1) / 10: 97.5 % is 0.3
    none = aggregate([{"config_id": 0, "seed": 0, "hyperparameters": {},
                       "final": {"success_rate": 0.0, "mean_t_ratio": math.nan}}])[0]["t_ratio"]
    assert none["n"] == 0 and all(math.isnan(none[k]) for k in ("mean", "iqm", "ci_low", "ci_high"))


def test_aggregate_groups_by_configuration_across_seeds():
    trials = [
        {"config_id": 1, "seed": 0, "hyperparameters": {"learning_rate": 1e-3},
         "final": {"success_rate": 1.0, "mean_t_ratio": 1.2, "timesteps": 512, "budget_timesteps": 512}},
        {"config_id": 0, "seed": 0, "hyperparameters": {"learning_rate": 3e-4},
         "final": {"success_rate": 0.0, "mean_t_ratio": math.nan}},
        {"config_id": 0, "seed": 1, "hyperparameters": {"learning_rate": 3e-4},
         "final": {"success_rate": 1.0, "mean_t_ratio": 1.1}},
        {"config_id": 1, "seed": 1, "hyperparameters": {"learning_rate": 1e-3}, "final": None},
        {"config_id": 1, "seed": 2, "hyperparameters": {"learning_rate": 1e-3},
         "final": {"success_rate": 1.0, "mean_t_ratio": 1.0, "timesteps": 128, "budget_timesteps": 512}},  # ASHA
    ]
    rows = aggregate(trials)
    assert [r["config_id"] for r in rows] == [0, 1]
    assert rows[0]["seeds"] == [0, 1] and rows[0]["success_rate"]["mean"] == 0.5
    assert rows[0]["success_rate"]["ci_low"] == 0.0 and rows[0]["success_rate"]["ci_high"] == 1.0
    assert rows[0]["t_ratio"]["n"] == 1 and rows[0]["t_ratio"]["mean"] == pytest.approx(1.1)
    assert rows[1]["seeds"] == [0] and rows[1]["failed_seeds"] == [1] and rows[1]["stopped_seeds"] == [2]
    assert rows[1]["success_rate"]["n"] == 1
    table = summary_markdown(rows)
    assert "| 0 (failed: [1]) (stopped early: [2]) |" in table and "| 50 % | 50 % | [0, 100] % | 1.100 |" in table
    assert rows[1]["t_ratio"]["iqm"] == pytest.approx(1.2)


def test_configurations_grid_and_random():
    assert configurations({"a": [1, 2], "b": ["x", "y"]}) == [
        {"a": 1, "b": "x"}, {"a": 1, "b": "y"}, {"a": 2, "b": "x"}, {"a": 2, "b": "y"}]
    drawn = configurations({"a": [1]}, loguniform={"lr": (1e-4, 1e-2)}, choice={"n": [64, 128]}, num_samples=5,
                           seed=3)
    assert len(drawn) == 5 and all(1e-4 <= c["lr"] <= 1e-2 and c["n"] in (64, 128) and c["a"] == 1 for c in drawn)
    assert drawn == configurations({"a": [1]}, loguniform={"lr": (1e-4, 1e-2)}, choice={"n": [64, 128]},
                                   num_samples=5, seed=3)
    with pytest.raises(SweepError, match="needs a random key"):
        configurations({"a": [1, 2]}, num_samples=2)
    with pytest.raises(SweepError, match="swept once; repeated: a"):
        configurations({"a": [1]}, choice={"a": [2]})


def test_parse_values_and_score():
    assert parse_values("learning_rate=3e-4,1e-3", "--grid") == ("learning_rate", [3e-4, 1e-3])
    assert parse_values("net=[64,64],[32]", "--grid") == ("net", [[64, 64], [32]])
    assert parse_values("mode=heading,heading-los", "--grid") == ("mode", ["heading", "heading-los"])
    with pytest.raises(SweepError, match="--grid entries must look like KEY=V1,V2"):
        parse_values("learning_rate", "--grid")
    # success dominates; then the lower t/t*; no t/t* counts as 10
    assert tune_score({"success_rate": 1.0, "mean_t_ratio": 1.2}) == pytest.approx(1.0 - 1.2e-4)
    assert tune_score({"success_rate": 0.0, "mean_t_ratio": math.nan}) == pytest.approx(-1e-3)
    assert tune_score({"success_rate": 0.5, "mean_t_ratio": 50.0}) == pytest.approx(0.5 - 1e-3)
    # the order of rank_key, for evaluations of up to 999 episodes with t/t* below 10
    rows = [{"success_rate": s / 999, "mean_t_ratio": t} for s in (0, 1, 998, 999) for t in (1.0, 1.001, 9.99, None)]
    assert sorted(rows, key=tune_score) == sorted(rows, key=rank_key)


def test_sweep_rejects_a_hyperparameter_typo_before_any_trial(tmp_path, monkeypatch, capsys):
    from agents import sweep

    monkeypatch.setattr(sweep, "_init_ray", lambda *a: None)   # the check comes before any cluster work
    status = sweep.main(["--algo", "ppo", "--env", ENV_ID, "--grid", "learning_rat=1e-3,3e-4",
                         "--storage", str(tmp_path)])
    assert status == 2
    assert "unknown hyperparameter 'learning_rat' for ppo; did you mean 'learning_rate'?" in capsys.readouterr().err
    assert not any(tmp_path.iterdir())


def test_evaluate_refuses_a_ray_address_that_is_not_a_string():
    from baselines.evaluate import evaluate

    with pytest.raises(ValueError, match="address must be a Ray address string"):
        evaluate("vortex-pair-3", ["pn"], ray_address=6379)


def test_train_run_reports_each_evaluation_with_a_checkpoint_of_its_step(tmp_path, monkeypatch):
    """train.run's on_evaluation hook: every evaluation's row, with a checkpoint written at that step first."""
    from agents.run_setup import build_parser, prepare
    from agents.train import run as train_run

    monkeypatch.setenv("OMP_NUM_THREADS", "1")
    hp = tmp_path / "tiny-ppo.yml"
    hp.write_text(TINY_PPO, encoding="utf-8")
    argv = ["--algo", "ppo", "--env", ENV_ID, "--hyperparams", str(hp), "--out", str(tmp_path / "run"), "-n", "192",
            "--eval-freq", "64", "--eval-episodes", "1", "--no-progress"]
    setup = prepare(build_parser().parse_args(argv), argv)
    seen = []
    assert train_run(setup, on_evaluation=lambda row, checkpoint: seen.append(
        (row["timesteps"], checkpoint.name, json.loads((checkpoint / "state.json").read_text())["num_timesteps"]))) == 0
    logged = json.loads((tmp_path / "run" / "evaluations.json").read_text())["evaluations"]
    assert [t for t, _, _ in seen] == [row["timesteps"] for row in logged]
    assert sorted({t for t, _, _ in seen}) == [64, 128, 192]
    assert all(int(name) == t == steps for t, name, steps in seen)


def test_tuner_setup_and_restore_flags(tmp_path):
    from agents import sweep

    args = sweep.build_parser().parse_args(["--algo", "ppo", "--env", ENV_ID, "--seeds", "0", "1", "--grid",
                                            "learning_rate=1e-3,3e-4", "--asha", "-n", "1024", "--eval-freq", "256",
                                            "--storage", str(tmp_path), "--name", "x"])
    tuner, experiment = sweep._tuner(args)
    assert experiment == f"{tmp_path.resolve()}/x"
    from ray.tune.schedulers import ASHAScheduler

    assert isinstance(sweep._scheduler(args), ASHAScheduler)
    assert sweep._scheduler(sweep.build_parser().parse_args(["--algo", "ppo", "--env", ENV_ID])) is None
    bad = sweep.build_parser().parse_args(["--restore", str(tmp_path / "x"), "--algo", "ppo"])
    with pytest.raises(SweepError, match="--algo cannot be combined with --restore"):
        sweep._tuner(bad)
    with pytest.raises(SweepError, match="holds no Tune experiment"):
        sweep._tuner(sweep.build_parser().parse_args(["--restore", str(tmp_path / "nothing")]))



def test_local_cluster_refuses_bad_arguments():
    from agents.ray_local import LocalCluster

    with pytest.raises(ValueError, match="num_cpus must be a positive integer, got 0"):
        LocalCluster(num_cpus=0)
    with pytest.raises(ValueError, match="object_store_memory must be an integer >= 78643200, got "):
        LocalCluster(object_store_memory=1_000_000)
    with pytest.raises(ValueError, match=r"start_timeout must be a finite number > 0 s, got 0\.0"):
        LocalCluster(start_timeout=0.0)


def test_sweep_scaling_benchmark_derives_the_overheads_by_hand():
    """benchmarks/sweep_scaling.py's arithmetic (its runs take minutes and are not run here)."""
    bench = load_script("benchmarks/sweep_scaling.py")

    def trials(times, train, nodes):
        return [{"time_total_s": t, "train_wall_s": train, "timesteps": 512, "node_id": n}
                for t, n in zip(times, nodes, strict=True)]

    measured = {"one_node": {"wall_s": 100.0, "trials": trials([20.0, 20.0, 20.0, 20.0], 15.0, "aaaa")},
                "two_nodes": {"wall_s": 70.0, "trials": trials([24.0, 26.0, 24.0, 26.0], 19.0, "abab")}}
    d = bench.derive(measured)
    assert d["per_sweep_s"] == pytest.approx(20.0)                    # 100 s wall - 4 x 20 s of trials
    assert d["speedup"] == pytest.approx(100.0 / 70.0)
    assert d["speedup_bound"] == pytest.approx(100.0 / 60.0)          # (20 + 80) / (20 + 80 / 2)
    assert d["one_node"]["at_once"] == pytest.approx(1.0)             # 80 s of trials in 100 - 20 s
    assert d["two_nodes"]["at_once"] == pytest.approx(2.0)            # 100 s of trials in 70 - 20 s
    assert d["one_node"]["per_trial_s"] == pytest.approx(5.0) and d["two_nodes"]["per_trial_s"] == pytest.approx(6.0)
    assert d["two_nodes"]["trials_per_node"] == [2, 2] and d["one_node"]["trials_per_node"] == [4]
    assert (d["two_nodes"]["trial_min_s"], d["two_nodes"]["trial_max_s"]) == (24.0, 26.0)
    measured.update(standalone={"process_wall_s": 25.0, "train_wall_s": 18.0}, total_s=300.0,
                    standalone_again={"process_wall_s": 26.0, "train_wall_s": 19.0}, versions={"ray": "x"},
                    load={k: (0.5, 0.6, 0.7) for k in ("before", "one_node", "two_nodes", "after")})
    text = bench.markdown(measured, d, 512, 64)
    assert "| speed-up | 1 | **1.43×** |" in text and "| trials running at once, on average | 1.00 | **2.00** |" in text
    assert "| trials per node | 4 | 2 + 2 |" in text and "Load average (1, 5, 15 min) before: 0.50, 0.60, 0.70" in text


def test_sweep_scaling_benchmark_replaces_only_its_marked_block(tmp_path):
    bench = load_script("benchmarks/sweep_scaling.py")
    doc = f"# T\n\nkept above\n{bench.BEGIN}\nold table\n{bench.END}\nkept below\n"
    assert bench.replace_block(doc, "new\n") == f"# T\n\nkept above\n{bench.BEGIN}\nnew\n{bench.END}\nkept below\n"
    with pytest.raises(ValueError, match="must hold the line .* once"):
        bench.replace_block("# T\nno markers\n", "new\n")
    with pytest.raises(ValueError, match="found 1 begin and 0 end markers"):
        bench.replace_block(f"{bench.BEGIN}\n", "new\n")
    # --write of a file without the markers is refused before any cluster starts
    unmarked = tmp_path / "doc.md"
    unmarked.write_text("# no block\n")
    with pytest.raises(ValueError, match="found 0 begin and 0 end markers"):
        bench.main(["--write", str(unmarked)])
    with pytest.raises(SystemExit):
        bench.main(["--steps", "64", "--eval-freq", "128"])

# -- clusters -----------------------------------------------------------------------------------------------------

@pytest.fixture
def cluster():
    """A one-CPU head (workers added by the test), stopped after the test whatever happens."""
    with LocalCluster() as c:
        yield c


def _sweep_cmd(tmp_path: Path, address: str, name: str) -> list[str]:
    hp = tmp_path / "tiny-ppo.yml"
    hp.write_text(TINY_PPO, encoding="utf-8")
    return [str(Path(sys.executable).with_name("auv-sweep")), "--algo", "ppo", "--env", ENV_ID,
            "--hyperparams", str(hp), "--seeds", "0", "1", "--grid", "learning_rate=3e-4,1e-3",
            "-n", str(STEPS), "--eval-freq", str(EVAL_FREQ), "--eval-episodes", "1", "--address", address,
            "--storage", str(tmp_path / "store"), "--name", name, "--max-failures", "3"]


def _stop(proc: subprocess.Popen) -> None:
    if proc.poll() is None:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(proc.pid, signal.SIGKILL)
        proc.wait(timeout=30)


def _reported(experiment: Path, trial: str) -> int:
    """How many checkpoints (one per evaluation) a trial has reported to Tune's storage."""
    return len(list((experiment / trial).glob("checkpoint_*")))


def _trainers(raylet: int) -> list[tuple[int, Path]]:
    """``(pid, trial name)`` of every auv-train process (the spawned child of a Tune trial actor) under this
    raylet; the actor runs in a working folder named after its trial."""
    out = []
    for actor in children(raylet):
        for child in children(actor):
            with contextlib.suppress(OSError):
                if b"spawn_main" in Path(f"/proc/{child}/cmdline").read_bytes():
                    out.append((child, Path(os.readlink(f"/proc/{actor}/cwd")).name))
    return out


def _summary(out: Path) -> dict:
    return json.loads((out / "summary.json").read_text())


def _timesteps(trial: dict) -> list[int]:
    return [int(e["timesteps"]) for e in trial["evaluations"]]


def test_sweep_survives_a_worker_node_killed_mid_sweep(cluster, tmp_path):
    """Four trials over two one-CPU nodes; the worker's raylet is SIGKILLed while a trial trains on it, after it
    reported two evaluations; every trial finishes, the killed one from its last checkpoint."""
    worker = cluster.add_worker()
    worker_raylet = cluster.raylet_of(worker)
    experiment = tmp_path / "store" / "killnode"
    log = tmp_path / "driver.log"
    with open(log, "w") as fh:
        driver = subprocess.Popen(_sweep_cmd(tmp_path, cluster.address, "killnode"), stdout=fh,
                                  stderr=subprocess.STDOUT, env=cluster.env, cwd=tmp_path, start_new_session=True)
    try:
        deadline = time.monotonic() + 240
        killed_in = None
        while killed_in is None:
            assert driver.poll() is None, f"the sweep ended before the kill:\n{log.read_text()[-3000:]}"
            assert time.monotonic() < deadline, f"no trial trained on the worker:\n{log.read_text()[-3000:]}"
            for trainer, name in _trainers(worker_raylet):
                if _reported(experiment, name) >= 2:
                    # Held still, so that the kill lands mid-training whatever the machine's load.
                    os.kill(trainer, signal.SIGSTOP)
                    if _reported(experiment, name) < STEPS // EVAL_FREQ:
                        os.kill(worker_raylet, signal.SIGKILL)
                        killed_in = name
                        break
                    os.kill(trainer, signal.SIGCONT)
            time.sleep(0.1)
        assert driver.wait(timeout=300) == 0, log.read_text()[-4000:]
    finally:
        _stop(driver)
    summary = _summary(experiment)
    trials = summary["trials"]
    assert len(trials) == 4 and all(t["final"] is not None for t in trials), summary
    assert all(t["final"]["timesteps"] == STEPS and t["final"]["final"] for t in trials)
    on_worker = [t for t in trials if any(e["raylet_pid"] == worker_raylet for e in t["evaluations"])]
    assert on_worker, "no trial ran on the worker node"
    resumed = [t for t in trials if t["final"]["start_timesteps"] > 0]
    assert resumed and all(t in on_worker for t in resumed)
    assert killed_in in [Path(t["path"]).name for t in resumed], killed_in
    for t in resumed:
        steps = _timesteps(t)
        before = [e for e in t["evaluations"] if e["raylet_pid"] == worker_raylet]
        after = [e for e in t["evaluations"] if e["raylet_pid"] != worker_raylet]
        # the step count runs on from the last reported checkpoint: never back to the first evaluation
        assert steps == sorted(steps) and steps.count(EVAL_FREQ) == 1, steps
        assert len(before) >= 2 and after
        assert {e["start_timesteps"] for e in after} == {int(before[-1]["checkpoint_steps"])}
        assert {e["resumes"] for e in before} == {0} and {e["resumes"] for e in after} == {1}
    # the best run's folder is a model auv-eval can fly
    best = Path(summary["best"]["folder"])
    assert (best / "best_model.zip").exists() and json.loads((best / "config.json").read_text())["status"] == \
        "completed"
    from baselines.policies import make_policy

    assert make_policy(f"model:{best}").env_overrides["control_period"] == 30.0


def _completed_trial_dirs(experiment: Path) -> dict[str, list[str]]:
    """Trial folder -> its checkpoint folders, for trials whose newest checkpoint says training completed."""
    out = {}
    for trial in sorted(experiment.glob("trial_*")):
        checkpoints = sorted(p.name for p in trial.glob("checkpoint_*"))
        if checkpoints:
            with contextlib.suppress(OSError, ValueError):
                config = json.loads((trial / checkpoints[-1] / "config.json").read_text())
                if config.get("status") == "completed":
                    out[trial.name] = checkpoints
    return out


def test_sweep_restored_after_its_driver_is_killed(cluster, tmp_path):
    """The driver is SIGKILLed once a trial has completed; --restore finishes the sweep, and the completed trials
    are not run again (their checkpoints are untouched and their results kept)."""
    experiment = tmp_path / "store" / "killdriver"
    log = tmp_path / "driver.log"
    with open(log, "w") as fh:
        driver = subprocess.Popen(_sweep_cmd(tmp_path, cluster.address, "killdriver"), stdout=fh,
                                  stderr=subprocess.STDOUT, env=cluster.env, cwd=tmp_path, start_new_session=True)
    try:
        deadline = time.monotonic() + 240
        while True:
            assert driver.poll() is None, f"the sweep ended before the kill:\n{log.read_text()[-3000:]}"
            assert time.monotonic() < deadline, log.read_text()[-3000:]
            completed = _completed_trial_dirs(experiment)
            if completed:
                time.sleep(2.0)     # the experiment state (written every second) records the completion
                completed = _completed_trial_dirs(experiment)
                break
            time.sleep(0.2)
        os.killpg(driver.pid, signal.SIGKILL)
        driver.wait(timeout=30)
    finally:
        _stop(driver)
    assert 1 <= len(completed) < 4
    stamps = {name: [(experiment / name / c).stat().st_mtime_ns for c in cps] for name, cps in completed.items()}
    log2 = tmp_path / "restore.log"
    with open(log2, "w") as fh:
        restore = subprocess.Popen([str(Path(sys.executable).with_name("auv-sweep")), "--restore", str(experiment),
                                    "--address", cluster.address], stdout=fh, stderr=subprocess.STDOUT,
                                   env=cluster.env, cwd=tmp_path, start_new_session=True)
    try:
        assert restore.wait(timeout=300) == 0, log2.read_text()[-4000:]
    finally:
        _stop(restore)
    summary = _summary(experiment)
    assert len(summary["trials"]) == 4 and all(t["final"] is not None for t in summary["trials"])
    for name, checkpoints in completed.items():
        assert sorted(p.name for p in (experiment / name).glob("checkpoint_*")) == checkpoints
        assert [(experiment / name / c).stat().st_mtime_ns for c in checkpoints] == stamps[name]
    by_folder = {Path(t["path"]).name: t for t in summary["trials"]}
    for name in completed:
        steps = _timesteps(by_folder[name])
        assert steps == sorted(steps) and steps.count(EVAL_FREQ) == 1   # one run, not two


def test_distributed_evaluation_equals_serial(cluster, tmp_path, monkeypatch):
    from baselines.evaluate import evaluate, write_evaluation

    for key, value in cluster.env.items():
        if key.startswith("RAY_"):
            monkeypatch.setenv(key, value)
    policies = ["pn", "optimal", "model:agents/pretrained/random-eddies"]
    root = Path(__file__).resolve().parent.parent
    monkeypatch.chdir(root)
    serial = evaluate("random-eddies", policies, episodes=3, seed=11, progress=False)
    ray.init(address=cluster.address, logging_level="ERROR")
    try:
        distributed = evaluate("random-eddies", policies, episodes=3, seed=11, progress=False,
                               ray_address=cluster.address)
        assert ray.is_initialized()      # a Ray the caller initialised is left running
        from baselines.distributed import solve_references

        solved = solve_references("random-eddies", [12, 13], {"action_mode": "heading"})
        assert [ref.time for _, ref in solved] == [serial.references[k].time for k in (1, 2)]
        assert [sc.start.tolist() for sc, _ in solved] == [serial.scenarios[k].start.tolist() for k in (1, 2)]
    finally:
        ray.shutdown()
    write_evaluation(serial, tmp_path / "serial", plots=False)
    write_evaluation(distributed, tmp_path / "ray", plots=False)
    assert (tmp_path / "serial" / "episodes.csv").read_bytes() == (tmp_path / "ray" / "episodes.csv").read_bytes()
    # evaluation.json to the byte too: the solver's wall-clock seconds are in timings.json
    assert (tmp_path / "serial" / "evaluation.json").read_bytes() == (tmp_path / "ray" / "evaluation.json").read_bytes()
    timings = json.loads((tmp_path / "serial" / "timings.json").read_text())
    assert timings["references"]["0"]["diagnostics"]["wall_s"] > 0.0
    # the time series too, bit for bit
    for a, b in zip(serial.episodes, distributed.episodes, strict=True):
        for key in a.series:
            np.testing.assert_array_equal(a.series[key], b.series[key])
    assert [e.seed for e in distributed.episodes] == [11, 12, 13] * 3


def test_retrain_on_ray_trains_the_same_models_as_one_after_another(cluster, tmp_path, monkeypatch):
    """agents.retrain with --ray-address: one Ray task per seed on the cluster, the same weights and the same
    imitation log as the seeds trained here one after another."""
    import hashlib
    from dataclasses import replace

    from stable_baselines3 import PPO

    from agents import retrain

    for key, value in cluster.env.items():
        if key.startswith("RAY_"):
            monkeypatch.setenv(key, value)
    recipe = replace(retrain.recipe_for("vortex-pair-3"), fields=2, rounds=1, validation=2, epochs=1, workers=1)
    here = retrain.retrain(recipe, [0, 1], tmp_path / "here", progress=False)
    there = retrain.retrain(recipe, [0, 1], tmp_path / "ray", ray_address=cluster.address, progress=False)
    assert not ray.is_initialized()      # the Ray session retrain opened is closed

    def weights(folder):
        policy = PPO.load(folder / "best_model.zip", device="cpu").policy
        return hashlib.sha256(b"".join(p.detach().numpy().tobytes() for p in policy.parameters())).hexdigest()

    def log(folder):
        # but the wall-clock seconds and the digest of each round's resume.zip (a saved zip holds its time of
        # saving; the weights themselves are compared above)
        data = json.loads((folder / "imitation-log.json").read_text())
        for entry in data["rounds"]:
            entry.pop("seconds")
            entry.pop("resume_sha256")
        return data

    assert [weights(f) for f in here] == [weights(f) for f in there]
    assert weights(here[0]) != weights(here[1])
    assert [log(f) for f in here] == [log(f) for f in there]
