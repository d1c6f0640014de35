"""Shared helpers of the benchmarks: robots loaded once, their operation counts, pedantic runs that count calls.

Run them with ``amfc-pin bench`` (one run, CSV report) or, from a checkout, with pytest-benchmark's own options:
``pytest benchmarks/``, ``pytest benchmarks/ --benchmark-autosave``, ``--benchmark-compare``,
``--benchmark-json=FILE``. ``benchmarks/pytest.ini`` makes this folder its own pytest root, so the
project's ``--benchmark-disable`` (for ``tests/``) does not apply here. With ``--benchmark-disable``
each benchmark calls its target once and still checks the result, a quick smoke test. ``--commands`` (what
``amfc-pin bench --commands`` passes) also times the long ones: the whole ``tune`` and ``evaluate`` commands
and the 1620-run robustness sweep.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from typing import Any

import pytest

from amfc_pin.opcount.count import count_robot
from amfc_pin.plant.arms import Robot, load_robot


@pytest.fixture(scope="session")
def robot() -> Callable[[str], Robot]:
    """``robot(name)``: the robot ``name``, loaded once per benchmark session."""
    return functools.cache(load_robot)


@pytest.fixture(scope="session")
def op_counts(robot: Callable[[str], Robot]) -> Callable[[str], dict[str, dict[str, int]]]:
    """``op_counts(name)[controller]``: the step's counted multiplications and additions (Table IV)."""

    @functools.cache
    def counts(name: str) -> dict[str, dict[str, int]]:
        return {
            row.controller: {"multiplications": row.ops.multiplications, "additions": row.ops.additions}
            for row in count_robot(robot(name))
        }

    return counts


@pytest.fixture
def counted_pedantic(benchmark: Any) -> Callable[..., tuple[Any, int]]:
    """``counted_pedantic(target, rounds, warmup_rounds, iterations, **kwargs)``: see :func:`pedantic`."""
    return functools.partial(pedantic, benchmark)


def pedantic(
    benchmark: Any, target: Callable[..., Any], rounds: int, warmup_rounds: int, iterations: int, **kwargs: Any
) -> tuple[Any, int]:
    """``benchmark.pedantic(target, ...)``, and how many times ``target`` was called in all.

    The count is what a stateful step's result depends on: pytest-benchmark calls ``target``
    ``iterations`` times in each warm-up and timed round, then once more for the returned result
    when ``iterations > 1``; once only when benchmarking is disabled.
    """
    result = benchmark.pedantic(target, rounds=rounds, warmup_rounds=warmup_rounds, iterations=iterations, **kwargs)
    if benchmark.disabled:
        return result, 1
    return result, (rounds + warmup_rounds) * iterations + (1 if iterations > 1 else 0)


def pytest_addoption(parser: pytest.Parser) -> None:
    """``--commands``: also time the long ones: ``tune`` and ``evaluate``, and the robustness sweep."""
    parser.addoption("--commands", action="store_true", default=False,
                     help="also time tune, evaluate and the robustness sweep (about four minutes)")  # fmt: skip


@pytest.fixture(scope="session")
def long_commands(request: pytest.FixtureRequest) -> bool:
    """Whether ``--commands`` was given."""
    return bool(request.config.getoption("--commands"))
