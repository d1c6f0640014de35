"""Bootstrap intervals and the paired test of the verdict, against closed forms and seeded samples."""

from __future__ import annotations

import numpy as np
import pytest

from amfc_pin.errors import AmfcPinError
from amfc_pin.study.statistics import bootstrap_interval, paired_test


def test_an_interval_is_reproducible_for_a_seed_and_stable_across_seeds() -> None:
    values = np.random.default_rng(5).lognormal(0.0, 1.0, 24)
    a = bootstrap_interval(values, "median", seed=7)
    b = bootstrap_interval(values, "median", seed=7)
    c = bootstrap_interval(values, "median", seed=8)
    assert a == b
    assert a.low < a.estimate < a.high
    # 4000 resamples: another seed moves the end points by a small part of the width
    width = a.high - a.low
    assert abs(a.low - c.low) < 0.1 * width and abs(a.high - c.high) < 0.1 * width


def test_the_median_interval_covers_the_true_median_about_95_percent_of_the_time() -> None:
    # Seeded: 200 samples of 24 from N(0, 1), true median 0. A percentile interval's coverage for the
    # median of 24 is close to nominal; binomial(200, 0.95) lies in [180, 197] with probability > 0.99.
    rng = np.random.default_rng(11)
    covered = 0
    for trial in range(200):
        interval = bootstrap_interval(rng.normal(size=24), "median", seed=trial, resamples=1000)
        covered += interval.low <= 0.0 <= interval.high
    assert 180 <= covered <= 197


def test_the_worst_case_interval_never_passes_the_worst_observed() -> None:
    values = [0.2, 0.5, 0.4, 3.0, 0.3, 0.6, 0.45, 0.7]
    interval = bootstrap_interval(values, "worst")
    assert interval.estimate == 3.0
    assert interval.high == 3.0
    assert interval.low < 3.0  # resamples that miss the 3.0 exist
    assert interval.n == 8


def test_a_sample_without_spread_has_a_point_interval() -> None:
    assert bootstrap_interval([1.5], "median") == bootstrap_interval([1.5, 1.5], "median").__class__(1.5, 1.5, 1.5, 1)
    assert bootstrap_interval([2.0, 2.0, 2.0], "worst").high == 2.0


@pytest.mark.parametrize(
    ("values", "statistic", "match"),
    [([], "median", "at least one finite"), ([1.0, np.nan], "median", "finite"), ([1.0], "mean", "accepted")],
)
def test_bad_samples_are_refused(values: list[float], statistic: str, match: str) -> None:
    with pytest.raises(AmfcPinError, match=match):
        bootstrap_interval(values, statistic)


def test_the_paired_test_matches_the_exact_signed_rank_distribution() -> None:
    # All 6 differences negative and distinct: the exact two-sided p-value is 2 / 2**6 = 0.03125.
    first = [0.1, 0.2, 0.3, 0.4, 0.5, 0.6]
    second = [0.15, 0.4, 0.35, 1.0, 0.52, 0.9]
    test = paired_test(first, second)
    assert test.p_value == pytest.approx(2 / 2**6, rel=1e-12)
    assert test.first_better == 6
    assert test.median_difference == pytest.approx(np.median(np.subtract(first, second)))


def test_equal_samples_give_p_one_and_mismatched_ones_are_refused() -> None:
    assert paired_test([1.0, 2.0], [1.0, 2.0]).p_value == 1.0
    with pytest.raises(AmfcPinError, match="same non-zero length"):
        paired_test([1.0], [1.0, 2.0])
    with pytest.raises(AmfcPinError, match="finite"):
        paired_test([np.inf], [1.0])


def test_scenario_classes_split_at_80_and_100_percent_of_the_limit() -> None:
    from amfc_pin.study.feasibility import scenario_class

    limit = (100.0, 200.0)
    assert scenario_class(np.array([80.0, 10.0]), limit) == "feasible"
    assert scenario_class(np.array([80.0001, 10.0]), limit) == "marginal"
    assert scenario_class(np.array([10.0, 200.0]), limit) == "marginal"
    assert scenario_class(np.array([10.0, 200.01]), limit) == "infeasible"
    assert scenario_class(np.array([1e6, 1e6]), None) == "feasible"


def test_the_failure_bound_catches_a_237_degree_run_that_never_diverged() -> None:
    # The planted case: a PD + gravity run at a delay of 3 samples reached 237° and 2.2e5 N·m with
    # |q| under the simulator's 4π bound, so it was not a divergence.
    from amfc_pin.study.feasibility import run_failed

    rated = (97.6, 186.4, 89.4)
    assert run_failed(False, 237.0, np.array([2.2e5, 10.0, 10.0]), rated)
    assert run_failed(False, 237.0, None, None)  # the error bound alone
    assert run_failed(False, 5.0, np.array([10.0, 2000.0, 10.0]), rated)  # the torque bound alone
    assert run_failed(True, None, None, rated)
    assert not run_failed(False, 5.0, np.array([900.0, 1000.0, 800.0]), rated)
