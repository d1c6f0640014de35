"""Wall time: each controller's step timed by pytest-benchmark, and the ``bench`` report."""
