"""auv-train's run folders are locked, recoverable and never mixed.

Smoke runs of a few hundred steps (tiny PPO, a 200 m crossing, a coarse physics step): the plumbing, not learning.
"""

from __future__ import annotations

import builtins
import errno
import hashlib
import io
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

pytest.importorskip("stable_baselines3")

from agents.run_folder import LOCK_NAME, checkpoint_problem, latest_checkpoint  # noqa: E402
from agents.train import main  # noqa: E402

REPO = Path(__file__).resolve().parents[2]
SCENARIO = """\
name: short-crossing
field: {type: uniform, u: 0.0, v: 0.3}
start: [-100, 0]
goal: [100, 0]
bounds: [-300, 300, -300, 300]
time_limit: 400
"""
HYPERPARAMS = """\
default:
  policy: MlpPolicy
  env_kwargs: {action_mode: heading-los, physics_dt: 0.5, control_period: 5.0}
  normalize: true
  policy_kwargs: {net_arch: [16], log_std_init: -2.0}
  n_steps: 64
  batch_size: 32
  n_epochs: 2
"""


@pytest.fixture()
def files(tmp_path):
    scenario = tmp_path / "short.yml"
    scenario.write_text(SCENARIO, encoding="utf-8")
    hp = tmp_path / "ppo.yml"
    hp.write_text(HYPERPARAMS, encoding="utf-8")
    return scenario, hp


def args(files, out, timesteps, *extra, eval_freq=64, save_freq=64):
    scenario, hp = files
    return ["--algo", "ppo", "--env", str(scenario), "--hyperparams", str(hp), "--out", str(out), "--timesteps",
            str(timesteps), "--eval-freq", str(eval_freq), "--eval-episodes", "1", "--save-freq", str(save_freq),
            "--no-progress", *extra]


def rows(run):
    return json.loads((run / "evaluations.json").read_text())["evaluations"]


def sha256(path):
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def one_error_line(err: str) -> str:
    lines = [line for line in err.strip().splitlines() if "warning" not in line]
    assert len(lines) == 1 and "Traceback" not in err, err
    return lines[0]


# -- the lock -------------------------------------------------------------------------------------------------
def test_a_second_run_on_the_same_out_is_refused_while_the_first_runs(tmp_path, files):
    # Before: both exited 0 and interleaved (config from one, checkpoints from both, one evaluation log gone).
    run = tmp_path / "run"
    env = {**os.environ, "PYTHONUNBUFFERED": "1", "MPLBACKEND": "Agg"}
    first = subprocess.Popen([sys.executable, "-m", "agents.train", *args(files, run, 1_000_000, eval_freq=100_000,
                                                                          save_freq=64)],
                             cwd=REPO, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                             preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    try:
        deadline = time.monotonic() + 240
        while latest_checkpoint(run) is None:
            assert first.poll() is None, first.communicate()
            assert time.monotonic() < deadline, "no checkpoint in time"
            time.sleep(0.2)
        second = subprocess.run([sys.executable, "-m", "agents.train", *args(files, run, 128)], cwd=REPO, env=env,
                                capture_output=True, text=True, timeout=240)
        resume = subprocess.run([sys.executable, "-m", "agents.train", "--resume", str(run), "--no-progress"],
                                cwd=REPO, env=env, capture_output=True, text=True, timeout=240)
    finally:
        first.send_signal(signal.SIGKILL)
        first.communicate(timeout=60)
    for result in (second, resume):
        assert result.returncode == 2, result.stderr
        line = one_error_line(result.stderr)
        assert f"is in use by another auv-train run (pid {first.pid} on " in line, line
    # The refused runs wrote nothing: one command line, the first run's.
    assert len((run / "command.txt").read_text().splitlines()) == 1
    # Killed with SIGKILL, the first run holds nothing: the OS released the lock and the run resumes.
    assert main(["--resume", str(run), "--timesteps", str(int(latest_checkpoint(run).name) + 64),
                 "--no-progress"]) == 0


def test_lock_file_records_the_holder_and_a_refused_new_folder_is_removed(tmp_path, files, capsys):
    from agents.run_folder import RunLock, TrainingSetupError

    run = tmp_path / "new"
    lock = RunLock(run, "--out", create=True)
    lock.acquire()
    try:
        assert (run / LOCK_NAME).read_text().startswith(f"pid {os.getpid()} on ")
        with pytest.raises(TrainingSetupError, match=r"is in use by another auv-train run \(pid "):
            RunLock(run, "--out", create=True).acquire()
    finally:
        lock.release()
    assert not run.exists()   # created by the lock, holding only the lock file: removed again
    # A bad command line on a new --out leaves no folder either.
    assert main(args(files, run, 128, "--env-kwargs", "goal_radus=3")) == 2
    assert not run.exists()


# -- recovery -------------------------------------------------------------------------------------------------
def test_a_truncated_newest_checkpoint_falls_back_to_the_previous_one(tmp_path, files, capsys):
    # Before: --resume stopped with a traceback (BadZipFile) although the previous checkpoint was intact.
    run = tmp_path / "run"
    assert main(args(files, run, 192, eval_freq=-1)) == 0
    newest = latest_checkpoint(run)
    assert newest.name == f"{192:012d}"
    model = newest / "model.zip"
    size = model.stat().st_size
    with open(model, "r+b") as fh:
        fh.truncate(size // 2)
    assert checkpoint_problem(newest) == f"model.zip holds {size // 2} bytes, {size} were written (truncated)"
    capsys.readouterr()
    assert main(["--resume", str(run), "--timesteps", "256", "--no-progress"]) == 0
    out = capsys.readouterr()
    assert f"checkpoint {192:012d} is damaged (model.zip holds {size // 2} bytes" in out.err
    assert f"resuming {run} from {128:012d} (128 steps)" in out.out
    assert (run / "checkpoints" / f".damaged-{192:012d}").is_dir()
    from stable_baselines3 import PPO

    assert PPO.load(str(run / "final" / "final_model.zip"), device="cpu").num_timesteps == 256


@pytest.mark.parametrize(("target", "text", "status", "message"), [
    ("config.json", "{not json", 2, r"run configuration '.*config\.json' is not valid JSON"),
    ("config.json", '{"algo": "ppo", "env_id": "x", "timesteps": "many"}', 2,
     r"run configuration '.*config\.json' has no env_kwargs \(the env options"),
    ("config.json", "[1, 2]", 2, r"run configuration '.*' must hold a JSON object, got list"),
    ("evaluations.json", '{"evaluations": [', 2, r"evaluation log '.*evaluations\.json' is not valid JSON"),
    ("evaluations.json", '{"evaluations": 5}', 2, r"evaluation log '.*' is damaged: 'evaluations' must be a list"),
    ("state.json", "{", 0, None),   # the newest checkpoint's: damaged, so the previous one is used
])
def test_broken_run_files_are_one_line_errors_or_a_fallback(tmp_path, files, capsys, target, text, status,
                                                             message):
    import re

    run = tmp_path / "run"
    assert main(args(files, run, 192)) == 0
    path = (latest_checkpoint(run) / target) if target == "state.json" else run / target
    path.write_text(text, encoding="utf-8")
    capsys.readouterr()
    assert main(["--resume", str(run), "--timesteps", "256", "--no-progress"]) == status
    err = capsys.readouterr().err
    if message is None:
        assert f"checkpoint {192:012d} is damaged (checkpoint state" in err
    else:
        assert re.search(message, one_error_line(err)), err


def test_a_read_only_out_is_a_one_line_error(tmp_path, files, capsys, monkeypatch):
    # Root ignores permission bits, so the read-only file system is simulated: every open for writing below
    # tmp_path/ro fails as on a read-only mount.
    real_open, real_mkdir = os.open, os.mkdir
    ro = str(tmp_path / "ro")

    def open_(path, flags, *a, **k):
        if str(path).startswith(ro) and flags & (os.O_WRONLY | os.O_RDWR | os.O_CREAT):
            raise OSError(errno.EROFS, os.strerror(errno.EROFS), str(path))
        return real_open(path, flags, *a, **k)

    def mkdir_(path, *a, **k):
        if str(path).startswith(ro):
            raise OSError(errno.EROFS, os.strerror(errno.EROFS), str(path))
        return real_mkdir(path, *a, **k)

    (tmp_path / "ro").mkdir()
    monkeypatch.setattr(os, "open", open_)
    monkeypatch.setattr(os, "mkdir", mkdir_)
    assert main(args(files, tmp_path / "ro" / "run", 128)) == 2
    assert "cannot create the run folder" in one_error_line(capsys.readouterr().err)
    assert main(args(files, tmp_path / "ro", 128)) == 2
    assert "cannot write in the run folder" in one_error_line(capsys.readouterr().err)


class _DiskFull:
    """``open`` / ``io.open`` whose files under ``root`` fail the ``fail_at``-th write with ENOSPC (counting all
    writes to such files); ``fail_at=None`` only counts. The files are real buffered files (SB3 checks the type)."""

    def __init__(self, root: Path, fail_at: int | None) -> None:
        self.root, self.fail_at, self.writes = str(root), fail_at, 0
        self.real = io.open

    def count(self) -> None:
        self.writes += 1
        if self.fail_at is not None and self.writes >= self.fail_at:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    def __call__(self, file, mode="r", buffering=-1, encoding=None, errors=None, newline=None, *a, **k):
        if not (isinstance(file, (str, os.PathLike)) and os.fspath(file).startswith(self.root)
                and any(c in mode for c in "wax+")):
            return self.real(file, mode, buffering, encoding, errors, newline, *a, **k)
        owner = self

        class Writer(io.BufferedRandom if "+" in mode else io.BufferedWriter):
            def write(self, data):
                owner.count()
                return super().write(data)

        buffered = Writer(io.FileIO(file, mode.replace("b", "").replace("t", "")))
        if "b" in mode:
            return buffered
        return io.TextIOWrapper(buffered, encoding=encoding or "utf-8", errors=errors, newline=newline)


def _train_with(monkeypatch, disk: _DiskFull, argv) -> int:
    with monkeypatch.context() as m:
        m.setattr(builtins, "open", disk)
        m.setattr(io, "open", disk)
        return main(argv)


def _check_consistent(run: Path) -> None:
    """Nothing half-written, nothing mixed: no temporary file, every checkpoint intact, the best model and its
    statistics those the log's best row names, the CSV and JSON logs the same rows."""
    assert not [p for p in run.rglob("*") if ".tmp" in p.name or "auv-eval-new" in p.name], list(run.rglob("*"))
    for ckpt in (run / "checkpoints").glob("[0-9]*"):
        assert checkpoint_problem(ckpt) is None, ckpt
    if (run / "evaluations.json").exists():
        log = rows(run)
        best = [r for r in log if r["is_best"]]
        if (run / "best_model.zip").exists() and best:
            assert best[-1]["files"] == {"best_model.zip": sha256(run / "best_model.zip"),
                                         "vecnormalize.pkl": sha256(run / "vecnormalize.pkl")}
        csv_steps = [int(line.split(",")[0]) for line in (run / "evaluations.csv").read_text().splitlines()[1:]]
        assert csv_steps == [r["timesteps"] for r in log]


def test_a_full_disk_loses_and_mixes_nothing(tmp_path, files, monkeypatch, capsys):
    # Before: vecnormalize.pkl was published without best_model.zip and the evaluation just computed was lost.
    counting = _DiskFull(tmp_path, None)
    assert _train_with(monkeypatch, counting, args(files, tmp_path / "clean", 192)) == 0
    total = counting.writes
    assert total > 20
    for k, fail_at in enumerate(sorted({2, total // 4, total // 2, (3 * total) // 4, total - 1})):
        run = tmp_path / f"full{k}"
        capsys.readouterr()
        status = _train_with(monkeypatch, _DiskFull(run, fail_at), args(files, run, 192))
        out = capsys.readouterr()
        assert status == 1, (fail_at, out.err)
        line = one_error_line(out.err)
        assert "writing the run folder failed" in line and "the disk is full" in line and "nothing half-written" in line
        _check_consistent(run)
        # Every evaluation computed was printed, also one whose files could not be written.
        printed = [int(line.split()[2]) for line in out.out.splitlines() if line.startswith("eval @")]
        logged = [r["timesteps"] for r in rows(run)] if (run / "evaluations.json").exists() else []
        assert logged == printed[:len(logged)] and len(printed) - len(logged) <= 1
        # With space again the run resumes (or, killed before its first checkpoint, starts afresh) and ends.
        again = ["--resume", str(run), "--no-progress"] if latest_checkpoint(run) else args(files, run, 192)
        assert main(again) == 0, capsys.readouterr().err
        _check_consistent(run)


# -- leftovers and the evaluation log -------------------------------------------------------------------------
def test_leftover_temporary_checkpoints_are_removed(tmp_path, files):
    # Before: a 0-byte checkpoints/.tmp-<steps>-<pid>/ of a killed run stayed for good.
    run = tmp_path / "run"
    assert main(args(files, run, 128)) == 0
    leftover = run / "checkpoints" / f".tmp-{192:012d}-999999"
    leftover.mkdir()
    assert main(["--resume", str(run), "--timesteps", "192", "--no-progress"]) == 0
    assert not leftover.exists()
    assert sorted(p.name for p in (run / "checkpoints").iterdir()) == [f"{128:012d}", f"{192:012d}"]


def test_a_resume_marks_the_abandoned_rows_and_a_completed_run_logs_each_step_once(tmp_path, files):
    # Before: a completed run logged its last step twice; after a resume two unmarked rows shared a step.
    run = tmp_path / "run"
    assert main(args(files, run, 192)) == 0
    assert [r["timesteps"] for r in rows(run)] == [64, 128, 192]
    # As if killed after the evaluation at 192 but before its checkpoint was written.
    import shutil

    shutil.rmtree(run / "checkpoints" / f"{192:012d}")
    assert main(["--resume", str(run), "--timesteps", "256", "--no-progress"]) == 0
    log = rows(run)
    assert [(r["timesteps"], r["segment"], r.get("superseded")) for r in log] == [
        (64, 0, None), (128, 0, None), (192, 0, 1), (192, 1, None), (256, 1, None)]
    unmarked = [r["timesteps"] for r in log if not r.get("superseded")]
    assert len(unmarked) == len(set(unmarked))


def test_a_folder_killed_before_its_first_checkpoint_is_reused_and_keeps_the_attempt(tmp_path, files, capsys):
    # Before: a folder with a best model but no checkpoint could be neither resumed nor reused.
    run = tmp_path / "run"
    assert main(args(files, run, 128)) == 0
    import shutil

    shutil.rmtree(run / "checkpoints")   # what a kill after the first evaluation, before any checkpoint, leaves
    shutil.rmtree(run / "final")
    best = sha256(run / "best_model.zip")
    capsys.readouterr()
    assert main(["--resume", str(run), "--no-progress"]) == 2
    assert "stopped before its first checkpoint: start it again with the same command" in capsys.readouterr().err
    assert main(args(files, run, 128)) == 0
    assert sha256(run / "abandoned-1" / "best_model.zip") == best
    assert (run / "abandoned-1" / "evaluations.json").is_file() and latest_checkpoint(run).name == f"{128:012d}"
    assert [r["timesteps"] for r in rows(run)] == [64, 128]
