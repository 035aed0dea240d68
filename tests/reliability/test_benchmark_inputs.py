"""``auv-eval benchmark``'s inputs (docs/reliability.md, "The benchmark's inputs"): model labels, score files,
options that need ``--fly``, and a model scored on another task than its own. Nothing here flies an episode: what
is refused is refused before the first flight."""

from __future__ import annotations

import json
import math
import re
import warnings
from pathlib import Path

import pytest

from baselines import benchmark as bm
from baselines.cli import main
from tests.reliability.common import ROOT, assert_cases_documented

TASK = bm.TASKS["random-eddies"]
PRETRAINED = ROOT / "agents" / "pretrained"


def _one_line_error(capsys, argv) -> str:
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("auv-eval: error: ") and "\n" not in err and "Traceback" not in err, err
    return err


# -- model labels ------------------------------------------------------------------------------------------------
LABELS = [
    ("fixed-policy-method", ["--model", "pn-s0=RUN"], r"model label 'pn-s0' names the fixed policy 'pn'"),
    ("fixed-policy-name", ["--model", "optimal-replan-s2=RUN"], r"names the fixed policy 'optimal-replan'"),
    ("path-outside", ["--model", "../x-s0=RUN"],
     r"model label '\.\./x-s0' is not allowed: it must be <method>-s<seed>"),
    ("path-inside", ["--model", "sub/x-s0=RUN"], r"model label 'sub/x-s0' is not allowed"),
    ("absolute-path", ["--model", "/tmp/x-s0=RUN"], r"model label '/tmp/x-s0' is not allowed"),
    ("no-seed", ["--model", "ppo=RUN"], r"model label 'ppo' is not allowed"),
    ("leading-zero-seed", ["--model", "ppo-s01=RUN"], r"model label 'ppo-s01' is not allowed"),
    ("duplicate", ["--model", "ppo-s0=RUN1", "--model", "ppo-s0=RUN2"],
     r"--model gives label 'ppo-s0' twice \('RUN1' and 'RUN2'\)"),
    ("no-equals", ["--model", "ppo-s0"], r"--model takes LABEL=RUN"),
]


@pytest.mark.parametrize(("extra", "pattern"), [c[1:] for c in LABELS], ids=[c[0] for c in LABELS])
def test_model_labels(tmp_path, capsys, extra, pattern):
    """Each bad label is exit status 2 with one line, before any model is loaded or field flown: nothing written."""
    scores = tmp_path / "scores"
    err = _one_line_error(capsys, ["benchmark", "--task", TASK.name, "--fly", "--scores", str(scores), *extra])
    assert re.search(pattern, err), err
    assert list(tmp_path.iterdir()) == []


def test_model_label_cases_are_documented():
    assert_cases_documented(LABELS, "test_model_labels")


def test_labels_of_write_scores_follow_the_same_rule(tmp_path):
    for label in ("../x-s0", "pn-s0", "x/y", ""):
        with pytest.raises(ValueError, match="not allowed|fixed policy"):
            bm.write_scores(tmp_path, TASK, label, "p", _rows(2))
    assert list(tmp_path.iterdir()) == []
    assert bm.check_label("dagger-random-eddies-s4") == ("dagger-random-eddies", 4)
    assert bm.check_label("pn") == ("pn", None)


# -- score files -------------------------------------------------------------------------------------------------
def _rows(n, ratio=1.1):
    return [{"seed": TASK.test[0] + i, "success": True, "reason": "goal", "time": 100.0 * ratio, "t_star": 100.0,
             "t_ratio": ratio, "energy_kj": 20.0, "final_miss": 4.9} for i in range(n)]


def _file(**changes):
    data = {"task": TASK.name, "label": "pn", "policy": "pn", "test": list(TASK.test), "rows": _rows(3)}
    data.update(changes)
    return data


def _row(i=0, **changes):
    rows = _rows(3)
    rows[i].update(changes)
    return _file(rows=rows)


def _without(key):
    rows = _rows(3)
    del rows[1][key]
    return _file(rows=rows)


FAILURE = {"success": False, "reason": "time_limit", "t_ratio": None}
SCORE_FILES = [
    ("t-ratio-negative", _file(rows=[{**r, "t_ratio": -5.0, "time": -500.0} for r in _rows(3)]),
     r"rows\[0\] \(seed 2000000\) time must be a finite number of seconds > 0, got -500\.0"),
    ("t-ratio-negative-time-positive", _row(0, t_ratio=-5.0),
     r"rows\[0\] \(seed 2000000\) t_ratio must be a finite number > 0 for a success, got -5\.0"),
    ("t-ratio-nan", _row(2, t_ratio=math.nan), r"rows\[2\] \(seed 2000002\) t_ratio must be a finite number > 0 "
                                               r"for a success, got nan"),
    ("t-ratio-null-success", _row(1, t_ratio=None), r"rows\[1\] .* t_ratio must be a finite number > 0 for a success"),
    ("t-ratio-inconsistent", _row(1, t_ratio=1.2),
     r"rows\[1\] .* t_ratio 1\.2 is not time / t_star = 110\.0\d* / 100\.0"),
    ("t-ratio-missing", _without("t_ratio"), r"rows\[1\] \(seed 2000001\) has no t_ratio \(a row holds exactly seed"),
    ("unknown-key", _row(0, t_ratoi=1.1), r"rows\[0\] .* has unknown key\(s\) 't_ratoi'"),
    ("row-not-object", _file(rows=[1.1, 1.2]), r"rows\[0\] must be a JSON object"),
    ("success-text", _row(0, success="yes"), r"success must be true or false, got 'yes'"),
    ("reason-unknown", _row(0, reason="arrived"), r"reason must be one of goal, left_domain, time_limit, land, "
                                                  r"numerical_error, got 'arrived'"),
    ("success-without-goal", _row(0, reason="land"), r"success true does not match reason 'land'"),
    ("failure-with-t-ratio", _row(0, **{**FAILURE, "t_ratio": 1.1}), r"t_ratio must be null for a failure"),
    ("time-zero", _row(0, time=0.0), r"time must be a finite number of seconds > 0, got 0\.0"),
    ("t-star-negative", _row(0, t_star=-100.0), r"t_star must be a number of seconds > 0"),
    ("t-star-bool", _row(0, t_star=True), r"t_star must be a number of seconds > 0 .*, got True"),
    ("energy-inf", _row(0, energy_kj=math.inf), r"energy_kj must be a finite number of kJ >= 0, got inf"),
    ("seed-out-of-order", _row(1, seed=TASK.test[0] + 7), r"rows\[1\] .* seed must be 2000001"),
    ("seed-outside-the-test-range", _file(rows=[{**r, "seed": r["seed"] - 1_000_000} for r in _rows(2)]),
     r"rows\[0\] .* seed must be 2000000"),
    ("rows-missing", {k: v for k, v in _file().items() if k != "rows"}, r"has no 'rows'"),
    ("rows-empty", _file(rows=[]), r"rows must be a list of 1 to 200 score rows .*, got 0 rows"),
    ("other-task", _file(task="vortex-pair-3"), r"holds scores of task 'vortex-pair-3', not 'random-eddies'"),
    ("other-test-range", _file(test=[0, 200]), r"test must be the task's test range \[2000000, 2000200\]"),
    ("label-not-file-name", _file(label="tracking"), r"label 'tracking' must be the file's name, 'pn'"),
    ("policy-not-label", _file(policy="tracking"), r"policy must be 'pn' \(the fixed policy's name\)"),
    ("not-an-object", [1, 2], r"must hold a JSON object, got list"),
]


@pytest.mark.parametrize(("data", "pattern"), [c[1:] for c in SCORE_FILES], ids=[c[0] for c in SCORE_FILES])
def test_bad_score_files(tmp_path, capsys, data, pattern):
    """Each bad file is refused by read_scores naming the file and the first bad key or row, and by the command
    with one line and exit status 2 (it used to give IQM -5.000, nan [nan, nan], a KeyError traceback, or leave
    another task's file out)."""
    (tmp_path / "pn.json").write_text(json.dumps(data), encoding="utf-8")
    bm.write_scores(tmp_path, TASK, "tracking", "tracking", _rows(3))
    with pytest.raises(ValueError, match=pattern) as info:
        bm.read_scores(tmp_path, TASK)
    assert str(tmp_path / "pn.json") in str(info.value)
    err = _one_line_error(capsys, ["benchmark", "--task", TASK.name, "--scores", str(tmp_path)])
    assert "pn.json" in err


def test_bad_score_file_cases_are_documented():
    assert_cases_documented(SCORE_FILES, "test_bad_score_files")


def test_a_failure_row_as_write_scores_writes_it_is_valid(tmp_path):
    """A failure (t_ratio NaN, written null; t_star inf, written "inf") and a success are read back."""
    rows = _rows(3)
    rows[1].update(FAILURE, t_ratio=math.nan, t_star=math.inf)
    bm.write_scores(tmp_path, TASK, "pn", "pn", rows)
    [data] = bm.read_scores(tmp_path, TASK)["pn"]
    assert data["rows"][1]["t_ratio"] is None and data["rows"][1]["t_star"] == "inf"
    assert "| pn | 1 | 66.7 %" in bm.table(tmp_path, TASK, reps=50)


@pytest.mark.parametrize("name", list(bm.TASKS))
def test_every_shipped_score_file_passes_the_checks(name):
    task = bm.TASKS[name]
    files = sorted(bm.shipped_scores(task).glob("*.json"))
    assert files
    for path in files:
        bm.check_score_file(json.loads(path.read_text(encoding="utf-8")), path, task)
    methods = bm.read_scores(bm.shipped_scores(task), task)
    assert sum(len(v) for v in methods.values()) == len(files)
    assert set(bm.FIXED_POLICIES) <= set(methods)


# -- nothing lost ------------------------------------------------------------------------------------------------
def test_a_score_file_of_another_task_or_model_is_not_replaced(tmp_path):
    other = bm.TASKS["vortex-pair-3"]
    path = bm.write_scores(tmp_path, other, "pn", "pn", [{**r, "seed": other.test[0] + i}
                                                         for i, r in enumerate(_rows(2))])
    before = path.read_bytes()
    with pytest.raises(ValueError, match=r"holds the scores of task 'vortex-pair-3'; writing task 'random-eddies' "
                                         r"there would lose them"):
        bm.write_scores(tmp_path, TASK, "pn", "pn", _rows(2))
    assert path.read_bytes() == before
    run1 = bm.write_scores(tmp_path, TASK, "ppo-s0", "model:a", _rows(2), {"model": "runs/a"})
    bm.write_scores(tmp_path, TASK, "ppo-s0", "model:a", _rows(3), {"model": "runs/a"})   # the same run again
    with pytest.raises(ValueError, match=r"holds the scores of task 'random-eddies', model 'runs/a'; writing .*"
                                         r"model 'runs/b' there would lose them"):
        bm.write_scores(tmp_path, TASK, "ppo-s0", "model:b", _rows(2), {"model": "runs/b"})
    assert len(json.loads(run1.read_text())["rows"]) == 3


def test_run_checks_every_target_before_it_flies(tmp_path, monkeypatch):
    """A conflict at the second run's file is found before the first run is flown (a long run cannot end in a
    refused write)."""
    bm.write_scores(tmp_path, bm.TASKS["vortex-pair-3"], "tracking", "tracking",
                    [{**r, "seed": 2_000_000 + i} for i, r in enumerate(_rows(1))])
    monkeypatch.setattr(bm, "fly", lambda *a, **k: pytest.fail("flew before the targets were checked"))
    with pytest.raises(ValueError, match="tracking.json' holds the scores of task 'vortex-pair-3'"):
        bm.run(TASK, tmp_path, policies=("pn", "tracking"), fields=1)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["tracking.json"]


# -- options that need --fly; a model of another task --------------------------------------------------------------
@pytest.mark.parametrize(("extra", "flag"), [(["--fields", "5"], "--fields"),
                                             (["--model", "ppo-s0=RUN"], "--model")])
def test_fly_options_without_fly_are_refused(capsys, extra, flag):
    err = _one_line_error(capsys, ["benchmark", "--task", TASK.name, *extra])
    assert f"{flag} is used only with --fly" in err


def test_fields_out_of_range_is_refused_before_flying(tmp_path, capsys):
    err = _one_line_error(capsys, ["benchmark", "--task", TASK.name, "--fly", "--fields", "201",
                                   "--scores", str(tmp_path / "s")])
    assert "--fields" in err and "200" in err
    assert not (tmp_path / "s").exists()


class _Stop(Exception):
    pass


def _warnings_before_flying(monkeypatch, task, model) -> list[str]:
    def stop(*args, **kwargs):
        raise _Stop

    monkeypatch.setattr(bm, "fly", stop)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        with pytest.raises(_Stop):
            bm.run(task, Path("unused"), policies=(), models={"dagger-s0": str(model)}, fields=1)
    return [str(w.message) for w in caught if issubclass(w.category, UserWarning)]


def test_a_model_of_another_task_is_scored_with_a_warning(monkeypatch):
    pytest.importorskip("stable_baselines3")
    model = PRETRAINED / "random-eddies-dagger"
    [message] = _warnings_before_flying(monkeypatch, bm.TASKS["random-eddies-strong"], model)
    assert message.startswith(f"dagger-s0: model {str(model)!r} was trained on task 'random-eddies' (scenario "
                              "'random-eddies') and is scored on task 'random-eddies-strong' (scenario "
                              "'random-eddies-strong'): its scores say how it generalises"), message
    assert _warnings_before_flying(monkeypatch, TASK, model) == []   # its own task: silent
