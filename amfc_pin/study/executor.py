"""One executor for every batch: pure calls, chunked, run in-process, on a LocalCluster or on a Dask scheduler.

Item ``i`` of a batch is run id ``i``; results come back in run-id order whatever the worker count, so
outputs are byte-identical for any ``--workers``. Where a batch runs, and what a sick cluster does, is
docs/reliability.md's "cluster fault model".
"""

from __future__ import annotations

import contextlib
import logging
import math
import os
import re
import signal
import socket
import threading
import time
import warnings
from collections.abc import Callable, Sequence
from typing import Any, TypeVar

from .. import signals
from ..errors import AmfcPinError

T = TypeVar("T")
R = TypeVar("R")

SMALL_BATCH = 8  # [runs] a batch with fewer runs runs in-process: a cluster's start (~0.5 s) would cost more
SMALL_WORK_SAMPLES = 200_000  # [samples] with no --workers given, a batch of fewer samples in all runs in-process:
# a second worker saves half of one core's work and a local cluster of 2 costs ~0.22-0.26 s to start, load the code
# and close, while one core runs 430,000-640,000 samples/s: break-even near 200,000-330,000 samples, this bound its
# low end (benchmarks/test_sweep.py's mixed-90 sweep with runs of 2, 3 and 4.4 s, timed in-process and on a new
# cluster, medians of five rounds each, this machine, 2026-12-25: at 270,000 samples the cluster won, 0.57 s to 0.62 s)
MAX_CHUNK = 50  # [runs] per task: ~0.2-2 s of work, a fine-grained progress line and resume; each task costs the
# scheduler's process ~3 ms of CPU here, which on 2 cores the workers lose (the 1620-run robustness sweep on 2 workers:
# 5.2 s a round in 33 tasks against 5.5 s in 65, medians of 4 rounds paired)
CHUNKS_PER_WORKER = 4  # tasks per worker in a batch, at least: balances uneven runs at ~1 ms of scheduling each
HANDSHAKE_TIMEOUT_S = 10.0  # [s] a scheduler's TCP connect and first handshake bytes
DEFAULT_WORKER_TIMEOUT_S = 30.0  # [s] without a live worker before a batch stops (--worker-timeout)
POLL_S = 0.5  # [s] between liveness checks while a batch waits for its chunks
FETCH_TIMEOUT_S = 2.0  # [s] to fetch a finished chunk's result before looking again
STATUS_POLL_S = 0.01  # [s] between looks at the chunks' states
CLOSE_TIMEOUT_S = 3.0  # [s] for the client and the local cluster to close
WATCHDOG_PERIOD_S = 0.5  # [s] between a local worker's checks that its parent is alive
ADDRESS_FORM = "tcp://HOST:PORT (e.g. tcp://127.0.0.1:8786)"
_ADDRESS = re.compile(r"tcp://(?P<host>\[[0-9A-Fa-f:.]+\]|[A-Za-z0-9._-]+):(?P<port>[0-9]{1,5})")

ProgressFn = Callable[[int, int, Any], None]
ChunkFn = Callable[[list[int], list[Any]], None]


class _NotYet(Exception):
    """A finished chunk whose result could not be fetched yet."""


class ClusterError(AmfcPinError):
    """A batch could not finish on its cluster: no scheduler, no live worker, or the scheduler lost."""


def parse_address(text: str) -> str:
    """A Dask scheduler address, checked: ``tcp://HOST:PORT`` with a port 1 … 65535.

    Raises:
        AmfcPinError: for any other text, naming the accepted form.
    """
    match = _ADDRESS.fullmatch(text) if isinstance(text, str) else None
    if match is None or not 1 <= int(match["port"]) <= 65535:
        raise AmfcPinError(f"--scheduler takes {ADDRESS_FORM}, got {text!r}")
    return text


def available_cores() -> int:
    """Cores this process may run on."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):  # pragma: no cover - not Linux
        return max(1, os.cpu_count() or 1)


def start_method() -> str:
    """How a local worker starts: ``fork`` where the platform has it (with the parent's code), else ``spawn``."""
    import multiprocessing

    return "fork" if "fork" in multiprocessing.get_all_start_methods() else "spawn"


def chunks(count: int, workers: int) -> list[range]:
    """Run ids 0 … count-1 in chunks of ``ceil(count / (CHUNKS_PER_WORKER × workers))``, :data:`MAX_CHUNK` at most."""
    size = max(1, min(MAX_CHUNK, math.ceil(count / (CHUNKS_PER_WORKER * max(1, workers)))))
    return [range(i, min(i + size, count)) for i in range(0, count, size)]


def run_chunk(fn: Callable[[T], R], items: Sequence[T]) -> list[R]:
    """The results of one chunk (a task on a worker)."""
    return [fn(item) for item in items]


def _probe(address: str, timeout: float) -> None:
    """Connect to ``address`` and read the first bytes of its handshake, within ``timeout`` [s].

    A Dask scheduler writes its handshake as soon as it accepts a connection. A port that accepts
    and never answers would make ``distributed.Client`` wait forever.
    """
    match = _ADDRESS.fullmatch(address)
    assert match is not None
    host, port = match["host"].strip("[]"), int(match["port"])
    try:
        with socket.create_connection((host, port), timeout=timeout) as sock:
            sock.settimeout(timeout)
            if not sock.recv(8):
                raise ClusterError(f"the Dask scheduler at {address} closed the connection during the handshake")
    except TimeoutError:
        raise ClusterError(f"the Dask scheduler at {address} did not answer within {timeout:g} s") from None
    except OSError as exc:
        raise ClusterError(f"cannot reach the Dask scheduler at {address}: {exc.strerror or exc}") from None


def dask_setup(worker: Any = None) -> None:
    """Preload of a local worker process: end with its parent, leave signals to the parent.

    A daemon thread polls ``os.getppid()``: once the parent is gone (even killed by SIGKILL) the
    worker leaves at once. Ctrl-C, sent to the whole process group, is the parent's to handle;
    SIGTERM ends the worker without the traceback of a half-closed connection.
    """
    parent = os.getppid()

    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(WATCHDOG_PERIOD_S)
        os._exit(1)

    threading.Thread(target=watch, name="amfc-pin parent watchdog", daemon=True).start()
    with contextlib.suppress(ValueError):  # not the main thread: the signals stay as they are
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        signal.signal(signal.SIGTERM, lambda signum, frame: os._exit(143))


class Executor:
    """Runs batches of pure calls (see the module); a context manager that closes every cluster and socket.

    Args:
        workers: Worker processes asked for; 1 runs every batch in this process. A local cluster
            has ``min(cores, workers)``.
        scheduler: A checked address (:func:`parse_address`) of an existing Dask scheduler, or None.
        worker_timeout: Seconds without a live worker before a batch stops [s].
        automatic: ``workers`` is a default, not asked for (the CLI without ``--workers``): a batch of
            less work than :data:`SMALL_WORK_SAMPLES` then runs in this process too.
    """

    def __init__(self, workers: int = 1, scheduler: str | None = None,
                 worker_timeout: float = DEFAULT_WORKER_TIMEOUT_S, automatic: bool = False) -> None:  # fmt: skip
        if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
            raise AmfcPinError(f"--workers takes a whole number ≥ 1, got {workers!r}")
        if not (isinstance(worker_timeout, (int, float)) and math.isfinite(worker_timeout) and worker_timeout > 0):
            raise AmfcPinError(f"--worker-timeout takes a number of seconds > 0, got {worker_timeout!r}")
        self.scheduler = None if scheduler is None else parse_address(scheduler)
        self.requested = workers
        self.automatic = bool(automatic)
        self.worker_timeout = float(worker_timeout)
        self._client: Any = None
        self._cluster: Any = None
        self._log_levels: dict[logging.Logger, int] | None = None
        self._config: Any = None
        self.used = 1
        """Workers the last batch ran on (1 in-process)."""

    # ---------------------------------------------------------------------------------- lifetime
    def open(self) -> Executor:
        """Connect to ``scheduler`` now (the handshake, then a live worker), before any output is made.

        Without a scheduler this does nothing: a local cluster starts with the first batch that needs it.

        Raises:
            ClusterError: no handshake within :data:`HANDSHAKE_TIMEOUT_S`, or no live worker within
                ``worker_timeout``.
        """
        if self.scheduler is not None and self._client is None:
            _probe(self.scheduler, HANDSHAKE_TIMEOUT_S)
            from dask.distributed import Client

            self._silence()
            try:
                self._client = Client(self.scheduler, timeout=f"{HANDSHAKE_TIMEOUT_S}s", set_as_default=False)
            except (OSError, TimeoutError) as exc:
                raise ClusterError(f"cannot connect to the Dask scheduler at {self.scheduler}: {exc}") from None
            self._wait_for_a_worker()
        return self

    def _wait_for_a_worker(self) -> None:
        end = time.monotonic() + self.worker_timeout
        while self._live_workers() == 0:
            if time.monotonic() >= end:
                self.close()
                raise ClusterError(f"the Dask scheduler at {self.scheduler} has had no live worker for"
                                   f" {self.worker_timeout:g} s (--worker-timeout)")  # fmt: skip
            signals.check()
            time.sleep(POLL_S)

    def _live_workers(self) -> int:
        """Workers the scheduler knows now; raises ClusterError if the scheduler is gone."""
        client = self._client
        try:
            if client.status not in ("running", "connecting", "newly-created"):
                raise OSError(client.status)
            return len(client.sync(client.scheduler.ncores, callback_timeout=self.worker_timeout))
        except (OSError, TimeoutError) as exc:
            raise ClusterError(f"lost the Dask scheduler {self._where()} ({exc or type(exc).__name__})") from None

    def _where(self) -> str:
        return f"at {self.scheduler}" if self.scheduler else "of the local cluster"

    def _local_client(self) -> Any:
        """The client of the local cluster, started now if it is not running."""
        if self._client is None:
            import dask
            from dask.distributed import Client, LocalCluster

            self._silence()
            method = start_method()
            # Python ≥ 3.12 warns at every fork of a process with threads; Dask's own thread is idle then.
            warnings.filterwarnings(
                "ignore", message=r".*use of fork\(\) may lead to deadlocks", category=DeprecationWarning
            )
            n = min(available_cores(), self.requested)
            # Kept for the cluster's life: a worker the nanny restarts is started the same way. No
            # statistical profiler (it samples every task's stack every 10 ms, for a dashboard nobody sees).
            self._config = dask.config.set({"distributed.worker.multiprocessing-method": method,
                                            "distributed.scheduler.allowed-failures": 3,
                                            "distributed.worker.profile.enabled": False})  # fmt: skip
            try:
                # dashboard_address=None alone still serves the scheduler's HTTP routes on 8787
                # (and warns when a neighbour holds it): no dashboard, a free port on loopback.
                self._cluster = LocalCluster(
                    n_workers=n,
                    threads_per_worker=1,
                    processes=True,
                    host="127.0.0.1",
                    scheduler_port=0,
                    dashboard_address=None,
                    worker_dashboard_address=None,
                    silence_logs=logging.CRITICAL,
                    scheduler_kwargs={"dashboard": False, "dashboard_address": "127.0.0.1:0"},
                    preload=[__name__],
                )
                self._client = Client(self._cluster, set_as_default=False)
            except Exception as exc:  # no fork, no free port, a worker that cannot start
                self.close()
                raise ClusterError(f"cannot start a local Dask cluster of {n} workers: {exc}") from None
        return self._client

    def _silence(self) -> None:
        """Dask's own log lines stay off stderr while a client runs: a failure is this module's one line."""
        if self._log_levels is None:
            # and asyncio's: a fetch given up on leaves a task whose end nobody awaits
            names = [
                "asyncio",
                "distributed",
                *(n for n in logging.root.manager.loggerDict if n.startswith("distributed.")),
            ]
            loggers = [logging.getLogger(name) for name in names]
            self._log_levels = {logger: logger.level for logger in loggers}
            for logger in loggers:
                logger.setLevel(logging.CRITICAL + 1)

    def close(self) -> None:
        """Close the client and the local cluster (each within :data:`CLOSE_TIMEOUT_S`)."""
        client, cluster = self._client, self._cluster
        self._client = self._cluster = None
        if client is not None:
            with contextlib.suppress(Exception):
                client.close(timeout=CLOSE_TIMEOUT_S)
        if cluster is not None:
            with contextlib.suppress(Exception):
                cluster.close(timeout=CLOSE_TIMEOUT_S)
        if self._config is not None:
            self._config.__exit__(None, None, None)
            self._config = None
        for logger, level in (self._log_levels or {}).items():
            logger.setLevel(level)
        self._log_levels = None

    def __enter__(self) -> Executor:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # ------------------------------------------------------------------------------------ batches
    def in_process(self, count: int, samples: int | None = None) -> bool:
        """Whether a batch of ``count`` runs (``samples`` sampling periods in all, if known) runs in this process."""
        if self.scheduler is not None:
            return False
        small = self.automatic and samples is not None and samples < SMALL_WORK_SAMPLES
        return self.requested <= 1 or count < SMALL_BATCH or available_cores() == 1 or small

    def map(
        self,
        fn: Callable[[T], R],
        items: Sequence[T],
        progress: ProgressFn | None = None,
        on_chunk: ChunkFn | None = None,
        keep: bool = True,
        samples: int | None = None,
    ) -> list[R]:
        """``[fn(item) for item in items]``, in that order, run where the executor runs batches.

        Args:
            fn: A picklable function of one item (a module-level function or a ``functools.partial``).
            items: The per-run arguments; item ``i`` is run id ``i``.
            progress: ``progress(i, total, item)``: in-process as run ``i`` (0-based) starts, on a
                cluster once ``i + 1`` runs are done.
            on_chunk: ``on_chunk(run_ids, results)`` in this process as each chunk completes (in
                completion order), e.g. to write it at once.
            keep: Keep the results and return them; False returns ``[]`` (``on_chunk`` has had them),
                so a long batch's memory stays that of a few chunks.
            samples: The batch's work, its runs' sampling periods in all (:meth:`in_process`); None if unknown.

        Raises:
            ClusterError: no live worker for ``worker_timeout`` s, or the scheduler lost.
            AmfcPinError: what a run raised (the first in completion order).
        """
        items = list(items)
        if not items:
            return []
        if self.in_process(len(items), samples):
            self.used = 1
            return self._map_here(fn, items, progress, on_chunk, keep)
        client = self.open()._client if self.scheduler else self._local_client()
        return self._map_on(client, fn, items, progress, on_chunk, keep)

    def _map_here(self, fn: Callable[[T], R], items: list[T], progress: ProgressFn | None,
                  on_chunk: ChunkFn | None, keep: bool) -> list[R]:  # fmt: skip
        results: list[R] = []
        for chunk in chunks(len(items), 1):
            mine = []
            for i in chunk:
                signals.check()  # a safe point: a signal swallowed by a library ends the batch here
                if progress is not None:
                    progress(i, len(items), items[i])
                mine.append(fn(items[i]))
            if keep:
                results.extend(mine)
            if on_chunk is not None:
                on_chunk(list(chunk), mine)
        return results

    def _map_on(self, client: Any, fn: Callable[[T], R], items: list[T], progress: ProgressFn | None,
                on_chunk: ChunkFn | None, keep: bool) -> list[R]:  # fmt: skip
        self.used = max(1, self._live_workers())
        parts = chunks(len(items), self.used)
        futures = [client.submit(run_chunk, fn, [items[i] for i in chunk], pure=False, retries=0) for chunk in parts]
        results: list[list[R] | None] = [None] * len(parts)
        pending = dict(enumerate(futures))
        done_runs, idle_since, checked = 0, None, time.monotonic()
        try:
            while pending:
                signals.check()
                # "lost" (its worker died) waits, as "pending", for the scheduler to run it again
                finished = [k for k, future in pending.items() if future.status in ("finished", "error", "cancelled")]
                fetched = False
                for k in finished:
                    future = pending[k]
                    try:
                        chunk = self._result(future)
                    except _NotYet:  # its worker died with the result: the scheduler runs it again
                        continue
                    del pending[k]
                    fetched = True
                    future.release()
                    done_runs += len(parts[k])
                    if keep:
                        results[k] = chunk
                    if on_chunk is not None:
                        on_chunk(list(parts[k]), chunk)
                    if progress is not None:
                        progress(done_runs - 1, len(items), items[parts[k][-1]])
                if fetched:
                    idle_since = None
                    continue
                time.sleep(STATUS_POLL_S)
                if time.monotonic() - checked < POLL_S:
                    continue
                checked = time.monotonic()
                if self._live_workers():
                    idle_since = None
                elif idle_since is None:
                    idle_since = checked
                elif checked - idle_since >= self.worker_timeout:
                    raise ClusterError(f"no live Dask worker {self._where()} for {self.worker_timeout:g} s"
                                       f" (--worker-timeout); {done_runs} of {len(items)} runs done")  # fmt: skip
        except ClusterError:
            raise
        except BaseException:  # a run's error, a signal: the other chunks are dropped
            with contextlib.suppress(Exception):
                client.cancel(list(pending.values()), reason="amfc-pin stopped the batch")
            raise
        return [r for chunk in results for r in (chunk or [])]

    def _result(self, future: Any) -> Any:
        """A finished chunk's results; a run's own error as it is, a cluster's as ClusterError."""
        from dask.distributed import CancelledError

        try:
            return future.result(timeout=FETCH_TIMEOUT_S)
        except TimeoutError:
            raise _NotYet from None
        except CancelledError:
            raise ClusterError(f"lost the Dask scheduler {self._where()}: its tasks were cancelled") from None
        except AmfcPinError:
            raise
        except OSError as exc:
            raise ClusterError(f"lost the Dask scheduler {self._where()} ({exc or type(exc).__name__})") from None
        except Exception as exc:
            if type(exc).__name__ == "KilledWorker":
                raise ClusterError(f"a chunk killed every worker it ran on {self._where()}: {exc}") from None
            raise


__all__ = [
    "ADDRESS_FORM",
    "DEFAULT_WORKER_TIMEOUT_S",
    "HANDSHAKE_TIMEOUT_S",
    "SMALL_BATCH",
    "ClusterError",
    "Executor",
    "available_cores",
    "chunks",
    "parse_address",
    "run_chunk",
    "start_method",
]
