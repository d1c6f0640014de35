"""Shared fixtures: seeded random states of the PUMA 600; one real ``amfc-pin reproduce`` per session."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from cli_helpers import cli

SEED = 20260612  # fixed seed for every random state in the tests (documented in the README)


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
