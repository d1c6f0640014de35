"""Reproducers of docs/reliability.md's promises that no other test file turns into a check.

- ``tune --workers 1`` killed by SIGKILL leaves no process behind (``--workers 2`` is checked with the
  cluster faults).
- A local cluster started in this process, while another program holds port 8787 (a neighbour's
  dashboard), starts, runs and closes without a warning (warnings are errors here).
"""

from __future__ import annotations

import contextlib
import os
import signal
import socket
import subprocess
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

from amfc_pin.study import executor
from amfc_pin.study.executor import Executor

from cli_helpers import amfc_pin_executable, session_members

SURVIVOR_WAIT = 5.0  # [s] for every process of the run to end after its main process was killed


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="reads /proc")
def test_no_process_of_tune_on_one_worker_survives_a_sigkill(tmp_path: Path) -> None:
    command = [*amfc_pin_executable(), "tune", "--controller", "amfc", "--budget", "30", "--workers", "1",
               "--quiet", "--out", "out"]  # fmt: skip
    proc = subprocess.Popen(command, cwd=tmp_path, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            start_new_session=True)  # fmt: skip
    try:
        end = time.monotonic() + 120
        while not (tmp_path / "out").exists():  # the first design is under way
            assert proc.poll() is None, "tune ended before it was killed"
            assert time.monotonic() < end, "no output folder after 120 s"
            time.sleep(0.05)
        time.sleep(0.5)
        assert proc.poll() is None, "tune ended before it was killed"
    finally:
        proc.kill()
        proc.wait(timeout=30)
    end = time.monotonic() + SURVIVOR_WAIT
    while session_members(proc.pid) and time.monotonic() < end:
        time.sleep(0.1)
    survivors = session_members(proc.pid)
    for pid in survivors:
        os.kill(pid, signal.SIGKILL)
    assert not survivors, f"processes alive {SURVIVOR_WAIT:g} s after the SIGKILL: {survivors}"


@contextlib.contextmanager
def port_8787_held() -> Iterator[None]:
    """Hold 127.0.0.1:8787 for the block (or leave it to whoever holds it already)."""
    with socket.socket() as holder:
        with contextlib.suppress(OSError):  # held already, by a neighbour
            holder.bind(("127.0.0.1", 8787))
            holder.listen()
        yield


def _double(x: int) -> int:
    return 2 * x


@pytest.mark.skipif(executor.available_cores() < 2, reason="one core: the batch runs in this process")
def test_a_local_cluster_beside_a_neighbour_on_port_8787_runs_without_a_warning() -> None:
    items = list(range(40))
    with port_8787_held():
        with socket.socket() as probe, pytest.raises(OSError):
            probe.bind(("127.0.0.1", 8787))
        with Executor(2) as ex:
            results = ex.map(_double, items)
            assert ex.used == 2
    assert results == [2 * x for x in items]
