"""auv-eval's inputs and result folders: what it does with a hostile model file,
a model scored on another scenario, env options it would ignore or read twice, and an earlier result folder."""

from __future__ import annotations

import base64
import errno
import json
import os
import shutil
import subprocess
import sys
import warnings
import zipfile
from pathlib import Path

import pytest

from auv_current_env.scenarios import make_scenario
from auv_current_env.vehicle import R2D4Params
from baselines.cli import main
from baselines.cli_support import parse_env_kwargs

REPO = Path(__file__).resolve().parents[2]
PRETRAINED = REPO / "agents" / "pretrained" / "vortex-pair-3"


class _Payload:
    def __init__(self, marker: Path) -> None:
        self.marker = str(marker)

    def __reduce__(self):
        return os.system, (f"touch {self.marker}",)


def hostile_model(tmp_path: Path, where: str) -> tuple[Path, Path]:
    """A copy of a shipped model whose pickled observation space (``where="model"``) or statistics file
    (``"stats"``) runs ``touch MARKER`` when unpickled."""
    import pickle

    pytest.importorskip("stable_baselines3")
    folder, marker = tmp_path / "model", tmp_path / "PAYLOAD-RAN"
    shutil.copytree(PRETRAINED, folder)
    payload = pickle.dumps(_Payload(marker))
    if where == "stats":
        (folder / "vecnormalize.pkl").write_bytes(payload)
    else:
        with zipfile.ZipFile(PRETRAINED / "best_model.zip") as src:
            members = {n: src.read(n) for n in src.namelist()}
        data = json.loads(members["data"])
        data["observation_space"][":serialized:"] = base64.b64encode(payload).decode()
        members["data"] = json.dumps(data).encode()
        with zipfile.ZipFile(folder / "best_model.zip", "w") as dst:
            for name, blob in members.items():
                dst.writestr(name, blob)
    return folder, marker


@pytest.mark.parametrize("where", ["model", "stats"])
def test_a_pickle_payload_in_a_model_is_refused_before_it_runs(tmp_path, where):
    # Before: the payload ran, then the load was reported as "cannot load ... as a stable-baselines3 model".
    from baselines.model_policy import ModelPolicy
    from baselines.safe_pickle import UnsafePickleError

    folder, marker = hostile_model(tmp_path, where)
    with pytest.raises(UnsafePickleError, match=r"holds a pickle that imports posix\.system, which no "
                                                r"stable-baselines3 model needs: not loaded \(nothing in the file "
                                                r"has run\)"):
        ModelPolicy(folder)
    assert not marker.exists()


def test_auv_eval_reports_a_hostile_model_in_one_line_and_runs_nothing(tmp_path):
    folder, marker = hostile_model(tmp_path, "model")
    result = subprocess.run([sys.executable, "-c", "import sys; from baselines.cli import main; sys.exit(main())",
                             "evaluate", "--scenario", "vortex-pair-3", "--policies", f"model:{folder}"],
                            capture_output=True, text=True, timeout=300, cwd=REPO,
                            env={**os.environ, "MPLBACKEND": "Agg"})
    assert result.returncode == 2 and not marker.exists(), result.stderr
    [line] = result.stderr.strip().splitlines()
    assert line.startswith("auv-eval: error: model file") and "imports posix.system" in line


def test_an_unloadable_model_says_what_ran(tmp_path):
    pytest.importorskip("stable_baselines3")
    from baselines.model_policy import ModelPolicy

    folder = tmp_path / "model"
    shutil.copytree(PRETRAINED, folder)
    with zipfile.ZipFile(PRETRAINED / "best_model.zip") as src:
        members = {n: src.read(n) for n in src.namelist() if n != "policy.pth"}
    with zipfile.ZipFile(folder / "best_model.zip", "w") as dst:
        for name, blob in members.items():
            dst.writestr(name, blob)
    with pytest.raises(ValueError, match=r"cannot load .* as a stable-baselines3 model: .*its pickled parts passed "
                                         r"the import check, so what ran while trying was numpy, gymnasium"):
        ModelPolicy(folder)


def test_a_model_scored_on_another_scenario_warns_once():
    # Before: scored without a word although config.json records the training scenario's fingerprint.
    pytest.importorskip("stable_baselines3")
    from baselines.model_policy import ModelPolicy

    policy = ModelPolicy(PRETRAINED)
    params = R2D4Params()
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert policy.reset_options(make_scenario("vortex-pair-3"), params) == {}   # its own: silent
    with pytest.warns(UserWarning, match=r"was trained on scenario 'vortex-pair-3' \(fingerprint 7853de50f49b\) "
                                         r"and is scored on 'vortex-pair-2'"):
        policy.reset_options(make_scenario("vortex-pair-2"), params)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        policy.reset_options(make_scenario("vortex-pair-2"), params)   # once per scenario
    assert policy.check_scenario(make_scenario("vortex-pair-2")) is False


@pytest.mark.parametrize(("argv", "message"), [
    (["--env-kwargs", "scenario=shear"], "--env-kwargs scenario=shear is not an env option here: give the scenario "
                                         "with --scenario"),
    (["--env-kwargs", "goal_radius=3", "goal_radius=5"], "--env-kwargs gives goal_radius twice (3 and '5'); "
                                                         "give each option once"),
])
def test_env_kwargs_that_would_be_ignored_or_overwritten_are_errors(capsys, argv, message):
    # Before: scenario=shear was dropped silently (uniform was flown) and the last goal_radius was kept.
    assert main(["evaluate", "--scenario", "uniform", "--policies", "pn", "--quiet", *argv]) == 2
    [line] = capsys.readouterr().err.strip().splitlines()
    assert line == f"auv-eval: error: {message}"


def test_parse_env_kwargs_refuses_a_repeated_key_and_bounds_what_it_quotes():
    with pytest.raises(ValueError, match=r"gives a twice"):
        parse_env_kwargs(["a=1", "b=2", "a=1"])
    with pytest.raises(ValueError) as info:
        parse_env_kwargs(["x" * 100_000])
    assert len(str(info.value)) < 300
    assert parse_env_kwargs(["a=" + "(" * 10_000]) == {"a": "(" * 10_000}   # unparsable: the plain string


# -- auv-eval result folders -------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def evaluation():
    from baselines.evaluate import evaluate

    return evaluate("uniform", ["pn"], episodes=1, with_reference=False, progress=False)


def test_a_new_result_replaces_the_earlier_one_as_a_whole(tmp_path, evaluation):
    # Before: a new evaluation without figures left the earlier figures beside the new CSV / JSON.
    from baselines.evaluate import write_evaluation

    out = tmp_path / "results"
    write_evaluation(evaluation, out, plots=True)
    assert {p.name for p in out.iterdir()} == {"episodes.csv", "evaluation.json", "timings.json", "paths.png",
                                               "headings.png", "deflections.png"}
    (out / "notes.txt").write_text("mine")
    written = write_evaluation(evaluation, out, plots=False)
    assert [p.name for p in written] == ["episodes.csv", "evaluation.json", "timings.json"]
    assert {p.name for p in out.iterdir()} == {"episodes.csv", "evaluation.json", "timings.json", "notes.txt"}
    assert (out / "notes.txt").read_text() == "mine"


def test_a_full_disk_leaves_the_earlier_result_folder_as_it_was(tmp_path, evaluation, monkeypatch):
    import baselines.evaluate as ev_module
    from baselines.evaluate import write_evaluation

    out = tmp_path / "results"
    write_evaluation(evaluation, out, plots=True)
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    real = ev_module.atomic_write_text

    def full(path, text):
        if Path(path).name == "evaluation.json":
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(path))
        real(path, text)

    monkeypatch.setattr(ev_module, "atomic_write_text", full)
    with pytest.raises(OSError, match="No space left on device"):
        write_evaluation(evaluation, out, plots=False)
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before   # no new CSV beside the old figures
    assert [p.name for p in tmp_path.iterdir()] == ["results"]          # no temporary folder left
    with pytest.raises(OSError):
        write_evaluation(evaluation, tmp_path / "new", plots=False)
    assert [p.name for p in tmp_path.iterdir()] == ["results"]
