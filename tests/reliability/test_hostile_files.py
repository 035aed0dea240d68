"""Hostile scenario and hyperparameter files cost bounded time and memory, and end in one
ValueError (one line on the command line) -- never another exception type, a hang or a multi-gigabyte message."""

import contextlib
import os
import re
import subprocess
import sys
import threading
import time

import pytest

from agents.config import HyperparameterError, load_hyperparams
from auv_current_env.io import MAX_REPR, MAX_YAML_BYTES, read_yaml, short_repr
from auv_current_env.scenarios import load_scenario_file, make_scenario

from .common import SCENARIO_YAML

GOOD = SCENARIO_YAML   # a valid scenario file the cases below spoil

# "Billion laughs": 9 levels of 9 aliases, 9**9 = 387 million strings from a 486-byte file.
BOMB = "".join([f"a0: &a0 [{', '.join(['lol'] * 9)}]\n"]
               + [f"a{k}: &a{k} [{', '.join([f'*a{k - 1}'] * 9)}]\n" for k in range(1, 9)])


def write(tmp_path, text, name="s.yml"):
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def value_error_within(fn, seconds=10.0) -> ValueError:
    """The ValueError ``fn()`` raises, within ``seconds`` (a thread, so a regression fails instead of hanging)."""
    outcome = []

    def target():
        try:
            fn()
        except BaseException as exc:  # noqa: BLE001 - recorded and checked below
            outcome.append(exc)
        else:
            outcome.append(None)

    worker = threading.Thread(target=target, daemon=True)
    t0 = time.perf_counter()
    worker.start()
    worker.join(timeout=seconds)
    assert not worker.is_alive(), f"still running after {seconds} s"
    [exc] = outcome
    assert isinstance(exc, ValueError), f"expected a ValueError, got {exc!r}"
    assert time.perf_counter() - t0 < seconds
    return exc


def test_alias_bomb_scenario_is_refused_at_once_with_a_short_message(tmp_path):
    # Before: 70 s and > 2.5 GB, then MemoryError.
    path = write(tmp_path, BOMB + GOOD.replace("name: cross", "name: *a8"))
    exc = value_error_within(lambda: load_scenario_file(path), 5.0)
    assert "aliases (*a0) are not allowed" in str(exc) and len(str(exc)) < 600


def test_alias_bomb_hyperparameter_file_is_refused(tmp_path):
    path = write(tmp_path, BOMB + "default: {policy: MlpPolicy, n_steps: *a8}\n")
    exc = value_error_within(lambda: load_hyperparams(path), 5.0)
    assert isinstance(exc, HyperparameterError) and "aliases" in str(exc) and len(str(exc)) < 600


def test_single_anchor_without_alias_still_reads():
    # Anchors alone expand nothing; only aliases are refused.
    import tempfile

    with tempfile.TemporaryDirectory() as folder:
        path = os.path.join(folder, "a.yml")
        with open(path, "w", encoding="utf-8") as fh:
            fh.write("a: &x [1, 2]\n")
        assert read_yaml(path, "file") == {"a": [1, 2]}


def test_nesting_20000_deep_is_a_value_error(tmp_path):
    # Before: RecursionError.
    path = write(tmp_path, "field: " + "[" * 20000 + "]" * 20000 + "\n")
    exc = value_error_within(lambda: load_scenario_file(path))
    assert "nested more than 64 deep" in str(exc)


@pytest.mark.parametrize(("replace", "by", "message"), [
    ("{type: uniform, u: 0.0, v: 0.5}", "{type: [uniform]}", r"a field's type must be a name \(uniform, "),
    ("{type: uniform, u: 0.0, v: 0.5}", "{type: {a: 1}}", r"a field's type must be a name"),
    ("{type: uniform, u: 0.0, v: 0.5}", "{type: netcdf, path: 5}",
     r"field 'netcdf': path must be a file name \(a string\), got 5"),
    ("{type: uniform, u: 0.0, v: 0.5}", "{type: netcdf, path: [a.nc]}", r"path must be a file name"),
    ("u: 0.0", "u: true", r"field 'uniform': u must be a number \(or numbers\), got the boolean True"),
    ("v: 0.5", "v: false", r"field 'uniform': v must be a number"),
    ("{type: uniform, u: 0.0, v: 0.5}", "{type: linear, A: [[true, 0], [0, 1]]}", r"A must be a number"),
    ("{type: uniform, u: 0.0, v: 0.5}", "{type: shear, h: true}", r"field 'shear': h must be a number"),
    ("start: [-400, 0]", "start: [true, 0]", r"start must be a number \(or numbers\), got the boolean"),
    ("bounds: [-800, 800, -800, 800]", "bounds: [-800, true, -800, 800]", r"bounds must be a number"),
    ("time_limit: 1500", "time_limit: true", r"time_limit must be a number"),
    ("time_limit: 1500", "time_limit: 1" + "0" * 400, r"time_limit must be a positive number of seconds"),
    ("start: [-400, 0]", "start: [1" + "0" * 400 + ", 0]", r"start must be two finite numbers"),
    ("name: cross", "name: [a, b]", r"scenario name must be text, got \['a', 'b'\]"),
    ("name: cross", "name: 5", r"scenario name must be text, got 5"),
    ("name: cross", "description: {a: 1}", r"scenario description must be text"),
    ("time_limit: 1500", "time_limit: 1500\n1: 2", r"unknown scenario key 1 "),
    ("time_limit: 1500", "time_limit: 1500\ntime_limit: 20", r"duplicate key 'time_limit' \(each key may appear"),
    ("{type: uniform, u: 0.0, v: 0.5}", "{type: uniform, u: 0.0, u: 0.5}", r"duplicate key 'u'"),
])
def test_wrong_types_duplicates_and_booleans_are_value_errors(tmp_path, replace, by, message):
    # Before: TypeError ([uniform], path 5), True read as 1 m/s, the last duplicate kept, OverflowError (10**400).
    path = write(tmp_path, GOOD.replace(replace, by))
    exc = value_error_within(lambda: load_scenario_file(path))
    assert type(exc) is ValueError
    assert re.search(message, str(exc)), str(exc)


HOSTILE_VALUES = ["true", "null", "[]", "{}", "[[[[1]]]]", "'x'", "1" + "0" * 400, "-.inf", ".nan", "[1, 2, 3]",
                  "{a: {b: c}}", "2026-06-01", "!!binary aGVsbG8=", "[true, false]", "{type: sum, parts: [5]}"]
KEYS = {"name": "cross", "description": "x", "field": "{type: uniform, u: 0.0, v: 0.5}", "start": "[-400, 0]",
        "goal": "[400, 0]", "bounds": "[-800, 800, -800, 800]", "time_limit": "1500", "start_heading_deg": "10"}
FIELDS = ["{type: uniform, u: %s, v: 0.5}", "{type: linear, A: %s}", "{type: linear, v0: %s}",
          "{type: shear, h: %s}", "{type: vortical-source, x0: %s, y0: 0, m: 0, K: 1}",
          "{type: rankine-vortex, x0: 0, y0: 0, circulation: %s, core_radius: 10}",
          "{type: double-gyre, amplitude: %s, length: 100}", "{type: tidal, mean: %s}",
          "{type: gridded, x: %s, y: [0, 1], u: [[0, 0], [0, 0]], v: [[0, 0], [0, 0]]}",
          "{type: netcdf, path: %s}", "{type: netcdf, path: x.nc, region: %s}", "{type: sum, parts: %s}", "%s"]


@pytest.mark.parametrize("value", HOSTILE_VALUES)
def test_every_key_with_every_hostile_value_is_a_value_error_or_a_scenario(tmp_path, value):
    # Each scenario key and each field parameter replaced in turn: the reader raises nothing but ValueError.
    texts = [GOOD.split("field:")[0] + "\n".join(f"{k}: {value if k == key else v}" for k, v in KEYS.items())
             for key in KEYS]
    texts += ["\n".join(f"{k}: {(f % value) if k == 'field' else v}" for k, v in KEYS.items()) for f in FIELDS]
    for k, text in enumerate(texts):
        path = write(tmp_path, text, f"case{k}.yml")
        try:
            load_scenario_file(path)
        except ValueError as exc:
            assert len(str(exc)) < 1000
        except Exception as exc:  # noqa: BLE001
            pytest.fail(f"{type(exc).__name__} for\n{text}\n{exc}")


def test_a_fifo_scenario_is_refused_without_blocking(tmp_path):
    # Before: open() blocked for good.
    fifo = tmp_path / "scenario.yml"
    os.mkfifo(fifo)
    try:
        exc = value_error_within(lambda: make_scenario(str(fifo)))
    finally:  # a blocked reader (a regression) is released by a writer
        with contextlib.suppress(OSError):
            os.close(os.open(fifo, os.O_WRONLY | os.O_NONBLOCK))
    assert "it is a FIFO (named pipe), not a regular file" in str(exc)


def test_a_file_beyond_the_size_limit_is_refused_before_parsing(tmp_path):
    path = tmp_path / "big.yml"
    with open(path, "wb") as fh:
        fh.truncate(MAX_YAML_BYTES + 1)
    exc = value_error_within(lambda: load_scenario_file(path))
    assert f"at most {MAX_YAML_BYTES} are read" in str(exc)


def test_messages_quote_bounded_reprs(tmp_path):
    # A huge list, a huge string key and a huge unknown type: the messages stay short.
    big_list = "[" + ", ".join(["1"] * 200_000) + "]"
    for text in (GOOD.replace("[-400, 0]", big_list), GOOD + "k" * 500_000 + ": 1\n",
                 GOOD.replace("{type: uniform, u: 0.0, v: 0.5}", "{type: " + "x" * 500_000 + "}")):
        path = write(tmp_path, text)
        exc = value_error_within(lambda path=path: load_scenario_file(path), 30.0)
        assert len(str(exc)) < 2 * MAX_REPR + 400, len(str(exc))


def test_short_repr_is_bounded_and_cheap():
    deep = []
    for _ in range(10_000):
        deep = [deep]
    for value in (list(range(10 ** 6)), "x" * 10 ** 7, 10 ** 4000, {str(k): k for k in range(10 ** 5)}, deep):
        t0 = time.perf_counter()
        text = short_repr(value)
        assert len(text) <= MAX_REPR and time.perf_counter() - t0 < 1.0


def cli(*args, timeout=120):
    env = {**os.environ, "MPLBACKEND": "Agg"}
    return subprocess.run([sys.executable, "-c", "import sys; from baselines.cli import main; sys.exit(main())",
                           *args] if args[0] != "auv-train" else
                          [sys.executable, "-c", "import sys; from agents.train import main; sys.exit(main())",
                           *args[1:]], capture_output=True, text=True, timeout=timeout, env=env)


@pytest.mark.parametrize("command", ["solve", "evaluate", "plot-field", "auv-train"])
def test_clis_print_one_line_for_a_hostile_file(tmp_path, command):
    # Before: auv-eval solve wrote 1.6 GB to stderr, auv-train --hyperparams 2.1 GB.
    bomb = write(tmp_path, BOMB + GOOD.replace("name: cross", "name: *a8"), "bomb.yml")
    if command == "auv-train":
        args = ("auv-train", "--algo", "ppo", "--env", "uniform", "--hyperparams", str(bomb), "--out",
                str(tmp_path / "run"))
    else:
        args = (command, "--scenario", str(bomb))
    result = cli(*args)
    assert result.returncode == 2, result.stderr[-2000:]
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in result.stderr, result.stderr[-2000:]
    assert "aliases (*a0) are not allowed" in lines[0] and len(lines[0]) < 1000


def test_a_duplicate_key_in_a_hyperparameter_file_is_refused(tmp_path):
    # Before: the last value was kept (as rl-zoo3 keeps it), so one of two learning rates was silently dropped.
    path = tmp_path / "hp.yml"
    path.write_text("default:\n  policy: MlpPolicy\n  learning_rate: 0.001\n  learning_rate: 0.1\n", encoding="utf-8")
    with pytest.raises(HyperparameterError, match=r"duplicate key 'learning_rate'"):
        load_hyperparams(path)


def test_a_control_character_in_a_yaml_file_is_a_value_error(tmp_path):
    # Before: PyYAML's ReaderError escaped (raised while the loader was built, outside the handler).
    path = tmp_path / "ctl.yml"
    path.write_text("\x08", encoding="utf-8")
    with pytest.raises(ValueError, match="not valid YAML: unacceptable character"):
        load_scenario_file(path)


@pytest.mark.parametrize("value", ["!!int 1e3", "!!float abc", "!!bool maybe", "!!timestamp x", "!!int " + "9" * 5001])
def test_tagged_scalars_yaml_cannot_build_are_value_errors_naming_the_file(tmp_path, value):
    # found by test_fuzz's exploration: a bare ValueError, a KeyError or an AttributeError escaped the reader
    path = tmp_path / "tagged.yml"
    path.write_text(f"default:\n  learning_rate: {value}\n", encoding="utf-8")
    with pytest.raises(HyperparameterError, match="tagged.yml"):
        load_hyperparams(path)
    with pytest.raises(ValueError, match="tagged.yml"):
        load_scenario_file(path)
