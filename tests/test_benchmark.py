"""The benchmark protocol (baselines.benchmark): seed ranges, the statistics, score files and tables."""

from __future__ import annotations

import itertools
import json
import math
import re

import numpy as np
import pytest

from baselines import benchmark as bm
from baselines.reproducibility import LEARNED_POLICY, compare_rows


@pytest.mark.parametrize("name", sorted(bm.TASKS))
def test_a_task_s_train_validation_and_test_seeds_do_not_overlap(name):
    task = bm.TASKS[name]
    ranges = [range(*task.train), task.validation_seeds, task.test_seeds]
    for a, b in itertools.combinations(ranges, 2):
        assert a.stop <= b.start or b.stop <= a.start, (a, b)
    assert len(task.test_seeds) >= 200
    assert len(task.validation_seeds) >= 50


def test_training_runs_draw_disjoint_blocks_of_the_train_range():
    task = bm.TASKS["random-eddies"]
    blocks = [task.train_seeds(s) for s in range(10)]
    for a, b in itertools.combinations(blocks, 2):
        assert a.stop <= b.start or b.stop <= a.start
    for block in blocks:
        assert task.train[0] <= block.start and block.stop <= task.train[1]
    with pytest.raises(ValueError, match="run seed"):
        task.train_seeds(10)


def test_unknown_task_names_the_known_ones():
    with pytest.raises(ValueError, match="did you mean 'random-eddies'"):
        bm.task_by_name("random-edies")


def test_iqm_is_the_mean_of_the_middle_half():
    assert bm.iqm([8, 1, 7, 2, 6, 3, 5, 4]) == pytest.approx((3 + 4 + 5 + 6) / 4)
    assert bm.iqm(np.arange(1.0, 101.0)) == pytest.approx(np.mean(np.arange(26.0, 76.0)))
    # failures score inf: the IQM stays finite while at most a quarter fail, and is inf beyond
    assert bm.iqm([1.0, 1.0, 1.0, math.inf]) == pytest.approx(1.0)
    assert bm.iqm([1.0, 1.0, math.inf, math.inf]) == math.inf


def test_bootstrap_of_a_constant_matrix_is_the_constant_and_is_seeded():
    point, lo, hi = bm.stratified_bootstrap(np.full((5, 40), 1.03), reps=200)
    assert point == lo == hi == pytest.approx(1.03)
    x = np.random.default_rng(1).normal(1.05, 0.03, size=(5, 60))
    assert bm.stratified_bootstrap(x, reps=300, seed=4) == bm.stratified_bootstrap(x, reps=300, seed=4)
    p, lo, hi = bm.stratified_bootstrap(x, reps=500)
    assert lo < p < hi
    # the interval covers the spread of the IQM: for n iid N(mu, s) scores it is about +-2 s / sqrt(n) wide
    assert 0.5 * 0.03 / math.sqrt(300) < (hi - lo) / 4 < 2.0 * 0.03 / math.sqrt(300) * 1.5


def test_bootstrap_with_failures_has_an_infinite_upper_end_only_when_a_quarter_can_fail():
    x = np.ones((4, 20))
    x[:, :2] = math.inf          # 10 % failures: finite everywhere
    assert all(math.isfinite(v) for v in bm.stratified_bootstrap(x, reps=300))
    x[:, :9] = math.inf          # 45 %: the IQM itself is inf
    assert bm.stratified_bootstrap(x, reps=300)[0] == math.inf


def test_bootstrap_refuses_bad_shapes():
    with pytest.raises(ValueError, match="runs, fields"):
        bm.stratified_bootstrap(np.zeros((2, 2, 2)))
    with pytest.raises(ValueError, match="confidence"):
        bm.stratified_bootstrap(np.zeros((2, 2)), confidence=1.5)


def _rows(seeds, ratios):
    return [{"seed": s, "success": math.isfinite(r), "reason": "goal" if math.isfinite(r) else "time_limit",
             "time": 100.0 * r if math.isfinite(r) else 900.0, "t_star": 100.0,
             "t_ratio": r if math.isfinite(r) else math.nan, "energy_kj": 20.0 * r if math.isfinite(r) else 180.0,
             "final_miss": 1.0} for s, r in zip(seeds, ratios, strict=True)]


def test_score_files_make_the_table(tmp_path):
    task = bm.TASKS["random-eddies"]
    seeds = list(task.test_seeds[:8])
    bm.write_scores(tmp_path, task, "pn", "pn", _rows(seeds, [1.2] * 8))
    for s in range(3):
        bm.write_scores(tmp_path, task, f"dagger-s{s}", "model:x", _rows(seeds, [1.0 + 0.01 * s] * 7 + [math.inf]))
    methods = bm.read_scores(tmp_path, task)
    assert sorted(methods) == ["dagger", "pn"]
    assert len(methods["dagger"]) == 3
    s = bm.method_summary(methods["dagger"], reps=200)
    assert s["success"] == pytest.approx(7 / 8)
    assert s["mean_t_ratio"] == pytest.approx(1.01)
    assert s["worst_t_ratio"] == pytest.approx(1.02)
    # IQM of 21 finite scores (7 each of 1.00, 1.01, 1.02) and 3 failures: the middle 12 of 24
    pooled = np.sort([1.0 + 0.01 * k for k in range(3) for _ in range(7)] + [math.inf] * 3)
    assert s["iqm_t_ratio"] == pytest.approx(float(np.mean(pooled[6:18])))
    text = bm.table(tmp_path, task, reps=200)
    assert text.splitlines()[2].startswith("| dagger | 3 | 87.5 %")
    assert "| pn | 1 | 100.0 %" in text
    data = json.loads((tmp_path / "pn.json").read_text())
    assert data["task"] == "random-eddies" and data["test"] == list(task.test)


def test_score_files_of_other_test_fields_are_refused(tmp_path):
    task = bm.TASKS["random-eddies"]
    bm.write_scores(tmp_path, task, "pn", "pn", _rows(task.test_seeds[:4], [1.1] * 4))
    bm.write_scores(tmp_path, task, "tracking", "tracking", _rows(task.test_seeds[1:5], [1.1] * 4))
    with pytest.raises(ValueError, match=r"tracking\.json'\: rows\[0\] \(seed 2000001\) seed must be 2000000"):
        bm.read_scores(tmp_path, task)
    with pytest.raises(ValueError, match="no score files"):
        bm.read_scores(tmp_path / "empty", task)


@pytest.mark.cross_machine
@pytest.mark.parametrize("name", ["random-eddies", "random-eddies-strong", "vortex-pair-3", "ocean-sample"])
def test_the_shipped_scores_of_the_fixed_policies_are_reproduced(name):
    """Re-flying PN, tracking, optimal and optimal-replan on the first two test fields gives the shipped rows by
    the cross-machine rule (seeds, successes and reasons equal; times, energies, t* within the tolerance)."""
    task = bm.TASKS[name]
    folder = bm.shipped_scores(task)
    if not folder.is_dir():
        pytest.fail(f"no shipped score files for {name} in {folder}")
    assert set(bm.FIXED_POLICIES) <= set(bm.read_scores(folder, task))
    result = bm.check_against(folder, task, 2, progress=False)
    assert result.ok, result.problems
    assert result.rows == 2 * len(bm.FIXED_POLICIES)


@pytest.mark.cross_machine
def test_the_benchmark_check_prints_its_largest_deviation_and_fails_on_a_changed_row(tmp_path, capsys):
    from baselines.cli import main

    task = bm.TASKS["vortex-pair-3"]
    assert main(["benchmark", "--task", task.name, "--check", "1"]) == 0
    out = capsys.readouterr().out
    assert re.search(r"first 1 test fields reproduce the score files \(4 rows, largest deviations: time \S+, "
                     r"t_star \S+, t_ratio \S+, energy_kj \S+, final_miss \S+ m \(tolerance of a float64 policy: "
                     r"1e-06 relative", out), out
    for path in bm.shipped_scores(task).glob("*.json"):
        (tmp_path / path.name).write_text(path.read_text())
    pn = json.loads((tmp_path / "pn.json").read_text())
    row = pn["rows"][0]
    row["time"] *= 1 + 1e-5
    row["t_ratio"] = row["time"] / row["t_star"]     # a consistent file, 1e-5 slower than the flight
    (tmp_path / "pn.json").write_text(json.dumps(pn))
    assert main(["benchmark", "--task", task.name, "--check", "1", "--scores", str(tmp_path)]) == 1
    out = capsys.readouterr().out
    assert "pn, seed 2000000: time 599.47" in out and "(deviation 1e-05 relative > 1e-06" in out
    assert "differ from the score files (values outside the tolerance: 2)" in out   # time and t/t*


def test_the_benchmark_command_prints_the_shipped_table(capsys):
    from baselines.cli import main

    assert main(["benchmark", "--task", "random-eddies"]) == 0
    out = capsys.readouterr().out
    assert "| optimal-replan | 1 | 100.0 %" in out
    assert re.search(r"\| dagger \| [2-9] \| 9\d\.\d %", out)   # a learned method over its training seeds
    assert "200 test fields" in out


@pytest.mark.cross_machine
@pytest.mark.parametrize(("task_name", "label"), [("random-eddies", f"dagger-s{s}") for s in range(5)]
                         + [("vortex-pair-3", f"dagger-s{s}") for s in range(5)])
def test_the_shipped_dagger_model_reproduces_its_score_file_on_three_fields(task_name, label):
    """Each shipped DAgger model (agents/pretrained/<task>-dagger[-s<seed>]) flown on the first three test fields
    gives the rows of its score file by the cross-machine rule of a learned policy (the model, its normalisation
    and its env options are what was scored; torch's float32 inference is CPU-dependent in the last bits)."""
    import json as _json

    from auv_current_env import io

    task = bm.TASKS[task_name]
    shipped = io.read_json(bm.shipped_scores(task) / f"{label}.json", "score file")
    root = bm.shipped_scores(task).parent.parent.parent
    from baselines.model_policy import ModelPolicy

    policy = ModelPolicy(root / shipped["model"])
    assert policy.name == shipped["policy"]
    ev = bm.fly(task, [policy], fields=3, progress=False)
    rows = _json.loads(_json.dumps(io.json_ready(bm.score_rows(ev, policy.name))))
    result = compare_rows(shipped["rows"][:3], rows, LEARNED_POLICY, label=label)
    assert result.ok and result.rows == 3, result.problems


def test_learning_curve_bands_are_the_median_and_quartiles_over_seeds(tmp_path):
    runs = [([0, 1, 2], [1.5, 1.2, 1.1]), ([0, 1, 2], [1.3, 1.1, 1.05]), ([0, 1, 2, 3], [1.7, 1.0, 1.2, 9.0])]
    x, med, lo, hi = bm.curve_bands(runs)
    assert x.tolist() == [0, 1, 2]                  # cut to the shortest curve
    np.testing.assert_allclose(med, [1.5, 1.1, 1.1])
    np.testing.assert_allclose(lo, [1.4, 1.05, 1.075])   # linear between order statistics: (1.3 + 1.5) / 2, ...
    np.testing.assert_allclose(hi, [1.6, 1.15, 1.15])
    _, med2, _, _ = bm.curve_bands([([0, 1], [1.2, float("nan")]), ([0, 1], [1.4, 1.3])])
    np.testing.assert_allclose(med2, [1.3, 1.3])    # a missing point is left out
    with pytest.raises(ValueError, match="same x"):
        bm.curve_bands([([0, 1], [1, 1]), ([0, 2], [1, 1])])
    bm.plot_learning_curves({"m": runs}, tmp_path / "c.png", ylabel="y", title="t", xlabel="round")
    assert (tmp_path / "c.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_the_shipped_learned_method_meets_the_random_eddies_targets():
    """The protocol's targets on random-eddies' test split, from the shipped score files of the learned method's
    five training seeds: success >= 99 %, IQM t/t* <= 1.04, and the interval's upper end below both guidance
    laws' mean t/t* (the rows themselves are re-flown from the shipped models by the test above)."""
    task = bm.TASKS["random-eddies"]
    methods = bm.read_scores(bm.shipped_scores(task), task)
    dagger = bm.method_summary(methods["dagger"], reps=500)
    assert dagger["runs"] >= 5 and dagger["fields"] == len(task.test_seeds)
    assert dagger["success"] >= 0.99
    assert dagger["iqm_t_ratio"] <= 1.04
    for law in ("pn", "tracking"):
        assert dagger["iqm_ci"][1] < bm.method_summary(methods[law], reps=500)["mean_t_ratio"]


@pytest.mark.cross_machine
@pytest.mark.parametrize(("task_name", "label"), [
    ("random-eddies-strong", "dagger-random-eddies-s0"), ("random-eddies-strong", "dagger-random-eddies-s3"),
    ("ocean-sample", "dagger-random-eddies-s1"), ("ocean-sample", "ppo-s0"), ("ocean-sample", "ppo-s3")])
def test_the_shipped_learned_scores_of_the_other_tasks_are_reproduced(task_name, label):
    """The random-eddies DAgger models flown zero-shot on random-eddies-strong and ocean-sample (never trained on
    them) and the ocean-sample PPO seeds: the first two rows of their shipped score files, re-flown from the
    shipped models."""
    import json as _json

    from auv_current_env import io
    from baselines.model_policy import ModelPolicy

    task = bm.TASKS[task_name]
    shipped = io.read_json(bm.shipped_scores(task) / f"{label}.json", "score file")
    policy = ModelPolicy(bm.shipped_scores(task).parent.parent.parent / shipped["model"])
    assert policy.name == shipped["policy"]
    ev = bm.fly(task, [policy], fields=2, progress=False)
    rows = _json.loads(_json.dumps(io.json_ready(bm.score_rows(ev, policy.name))))
    result = compare_rows(shipped["rows"][:2], rows, LEARNED_POLICY, label=label)
    assert result.ok and result.rows == 2, result.problems


def test_the_shipped_learned_method_meets_the_vortex_pair_3_target():
    """vortex-pair-3 with 25 m start jitter: the learned method's mean t/t* over its five seeds and the 200 test
    starts is at most 1.02, and it arrives from every start."""
    task = bm.TASKS["vortex-pair-3"]
    dagger = bm.method_summary(bm.read_scores(bm.shipped_scores(task), task)["dagger"], reps=500)
    assert dagger["runs"] >= 5 and dagger["fields"] == len(task.test_seeds)
    assert dagger["success"] == 1.0
    assert dagger["mean_t_ratio"] <= 1.02


def test_the_ocean_sample_ppo_seeds_arrive_more_often_than_the_guidance_laws():
    """ocean-sample (no target of its own): the shipped PPO method's five seeds on the 200 test pairs; the lower
    end of its success interval lies above both guidance laws' success (they run aground on the coast)."""
    task = bm.TASKS["ocean-sample"]
    methods = bm.read_scores(bm.shipped_scores(task), task)
    ppo = bm.method_summary(methods["ppo"], reps=500)
    assert ppo["runs"] >= 5 and ppo["fields"] == len(task.test_seeds)
    for law in ("pn", "tracking"):
        assert ppo["success_ci"][0] > bm.method_summary(methods[law], reps=500)["success"]


def test_the_tables_show_the_tail_and_the_paired_win_rate_against_pn(tmp_path):
    task = bm.TASKS["random-eddies"]
    seeds = list(task.test_seeds[:10])
    pn = [1.2, 1.2, 1.2, 1.2, 1.2, 1.2, 1.2, 1.2, math.inf, 1.5]
    bm.write_scores(tmp_path, task, "pn", "pn", _rows(seeds, pn))
    # two runs: one faster than PN on fields 0-4 and where PN fails, slower elsewhere; one failing on field 9
    first = [1.1] * 5 + [1.25, 1.25, 1.25, 1.0, 1.6]
    second = [1.3] * 5 + [1.1, 1.1, 1.1, math.inf, math.inf]
    bm.write_scores(tmp_path, task, "dagger-s0", "model:x", _rows(seeds, first))
    bm.write_scores(tmp_path, task, "dagger-s1", "model:x", _rows(seeds, second))
    methods = bm.read_scores(tmp_path, task)
    s = bm.method_summary(methods["dagger"], reps=300, paired=methods["pn"])
    # wins: run 0 on fields 0-4 and 8 (PN failed) = 6; run 1 on fields 5-7 = 3 (1.3 is not < 1.2; both failing
    # on field 8 is no win): 9 of 20
    assert s["win_rate"] == pytest.approx(9 / 20)
    assert s["win_ci"][0] <= 9 / 20 <= s["win_ci"][1]
    # tail: above 1.3 are run 0's 1.6 and run 1's two failures (1.3 itself is not above): 3 of 20
    assert s["share_above_tail"] == pytest.approx(3 / 20)
    # p90 of 20 scores is the 18th smallest: 1.6 (then the two failures)
    assert s["p90_t_ratio"] == pytest.approx(1.6)
    pn_summary = bm.method_summary(methods["pn"], reps=300)
    assert pn_summary["p90_t_ratio"] == pytest.approx(1.5) and pn_summary["win_rate"] is None
    text = bm.table(tmp_path, task, reps=300)
    header, _, *body = text.splitlines()
    assert "p90 t/t*" in header and "> 1.3" in header and "faster than PN [95 % CI]" in header
    dagger_row = next(line for line in body if line.startswith("| dagger |"))
    assert "| 45.0 % [" in dagger_row and "| 15.0 % |" in dagger_row and "| 1.600 |" in dagger_row
    assert next(line for line in body if line.startswith("| pn |")).count("| -- |") == 1
