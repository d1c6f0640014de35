"""A prompt end and quiet signals: the console script's exit, and SIGINT and SIGTERM on a cluster.

Once its outputs are written and flushed, the console script leaves at once (``os._exit``), so a
signal just after its last output line finds a live run that reports it, or no run at all; never a
run that ignores it and exits 0 with no message. The in-process entry function returns instead.

A signal to ``sweep --workers 2`` or ``tune --workers 2`` (to the main process, or to the whole
process group as a terminal's Ctrl-C) leaves one line on stderr, whatever the workers were doing. Each
command's plan: first one trial of each kind (SIGINT or SIGTERM, to the process or its group) at each
anchor (amfc-pin's handler in place, or both workers alive), 8 trials, then seeded draws, the anchors
weighted 1:3 towards the running workers. The small campaign (``pytest``) is those first 8 trials of
each command (~10 s each); the full one (``AMFC_PIN_SIGNAL_TRIALS=full``, run by ``.ci/run``) 40 of
each (~1 min each), enough for a rare race between a worker's start and the signal to show.
"""

from __future__ import annotations

import os
import random
import signal
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import pytest

from amfc_pin.cli.entry import main

from cli_helpers import amfc_pin_executable, handler_installed, session_members, snapshot

EXPECTED = {signal.SIGINT: (130, "amfc-pin: interrupted"), signal.SIGTERM: (143, "amfc-pin: terminated")}
PF_EXITING = 0x4  # the kernel's flag of a task inside exit() (/proc/PID/stat, field 9)
SIMULATE = ("simulate", "--duration", "0.2")
END_TRIALS = 12
END_SEED = 7
LATEST = 0.4  # [s] after the last output line: the interpreter's clean-up took 0.20-0.36 s


def exiting(pid: int) -> bool:
    """The process is gone, a zombie, or inside the kernel's exit: a signal can no longer reach its code."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except (OSError, IndexError):
        return True
    return fields[0] in ("Z", "X") or bool(int(fields[6]) & PF_EXITING)


def _environment() -> dict[str, str]:
    return dict(os.environ, PYTHONWARNINGS="error")


@dataclass(frozen=True)
class EndTrial:
    delay: float  # [s] after the last output line
    signum: int
    sent: bool  # the process was still running its own code when the signal was sent
    returncode: int
    stderr: str
    linger: float  # [s] from the last output line to the exit


def run_after_last_line(command: list[str], lines: int, delay: float, signum: int, cwd: Path,
                        send: bool = True) -> EndTrial:  # fmt: skip
    """Run ``command``, read its ``lines`` output lines, then send ``signum`` ``delay`` [s] later (if ``send``)."""
    with subprocess.Popen(command, cwd=cwd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                          env=_environment()) as proc:  # fmt: skip
        assert proc.stdout is not None
        for _ in range(lines):
            proc.stdout.readline()
        last = time.monotonic()
        time.sleep(delay)
        sent = send and proc.poll() is None and not exiting(proc.pid)
        if sent:
            proc.send_signal(signum)
        _, stderr = proc.communicate(timeout=60)
        linger = time.monotonic() - last
    return EndTrial(delay, signum, sent, proc.returncode, stderr, linger)


@pytest.fixture(scope="module")
def lines(tmp_path_factory: pytest.TempPathFactory) -> int:
    """The output lines of a whole :data:`SIMULATE` run of the console script (which exits 0, silent on stderr)."""
    reference = subprocess.run([*amfc_pin_executable(), *SIMULATE], cwd=tmp_path_factory.mktemp("reference"),
                               capture_output=True, text=True, env=_environment(), timeout=120)  # fmt: skip
    assert reference.returncode == 0 and reference.stderr == "", reference.stderr
    return reference.stdout.count("\n")


def test_a_signal_just_after_the_last_output_line_is_never_an_exit_0_without_a_message(
    tmp_path: Path, lines: int
) -> None:
    rng = random.Random(END_SEED)
    plan = [(rng.uniform(0.0, LATEST), rng.choice([signal.SIGINT, signal.SIGTERM])) for _ in range(END_TRIALS)]
    with ThreadPoolExecutor(2) as pool:
        trials = list(pool.map(lambda p: run_after_last_line([*amfc_pin_executable(), *SIMULATE], lines, *p,
                                                             tmp_path), plan))  # fmt: skip
    problems = []
    for t in trials:
        where = f"{signal.Signals(t.signum).name} {t.delay * 1e3:.0f} ms after the last line"
        if t.returncode == 0 and t.stderr == "" and t.sent:
            problems.append(f"{where}: exit 0 with no message")
        elif t.returncode != 0:
            code, line = EXPECTED[t.signum]
            if (t.returncode, t.stderr.splitlines()) != (code, [line]):
                problems.append(f"{where}: exit {t.returncode}, stderr {t.stderr!r}")
        elif t.stderr:
            problems.append(f"{where}: exit 0, stderr {t.stderr!r}")
    print(f"{sum(t.sent for t in trials)} of {len(trials)} signals reached a running process;"
          f" exits {sorted({t.returncode for t in trials})}")  # fmt: skip
    assert not problems, "\n".join(problems)


def test_the_console_script_leaves_soon_after_its_last_line_the_entry_function_returns(
    tmp_path: Path, lines: int, capsys: pytest.CaptureFixture[str]
) -> None:
    """The time from the last line to the exit is printed (not asserted); the entry function returns."""
    inline = "import sys; from amfc_pin.cli.entry import main; sys.exit(main())"
    cleanup = [sys.executable, "-c", inline, *SIMULATE]  # the interpreter's clean-up, as before
    lingers = {}
    for name, command in (("console script", [*amfc_pin_executable(), *SIMULATE]), ("interpreter exit", cleanup)):
        times = []
        for _ in range(3):
            trial = run_after_last_line(command, lines, 0.0, signal.SIGINT, tmp_path, send=False)
            assert trial.returncode == 0 and trial.stderr == "", trial.stderr
            times.append(trial.linger)
        lingers[name] = min(times)
    with capsys.disabled():
        print(" ".join(f"{name}: {t * 1e3:.0f} ms after the last line;" for name, t in lingers.items()))
    before = signal.getsignal(signal.SIGINT)
    assert main(["simulate", "--duration", "0.01", "--csv", str(tmp_path / "x.csv")]) == 0  # returned: no _exit
    assert signal.getsignal(signal.SIGINT) is before
    capsys.readouterr()


SPEC = """
name = "quiet"
seed = 5

[fixed]
command = "step"
duration = 60.0

[axes]
controller = ["amfc", "newton-euler", "computed-torque"]
payload = [0.0, 0.5, 1.0, 1.5, 2.0, 2.5, 3.0, 3.5, 4.0, 4.5, 5.0, 5.5, 6.0, 6.5, 7.0, 7.5, 8.0, 8.5, 9.0, 9.5]
noise_q = [0.0, 1e-6, 1e-5, 3e-5, 1e-4]
"""  # 300 60-s runs, none diverging (~25 s of work on 2 workers here): far from done when the signal comes
COMMANDS = {
    # --quiet: no progress lines, so that stderr is the signal's one line and whatever else a process printed.
    # Both have some 20 s of work once their workers are up (here), so that a signal at most LATEST_SIGNAL
    # after them finds them at work on a machine several times faster too; a signalled run ends at once.
    "sweep": ("sweep", "spec.toml", "--workers", "2", "--out", "out", "--quiet"),
    "tune": ("tune", "--budget", "400", "--controller", "amfc", "--workers", "2", "--out", "out", "--quiet"),
}
SIGNAL_TRIALS = {"small": 8, "full": 40}  # of each command, by campaign (conftest.py's signal_campaign)
SIGNAL_SEED = 5
PARALLEL = 4  # trials at once on 2 cores (each waits most of its time)
LATEST_SIGNAL = 1.0  # [s] after the moment a trial waits for (ANCHORS)
# What a trial waits for before its seeded delay: amfc-pin's handler (the signal then comes while the
# package is imported or the cluster starts), or both workers alive (while they run).
ANCHORS = ("handler", "workers", "workers", "workers")
KINDS = (("SIGINT", False), ("SIGTERM", False), ("SIGINT", True), ("SIGTERM", True))  # True: to the process group
SURVIVOR_WAIT = 5.0  # [s] for every process of the run to end after the main one did


def signal_plan(command: str, trials: int) -> list[tuple[int, str, float, str, bool]]:
    """``(index, anchor, delay, kind, group)`` of ``trials`` trials: each anchor with each kind once, then drawn."""
    rng = random.Random(f"{SIGNAL_SEED}-{command}")
    cover = [(anchor, rng.uniform(0.0, LATEST_SIGNAL), *kind) for anchor in sorted(set(ANCHORS)) for kind in KINDS]
    rest = [(rng.choice(ANCHORS), rng.uniform(0.0, LATEST_SIGNAL), *rng.choice(KINDS))
            for _ in range(trials - len(cover))]  # fmt: skip
    return [(i, *trial) for i, trial in enumerate(cover + rest)]


@dataclass(frozen=True)
class SignalTrial:
    index: int
    anchor: str
    delay: float  # [s] after the anchor
    kind: str
    group: bool
    returncode: int
    stderr: str
    survivors: tuple[int, ...]
    files_kept: bool
    temporaries: tuple[str, ...]


def signal_trial(command: str, index: int, anchor: str, delay: float, kind: str, group: bool,
                 folder: Path) -> SignalTrial:  # fmt: skip
    """Start ``command`` in a session of its own, signal it ``delay`` [s] after ``anchor`` (:data:`ANCHORS`)."""
    (folder / "spec.toml").write_text(SPEC)
    (folder / "keep.txt").write_bytes(b"an earlier file\r\n")
    before = snapshot(folder)
    command_line = [*amfc_pin_executable(), *COMMANDS[command]]
    with subprocess.Popen(command_line, cwd=folder, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                          env=_environment(), start_new_session=True) as proc:  # fmt: skip
        deadline = time.monotonic() + 60
        while not handler_installed(proc.pid) and proc.poll() is None and time.monotonic() < deadline:
            time.sleep(0.005)
        while anchor == "workers" and len(session_members(proc.pid)) < 3 and proc.poll() is None:
            time.sleep(0.005)
        time.sleep(delay)
        signum = signal.Signals[kind]
        if group:
            os.killpg(proc.pid, signum)
        else:
            proc.send_signal(signum)
        _, stderr = proc.communicate(timeout=120)
    deadline = time.monotonic() + SURVIVOR_WAIT
    while session_members(proc.pid) and time.monotonic() < deadline:
        time.sleep(0.1)
    survivors = tuple(session_members(proc.pid))
    for pid in survivors:  # not to leave them to the next test
        os.kill(pid, signal.SIGKILL)
    after = snapshot(folder)
    kept = all(after.get(name) == data for name, data in before.items())
    temporaries = tuple(name for name in after if name.rsplit("/", 1)[-1].startswith(".amfc-pin."))
    return SignalTrial(index, anchor, delay, kind, group, proc.returncode, stderr, survivors, kept, temporaries)


@pytest.mark.slow
@pytest.mark.parametrize("command", sorted(COMMANDS))
def test_a_signal_to_a_cluster_run_leaves_one_line_no_survivor_and_the_files_as_they_were(
    command: str, tmp_path: Path, signal_campaign: str
) -> None:
    plan = signal_plan(command, SIGNAL_TRIALS[signal_campaign])
    assert {(anchor, kind, group) for _, anchor, _, kind, group in plan} == {
        (anchor, kind, group) for anchor in ANCHORS for kind, group in KINDS
    }  # every kind at every anchor
    folders = [tmp_path / f"trial{i:02d}" for i in range(len(plan))]
    for folder in folders:
        folder.mkdir()
    with ThreadPoolExecutor(PARALLEL) as pool:
        trials = list(pool.map(lambda p: signal_trial(command, *p, folders[p[0]]), plan))
    problems = []
    for t in trials:
        to = "group" if t.group else "process"
        where = f"trial {t.index} ({t.kind} to the {to} {t.delay * 1e3:.0f} ms after {t.anchor})"
        code, line = EXPECTED[signal.Signals[t.kind]]
        if t.returncode == 0:
            continue  # the run ended before the signal: judged by the files below only
        if (t.returncode, t.stderr.splitlines()) != (code, [line]):
            problems.append(f"{where}: exit {t.returncode}, stderr {t.stderr!r}")
        if t.survivors:
            problems.append(f"{where}: processes alive {SURVIVOR_WAIT:g} s later: {t.survivors}")
        if not t.files_kept or t.temporaries:
            problems.append(f"{where}: earlier files changed or temporaries left: {t.temporaries}")
    finished = sum(t.returncode == 0 for t in trials)
    print(f"{command}, {signal_campaign} campaign: {len(trials)} trials, {finished} finished before the signal")
    assert not problems, "\n".join(problems)
    assert finished <= len(trials) // 4, f"{finished} runs ended before their signal: the test tests little"


@pytest.mark.parametrize("command", sorted(COMMANDS))
def test_the_small_cluster_campaign_is_the_start_of_the_full_one(command: str) -> None:
    small, full = (signal_plan(command, SIGNAL_TRIALS[c]) for c in ("small", "full"))
    assert small == full[: len(small)]
