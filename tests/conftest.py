"""Shared fixtures: seeded random states of the PUMA 600."""

from __future__ import annotations

import numpy as np
import pytest

SEED = 20260612  # fixed seed for every random state in the tests (documented in the README)


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(SEED)
