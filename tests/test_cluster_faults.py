"""A sick cluster fails in bounded time with one line; no worker outlives its parent; no fixed port.

Malformed addresses, a silent port and a scheduler without workers are checked in-process through the
CLI's entry function; the faults mid-batch run the real console script against a ``dask scheduler``
(and ``dask worker``) subprocess on port 0, or the sweep in-process on a LocalCluster of two forked
workers made in the test, one of which is killed. A test of what could hang has a ``timeout`` mark
(pytest-timeout, its SIGALRM method: the test fails and the session goes on; the thread method would
end the whole session, fixtures' subprocesses left running).
"""

from __future__ import annotations

import json
import os
import socket
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

from amfc_pin.cli.main import run_cli
from amfc_pin.study import executor

from cli_helpers import amfc_pin_executable, assert_stderr_lines, cli, descendants
from cli_helpers import run_cli as run_in_process

SPEC = """
name = "faults"
seed = 3

[fixed]
command = "step"
duration = 30.0

[axes]
controller = ["amfc", "newton-euler"]
payload = [0.0, 10.0]
noise_q = [0.0, 1e-3]
delay = [0, 1, 2, 3]
"""
# 32 30-s runs, 4 chunks of 8 on one worker (~0.4 s each here): a fault or a kill once the first part is
# written, or once the workers exist, lands with the sweep far from done, on a machine several times faster too.
DASK = Path(sys.executable).with_name("dask")


def _spec(folder: Path) -> Path:
    path = folder / "faults.toml"
    path.write_text(SPEC)
    return path


@pytest.mark.parametrize(
    "address",
    ["garbage", "", "inproc://x", "tcp://127.0.0.1", "tcp://localhost:notaport", "http://127.0.0.1:8786",
     "tls://127.0.0.1:1", "tcp://127.0.0.1:0", "tcp://127.0.0.1:65536", "tcp://:8786"],
)  # fmt: skip
def test_a_malformed_address_is_one_line_naming_the_form_before_any_output(
    address: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    spec = _spec(tmp_path)
    out = tmp_path / "out"
    assert run_cli(["sweep", str(spec), "--out", str(out), "--scheduler", address]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("amfc-pin: error:"), err
    assert "tcp://HOST:PORT" in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["faults.toml"]


@pytest.mark.parametrize("command", ["compare", "tune", "evaluate", "reproduce"])
def test_every_batch_command_takes_the_same_cluster_flags(command: str, capsys: pytest.CaptureFixture[str],
                                                          tmp_path: Path) -> None:  # fmt: skip
    out = tmp_path / "out"
    flag = ["--out", str(out / "x.csv")] if command == "compare" else ["--out", str(out)]
    assert run_cli([command, *flag, "--scheduler", "tcp://127.0.0.1"]) == 2
    assert "tcp://HOST:PORT" in capsys.readouterr().err
    assert run_cli([command, *flag, "--scheduler", "tcp://127.0.0.1:1", "--workers", "2"]) == 2
    assert "drop --workers" in capsys.readouterr().err
    assert run_cli([command, *flag, "--worker-timeout", "0"]) == 2
    assert "--worker-timeout" in capsys.readouterr().err
    assert not out.exists()


@pytest.mark.timeout(30, method="signal")  # ~1 s: the handshake timeout is set to 1 s
def test_a_port_that_accepts_but_never_answers_is_refused_within_the_handshake_timeout(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr(executor, "HANDSHAKE_TIMEOUT_S", 1.0)  # the real one is 10 s
    with socket.socket() as silent:
        silent.bind(("127.0.0.1", 0))
        silent.listen(8)  # the kernel completes the connection; nobody ever reads or writes
        port = silent.getsockname()[1]
        out = tmp_path / "out"
        code = run_cli(["sweep", str(_spec(tmp_path)), "--out", str(out), "--scheduler", f"tcp://127.0.0.1:{port}"])
    assert code == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "did not answer within 1 s" in err, err
    assert not out.exists()


@pytest.fixture
def scheduler(tmp_path: Path) -> Iterator[tuple[str, subprocess.Popen]]:
    """A ``dask scheduler`` subprocess on a free port, no dashboard, no worker: its address and process."""
    info = tmp_path / "scheduler.json"
    command = [str(DASK), "scheduler", "--scheduler-file", str(info), "--port", "0", "--host", "127.0.0.1",
               "--no-dashboard"]  # fmt: skip
    proc = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        end = time.monotonic() + 60
        while not info.exists() or not info.read_text():
            assert proc.poll() is None and time.monotonic() < end, "the scheduler did not start"
            time.sleep(0.05)
        time.sleep(0.1)  # the file is written whole, but give it a moment
        yield json.loads(info.read_text())["address"], proc
    finally:
        proc.kill()
        proc.wait(timeout=30)


def _worker(address: str) -> subprocess.Popen:
    return subprocess.Popen([str(DASK), "worker", address, "--no-nanny", "--nthreads", "1", "--no-dashboard"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)  # fmt: skip


@pytest.mark.timeout(60, method="signal")  # ~3 s: the scheduler's start, then a --worker-timeout of 1 s
def test_a_scheduler_without_workers_is_refused_after_the_worker_timeout(
    scheduler: tuple[str, subprocess.Popen], tmp_path: Path
) -> None:
    proc = run_in_process("sweep", str(_spec(tmp_path)), "--out", "out", "--scheduler", scheduler[0],
                          "--worker-timeout", "1", cwd=tmp_path)  # fmt: skip
    assert proc.returncode == 2
    (line,) = assert_stderr_lines(proc)
    assert "no live worker for 1 s" in line and "--worker-timeout" in line
    assert not (tmp_path / "out").exists()


def _wait_for_parts(parts: Path, proc: subprocess.Popen, timeout: float = 120) -> None:
    end = time.monotonic() + timeout
    while not (parts.is_dir() and any(parts.glob("part-*.csv"))):
        if proc.poll() is not None or time.monotonic() > end:
            proc.kill()
            pytest.fail(f"no part before the sweep ended: {proc.communicate()}")
        time.sleep(0.05)


@pytest.fixture(scope="module")
def whole_sweep(tmp_path_factory: pytest.TempPathFactory) -> bytes:
    """The runs.csv of :data:`SPEC` swept whole on one worker, in this process."""
    folder = tmp_path_factory.mktemp("whole")
    whole = run_in_process("sweep", str(_spec(folder)), "--out", "whole", "--workers", "1", cwd=folder)
    assert whole.returncode == 3, whole.stderr  # the AMFC diverges with a delay: reports written, exit 3
    return (folder / "whole" / "runs.csv").read_bytes()


@pytest.mark.parametrize("fault", ["worker", "scheduler"])
def test_a_lost_worker_or_scheduler_stops_the_sweep_in_one_line_and_resume_goes_on(
    fault: str, scheduler: tuple[str, subprocess.Popen], tmp_path: Path, whole_sweep: bytes
) -> None:
    address, server = scheduler
    spec = _spec(tmp_path)
    worker = _worker(address)
    try:
        command = [*amfc_pin_executable(), "sweep", str(spec), "--out", "out", "--scheduler", address,
                   "--worker-timeout", "2", "--quiet"]  # fmt: skip
        proc = subprocess.Popen(command, cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                                env=dict(os.environ, PYTHONWARNINGS="error"))  # fmt: skip
        _wait_for_parts(tmp_path / "out" / "parts", proc)
        assert spec.read_bytes() == SPEC.encode()
        if fault == "worker":
            worker.kill()
        else:
            server.kill()
        _, err = proc.communicate(timeout=60)
    finally:
        worker.kill()
        worker.wait(timeout=30)
    assert proc.returncode == 2, err
    assert "Traceback" not in err and err.count("\n") == 1, err
    assert ("no live Dask worker" if fault == "worker" else "lost the Dask scheduler") in err
    assert "--resume" in err
    kept = sorted((tmp_path / "out" / "parts").glob("part-*.csv"))
    assert kept
    done = run_in_process("sweep", str(spec), "--out", "out", "--workers", "1", "--resume", cwd=tmp_path)
    assert done.returncode == 3, done.stderr  # the AMFC diverges with a delay: reports written, exit 3
    assert f"({32 - 8 * len(kept)} run now" in done.stdout  # one worker: chunks of 8 runs
    assert (tmp_path / "out" / "runs.csv").read_bytes() == whole_sweep
    assert spec.read_bytes() == SPEC.encode()  # the spec, read by three commands, is byte-identical
    assert (tmp_path / "out" / "spec.toml").read_bytes() == SPEC.encode()


RETRY_SPEC = SPEC.replace("duration = 30.0", "duration = 2.0").replace("[0, 1, 2, 3]", "[0, 1]")  # 16 short runs


@pytest.mark.timeout(120, method="signal")  # ~3 s: the sweep in-process, then on a cluster of two forked workers
@pytest.mark.filterwarnings(r"ignore:.*use of fork\(\) may lead to deadlocks:DeprecationWarning")  # Python ≥ 3.12
def test_one_worker_lost_while_another_lives_is_retried_and_the_sweep_is_complete(tmp_path: Path) -> None:
    import collections
    import signal
    import threading

    import dask
    from dask.distributed import Client, LocalCluster

    spec = tmp_path / "retry.toml"
    spec.write_text(RETRY_SPEC)
    whole = run_in_process("sweep", str(spec), "--out", "whole", "--workers", "1", "--quiet", cwd=tmp_path)
    killed: list[int] = []
    stop = threading.Event()
    # Workers forked from this process, as amfc-pin's local cluster forks its own: they start with its imports.
    with dask.config.set({"distributed.worker.multiprocessing-method": "fork"}):
        # no dashboard and no fixed port, as amfc-pin's own (a neighbour may hold 8787: .ci/run starts one)
        cluster = LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1", scheduler_port=0,
                               dashboard_address=None, worker_dashboard_address=None,
                               scheduler_kwargs={"dashboard": False, "dashboard_address": "127.0.0.1:0"})  # fmt: skip
    try:
        client = Client(cluster, set_as_default=False)
        pids = client.run(os.getpid)  # worker address -> its process id
        assert len(pids) == 2

        def kill_the_first_busy_worker() -> None:  # mid-batch: a worker the scheduler has given a chunk
            while not stop.is_set():
                busy = [address for address, keys in client.processing().items() if keys and address in pids]
                if busy:
                    os.kill(pids[busy[0]], signal.SIGKILL)
                    killed.append(pids[busy[0]])
                    return
                time.sleep(0.002)

        killer = threading.Thread(target=kill_the_first_busy_worker, daemon=True)
        killer.start()
        swept = run_in_process("sweep", str(spec), "--out", "out", "--scheduler", cluster.scheduler_address,
                               "--quiet", cwd=tmp_path)  # fmt: skip
        stop.set()
        killer.join(timeout=30)
        client.close()
        starts = collections.Counter(key for key, _, finish, *_ in cluster.scheduler.transition_log
                                     if finish == "processing")  # fmt: skip
    finally:
        stop.set()
        cluster.close()
    assert killed, "no worker was seen holding a chunk"
    assert any(count > 1 for count in starts.values()), starts  # the killed worker's chunk was given out again
    assert swept.returncode == whole.returncode, swept.stderr
    assert swept.stderr == whole.stderr.replace("whole/", "out/")  # no line about the lost worker
    assert "on the cluster at" in swept.stdout and "16 runs (16 run now" in swept.stdout
    assert (tmp_path / "out" / "runs.csv").read_bytes() == (tmp_path / "whole" / "runs.csv").read_bytes()


def _alive(pid: int) -> bool:
    try:
        text = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return False
    return text[text.rindex(")") + 2] != "Z"


ORPHAN_COMMANDS = {
    "sweep": ["sweep", "faults.toml", "--out", "out"],
    "tune": ["tune", "--controller", "amfc", "--budget", "400", "--out", "out"],
    "evaluate": ["evaluate", "--controllers", "amfc", "--out", "out"],
    "compare": ["compare", "--controllers", "amfc,newton-euler,computed-torque", "--payloads", "0,1,2,3,4,5,6,7,8,9",
                "--duration", "60", "--out", "out.csv"],
}  # fmt: skip  # each far from done 0.5 s after its workers appear, on a machine several times faster too


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="reads /proc")
@pytest.mark.parametrize("command", list(ORPHAN_COMMANDS))
def test_no_worker_survives_a_sigkill_of_its_parent(command: str, tmp_path: Path) -> None:
    _spec(tmp_path)
    proc = subprocess.Popen([*amfc_pin_executable(), *ORPHAN_COMMANDS[command], "--workers", "2", "--quiet"],
                            cwd=tmp_path, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)  # fmt: skip
    try:
        end = time.monotonic() + 120
        while len(descendants(proc.pid)) < 2:  # the local cluster's two workers
            assert proc.poll() is None, f"{command} ended before its workers started"
            assert time.monotonic() < end, "no workers after 120 s"
            time.sleep(0.05)
        time.sleep(0.5)  # mid-run
        children = descendants(proc.pid)
        assert proc.poll() is None, f"{command} ended before it was killed"
    finally:
        proc.kill()
        proc.wait(timeout=30)
    end = time.monotonic() + 5
    while any(_alive(pid) for pid in children) and time.monotonic() < end:
        time.sleep(0.1)
    assert not [pid for pid in children if _alive(pid)], f"{command}: workers outlived their parent"


def test_a_sweep_beside_another_cluster_with_a_dashboard_on_8787_prints_nothing_extra(tmp_path: Path) -> None:
    import warnings

    from dask.distributed import LocalCluster

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the neighbour's own warnings (8787 held by yet another one) are not ours
        neighbour = LocalCluster(n_workers=1, processes=False, dashboard_address="127.0.0.1:8787")
    try:
        with socket.socket() as probe, pytest.raises(OSError):
            probe.bind(("127.0.0.1", 8787))  # the port is taken, by the neighbour or by someone else
        spec = tmp_path / "small.toml"
        spec.write_text(SPEC.replace("duration = 30.0", "duration = 0.5").replace("[0, 1, 2, 3]", "[0, 2]"))
        proc = cli("sweep", str(spec), "--out", "out", "--workers", "2", "--quiet", cwd=tmp_path, timeout=300)
    finally:
        neighbour.close()
    assert proc.returncode == 3, proc.stderr  # the AMFC diverges at a delay of 2 samples
    assert proc.stderr.strip().splitlines() == [
        "amfc-pin: 4 of 16 runs diverged; see the status column of out/runs.csv"
    ]
    assert "on 2 worker(s)" in proc.stdout
