"""`auv-eval paper` end to end: every claim of the reproduction holds."""

import json
import math
import re
from pathlib import Path

from baselines.paper import reproduce_paper

README = Path(__file__).resolve().parent.parent / "README.md"


def test_paper_reproduction_checks_all_pass(tmp_path):
    report = reproduce_paper(tmp_path, plots=True, progress=False)
    results = json.loads((tmp_path / "results.json").read_text())
    failed = [c for c in results["checks"] if not c["passed"]]
    assert not failed, failed
    assert len(results["checks"]) >= 16
    # The README states how many checks the report prints.
    stated = re.search(r"\(all (\d+) pass\)", README.read_text(encoding="utf-8"))
    assert stated is not None and int(stated.group(1)) == len(results["checks"])
    # The kernels' compilation is timed apart from the solve and reported on its own, as the JSON says.
    compile_seconds = results["kernel_compile_seconds"]
    assert isinstance(compile_seconds, float) and math.isfinite(compile_seconds) and compile_seconds >= 0.0
    assert f"after {compile_seconds:.0f} s loading or compiling the kernels" in report
    assert "## Table III" in report and "## Table V" in report and "## Table VI" in report
    assert (tmp_path / "report.md").read_text() == report
    for name in ("fig08-shear.png", "fig09c-vortex-pair-3-paths.png", "fig10-arbitrary-headings.png",
                 "fig10-arbitrary-deflections.png"):
        assert (tmp_path / name).read_bytes()[:4] == b"\x89PNG"
    # Table III's numbers, in the JSON too.
    numeric = results["table_iii"]["numeric"]
    assert abs(numeric["time"] - 353.489) < 0.01
    assert abs(numeric["initial_heading_deg"] - 344.981) < 0.01
