"""The command lines under bad input (``baselines.cli``, ``agents.train``): a bad flag is one line and exit status 2
(1 for a failing write), checked before the work; the help says to load only trusted models and checkpoints.

Moved from ``tests/test_reliability.py`` (issue 8), which was organised by the issue, not by module.
"""

from __future__ import annotations

import re

import pytest

import auv_current_env  # noqa: F401  (registers the env ids)

from .common import ROOT


def _cli(argv, capsys):
    from baselines.cli import main

    try:
        code = main(argv)
    except SystemExit as exc:  # argparse usage errors
        code = exc.code
    return code, capsys.readouterr().err


CLI_BAD = [
    ("episodes-zero", ["evaluate", "--scenario", "uniform", "--episodes", "0"], 2,
     r"--episodes must be a positive integer, got 0"),
    ("episodes-text", ["evaluate", "--scenario", "uniform", "--episodes", "two"], 2,
     r"argument --episodes: invalid int value: 'two'"),
    ("seed-negative", ["solve", "--scenario", "random-eddies", "--seed", "-1"], 2,
     r"--seed must be a non-negative integer, got -1"),
    ("time-nan", ["plot-field", "--scenario", "double-gyre", "--time", "nan"], 2,
     r"--time must be a finite number of seconds, got nan"),
    ("method-unknown", ["solve", "--scenario", "uniform", "--method", "newton"], 2,
     r"argument --method: invalid choice: 'newton' \(choose from"),
    ("policies-empty", ["evaluate", "--scenario", "uniform", "--policies", ","], 2,
     r"--policies needs at least one policy name"),
    ("policy-typo", ["evaluate", "--scenario", "uniform", "--policies", "pm"], 2, r"did you mean 'pn'"),
    ("scenario-typo", ["solve", "--scenario", "unifrom"], 2, r"unknown scenario 'unifrom'; did you mean 'uniform'"),
    ("env-kwargs-typo", ["evaluate", "--scenario", "uniform", "--policies", "pn", "--env-kwargs", "goal_radus=3"],
     2, r"unknown AUVCurrentEnv option 'goal_radus'; did you mean 'goal_radius'"),
    ("env-kwargs-value", ["evaluate", "--scenario", "uniform", "--policies", "pn", "--env-kwargs",
                          "vehicle={'design_speed': 0}"], 2, r"design_speed must be a finite number > 0, got 0"),
    ("env-kwargs-no-equals", ["evaluate", "--scenario", "uniform", "--env-kwargs", "goal_radius"], 2,
     r"--env-kwargs entries must look like key=value, got 'goal_radius'"),
]


@pytest.mark.parametrize(("argv", "code", "pattern"), [c[1:] for c in CLI_BAD], ids=[c[0] for c in CLI_BAD])
def test_cli_bad_input(argv, code, pattern, capsys):
    got, err = _cli(argv, capsys)
    assert got == code
    assert re.search(pattern, err), err


def test_cli_out_is_checked_before_the_work(tmp_path, capsys, monkeypatch):
    import baselines.evaluate

    def never(*args, **kwargs):  # pragma: no cover - must not be reached
        raise AssertionError("the evaluation ran although --out cannot be written")

    monkeypatch.setattr(baselines.evaluate, "evaluate", never)
    a_file = tmp_path / "results"
    a_file.write_text("not a folder")
    code, err = _cli(["evaluate", "--scenario", "uniform", "--policies", "pn", "--out", str(a_file)], capsys)
    assert code == 2 and re.search(r"--out must be a folder, but '.*results' is a file", err)
    code, err = _cli(["plot-field", "--scenario", "uniform", "--out", str(tmp_path)], capsys)
    assert code == 2 and re.search(r"--out must be an image file, but '.*' is a folder", err)


def test_cli_write_errors_exit_1_with_a_message(tmp_path, capsys, monkeypatch):
    import auv_current_env.render as render

    def full(fig, path, dpi=120):
        raise OSError(28, "No space left on device", str(path))

    monkeypatch.setattr(render, "save_figure", full)
    code, err = _cli(["plot-field", "--scenario", "uniform", "--out", str(tmp_path / "f.png")], capsys)
    assert code == 1
    assert "auv-eval: error: [Errno 28] No space left on device" in err


def test_auv_train_rejects_bad_input_clearly(capsys):
    pytest.importorskip("stable_baselines3")
    from agents.train import main as train_main

    for argv, pattern in ((["--algo", "ppo", "--env", "auv_current_env/R2D4-v0", "--timesteps", "0"],
                           r"--timesteps must be a positive integer, got '0'"),
                          (["--algo", "ppo", "--env", "auv_current_env/R2D4-v0", "--seed", "-2"],
                           r"--seed must be a non-negative integer, got '-2'"),
                          (["--algo", "dqn"], r"argument --algo: invalid choice: 'dqn'")):
        with pytest.raises(SystemExit) as exc:
            train_main(argv)
        assert exc.value.code == 2
        assert re.search(pattern, capsys.readouterr().err)


def test_auv_eval_help_says_to_load_only_trusted_models(capsys):
    from baselines.cli import build_parser

    assert "load only files you trust" in build_parser().format_help()
    from baselines.cli import main

    with pytest.raises(SystemExit) as exc:
        main(["evaluate", "--help"])
    assert exc.value.code == 0
    out = capsys.readouterr().out
    assert "model:PATH unpickles code: load only files you trust" in " ".join(out.split())


def test_auv_train_help_says_to_load_only_trusted_checkpoints():
    pytest.importorskip("stable_baselines3")
    from agents.run_setup import build_parser

    text = " ".join(build_parser().format_help().split())
    assert "unpickles code: resume only run folders you trust" in text


def test_sigkill_resume_is_tested_by_the_training_suite():
    source = (ROOT / "tests" / "test_agents.py").read_text(encoding="utf-8")
    assert "def test_sigkill_leaves_a_loadable_last_checkpoint_that_resumes" in source
    assert "signal.SIGKILL" in source
