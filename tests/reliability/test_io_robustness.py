"""Nothing lost (``auv_current_env.io``): writes are atomic, keep the usual permissions, and every result writer
goes through the atomic helpers.

Moved from ``tests/test_reliability.py`` (issue 8), which was organised by the issue, not by module.
"""

from __future__ import annotations

import ast
import os

import pytest

import auv_current_env  # noqa: F401  (registers the env ids)
from auv_current_env.io import atomic_path, atomic_write_text

from .common import ROOT, calls


def test_a_failing_write_leaves_the_old_file_intact(tmp_path):
    target = tmp_path / "results.json"
    atomic_write_text(target, '{"good": true}')
    with pytest.raises(RuntimeError, match="crash"), atomic_path(target) as tmp:
        tmp.write_text('{"half')
        raise RuntimeError("crash mid-write")
    assert target.read_text() == '{"good": true}'
    assert sorted(p.name for p in tmp_path.iterdir()) == ["results.json"]  # no temporary left behind


def test_a_failing_rename_leaves_the_old_file_intact(tmp_path, monkeypatch):
    import auv_current_env.io as io_module

    target = tmp_path / "report.md"
    atomic_write_text(target, "old report")

    def broken_replace(src, dst):
        raise OSError(5, "Input/output error")

    monkeypatch.setattr(io_module.os, "replace", broken_replace)
    with pytest.raises(OSError, match="Input/output"):
        atomic_write_text(target, "new report")
    assert target.read_text() == "old report"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["report.md"]


def test_atomic_writes_get_the_usual_permissions(tmp_path):
    umask = os.umask(0o022)
    os.umask(umask)
    atomic_write_text(tmp_path / "a.txt", "x")
    assert (tmp_path / "a.txt").stat().st_mode & 0o777 == 0o666 & ~umask


@pytest.mark.parametrize("module", ["baselines/evaluate.py", "baselines/paper.py", "baselines/cli.py",
                                    "auv_current_env/render/figures.py", "auv_current_env/render/frames.py",
                                    "auv_current_env/render/field.py", "agents/train.py", "agents/run_setup.py",
                                    "agents/run_folder.py", "agents/callbacks.py", "agents/export.py"])
def test_result_writers_go_through_the_atomic_helpers(module):
    """No plain writes of results: files are written by auv_current_env.io or render.figures.save_figure (whose own
    ``savefig`` goes to a temporary file it renames)."""
    plain = []
    for call in calls(ROOT / module):
        f = call.func
        name = f.attr if isinstance(f, ast.Attribute) else f.id if isinstance(f, ast.Name) else ""
        if name in ("write_text", "write_bytes", "to_csv") or (name == "dump" and "json" in ast.unparse(f)):
            plain.append((name, call.lineno))
        if name == "open" and len(call.args) > 1 and isinstance(call.args[1], ast.Constant) \
                and any(c in str(call.args[1].value) for c in "wax"):
            plain.append((name, call.lineno))
        if name == "savefig" and module != "auv_current_env/render/figures.py":
            plain.append((name, call.lineno))
    assert not plain, f"{module}: plain writes at {plain}"
