"""The executor: run-id order, chunking, in-process for small jobs, and the same results on a local cluster."""

from __future__ import annotations

import csv
import functools
import math
import os
from typing import TYPE_CHECKING

import pytest

from amfc_pin.errors import AmfcPinError
from amfc_pin.study import executor
from amfc_pin.study.executor import SMALL_BATCH, ClusterError, Executor, chunks, parse_address
from amfc_pin.study.sweep import estimated_samples, parse

import inprocess

if TYPE_CHECKING:
    from pathlib import Path

    from conftest import Study


def _square_and_pid(x: int) -> tuple[int, int]:
    return x * x, os.getpid()


def _fails_at(bad: int, x: int) -> int:
    if x == bad:
        raise AmfcPinError(f"run {x} is refused")
    return x


@pytest.mark.parametrize(("count", "workers"), [(1, 1), (7, 1), (100, 1), (100, 2), (1000, 2), (33, 8)])
def test_chunks_cover_every_run_id_once_in_order(count: int, workers: int) -> None:
    parts = chunks(count, workers)
    assert [i for part in parts for i in part] == list(range(count))
    # at most MAX_CHUNK runs, and small enough for about CHUNKS_PER_WORKER chunks per worker
    assert max(len(p) for p in parts) == min(
        executor.MAX_CHUNK, math.ceil(count / (executor.CHUNKS_PER_WORKER * workers))
    )


@pytest.mark.parametrize("address", ["tcp://127.0.0.1:8786", "tcp://scheduler.lab-2.example:1", "tcp://[::1]:65535"])
def test_an_address_of_the_form_tcp_host_port_is_accepted(address: str) -> None:
    assert parse_address(address) == address


def test_a_small_job_or_one_worker_runs_in_this_process_without_a_cluster() -> None:
    calls: list[tuple[int, int]] = []
    chunked: list[list[int]] = []
    with Executor(2) as ex:
        results = ex.map(_square_and_pid, list(range(SMALL_BATCH - 1)), lambda i, n, item: calls.append((i, n)),
                         lambda ids, rs: chunked.append(ids))  # fmt: skip
        assert ex._cluster is None and ex._client is None  # no cluster was started
    assert results == [(x * x, os.getpid()) for x in range(SMALL_BATCH - 1)]
    assert calls == [(i, SMALL_BATCH - 1) for i in range(SMALL_BATCH - 1)]  # as each run starts
    assert [i for ids in chunked for i in ids] == list(range(SMALL_BATCH - 1))
    with Executor(1) as ex:
        assert ex.map(_square_and_pid, list(range(40)))[-1] == (39 * 39, os.getpid())
        assert ex._cluster is None and ex.used == 1


def test_a_runs_error_stops_the_batch_as_it_is() -> None:
    with Executor(1) as ex, pytest.raises(AmfcPinError, match="run 3 is refused"):
        ex.map(functools.partial(_fails_at, 3), list(range(10)))


@pytest.mark.parametrize(("workers", "timeout"), [(0, 30.0), (True, 30.0), (1, 0.0), (1, float("inf"))])
def test_bad_settings_are_refused(workers: int, timeout: float) -> None:
    with pytest.raises(AmfcPinError):
        Executor(workers, worker_timeout=timeout)


def test_a_refused_connection_is_one_cluster_error() -> None:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]  # bound, never listening: the connection is refused
        with pytest.raises(ClusterError, match="cannot reach the Dask scheduler"):
            Executor(1, f"tcp://127.0.0.1:{port}").open()


def test_a_local_cluster_gives_the_in_process_results_in_run_id_order() -> None:
    items = list(range(60))
    done: list[int] = []
    with Executor(2) as ex:
        results = ex.map(_square_and_pid, items, on_chunk=lambda ids, rs: done.extend(ids))
        assert ex.used == min(2, executor.available_cores())
        with pytest.raises(AmfcPinError, match="run 37 is refused"):  # a run's error on a worker, as it is
            ex.map(functools.partial(_fails_at, 37), items)
        assert ex.map(_square_and_pid, items, keep=False) == []
    assert [r for r, _ in results] == [x * x for x in items]
    assert sorted(done) == items
    if executor.available_cores() > 1:
        assert os.getpid() not in {pid for _, pid in results}  # ran on the workers


def test_without_workers_asked_for_a_batch_of_little_work_runs_here(monkeypatch: pytest.MonkeyPatch) -> None:
    """The default (no --workers) weighs the work; a worker count asked for is what runs."""
    monkeypatch.setattr(executor, "available_cores", lambda: 2)
    small, big = executor.SMALL_WORK_SAMPLES - 1, executor.SMALL_WORK_SAMPLES
    automatic = Executor(2, automatic=True)
    assert automatic.in_process(100, small) and not automatic.in_process(100, big)
    assert not automatic.in_process(100, None)  # unknown work: the cluster
    assert not Executor(2).in_process(100, small)  # --workers 2 asked for
    assert Executor(2, automatic=True).in_process(SMALL_BATCH - 1, big)  # too few runs, whatever their work


def test_a_small_sweep_on_the_default_runs_in_process_and_counts_its_samples(tmp_path: Path) -> None:
    payloads = ", ".join(f"{kg:.1f}" for kg in range(9))
    text = f'[fixed]\ncommand = "step"\nduration = 0.2\n[axes]\npayload = [{payloads}]\n'
    spec = parse(text)
    assert estimated_samples(spec, spec.run_ids()) == 9 * 200  # nine 0.2-s runs at Ts = 1 ms
    assert estimated_samples(spec, []) == 0
    (tmp_path / "s.toml").write_text(text)
    done = inprocess.run("sweep", "s.toml", "--out", "out", "--quiet", cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    assert "on 1 worker(s)" in done.stdout  # 1,800 samples: no cluster started for them


@pytest.mark.slow
def test_evaluate_writes_the_same_bytes_on_1_and_2_workers(evaluated: Study) -> None:
    # The session's evaluate on one worker (conftest.py: in this process, no cluster) and the same on a
    # LocalCluster of 2, from the console script. (tune's: tests/test_tune.py.)
    two = evaluated.two
    assert two.returncode == evaluated.run.returncode, two.stderr
    for name in ("evaluation.csv", "summary.csv", "paired.csv"):
        assert (evaluated.folder / "one" / name).read_bytes() == (evaluated.folder / "two" / name).read_bytes(), name
    with (evaluated.folder / "one" / "evaluation.csv").open(newline="") as handle:
        assert {row["engine"] for row in csv.DictReader(handle)} == {"compiled"}
