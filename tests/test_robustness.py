"""amfc-pin never lies and never loses a report: bad input, divergence, interrupts, determinism.

Bad input and divergence run the CLI in this process (:func:`cli_helpers.run_cli`); interrupts and
determinism across processes need the console script in a process of its own (:func:`cli_helpers.cli`).
Those processes start with the module, in threads (:func:`background`), and go on beside the in-process
tests: nothing in them is timed against a clock but the SIGTERM trial's 1.5 s into a study of a minute; the
interrupted runs are signalled at what they show (their handler, their workers, a report renamed into place).
"""

from __future__ import annotations

import contextlib
import csv
import os
import shutil
import signal
import subprocess
import time
from collections.abc import Iterator
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import pytest

from amfc_pin.control import registry
from amfc_pin.study.executor import available_cores

from cli_helpers import (
    CliRun,
    amfc_pin_executable,
    cli,
    descendants,
    handler_installed,
    run_cli,
    session_members,
    write_bad_urdfs,
)

REPORTS = ("tracking.csv", "table2.csv", "table3.csv", "table4.csv", "fig2.png", "fig3.png")
CSV_REPORTS = ("tracking.csv", "table2.csv", "table3.csv", "table4.csv")


def assert_one_line_error(proc: subprocess.CompletedProcess[str] | CliRun, *needles: str, code: int = 2) -> None:
    assert proc.returncode == code, (proc.returncode, proc.stderr)
    assert "Traceback" not in proc.stderr + proc.stdout
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1, proc.stderr
    assert lines[0].startswith("amfc-pin: error: ") if code == 2 else lines[0].startswith("amfc-pin: ")
    for needle in needles:
        assert needle in lines[0], (needle, lines[0])


BAD_INPUTS = [
    (["simulate", "--payload", "-1"], ["payload [kg]", "≥ 0"]),
    (["simulate", "--payload", "nan"], ["payload [kg]", "finite"]),
    (["simulate", "--payload", "inf"], ["payload [kg]", "finite"]),
    (["compare", "--payloads", "0,-2.5"], ["payload [kg]", "≥ 0"]),
    (["simulate", "--controller", "pid"], ["unknown controller 'pid'", "amfc, computed-torque, newton-euler"]),
    (["compare", "--controllers", "amfc,lqr"], ["unknown controller 'lqr'", "accepted"]),
    (["simulate", "--command", "sine"], ["unknown command 'sine'", "step, ramp"]),
    (["compare", "--command", "sine"], ["unknown command 'sine'", "step, ramp"]),
    (["opcount", "--robots", "r2d2"], ["unknown robot 'r2d2'", "puma600"]),
    (["simulate", "--zeta", "0"], ["ζ", "> 0"]),
    (["simulate", "--zeta", "-1"], ["ζ", "> 0"]),
    (["simulate", "--omega", "0"], ["ω", "> 0"]),
    (["simulate", "--ts", "0"], ["Ts", "> 0"]),
    (["simulate", "--ts", "-0.001"], ["Ts", "> 0"]),
    (["simulate", "--ts", "0.2"], ["too coarse", "ω·Ts ≤ 0.5"]),
    (["simulate", "--q", "10,-1"], ["Q velocity weight", "> 0"]),
    (["simulate", "--q", "0,1"], ["Q position weight", "> 0"]),
    (["simulate", "--q", "1,2,3"], ["Q weight", "two values"]),
    (["simulate", "--controller", "newton-euler", "--f", "1"], ["--f is an option of amfc only", "newton-euler"]),
    (["simulate", "--controller", "computed-torque", "--f=-1"], ["--f is an option of amfc only"]),
    (["simulate", "--controller", "amfc", "--kp", "400"], ["--kp", "computed-torque, newton-euler", "amfc does not"]),
    (["compare", "--controllers", "computed-torque,newton-euler", "--form", "full"], ["--form", "amfc only"]),
    (["simulate", "--form", "other"], ["--form", "decoupled, full"]),
    (["simulate", "--controller", "newton-euler", "--kp", "0"], ["--kp", "> 0"]),
    (["simulate", "--f", "0"], ["F must be positive definite"]),
    (["simulate", "--m", "-5"], ["M must be positive definite"]),
    (["simulate", "--f-prime", "-1"], ["F' must be positive semidefinite"]),
    (["simulate", "--m-prime", "-1"], ["M' must be positive semidefinite"]),
    (["reproduce", "--f", "nan"], ["AMFC F", "finite"]),
    (["simulate", "--urdf", "missing.urdf"], ["missing.urdf", "does not exist"]),
    (["simulate", "--urdf", "garbled.urdf"], ["garbled.urdf", "does not parse"]),
    (["simulate", "--urdf", "two_joints.urdf"], ["expected exactly", "joint3"]),
    (["simulate", "--urdf", "triangle.urdf"], ["link2", "triangle inequality"]),
    (["simulate", "--urdf", "negative_mass.urdf"], ["link3", "mass"]),
    (["reproduce", "--out", "blocker/results"], ["cannot create folder", "blocker"]),
    (["simulate", "--csv", "blocker/run.csv"], ["cannot create folder"]),
    (["simulate", "--plot", "blocker/deeper/run.png"], ["cannot create folder"]),
    (["compare", "--out", "blocker/x.csv"], ["cannot create folder"]),
    (["opcount", "--out", "blocker/x.csv"], ["cannot create folder"]),
    (["bench", "--out", "blocker/x.csv"], ["cannot create folder"]),
    (["reproduce", "--out", "/proc/amfc-pin/results"], ["cannot create folder"]),  # unwritable even for root
    (["simulate", "--csv", "/dev/null"], ["not a regular file"]),
    (["simulate", "--csv", "a_folder"], ["is a folder"]),
    (["compare", "--payloads", "0,,5"], ["no empty item"]),
    (["compare", "--controllers", "amfc,amfc"], ["twice"]),
    (["opcount", "--robots", "ur5,ur5"], ["twice"]),
    (["simulate", "--csv", "same.png", "--plot", "same.png"], ["same file"]),
    (["simulate", "--duration", "0.0025"], ["whole number of periods"]),
    (["compare", "--out", "/sys/amfc-pin.csv"], ["cannot write to folder"]),  # exists, refuses even root
    (["simulate", "--urdf", "wrist_on_link1.urdf"], ["last joint"]),
    (["simulate", "--urdf", "zero_axis.urdf"], ["axis"]),
    (["simulate", "--urdf", "prismatic.urdf"], ["joint2", "revolute"]),
    (["simulate", "--urdf", "a_folder"], ["is a folder"]),
    (["simulate", "--zeta", "1e100"], ["eq. (13)", "no accurate solution"]),
    (["simulate", "--q", "1e300,1e300"], ["eq. (13)"]),
    (["simulate", "--duration", "1e9"], ["samples", "accepted"]),
    (["simulate", "--ts", "1e-9"], ["samples", "accepted"]),
    (["simulate", "--duration", "1e-6"], ["samples", "between 1 and"]),
    (["simulate", "--bogus"], ["unrecognized arguments: --bogus"]),
    (["frobnicate"], ["invalid choice", "reproduce"]),
]


@pytest.fixture
def workdir(tmp_path: Path) -> Path:
    write_bad_urdfs(tmp_path)
    (tmp_path / "blocker").write_text("a file where a folder is wanted\n")
    (tmp_path / "a_folder").mkdir()
    return tmp_path


@pytest.mark.parametrize(("args", "needles"), BAD_INPUTS, ids=[" ".join(a) for a, _ in BAD_INPUTS])
def test_bad_input_is_one_line_exit_2(args: list[str], needles: list[str], workdir: Path) -> None:
    before = sorted(p.name for p in workdir.rglob("*"))
    assert_one_line_error(run_cli(*args, cwd=workdir), *needles)
    assert sorted(p.name for p in workdir.rglob("*")) == before  # nothing written, not even half a file


def test_simulate_divergence_exits_3_naming_controller_payload_time_joint(tmp_path: Path) -> None:
    proc = run_cli("simulate", "--payload", "2.5", "--f-prime", "1000", "--csv", "run.csv", cwd=tmp_path)
    assert_one_line_error(proc, "amfc", "payload 2.5 kg", "diverged at t = ", "joint ", code=3)
    lines = (tmp_path / "run.csv").read_text(encoding="utf-8").splitlines()  # kept up to the divergence, marked
    assert lines[-1].endswith(",diverged") and all(line.endswith(",ok") for line in lines[1:-1])


def test_compare_records_divergence_and_completes_the_rest(tmp_path: Path) -> None:
    proc = run_cli("compare", "--controllers", "amfc,newton-euler", "--payloads", "0,5", "--duration", "1",
                   "--f-prime", "1000", "--out", "cmp.csv", "--quiet", cwd=tmp_path)  # fmt: skip
    assert proc.returncode == 3, proc.stderr
    assert "Traceback" not in proc.stderr and len(proc.stderr.strip().splitlines()) == 1
    with (tmp_path / "cmp.csv").open() as handle:
        rows = list(csv.DictReader(handle))
    amfc = [r for r in rows if r["controller"] == "amfc"]
    others = [r for r in rows if r["controller"] == "newton-euler"]
    assert amfc and all(r["status"].startswith("diverged: simulation diverged at t = ") for r in amfc)
    assert all(r["max_error_deg"] == "" for r in amfc)  # no number for a run that has none
    assert others and all(r["status"] == "ok" and float(r["max_error_deg"]) >= 0 for r in others)


@pytest.fixture(scope="module")
def diverged(tmp_path_factory: pytest.TempPathFactory) -> tuple[CliRun, Path]:
    """A short reproduce in which the AMFC diverges: the run and its folder (``out/`` in it)."""
    folder = tmp_path_factory.mktemp("diverged")
    proc = run_cli("reproduce", "--duration", "0.5", "--f-prime", "1000", "--out", "out", "--quiet", "--workers", "1",
                   cwd=folder)  # fmt: skip
    return proc, folder


def test_reproduce_records_divergence_and_writes_every_report(diverged: tuple[CliRun, Path]) -> None:
    proc, folder = diverged
    assert proc.returncode == 3, proc.stderr
    assert "Traceback" not in proc.stderr and len(proc.stderr.strip().splitlines()) == 1
    for name in REPORTS:
        assert (folder / "out" / name).stat().st_size > 0
    with (folder / "out" / "tracking.csv").open() as handle:
        rows = list(csv.DictReader(handle))
    assert all(r["status"].startswith("diverged: ") for r in rows if r["controller"] == "amfc")
    assert all(r["status"] == "ok" for r in rows if r["controller"] != "amfc")
    with (folder / "out" / "table2.csv").open() as handle:
        assert all(r["joint1_deg"] == "" for r in csv.DictReader(handle))  # no number where there is none


SHORT_REPRODUCE = ("reproduce", "--quiet", "--duration", "1", "--workers", "2")  # a whole study in a few
# seconds, on a local cluster (asked for: without --workers, so little work would run in the process itself)
# The moments of an interrupted run, each told by what the run shows, not by a clock: the start-up (amfc-pin's
# handler in place, the imports under way), the runs (both workers alive for 0.5 s; on one core, no cluster:
# the output folder made), the writes (tracking.csv replaced, the tables being written, the figures to come),
# the last write (fig2.png replaced, fig3.png to come).
MOMENTS = ("start-up", "runs", "writes", "last write")
RUNS_AFTER_WORKERS = 0.5  # [s]
# The last write's window (fig3.png drawn and written, the exit) is a few tenths of a second, and this process's
# poll thread can be kept from running for as long: the module's in-process tests hold the GIL in C code
# (matplotlib's drawing, numba's loop) while the machine runs several studies. A run that ends unseen was never
# signalled, so it proves nothing either way: it runs again, over the same files, up to this many times in all.
MOMENT_ATTEMPTS = 3


@dataclass(frozen=True)
class CompleteRun:
    """A complete console-script run of :data:`SHORT_REPRODUCE` with ``--out out``."""

    reports: dict[str, bytes]  # by name
    stdout: str


@dataclass(frozen=True)
class InterruptTrial:
    """One run of :data:`SHORT_REPRODUCE` over the earlier reports, signalled at one of :data:`MOMENTS`."""

    moment: str
    reached: bool  # the run showed its moment before it ended (then the signal was sent)
    returncode: int
    stderr: str
    reports: dict[str, bytes]  # what the folder held afterwards, by name
    temporaries: tuple[str, ...]  # temporary files left


def _wait_for(moment: str, proc: subprocess.Popen, out: Path, inodes: dict[str, int]) -> bool:
    """Wait until ``proc`` shows ``moment`` (True), or ends first (False)."""
    workers_since = None
    while proc.poll() is None:
        if moment == "start-up" and handler_installed(proc.pid):
            return True
        if moment == "runs":
            if available_cores() == 1:  # no cluster: the runs follow the output folder's making at once
                if out.is_dir():
                    return True
            elif workers_since is None and len(session_members(proc.pid)) >= 3:
                workers_since = time.monotonic()
            elif workers_since is not None and time.monotonic() - workers_since >= RUNS_AFTER_WORKERS:
                return True
        name = {"writes": "tracking.csv", "last write": "fig2.png"}.get(moment)
        if name is not None and (out / name).stat().st_ino != inodes[name]:  # renamed into place
            return True
        time.sleep(0.005)
    return False


def interrupt_campaign(sig: signal.Signals, folder: Path, earlier: Path) -> tuple[Path, list[InterruptTrial]]:
    """Over a copy of ``earlier`` in ``folder/out``, one run per moment, each sent ``sig`` at its moment."""
    out, before = folder / "out", folder / "before"
    shutil.copytree(earlier, out)
    trials = []
    for moment in MOMENTS:
        shutil.rmtree(before, ignore_errors=True)
        shutil.copytree(out, before)
        for attempt in range(MOMENT_ATTEMPTS):
            if attempt:  # the run ended before it was seen at its moment: again, over the same files
                shutil.rmtree(out)
                shutil.copytree(before, out)
            inodes = {name: (out / name).stat().st_ino for name in ("tracking.csv", "fig2.png")}
            proc = subprocess.Popen([*amfc_pin_executable(), *SHORT_REPRODUCE, "--out", "out"], cwd=folder,
                                    stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                                    start_new_session=True)  # fmt: skip
            reached = _wait_for(moment, proc, out, inodes)
            if reached:
                proc.send_signal(sig)
            _, stderr = proc.communicate(timeout=120)
            if reached:
                break
        reports = {name: (out / name).read_bytes() for name in REPORTS}
        temporaries = tuple(sorted(path.name for path in out.glob(".*.tmp")))
        trials.append(InterruptTrial(moment, reached, proc.returncode, stderr, reports, temporaries))
    return folder, trials


@pytest.fixture(scope="module", autouse=True)
def background(request: pytest.FixtureRequest, tmp_path_factory: pytest.TempPathFactory) -> Iterator[dict[str, Future]]:
    """The module's console-script runs, started with it (those its selected tests read), beside its other tests.

    None is timed: the SIGTERM trial's 40-s runs are far from done 1.5 s in however slow the machine, and the
    interrupt campaigns signal at what a run shows (:data:`MOMENTS`). The complete run and the two campaigns
    (SIGINT, SIGKILL) run at once, each in a folder of its own; the campaigns start over the earlier reports of
    :func:`diverged`, made here first.
    """
    selected = {item.name for item in request.session.items if item.module is request.module}
    interrupts = {sig: f"test_interrupted_reproduce_never_leaves_a_partial_report[{sig.name}]"
                  for sig in (signal.SIGINT, signal.SIGKILL)}  # fmt: skip
    with ThreadPoolExecutor(4) as pool:
        runs: dict[str, Future] = {}
        if "test_sigterm_exits_143_with_one_line" in selected:
            runs["sigterm"] = pool.submit(_sigterm_trial, tmp_path_factory.mktemp("sigterm"))
        if selected & {*interrupts.values(), "test_reproduce_is_byte_identical_across_processes"}:
            runs["complete"] = pool.submit(_complete_run, tmp_path_factory.mktemp("complete"))
        if selected & set(interrupts.values()):
            earlier = request.getfixturevalue("diverged")[1] / "out"
            for sig, name in interrupts.items():
                if name in selected:
                    runs[sig.name] = pool.submit(interrupt_campaign, sig, tmp_path_factory.mktemp(sig.name), earlier)
        yield runs


def _complete_run(folder: Path) -> CompleteRun:
    proc = cli(*SHORT_REPRODUCE, "--out", "out", cwd=folder)
    assert proc.returncode == 0, proc.stderr
    return CompleteRun({name: (folder / "out" / name).read_bytes() for name in REPORTS}, proc.stdout)


@pytest.fixture(scope="module")
def complete_run(background: dict[str, Future]) -> CompleteRun:
    """One console-script run of the short study, on a local cluster, for the determinism and the interrupt tests."""
    return background["complete"].result()


def test_reproduce_is_byte_identical_across_processes(tmp_path: Path, complete_run: CompleteRun) -> None:
    # A fresh console script (its runs on a local cluster), and this process (which has run other studies
    # before, and runs these itself): nothing of a process's history or start-up reaches the reports.
    second = run_cli(*SHORT_REPRODUCE, "--out", "b", "--workers", "1", cwd=tmp_path)
    assert second.returncode == 0, second.stderr
    for name in CSV_REPORTS:
        assert complete_run.reports[name] == (tmp_path / "b" / name).read_bytes(), name
    assert complete_run.stdout.replace("out/", "") == second.stdout.replace("b/", "")
    for name in ("fig2.png", "fig3.png"):  # not required of figures, but true: same bytes
        assert complete_run.reports[name] == (tmp_path / "b" / name).read_bytes(), name


def _complete_png(data: bytes) -> bool:
    return data.startswith(b"\x89PNG\r\n\x1a\n") and data.endswith(b"IEND\xaeB`\x82")


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGKILL], ids=["SIGINT", "SIGKILL"])
def test_interrupted_reproduce_never_leaves_a_partial_report(
    sig: signal.Signals, complete_run: CompleteRun, diverged: tuple[CliRun, Path], background: dict[str, Future]
) -> None:
    # Complete earlier reports, from a different run (0.5 s, the AMFC diverging), so a new file is told from
    # the old one.
    assert diverged[0].returncode == 3, diverged[0].stderr  # a diverged run writes every report, complete
    previous = {name: (diverged[1] / "out" / name).read_bytes() for name in REPORTS}
    new = complete_run.reports
    assert previous["tracking.csv"] != new["tracking.csv"]
    # The signal at moments spread over such a run: in the start-up, during the runs, during the writes.
    folder, trials = background[sig.name].result()
    assert [t.moment for t in trials] == list(MOMENTS)
    for t in trials:
        assert t.reached, (t.moment, t.returncode, t.stderr)  # the run got there, and was signalled there
        if sig == signal.SIGINT:
            assert t.returncode in (0, 130), (t.moment, t.returncode, t.stderr)  # 0: it had finished
            assert t.stderr.strip() == ("amfc-pin: interrupted" if t.returncode else "")
        else:
            assert t.returncode == -signal.SIGKILL, (t.moment, t.returncode, t.stderr)
        for name in REPORTS:
            # The old complete file or the new complete one (PNGs are byte-reproducible too).
            assert t.reports[name] in (previous[name], new[name]), (name, t.moment)
            assert name.endswith(".csv") or _complete_png(t.reports[name])
        if sig == signal.SIGINT:
            assert not t.temporaries, (t.moment, t.temporaries)  # cleaned up on the way out
    # The signal stopped the writes half-way: after the writes' trial, tracking.csv was new and fig3.png, the
    # last report (written some 2 s later here), still the old one.
    writes = trials[MOMENTS.index("writes")]
    assert writes.reports["tracking.csv"] == new["tracking.csv"]
    assert writes.reports["fig3.png"] == previous["fig3.png"] != new["fig3.png"]
    if sig == signal.SIGINT:
        return  # nothing left behind (checked above) for a later run to remove
    # A later run removes what SIGKILL left and writes complete files.
    again = run_cli(*SHORT_REPRODUCE, "--out", "out", "--workers", "1", cwd=folder)
    assert again.returncode == 0
    assert not list((folder / "out").glob(".*.tmp"))
    for name in CSV_REPORTS:
        assert (folder / "out" / name).read_bytes() == new[name]


def _threads_and_children(pid: int) -> str:
    """What ``pid``'s threads wait in (state, kernel wait channel) and its live descendants, for a failure's message."""
    lines = []
    for task in sorted(Path(f"/proc/{pid}/task").glob("*")):
        try:
            state = next(line for line in (task / "status").read_text().splitlines() if line.startswith("State"))
            lines.append(f"thread {task.name}: {state.split(':', 1)[1].strip()}, in {(task / 'wchan').read_text()}")
        except (OSError, StopIteration):
            continue
    for child in sorted(descendants(pid)):
        with contextlib.suppress(OSError):
            lines.append(f"descendant {child}: {Path(f'/proc/{child}/cmdline').read_bytes()[:120]!r}")
    return "; ".join(lines)


def _sigterm_trial(folder: Path) -> tuple[int, str, Path]:
    # 40-s runs: a study of a minute or more here, still under way 1.5 s in on a machine many times faster
    proc = subprocess.Popen([*amfc_pin_executable(), "reproduce", "--quiet", "--duration", "40", "--out", "out"],
                            cwd=folder, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)  # fmt: skip
    time.sleep(1.5)
    proc.send_signal(signal.SIGTERM)
    try:
        _, stderr = proc.communicate(timeout=60)
    except subprocess.TimeoutExpired as exc:  # say where it waits, then leave nothing running
        where = _threads_and_children(proc.pid)
        proc.kill()
        proc.communicate()
        raise AssertionError(f"no exit 60 s after SIGTERM (stderr {exc.stderr!r}); {where}") from None
    return proc.returncode, stderr, folder


def test_sigterm_exits_143_with_one_line(background: dict[str, Future]) -> None:
    returncode, stderr, folder = background["sigterm"].result()
    assert returncode == 143 and stderr.strip() == "amfc-pin: terminated"
    assert not list((folder / "out").glob(".*.tmp")) if (folder / "out").exists() else True


def test_progress_on_a_terminal_and_off_it(tmp_path: Path) -> None:
    import pty

    leader, follower = pty.openpty()
    proc = subprocess.run([*amfc_pin_executable(), "compare", "--duration", "0.2", "--payloads", "0"], cwd=tmp_path,
                          stdout=subprocess.PIPE, stderr=follower, timeout=60)  # fmt: skip
    os.close(follower)
    shown = b""
    try:
        while chunk := os.read(leader, 4096):
            shown += chunk
    except OSError:
        pass
    os.close(leader)
    assert proc.returncode == 0
    assert b"compare: [1/%d]" % len(registry.names()) in shown  # one run per registered controller
    logged = run_cli("compare", "--duration", "0.2", "--payloads", "0", cwd=tmp_path)  # not a terminal: lines
    assert logged.stderr.splitlines()[-1].startswith("compare: 100 % ("), logged.stderr
    quiet = run_cli("compare", "--duration", "0.2", "--payloads", "0", "--quiet", cwd=tmp_path)
    assert quiet.stderr == ""
