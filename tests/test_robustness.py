"""Issue 13's robustness rule, on a small lab-like study of a seed nothing was tuned on.

Every estimation method but the teaching baselines (``acc``, ``gyro``) and the
lab's own filter (``lab-kf``) must be within 2 deg RMSE of the plain ``kf`` on
every trial and segment, against Qualisys, on trials shaped like the lab's
real ones (turns, any walking direction, a two-marker thigh, a short capture,
clipped heel strikes). ``gaitwatch bench lab`` prints the same on a larger study.
"""

import pytest

from gaitwatch_lib.benchmarks.lab import ROBUST_MARGIN_DEG, ROBUST_METHODS, lab_benchmark, robustness_violations
from gaitwatch_lib.simulate.study import simulate_study

SEED = 11  # the leg parameters were tuned on seed 1; the default study is 20131210; bench lab uses 7


@pytest.fixture(scope="module")
def lab_results(tmp_path_factory):
    study = simulate_study(tmp_path_factory.mktemp("lab"), seed=SEED, trials_per_experiment=1)
    return lab_benchmark(study)


def test_every_trial_of_the_lab_study_is_validated(lab_results):
    assert all(r["validated"] for r in lab_results["sync"]), lab_results["sync"]


def test_no_robust_method_is_more_than_2_deg_worse_than_the_kf(lab_results):
    assert ROBUST_MARGIN_DEG == 2.0 and {"smoother", "inertial", "mekf", "vqf", "gated-kf"} <= set(ROBUST_METHODS)
    bad = robustness_violations(lab_results["methods"])
    assert not bad, [(r["trial"], r["segment"], r["method"], round(r["excess_deg"], 2)) for r in bad]


def test_the_offset_is_within_one_sample_on_every_trial(lab_results):
    for r in lab_results["sync"]:
        assert abs(r["offset_error_gw_samples"]) <= 1.0, r


def test_the_requirements_of_one_study_and_the_table_over_seeds(lab_results):
    from gaitwatch_lib.benchmarks.lab import format_report, format_seed_table, requirements

    q = requirements(lab_results)
    assert q["robust"] and not q["robust_violations"]  # as the test above
    assert q["marker_segments"] == 20 and 0 <= q["marker_within"] <= 20
    assert q["vqf_cells"] == 20 and q["vqf"] == (q["vqf_cells_won"] == 20)
    assert q["drift"] == (not q["drift_unestimated_20s"] and all(abs(e) <= 20 for e in q["drift_errors_ppm"].values()))
    report = format_report(lab_results)  # the one-study report states the same verdicts
    for name, line in (("marker", "marker pitch within"), ("drift", "drift within"), ("vqf", "no worse than vqf")):
        verdict = next(x for x in report.splitlines() if line in x)
        assert verdict.endswith("holds") == q[name], (name, verdict)
    table = format_seed_table([(11, q), (12, q)])
    assert table.splitlines()[1].split()[0] == "11" and "requirement: robustness -> holds" in table
    if not q["marker"]:
        assert "requirement: marker pitch -> FAILS on seed(s) 11, 12" in table


def test_bench_lab_refuses_bad_seed_arguments(capsys):
    from gaitwatch_lib.cli.bench import lab as cli

    for argv in (["--seeds", "7,x"], ["--seeds", ","], ["--seeds", "7", "--study", "s.toml"]):
        with pytest.raises(SystemExit):
            cli.main(argv)
        assert "--seeds" in capsys.readouterr().err
