"""Shared fixtures: seeded random states of the PUMA 600; one real ``amfc-pin reproduce`` per session.

The signal campaigns (tests/test_signals.py, tests/test_quiet_signals.py) send signals at seeded moments
to real processes; their worth is in the number of trials. ``pytest`` runs a small campaign of each, which
still covers every kind of signal at every kind of moment; ``AMFC_PIN_SIGNAL_TRIALS=full`` runs the full
ones (``.ci/run`` does, as a step of its own): the :func:`signal_campaign` fixture.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

from cli_helpers import cli

SEED = 20260612  # fixed seed for every random state in the tests (documented in the README)
SIGNAL_TRIALS = "AMFC_PIN_SIGNAL_TRIALS"  # "full": the full signal campaigns; unset or "small": the small ones
CAMPAIGNS = ("small", "full")


def _campaign() -> str:
    return os.environ.get(SIGNAL_TRIALS) or "small"


def pytest_configure(config: pytest.Config) -> None:
    if _campaign() not in CAMPAIGNS:
        raise pytest.UsageError(f"{SIGNAL_TRIALS}={_campaign()!r}: accepted: {', '.join(CAMPAIGNS)} (or unset)")


def pytest_report_header(config: pytest.Config) -> str:
    other = f"; {SIGNAL_TRIALS}=full runs the full ones" if _campaign() == "small" else ""
    return f"signal campaigns: {_campaign()}{other}"


@pytest.fixture(scope="session")
def signal_campaign() -> str:
    """``"small"`` (the default) or ``"full"`` (``AMFC_PIN_SIGNAL_TRIALS=full``): which signal campaigns run."""
    return _campaign()


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(SEED)


@pytest.fixture(scope="session")
def reproduced(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, str]:
    """``amfc-pin reproduce --out results`` run once: its folder and its stdout."""
    folder = tmp_path_factory.mktemp("reproduce")
    proc = cli("reproduce", "--out", "results", "--quiet", cwd=folder)
    assert proc.returncode == 0, proc.stderr
    assert proc.stderr == ""  # --quiet: no progress lines
    return folder / "results", proc.stdout


@pytest.fixture(scope="session")
def reproduced_tracking(reproduced: tuple[Path, str]) -> Path:
    """The tracking.csv that reproduce wrote."""
    return reproduced[0] / "tracking.csv"
