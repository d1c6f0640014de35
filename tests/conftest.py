"""Shared fixtures: seeded random states of the PUMA 600; one ``amfc-pin reproduce`` per session; one
``tune`` and one ``evaluate`` per session, each on one worker and on two at once, read by the tests of what they
write and compared between the two.

The signal campaigns (tests/test_signals.py, tests/test_quiet_signals.py) send signals at seeded moments
to real processes; their worth is in the number of trials. ``pytest`` runs a small campaign of each, which
still covers every kind of signal at every kind of moment; ``AMFC_PIN_SIGNAL_TRIALS=full`` runs the full
ones (``.ci/run`` does, as a step of its own): the :func:`signal_campaign` fixture.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import tempfile
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

from amfc_pin.control.linalg import CACHE_ENV
from amfc_pin.study.executor import available_cores

from cli_helpers import CliRun, cli, run_cli

SEED = 20260612  # fixed seed for every random state in the tests (documented in the README)
SIGNAL_TRIALS = "AMFC_PIN_SIGNAL_TRIALS"  # "full": the full signal campaigns; unset or "small": the small ones
CAMPAIGNS = ("small", "full")
XDIST_ENV = ("PYTEST_XDIST_WORKER", "PYTEST_XDIST_WORKER_COUNT", "PYTEST_XDIST_TESTRUNUID")  # set in its workers


def _campaign() -> str:
    return os.environ.get(SIGNAL_TRIALS) or "small"


_KEPT: list[str] = []  # the folder of kept linear-algebra results this session made, if it made one


def pytest_configure(config: pytest.Config) -> None:
    if _campaign() not in CAMPAIGNS:
        raise pytest.UsageError(f"{SIGNAL_TRIALS}={_campaign()!r}: accepted: {', '.join(CAMPAIGNS)} (or unset)")
    if CACHE_ENV not in os.environ:  # the session's own, for every process it starts: the user's cache is not touched
        _KEPT.append(tempfile.mkdtemp(prefix="amfc-pin-kept-"))
        os.environ[CACHE_ENV] = _KEPT[0]
    for name in XDIST_ENV:  # the processes the tests start see a user's environment (pytest-benchmark reads these)
        os.environ.pop(name, None)


def pytest_unconfigure(config: pytest.Config) -> None:
    for folder in _KEPT:
        shutil.rmtree(folder, ignore_errors=True)


SESSION_STUDIES = ("reproduced", "tuned", "evaluated")  # the session fixtures that run a whole study


def pytest_xdist_auto_num_workers(config: pytest.Config) -> int:
    """``-n auto``: one worker per core this process may run on (its CPU affinity, as the executor counts them)."""
    return available_cores()


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """Under pytest-xdist (``--dist loadgroup``), the groups its workers are given whole.

    A test file is one group, so each module fixture is made once, and the files whose tests read one
    session study are one group with it, so each study runs once.
    """
    owner: dict[str, str] = {}

    def root(node: str) -> str:
        while owner.setdefault(node, node) != node:
            node = owner[node]
        return node

    files = [item.nodeid.split("::", 1)[0] for item in items]
    for item, file in zip(items, files, strict=True):
        for study in SESSION_STUDIES:
            if study in getattr(item, "fixturenames", ()):
                owner[root(f"study:{study}")] = root(file)
    studies = {root(f"study:{study}"): study for study in reversed(SESSION_STUDIES) if f"study:{study}" in owner}
    for item, file in zip(items, files, strict=True):
        group = root(file)
        item.add_marker(pytest.mark.xdist_group(f"study-{studies[group]}" if group in studies else group))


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
    """``amfc-pin reproduce --out results`` run once, in this process (its cluster started from it): its folder
    and its stdout.

    The reports are the same bytes from a fresh console script (tests/test_robustness.py); ``.ci/run`` runs the
    console script's own reproduce from another folder.
    """
    folder = tmp_path_factory.mktemp("reproduce")
    proc = run_cli("reproduce", "--out", "results", "--quiet", cwd=folder)
    assert proc.returncode == 0, proc.stderr
    assert proc.stderr == ""  # --quiet: no progress lines
    return folder / "results", proc.stdout


@dataclass(frozen=True)
class Study:
    """A study run once per session on one worker, in this process (no cluster), and on a LocalCluster of 2.

    The two run at once: the cluster's, as the console script, in a thread of its own while this process runs
    the one-worker study.

    Attributes:
        args: The command line, without ``--workers`` and ``--out``.
        folder: The folder they ran in; the outputs are in ``one/`` and ``two/``.
        run: The run on one worker: exit code, stdout, stderr.
        two: The run on two workers.
    """

    args: tuple[str, ...]
    folder: Path
    run: CliRun
    two: subprocess.CompletedProcess[str]


# tune: the AMFC (4 gains: 12 designs a generation) and PD + gravity (2 gains: 10), 13 designs each, so that
# both go on into a second generation and stop inside it.
TUNE_ARGS = ("tune", "--controller", "amfc,pd-gravity", "--budget", "13", "--quiet")
EVALUATE_ARGS = ("evaluate", "--controllers", "amfc", "--drives", "ideal", "--quiet")


def _study(tmp_path_factory: pytest.TempPathFactory, args: tuple[str, ...], codes: tuple[int, ...]) -> Study:
    if available_cores() < 2:  # --workers 2 would run in-process, and the two runs would be one computation twice
        pytest.skip("one core: the two-worker run would start no cluster")
    folder = tmp_path_factory.mktemp(args[0])
    with ThreadPoolExecutor(1) as pool:
        two = pool.submit(cli, *args, "--workers", "2", "--out", "two", cwd=folder, timeout=600)
        run = run_cli(*args, "--workers", "1", "--out", "one", cwd=folder)
        assert run.returncode in codes, run.stderr
        return Study(args, folder, run, two.result())


@pytest.fixture(scope="session")
def tuned(tmp_path_factory: pytest.TempPathFactory) -> Study:
    """:data:`TUNE_ARGS` (tests/test_tune.py compares one worker's with two's, tests/test_fairness.py reads it)."""
    return _study(tmp_path_factory, TUNE_ARGS, (0,))


@pytest.fixture(scope="session")
def evaluated(tmp_path_factory: pytest.TempPathFactory) -> Study:
    """:data:`EVALUATE_ARGS` (tests/test_executor.py compares one worker's with two's, test_fairness.py reads it)."""
    return _study(tmp_path_factory, EVALUATE_ARGS, (0, 3))
