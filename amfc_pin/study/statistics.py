"""Statistics of a verdict over scenarios: seeded bootstrap intervals and a paired Wilcoxon signed-rank test.

Both come from :mod:`scipy.stats`; what they mean for a benchmark's ranking is in docs/methods.md.
"""

from __future__ import annotations

import inspect
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from .. import signals
from ..errors import AmfcPinError

CONFIDENCE = 0.95  # [-] two-sided level of every interval in the reports
RESAMPLES = 4000  # bootstrap resamples: the end points of a 24-scenario interval move by < 2 % between seeds
BOOTSTRAP_SEED = 1983  # the paper's year: any fixed seed makes the intervals reproducible
STATISTICS = {"median": np.median, "worst": np.max}  # the two per-group statistics of the verdict


@dataclass(frozen=True)
class Interval:
    """A bootstrap confidence interval of one statistic.

    Attributes:
        estimate: The statistic of the sample itself.
        low: Lower end of the interval.
        high: Upper end of the interval.
        n: Sample size [-].
    """

    estimate: float
    low: float
    high: float
    n: int


def _rng_argument(seed: int) -> dict[str, np.random.Generator]:
    """``rng=`` on SciPy ≥ 1.15, ``random_state=`` before (the same generator either way)."""
    stats = signals.load("scipy.stats")  # here, not at import: scipy.stats costs a `simulate` about 0.2 s

    name = "rng" if "rng" in inspect.signature(stats.bootstrap).parameters else "random_state"
    return {name: np.random.default_rng(seed)}


def bootstrap_interval(
    values: Sequence[float],
    statistic: str,
    seed: int = BOOTSTRAP_SEED,
    confidence: float = CONFIDENCE,
    resamples: int = RESAMPLES,
) -> Interval:
    """A percentile-bootstrap interval of the ``statistic`` (``median`` or ``worst``) of ``values``.

    Resampling is over scenarios, with ``numpy.random.default_rng(seed)``: the same values and seed
    give the same interval. The percentile method is used for both statistics: BCa's acceleration is
    undefined for the maximum. The worst case's interval cannot reach beyond the worst value observed;
    it shows how much the worst case depends on which scenarios were drawn, not a bound on unseen ones.

    Args:
        values: One value per scenario (e.g. max error over joints [deg]), all finite.
        statistic: ``median`` or ``worst`` (the maximum).
        seed: Seed of the resampling.
        confidence: Two-sided level, in (0, 1).
        resamples: Number of bootstrap resamples, ≥ 100.

    Raises:
        AmfcPinError: for an unknown statistic, an empty or non-finite sample, or a bad level.
    """
    if statistic not in STATISTICS:
        raise AmfcPinError(f"unknown statistic {statistic!r}; accepted: {', '.join(STATISTICS)}")
    if not 0.0 < confidence < 1.0:
        raise AmfcPinError(f"confidence must be in (0, 1), got {confidence!r}")
    if resamples < 100:
        raise AmfcPinError(f"resamples must be at least 100, got {resamples!r}")
    data = np.asarray(values, dtype=float).reshape(-1)
    if data.size == 0 or not np.all(np.isfinite(data)):
        raise AmfcPinError(f"a bootstrap interval needs at least one finite value, got {data.size} ({data[:3]})")
    func = STATISTICS[statistic]
    estimate = float(func(data))
    if data.size == 1 or np.all(data == data[0]):
        return Interval(estimate, estimate, estimate, int(data.size))  # no spread to resample
    stats = signals.load("scipy.stats")

    result = stats.bootstrap(
        (data,),
        lambda sample, axis: func(sample, axis=axis),
        vectorized=True,
        n_resamples=resamples,
        confidence_level=confidence,
        method="percentile",
        **_rng_argument(seed),
    )
    ci = result.confidence_interval
    return Interval(estimate, float(ci.low), float(ci.high), int(data.size))


@dataclass(frozen=True)
class PairedTest:
    """A paired comparison of two controllers on the same scenarios.

    Attributes:
        median_difference: Median over scenarios of (first - second), in the values' unit.
        p_value: Two-sided p-value of the Wilcoxon signed-rank test [-]; 1.0 when every difference is zero.
        n: Number of pairs [-].
        first_better: Pairs in which the first value is smaller [-].
    """

    median_difference: float
    p_value: float
    n: int
    first_better: int


def paired_test(first: Sequence[float], second: Sequence[float]) -> PairedTest:
    """Wilcoxon signed-rank test (:func:`scipy.stats.wilcoxon`, two-sided) of ``first - second``.

    Args:
        first: One value per scenario (e.g. the AMFC's max error [deg]).
        second: The other controller's values on the same scenarios, in the same order.

    Raises:
        AmfcPinError: if the two differ in length, are empty, or hold a non-finite value.
    """
    a = np.asarray(first, dtype=float).reshape(-1)
    b = np.asarray(second, dtype=float).reshape(-1)
    if a.shape != b.shape or a.size == 0:
        raise AmfcPinError(f"a paired test needs two samples of the same non-zero length, got {a.size} and {b.size}")
    if not (np.all(np.isfinite(a)) and np.all(np.isfinite(b))):
        raise AmfcPinError("a paired test needs finite values; count failed runs apart instead of pairing them")
    diff = a - b
    better = int(np.sum(diff < 0))
    if np.all(diff == 0.0):
        return PairedTest(0.0, 1.0, int(a.size), better)
    stats = signals.load("scipy.stats")

    p = float(stats.wilcoxon(diff, zero_method="wilcox", alternative="two-sided").pvalue)
    return PairedTest(float(np.median(diff)), p, int(a.size), better)
