"""Fixtures and constants the test files share.

``U0`` and ``CRUISE_SPEED`` are the vehicle's own numbers, read from :class:`auv_current_env.vehicle.R2D4Params`
(not copies of its literals): a test that needs them at import time (in a parametrize table) imports them, ``from
conftest import U0`` (pytest puts this folder on ``sys.path``); a test function takes the fixture of the same name.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from auv_current_env.vehicle import R2D4Params

#: R2D4's design speed [m/s]: the speed the solver's references and the kinematic baselines fly at.
U0: float = R2D4Params().design_speed
#: R2D4's still-water speed at zero deflection [m/s] (thrust balances surge drag; within 1e-4 of ``U0``).
CRUISE_SPEED: float = R2D4Params().cruise_speed
#: The repository's root folder.
REPO = Path(__file__).resolve().parent.parent


def load_script(relative: str, name: str | None = None):
    """The module of a script that is not in a package (``scripts/...``, ``benchmarks/...``), by its path from the
    repository's root; registered in ``sys.modules`` under ``name`` (its file stem) while it loads, so its
    dataclasses can find their module."""
    import importlib.util
    import sys

    path = REPO / relative
    name = name or path.stem
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    sys.modules.setdefault(name, module)
    spec.loader.exec_module(module)
    return module


@pytest.fixture
def u0() -> float:
    """R2D4's design speed [m/s] (:data:`U0`)."""
    return U0


@pytest.fixture
def vehicle_params() -> R2D4Params:
    """R2D4's default parameters (frozen: a test cannot change them for another)."""
    return R2D4Params()


@pytest.fixture
def repo() -> Path:
    """The repository's root folder (:data:`REPO`)."""
    return REPO
