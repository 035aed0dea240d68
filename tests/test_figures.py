"""The figures in docs/: each listed in the manifest scripts/make_figures.py writes, with today's scenarios.

Fast: no solving, no flying; the fingerprints are of the scenarios' fields and geometry.
"""

import hashlib
import json
from pathlib import Path

import numpy as np
import pytest
from conftest import load_script
from matplotlib.figure import Figure

from auv_current_env.scenarios import get_factory
from baselines.reference import field_fingerprint

ROOT = Path(__file__).resolve().parent.parent
DOCS = ROOT / "docs"
MANIFEST = DOCS / "figures" / "manifest.json"


@pytest.fixture(scope="module")
def manifest() -> dict:
    return json.loads(MANIFEST.read_text(encoding="utf-8"))


def _today(name: str) -> str:
    factory = get_factory(name)
    return field_fingerprint(factory(np.random.default_rng(0)) if factory.randomized else factory())


def test_every_figure_in_docs_is_in_the_manifest_and_is_the_file_it_describes(manifest):
    listed = {entry["figure"]: entry for entry in manifest["figures"]}
    on_disk = {path.relative_to(DOCS).as_posix() for path in DOCS.rglob("*") if path.suffix.lower() in
               (".png", ".svg", ".pdf", ".jpg", ".jpeg", ".gif")}
    assert on_disk, "no figures found under docs/"
    assert sorted(on_disk - set(listed)) == []   # a figure nobody regenerates
    assert sorted(set(listed) - on_disk) == []   # an entry without its figure
    for name, entry in listed.items():
        digest = hashlib.sha256((DOCS / name).read_bytes()).hexdigest()
        assert digest == entry["sha256"], f"{name} was changed after scripts/make_figures.py wrote the manifest"


@pytest.mark.cross_machine
def test_every_recorded_scenario_fingerprint_is_todays(manifest):
    for entry in manifest["figures"]:
        assert entry["scenarios"], f"{entry['figure']} records no scenario"
        for scenario, fingerprint in entry["scenarios"].items():
            assert fingerprint == _today(scenario), (
                f"{entry['figure']} shows {scenario} as it was before its field or geometry changed: rerun "
                "python scripts/make_figures.py")


def test_the_readme_frame_and_the_paper_figures_were_regenerated_and_data_plots_name_their_source(manifest):
    listed = {entry["figure"]: entry for entry in manifest["figures"]}
    for name in ("figures/frame-vortex-pair-3.png", "figures/fig08-shear.png", "figures/fig09c-vortex-pair-3-paths.png",
                 "benchmarks-scaling.png"):
        assert listed[name]["regenerated"] is True
    assert listed["benchmarks-scaling.png"]["source"] == "docs/benchmarks.md"
    for entry in manifest["figures"]:
        if entry["regenerated"] and entry["source"]:
            for source in entry["source"].split(", "):
                assert (ROOT / source).is_file(), f"{entry['figure']}: its source {source} is not in the repository"
        if not entry["regenerated"]:
            assert entry.get("note"), f"{entry['figure']} is kept without saying why"


def test_the_script_knows_every_figure_of_the_manifest(manifest):
    script = load_script("scripts/make_figures.py")
    known = {name for names in script.FIGURES_OF.values() for name in names}
    assert known == {entry["figure"] for entry in manifest["figures"]}
    assert script.scenario_fingerprint("vortex-pair-3") == _today("vortex-pair-3")


def test_scaling_rows_read_the_benchmarks_tables():
    script = load_script("scripts/make_figures.py")
    page = """# Benchmarks

### Scaling

| envs | env-steps/s, one core | µs per env-step | env-steps/s, parallel=True |
|---:|---:|---:|---:|
| 1 | 50,221 | 19.91 | n/a |
| 256 | 473,525 | 2.11 | 821,126 |

| gridded cell [m] | nodes | env-steps/s (1,024 envs) |
|---:|---:|---:|
| 80 | 288 | 291,367 |

Plot: `docs/benchmarks-scaling.png`

### Memory
| run | x |
|---|---|
| ignored | 1 |
"""
    scale, grid = script.scaling_rows(page)
    assert [r["num_envs"] for r in scale] == [1, 256]
    assert [r["rate"] for r in scale] == [50221.0, 473525.0]
    assert np.isnan(scale[0]["rate_parallel"]) and scale[1]["rate_parallel"] == 821126.0
    assert grid == [{"resolution": 80.0, "nodes": 288, "rate": 291367.0}]
    with pytest.raises(ValueError, match="Scaling"):
        script.scaling_rows("# no tables here\n")
    # the page in the repository parses, with the rows the plot shows
    scale, grid = script.scaling_rows((DOCS / "benchmarks.md").read_text(encoding="utf-8"))
    assert len(scale) >= 4 and len(grid) >= 3


def test_scaling_plot_titles_name_throughput_not_step_cost(tmp_path, monkeypatch):
    from benchmarks import throughput

    drawn = []
    monkeypatch.setattr(Figure, "savefig", lambda self, *args, **kwargs: drawn.append(self))
    scale = [{"num_envs": n, "rate": 1000.0 * n, "rate_parallel": float("nan")} for n in (1, 4)]
    grid = [{"resolution": 10.0, "nodes": 100, "rate": 5.0e5}]
    throughput.plot(scale, grid, tmp_path / "scaling.png")
    (figure,) = drawn
    for ax in figure.axes:
        assert "step cost" not in ax.get_title().lower()
        assert "throughput" in ax.get_title().lower() and "throughput" in ax.get_ylabel().lower()


@pytest.mark.parametrize("name, words", [
    ("vp3-ppo-cp30-s0", "PPO, control period 30 s, seed 0"),
    ("vp3-ppo-sde-s0", "PPO, state-dependent exploration (gSDE), seed 0"),
    ("vp3-ppo-robust-s0", "PPO, start jitter, seed 0"),
])
def test_learning_curve_labels_are_words(tmp_path, name, words):
    from agents.plot import run_label

    assert run_label(tmp_path / name) == words   # no config.json: from the folder name's tokens


def test_learning_curve_label_from_the_run_config(tmp_path):
    from agents.plot import plot_runs, run_label

    run = tmp_path / "vp3-ppo-sde-s0"
    run.mkdir()
    (run / "config.json").write_text(json.dumps({
        "algo": "ppo", "env_kwargs": {"action_mode": "heading-los", "control_period": 10.0},
        "hyperparameters": {"use_sde": True}}), encoding="utf-8")
    assert run_label(run) == "PPO, control period 10 s, state-dependent exploration (gSDE)"
    (run / "evaluations.csv").write_text("timesteps,wall_time_s,success_rate,mean_t_ratio,worst_t_ratio\n"
                                         "10000,60,1.0,1.15,1.2\n20000,120,1.0,1.10,1.12\n", encoding="utf-8")
    drawn = []
    original = Figure.savefig

    def spy(self, *args, **kwargs):
        drawn.append([text.get_text() for ax in self.axes if ax.get_legend() for text in ax.get_legend().get_texts()])
        return original(self, *args, **kwargs)

    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(Figure, "savefig", spy)
        plot_runs([run], tmp_path / "curves.png")
    assert drawn == [["PPO, control period 10 s, state-dependent exploration (gSDE)"]]
