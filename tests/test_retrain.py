"""``python -m agents.retrain``: a task's learned method retrained over its seeds and scored, resumable; the
imitation's result independent of the process's torch threads and of its worker count; the recipes are the
shipped runs' options."""

from __future__ import annotations

import hashlib
import json
from dataclasses import replace

import pytest

torch = pytest.importorskip("torch")
pytest.importorskip("stable_baselines3")

from conftest import load_script  # noqa: E402

from agents import imitate, retrain  # noqa: E402
from baselines import benchmark as bm  # noqa: E402

TINY = ["--fields", "2", "--rounds", "0", "--validation", "2", "--epochs", "1", "--workers", "1",
        "--test-fields", "2", "--no-progress"]


def _weights(folder) -> str:
    from stable_baselines3 import PPO

    policy = PPO.load(folder / "best_model.zip", device="cpu").policy
    return hashlib.sha256(b"".join(p.detach().numpy().tobytes() for p in policy.parameters())).hexdigest()


def test_an_imitation_run_does_not_depend_on_the_torch_threads_or_the_workers(tmp_path):
    """The same seed trained with 1 and with 2 torch threads in the calling process, and with 2 worker processes,
    gives the same weights to the bit (before the thread counts were fixed, the orthogonal initialisation and
    the learner's flights differed in their last bits between 1 and 2 threads)."""
    recipe = replace(retrain.recipe_for("vortex-pair-3"), fields=3, rounds=1, validation=2, epochs=2)
    before = torch.get_num_threads()
    digests = []
    try:
        for threads, workers in ((1, 1), (2, 1), (1, 2)):
            torch.set_num_threads(threads)
            folder = tmp_path / f"t{threads}w{workers}"
            retrain.train_seed(recipe, 0, folder, workers=workers)
            assert torch.get_num_threads() == threads          # restored after the run
            digests.append(_weights(folder))
    finally:
        torch.set_num_threads(before)
    assert digests[0] == digests[1] == digests[2]


def test_retrain_trains_every_seed_scores_it_and_resumes(tmp_path, capsys):
    out = tmp_path / "bench"
    assert retrain.main(["--task", "vortex-pair-3", "--seeds", "0", "1", "--out", str(out), *TINY]) == 0
    text = capsys.readouterr().out
    assert "| dagger | 2 | " in text and "| optimal | 1 | " in text
    assert "vortex-pair-3: 2 test fields" in text
    scores = out / "scores" / "vortex-pair-3"
    for s in (0, 1):
        data = json.loads((scores / f"dagger-s{s}.json").read_text())
        assert [r["seed"] for r in data["rows"]] == [2_000_000, 2_000_001]
        assert data["model"] == str(out / f"vortex-pair-3-dagger-s{s}")
    # the fixed policies' rows are the shipped ones, cut to the same fields
    shipped = json.loads((bm.shipped_scores(bm.TASKS["vortex-pair-3"]) / "pn.json").read_text())
    assert json.loads((scores / "pn.json").read_text())["rows"] == shipped["rows"][:2]
    model = out / "vortex-pair-3-dagger-s0" / "best_model.zip"
    stamp = model.stat().st_mtime_ns
    first = (scores / "dagger-s0.json").read_bytes()
    assert retrain.main(["--task", "vortex-pair-3", "--seeds", "0", "1", "--out", str(out), *TINY]) == 0
    again = capsys.readouterr().out
    assert "seed 0: finished run in" in again and "seed 1: finished run in" in again
    assert model.stat().st_mtime_ns == stamp                  # not trained again
    assert (scores / "dagger-s0.json").read_bytes() == first  # and scored the same


@pytest.mark.parametrize(("argv", "message"), [
    (["--task", "random-edies"], "did you mean 'random-eddies'"),
    (["--task", "ocean-sample"], "has no shipped learned method"),
    (["--task", "random-eddies", "--seeds", "1", "1"], "seeds must not repeat"),
    (["--task", "random-eddies", "--seeds", "10"], "run seed must be in [0, 10)"),
    (["--task", "random-eddies", "--fields", "0"], "fields must be"),
    (["--task", "random-eddies", "--test-fields", "201"], "test_fields must be"),
])
def test_retrain_refuses_bad_requests_before_training(argv, message, capsys, tmp_path):
    with pytest.raises(SystemExit) as exc:
        retrain.main([*argv, "--out", str(tmp_path)])
    assert exc.value.code == 2
    assert message in capsys.readouterr().err
    assert not any(tmp_path.iterdir())


@pytest.mark.parametrize("task", sorted(retrain.RECIPES))
def test_the_recipes_are_the_options_the_shipped_runs_were_trained_with(task):
    """Every seed of a recipe is shipped, and its imitation log records the recipe's options."""
    from auv_current_env import io

    recipe = retrain.RECIPES[task]
    agent = {**bm.TASKS[task].agent_env_kwargs, **recipe.env_kwargs}
    for seed in recipe.seeds:
        folder = recipe.shipped_folder(seed)
        assert retrain.finished(folder, recipe), f"{folder} is not a finished run of the {task} recipe"
        log = io.read_json(folder / "imitation-log.json", "imitation log")
        assert (log["task"], log["seed"], log["fields_per_round"], log["epochs"]) == \
            (task, seed, recipe.fields, recipe.epochs)
        assert log["env_kwargs"] == agent
        config = io.read_json(folder / "config.json", "config")
        assert config["env_kwargs"] == agent and config["seed"] == seed


def test_the_recipe_command_is_the_imitation_command_line():
    """The command the docs print for a seed parses, with agents.imitate's own parser, to the recipe."""
    from baselines.cli_support import parse_env_kwargs

    recipe = retrain.RECIPES["random-eddies"]
    args = imitate.build_parser().parse_args(recipe.command(3, "runs/x").split()[3:])
    assert (args.task, args.seed, args.out) == ("random-eddies", 3, "runs/x")
    assert (args.fields, args.rounds, args.validation, args.epochs, args.workers) == \
        (recipe.fields, recipe.rounds, recipe.validation, recipe.epochs, recipe.workers)
    assert parse_env_kwargs(args.env_kwargs) == dict(recipe.env_kwargs)


def test_the_imitation_logs_the_expert_s_own_score_and_warns_when_it_is_slow(tmp_path, capsys):
    """At vortex-pair-3's 30 s control period the expert holding each re-solved heading for 30 s cannot home onto
    the 5 m circle (t/t* > 1.05: a warning); at 10 s it flies within a few per mille of t*."""
    for period, slow in ((30.0, True), (10.0, False)):
        out = tmp_path / f"cp{period:g}"
        assert imitate.main(["--task", "vortex-pair-3", "--out", str(out), "--fields", "2", "--rounds", "0",
                             "--validation", "1", "--epochs", "1", "--env-kwargs", f"control_period={period}"]) == 0
        text = capsys.readouterr().out
        ratio = json.loads((out / "imitation-log.json").read_text())["rounds"][0]["rollout_mean_t_ratio"]
        assert ("warning: the expert itself flies" in text) is slow
        assert (ratio > imitate.EXPERT_SLOW) is slow
        if not slow:
            assert 0.99 < ratio < 1.01


def _round_rows(folder):
    """The log's rounds without their wall times and the digests of their weights files (a saved zip holds its
    time of saving; the weights themselves are compared by _weights)."""
    log = json.loads((folder / "imitation-log.json").read_text())
    return [{k: v for k, v in r.items() if k not in ("seconds", "resume_sha256")} for r in log["rounds"]], \
        log.get("best_round")


def test_a_stopped_imitation_run_goes_on_from_its_last_round_to_the_same_bits(tmp_path, capsys):
    import shutil

    small = replace(retrain.recipe_for("vortex-pair-3"), fields=3, validation=2, epochs=2)
    whole, part = tmp_path / "whole", tmp_path / "part"
    retrain.train_seed(replace(small, rounds=2), 0, whole, workers=1)
    retrain.train_seed(replace(small, rounds=1), 0, part, workers=1)
    # a kill during round 2: its data set and RUN/last were already written, the log and resume.zip not yet
    shutil.copy(whole / "dataset.npz", part / "dataset.npz")
    shutil.rmtree(part / "last")
    shutil.copytree(whole / "last", part / "last")
    capsys.readouterr()
    retrain.train_seed(replace(small, rounds=2), 0, part, workers=1)
    assert "resuming " + str(part) + " after round 1" in capsys.readouterr().out
    assert _weights(part) == _weights(whole)
    assert _round_rows(part) == _round_rows(whole)
    assert (part / "resume.zip").read_bytes() != b"" and _weights(part / "last") == _weights(whole / "last")
    # a finished run started again does nothing
    stamp = (part / "best_model.zip").stat().st_mtime_ns
    imitate.train(bm.task_by_name("vortex-pair-3"), seed=0, out=part, fields=3, rounds=2, validation=2, epochs=2,
                  agent_kwargs={**bm.TASKS["vortex-pair-3"].agent_env_kwargs, **small.env_kwargs})
    assert "nothing to do" in capsys.readouterr().out
    assert (part / "best_model.zip").stat().st_mtime_ns == stamp


def test_an_imitation_folder_of_other_options_or_damaged_weights_is_not_resumed(tmp_path):
    small = replace(retrain.recipe_for("vortex-pair-3"), fields=3, rounds=0, validation=2, epochs=2)
    folder = tmp_path / "run"
    retrain.train_seed(small, 0, folder, workers=1)
    task = bm.task_by_name("vortex-pair-3")
    kwargs = {**task.agent_env_kwargs, **small.env_kwargs}
    with pytest.raises(ValueError, match=r"holds an imitation run with other options \(fields_per_round 3, asked 4"):
        imitate.train(task, seed=0, out=folder, fields=4, rounds=1, validation=2, epochs=2, agent_kwargs=kwargs)
    (folder / "resume.zip").write_bytes(b"not the weights")
    with pytest.raises(ValueError, match="resume.zip is missing or is not the weights of round 0"):
        imitate.train(task, seed=0, out=folder, fields=3, rounds=1, validation=2, epochs=2, agent_kwargs=kwargs)


def test_the_heldout_heading_error_is_the_wrapped_angle_in_degrees():
    import numpy as np

    script = load_script("scripts/imitation_heldout.py")
    # 0.99 and -0.99 are headings 3.6 degrees apart across +-180; 0.5 and 0 are 90 degrees apart
    row = script.heading_errors(np.array([0.99, 0.5, 0.0, 0.0]), np.array([-0.99, 0.0, 0.0, 0.0]))
    assert row["median"] == pytest.approx(1.8) and row["over30"] == 0.25
    assert row["rms"] == pytest.approx(np.sqrt((3.6 ** 2 + 90.0 ** 2) / 4))


def test_the_heldout_fits_find_a_function_of_the_observation_and_nothing_in_noise(tmp_path):
    """Labels that are a smooth function of the observation are learned (small held-out error); labels drawn
    independently of it leave every fit at the closed form of a random heading: error uniform on [0, 180] degrees,
    median 90, share above 30 degrees 5/6."""
    import numpy as np

    script = load_script("scripts/imitation_heldout.py")
    rng = np.random.default_rng(0)
    obs = rng.normal(size=(3000, 6)).astype(np.float32)
    for name, labels, check in [
        ("signal", 0.8 * np.tanh(obs[:, 0] - 0.5 * obs[:, 1]),
         lambda r: r["median"] < 5.0 and r["over30"] < 0.02),
        ("noise", rng.uniform(-1, 1, size=3000),
         lambda r: abs(r["median"] - 90.0) < 12.0 and abs(r["over30"] - 5 / 6) < 0.05),
    ]:
        path = tmp_path / f"{name}.npz"
        np.savez(path, observations=obs, labels=labels.astype(np.float32))
        rows = script.run(path, 0.2, epochs=30)
        assert [r["fit"] for r in rows] == ["mse-256x2-tanh", "mse-512x3-relu", "bins72-256x2-tanh",
                                            "bins72-512x3-relu", "data-0.25", "data-0.5", "data-1"]
        mse_and_bins = rows[:4] if name == "noise" else [rows[0], rows[1], rows[-1]]
        assert all(check(r) for r in mse_and_bins), (name, rows)
