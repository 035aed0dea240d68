"""What the robustness tests of several modules share: a test scenario, strong current fields, YAML text, and the
project's Python files (for the tests that read the source)."""

from __future__ import annotations

import ast
from pathlib import Path

import numpy as np  # noqa: F401

import auv_current_env.currents as cur
from auv_current_env.scenarios import Scenario

ROOT = Path(__file__).resolve().parents[2]

STILL = cur.UniformCurrent(0.0, 0.0)

def scenario(field, start=(-400.0, 0.0), goal=(400.0, 0.0), time_limit=1500.0, **kw):
    return Scenario("test", field, start, goal, (-800.0, 800.0, -800.0, 800.0), time_limit, **kw)

GRID = {"x": [0.0, 100.0, 200.0], "y": [0.0, 100.0], "u": [[0.0] * 3] * 2, "v": [[0.0] * 3] * 2}

SCENARIO_YAML = """name: cross
field: {type: uniform, u: 0.0, v: 0.5}
start: [-400, 0]
goal: [400, 0]
bounds: [-800, 800, -800, 800]
time_limit: 1500
"""

STRONG_FIELDS = {
    "adverse-3": cur.UniformCurrent(-3.0, 0.0),
    "cross-3": cur.UniformCurrent(0.0, 3.0),
    "cross-20": cur.UniformCurrent(0.0, 20.0),
    "eddy-5": cur.VorticalSource(0.0, 30.0, 0.0, 60.0, speed_limit=5.0),
    "sink-4": cur.VorticalSource(0.0, 0.0, -200.0, 50.0, speed_limit=4.0),
    "rankine-6": cur.RankineVortex(0.0, -20.0, 400.0, 10.0),
    "strain-0.02": cur.LinearCurrent(A=((0.02, 0.0), (0.0, -0.02))),
    "rotation-0.5": cur.LinearCurrent(A=((0.0, 0.5), (-0.5, 0.0))),
    "eddies+jet": cur.UniformCurrent(0.0, 2.0) + cur.VorticalSource(-150, 0, 0, -80, speed_limit=2.5)
    + cur.VorticalSource(200, 50, 30, 90, speed_limit=3.0),
    "numpy-path-cross-3": cur.FunctionField(lambda x, y, t: (0.0 * x, 3.0 + 0.0 * y), steady=True),
}

def calls(path: Path):
    tree = ast.parse(path.read_text(encoding="utf-8"))
    for node in ast.walk(tree):
        if isinstance(node, ast.Call):
            yield node

def python_files():
    for folder in ("auv_current_env", "baselines", "agents", "benchmarks", "scripts", "tests"):
        yield from sorted((ROOT / folder).rglob("*.py"))


def assert_cases_documented(cases, test: str) -> None:
    """The ids of ``cases`` (``(id, ...)`` rows of a parametrized table) are unique and each is listed in
    ``docs/reliability.md`` as ``test[id]``."""
    ids = [c[0] for c in cases]
    assert len(ids) == len(set(ids)), f"duplicate ids in {test}'s cases"
    table = (ROOT / "docs" / "reliability.md").read_text(encoding="utf-8")
    missing = [i for i in ids if f"{test}[{i}]" not in table]
    assert not missing, f"docs/reliability.md does not list {missing}"


def bad_input_tests(cases):
    """The two tests of a module's bad-input table ``cases`` (rows ``(id, call, pattern)``): ``test_bad_input``,
    each call raising a ValueError whose message matches its pattern, and the check that every id is unique and
    documented. A module binds them to those names so pytest collects them::

        test_bad_input, test_bad_input_ids_are_unique_and_documented = bad_input_tests(BAD_INPUT)
    """
    import pytest

    @pytest.mark.parametrize(("call", "pattern"), [c[1:] for c in cases], ids=[c[0] for c in cases])
    def test_bad_input(call, pattern):
        with pytest.raises(ValueError, match=pattern):
            call()

    def test_bad_input_ids_are_unique_and_documented():
        assert_cases_documented(cases, "test_bad_input")

    return test_bad_input, test_bad_input_ids_are_unique_and_documented
