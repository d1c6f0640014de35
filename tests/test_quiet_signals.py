"""A prompt end and quiet signals: the console script's exit, and SIGINT and SIGTERM on a cluster.

Once its outputs are written and flushed, the console script leaves at once (``os._exit``, without the
interpreter's clean-up: an atexit hook never runs), so a signal just after its last output line finds a
live run that reports it, or no run at all; never a run that ignores it and exits 0 with no message. That
window lasts microseconds, so most trials hold the finished run there (entry.py's test-only pause, just
before SIGINT and SIGTERM are blocked or just after) until their signal comes: each must then end with
the signal's code and line. The in-process entry function returns instead.

A signal to ``sweep --workers 2`` or ``tune --workers 2`` (to the main process, or to the whole
process group as a terminal's Ctrl-C) leaves one line on stderr, whatever the workers were doing; in
every trial, one the run finished before its signal too, no process of the run is left, no temporary
file, and every earlier file is as it was. Each
command's plan: first one trial of each kind (SIGINT or SIGTERM, to the process or its group) at each
anchor (amfc-pin's handler in place, or both workers alive), 8 trials, then seeded draws, the anchors
weighted 1:3 towards the running workers. The small campaign (``pytest``) is the first 4 trials of each
command (~5 s each): each sends both signals, to the process and to its group, at both anchors,
and the two cover every kind at every anchor between them. The full one (``AMFC_PIN_SIGNAL_TRIALS=full``,
run by ``.ci/run``) is 40 of each (~1 min each), every kind at every anchor for each command, enough for a
rare race between a worker's start and the signal to show.
"""

from __future__ import annotations

import os
import random
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import pytest

from amfc_pin import signals
from amfc_pin.cli.entry import EXIT_PAUSE, main
from amfc_pin.control.linalg import CACHE_ENV

from cli_helpers import amfc_pin_executable, handler_installed, session_members, snapshot

EXPECTED = {signal.SIGINT: (130, "amfc-pin: interrupted"), signal.SIGTERM: (143, "amfc-pin: terminated")}
PF_EXITING = 0x4  # the kernel's flag of a task inside exit() (/proc/PID/stat, field 9)
SIMULATE = ("simulate", "--duration", "0.2")
# The end's campaign: each trial reads the run's last output line, waits a seeded delay and sends SIGINT or
# SIGTERM. A "held" or "blocked" trial holds the run just before SIGINT and SIGTERM are blocked or just after
# (entry.py's test-only pause, EXIT_PAUSE), so that its signal surely lands in the window between the last
# line and the exit; a "plain" trial is the console script as users run it, which is mostly gone by then.
# The plan: first each kind of signal at each pause and plain, 6 trials, then seeded draws.
END_TRIALS = {"small": 6, "full": 24}  # by campaign (conftest.py's signal_campaign)
END_SEED = 7
END_WHERE = ("held", "blocked", "plain")
LATEST = 0.4  # [s] after the last output line, of a plain trial: the interpreter's clean-up took 0.20-0.36 s
LATEST_HELD = 0.3  # [s] after the last output line, of a held or blocked trial
END_PARALLEL = 3  # trials at once on 2 cores
PAUSE = 5.0  # [s] the most a held or blocked run waits for its signal: far beyond LATEST_HELD on any machine
ATEXIT_MARKER = "AMFC_PIN_TEST_ATEXIT_MARKER"  # the file that the interpreter's clean-up writes (sitecustomize)
SITECUSTOMIZE = f"""
import atexit
import os

if os.environ.get({ATEXIT_MARKER!r}):
    atexit.register(lambda: open(os.environ[{ATEXIT_MARKER!r}], "w").close())
"""  # on PYTHONPATH: every interpreter registers the hook; only an exit through the clean-up runs it


def exiting(pid: int) -> bool:
    """The process is gone, a zombie, or inside the kernel's exit: a signal can no longer reach its code."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except (OSError, IndexError):
        return True
    return fields[0] in ("Z", "X") or bool(int(fields[6]) & PF_EXITING)


def _environment(**extra: str) -> dict[str, str]:
    return dict(os.environ, PYTHONWARNINGS="error", **extra)


@dataclass(frozen=True)
class EndTrial:
    where: str  # END_WHERE
    delay: float  # [s] after the last output line
    signum: int
    sent: bool  # the process was still running its own code when the signal was sent
    returncode: int
    stderr: str


def run_after_last_line(command: list[str], lines: int, delay: float, signum: int, cwd: Path,
                        env: dict[str, str], where: str = "plain") -> EndTrial:  # fmt: skip
    """Run ``command``, read its ``lines`` output lines, then send ``signum`` ``delay`` [s] later."""
    with subprocess.Popen(command, cwd=cwd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                          env=env) as proc:  # fmt: skip
        assert proc.stdout is not None
        for _ in range(lines):
            proc.stdout.readline()
        time.sleep(delay)
        sent = proc.poll() is None and not exiting(proc.pid)
        if sent:
            proc.send_signal(signum)
        _, stderr = proc.communicate(timeout=60)
    return EndTrial(where, delay, signum, sent, proc.returncode, stderr)


@dataclass(frozen=True)
class Reference:
    """A whole :data:`SIMULATE` run of the console script, an atexit hook registered (:data:`SITECUSTOMIZE`)."""

    lines: int  # its output lines
    cleaned_up: bool  # the interpreter's clean-up ran (the hook wrote its marker)
    hook_path: str  # the PYTHONPATH folder that holds the hook


@pytest.fixture(scope="module")
def reference(tmp_path_factory: pytest.TempPathFactory) -> Reference:
    """The output lines of a whole :data:`SIMULATE` run (which exits 0, silent on stderr), and its exit's way."""
    hook = tmp_path_factory.mktemp("atexit-hook")
    (hook / "sitecustomize.py").write_text(SITECUSTOMIZE)
    marker = hook / "cleaned-up"
    path = os.pathsep.join(filter(None, [str(hook), os.environ.get("PYTHONPATH")]))
    run = subprocess.run([*amfc_pin_executable(), *SIMULATE], cwd=tmp_path_factory.mktemp("reference"),
                         capture_output=True, text=True, timeout=120,
                         env=_environment(PYTHONPATH=path, **{ATEXIT_MARKER: str(marker)}))  # fmt: skip
    assert run.returncode == 0 and run.stderr == "", run.stderr
    return Reference(run.stdout.count("\n"), marker.exists(), path)


def end_plan(trials: int) -> list[tuple[str, float, int]]:
    """``(where, delay, signum)`` of ``trials`` trials: each signal at each of :data:`END_WHERE` once, then drawn."""
    rng = random.Random(END_SEED)
    kinds = (signal.SIGINT, signal.SIGTERM)

    def delay(where: str) -> float:
        return rng.uniform(0.0, LATEST if where == "plain" else LATEST_HELD)

    cover = [(where, delay(where), signum) for where in END_WHERE for signum in kinds]
    rest = []
    for _ in range(trials - len(cover)):
        where = rng.choice(END_WHERE)
        rest.append((where, delay(where), rng.choice(kinds)))
    return cover + rest


def test_the_small_end_campaign_is_the_start_of_the_full_one() -> None:
    small, full = (end_plan(END_TRIALS[c]) for c in ("small", "full"))
    assert small == full[: len(small)]
    assert {(where, signum) for where, _, signum in small} == {
        (where, signum) for where in END_WHERE for signum in (signal.SIGINT, signal.SIGTERM)
    }


def test_a_signal_just_after_the_last_output_line_is_never_an_exit_0_without_a_message(
    tmp_path: Path, reference: Reference, signal_campaign: str
) -> None:
    plan = end_plan(END_TRIALS[signal_campaign])
    command = [*amfc_pin_executable(), *SIMULATE]

    def trial(where: str, delay: float, signum: int) -> EndTrial:
        env = _environment() if where == "plain" else _environment(**{EXIT_PAUSE: f"{where}:{PAUSE}"})
        return run_after_last_line(command, reference.lines, delay, signum, tmp_path, env, where)

    with ThreadPoolExecutor(END_PARALLEL) as pool:
        trials = list(pool.map(lambda p: trial(*p), plan))
    problems = []
    for t in trials:
        where = f"{t.where} trial, {signal.Signals(t.signum).name} {t.delay * 1e3:.0f} ms after the last line"
        code, line = EXPECTED[t.signum]
        if t.where != "plain" and not t.sent:
            problems.append(f"{where}: the run was gone before its signal, though it waits {PAUSE:g} s for one")
        if t.returncode == 0 and t.stderr == "" and t.sent:
            problems.append(f"{where}: exit 0 with no message")
        elif t.returncode != 0:
            if (t.returncode, t.stderr.splitlines()) != (code, [line]):
                problems.append(f"{where}: exit {t.returncode}, stderr {t.stderr!r}")
        elif t.stderr:
            problems.append(f"{where}: exit 0, stderr {t.stderr!r}")
    delivered = sum(t.sent for t in trials if t.where != "plain")
    print(f"{delivered} of {sum(t.where != 'plain' for t in trials)} held or blocked runs and"
          f" {sum(t.sent for t in trials if t.where == 'plain')} of {sum(t.where == 'plain' for t in trials)}"
          f" plain ones got their signal; exits {sorted({t.returncode for t in trials})}")  # fmt: skip
    assert not problems, "\n".join(problems)
    # Every held or blocked trial's signal came inside the window, and each pause took at least two of them.
    for pause in ("held", "blocked"):
        assert sum(t.sent and t.returncode != 0 for t in trials if t.where == pause) >= 2, pause


def test_the_console_script_leaves_without_the_interpreters_clean_up_the_entry_function_returns(
    tmp_path: Path, reference: Reference, capsys: pytest.CaptureFixture[str]
) -> None:
    """The console script ends with os._exit, its atexit hooks never run; run the entry function's way, they do."""
    assert reference.cleaned_up is False  # the console script left before the interpreter's clean-up
    inline = "import sys; from amfc_pin.cli.entry import main; sys.exit(main())"
    marker = tmp_path / "cleaned-up"
    control = subprocess.run([sys.executable, "-c", inline, *SIMULATE], cwd=tmp_path, capture_output=True, text=True,
                             timeout=120, env=_environment(PYTHONPATH=reference.hook_path,
                                                           **{ATEXIT_MARKER: str(marker)}))  # fmt: skip
    assert control.returncode == 0 and control.stderr == "", control.stderr
    assert control.stdout.count("\n") == reference.lines
    assert marker.exists()  # the test can fail: an exit through the interpreter's clean-up runs the hook
    before = signal.getsignal(signal.SIGINT)
    assert main(["simulate", "--duration", "0.01", "--csv", str(tmp_path / "x.csv")]) == 0  # returned: no _exit
    assert signal.getsignal(signal.SIGINT) is before
    capsys.readouterr()


def thread_masks(pid: int) -> dict[int, int]:
    """Each thread of ``pid`` (its id) and the signals it blocks (``SigBlk`` of /proc, a bit per signal)."""
    masks = {}
    for task in Path(f"/proc/{pid}/task").iterdir():
        status = (task / "status").read_text()
        masks[int(task.name)] = int(status.split("SigBlk:")[1].split()[0], 16)
    return masks


BLOCKS_BOTH = (1 << (signal.SIGINT - 1)) | (1 << (signal.SIGTERM - 1))


def test_every_thread_of_a_finished_run_blocks_sigint_and_sigterm(tmp_path: Path, reference: Reference) -> None:
    """So a signal sent at the end waits, pending, for the exit's check: no thread can take it unseen.

    The run loads numpy's and scipy's BLAS, each with its own thread pool (started inside
    ``signals.deferred``): its design is computed, in an empty folder of kept results. It is held in the exit's
    pause, once the main thread blocks both signals.
    """
    # Each BLAS starts OPENBLAS_NUM_THREADS - 1 threads: 2 whatever this process holds (a Dask nanny in an
    # earlier test sets 1 in os.environ before it spawns its worker) and however many cores the machine has.
    env = _environment(OPENBLAS_NUM_THREADS="2", **{EXIT_PAUSE: f"blocked:{PAUSE}", CACHE_ENV: str(tmp_path / "kept")})
    with subprocess.Popen([*amfc_pin_executable(), *SIMULATE], cwd=tmp_path, stdout=subprocess.PIPE,
                          stderr=subprocess.PIPE, text=True, env=env) as proc:  # fmt: skip
        assert proc.stdout is not None
        for _ in range(reference.lines):
            proc.stdout.readline()
        deadline = time.monotonic() + PAUSE / 2
        while thread_masks(proc.pid)[proc.pid] & BLOCKS_BOTH != BLOCKS_BOTH and time.monotonic() < deadline:
            time.sleep(0.01)
        masks = thread_masks(proc.pid)
        proc.send_signal(signal.SIGTERM)
        _, stderr = proc.communicate(timeout=60)
    assert len(masks) >= 3, masks  # the main thread and the two BLAS pools: the check has threads to judge
    assert {tid: mask & BLOCKS_BOTH for tid, mask in masks.items()} == dict.fromkeys(masks, BLOCKS_BOTH)
    assert (proc.returncode, stderr) == (143, "amfc-pin: terminated\n")


@pytest.fixture
def handling() -> Iterator[None]:
    """amfc-pin's signal handling installed in this process for one test, then the previous handlers back."""
    signals.install()
    try:
        yield
    finally:
        signals.uninstall()


def test_a_thread_started_inside_deferred_keeps_the_signals_blocked_and_one_sent_there_waits(handling: None) -> None:
    seen: dict[str, object] = {}

    def look() -> None:
        seen["thread"] = signal.pthread_sigmask(signal.SIG_BLOCK, ())

    before = signal.pthread_sigmask(signal.SIG_BLOCK, ())
    with pytest.raises(signals.Terminated) as raised, signals.deferred():
        seen["inside"] = signal.pthread_sigmask(signal.SIG_BLOCK, ())
        thread = threading.Thread(target=look)
        thread.start()
        thread.join()
        signal.pthread_kill(threading.main_thread().ident, signal.SIGTERM)  # to this thread: it waits
        seen["received"] = signals.received()
        seen["arrived"] = signals.arrived()  # what an atomic write looks at before its rename
    # (read after the block: an assertion inside would end it, and the signal's exception would hide it)
    assert raised.value.__context__ is None
    assert (seen["received"], seen["arrived"]) == (None, signal.SIGTERM)  # it waited, pending, and was seen
    assert signals.received() == signal.SIGTERM  # recorded as the block ended, and raised
    assert set(signals.HANDLED) <= seen["inside"] and set(signals.HANDLED) <= seen["thread"]
    assert signal.pthread_sigmask(signal.SIG_BLOCK, ()) == before  # the main thread's mask is back


def test_a_deferred_block_of_another_thread_leaves_the_main_threads_alone(handling: None) -> None:
    before = signal.pthread_sigmask(signal.SIG_BLOCK, ())
    inside, leave = threading.Event(), threading.Event()

    def other() -> None:
        with signals.deferred():
            inside.set()
            leave.wait(10)

    thread = threading.Thread(target=other)
    with signals.deferred():
        thread.start()
        inside.wait(10)
    blocked_after = signal.pthread_sigmask(signal.SIG_BLOCK, ())  # the main thread left first
    leave.set()
    thread.join()
    assert blocked_after == before and signal.pthread_sigmask(signal.SIG_BLOCK, ()) == before
    with pytest.raises(signals.Terminated):  # nothing is deferred now: the handler raises at once
        signal.raise_signal(signal.SIGTERM)


def test_sigint_wins_over_a_sigterm_recorded_first_until_the_result_is_decided(handling: None) -> None:
    signals.hold()  # only record: a second signal comes in no set order from another thread
    signal.raise_signal(signal.SIGTERM)
    assert signals.received() == signal.SIGTERM
    signal.raise_signal(signal.SIGINT)
    signal.raise_signal(signal.SIGTERM)
    assert signals.received() == signal.SIGINT
    signals.uninstall()
    signals.install()
    signals.hold()
    signal.raise_signal(signal.SIGTERM)
    assert signals.decide() == signal.SIGTERM  # the run says "terminated" and takes 143 from here on
    signal.raise_signal(signal.SIGINT)
    assert (signals.received(), signals.arrived()) == (signal.SIGTERM, signal.SIGTERM)


def test_uninstall_forgets_the_signal_so_later_api_calls_never_raise_it(handling: None) -> None:
    signals.hold()
    signal.raise_signal(signal.SIGTERM)
    assert signals.received() == signal.SIGTERM
    signals.uninstall()  # as the in-process entry function does once it has read the signal
    assert signals.received() is None
    signals.check()  # the safe point of an API call: nothing to raise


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
SIGNAL_TRIALS = {"small": 4, "full": 40}  # of each command, by campaign (conftest.py's signal_campaign)
SIGNAL_SEED = 5
PARALLEL = 4  # trials at once on 2 cores (each waits most of its time)
LATEST_SIGNAL = 1.0  # [s] after the moment a trial waits for (ANCHORS)
# What a trial waits for before its seeded delay: amfc-pin's handler (the signal then comes while the
# package is imported or the cluster starts), or both workers alive (while they run).
ANCHORS = ("handler", "workers", "workers", "workers")
KINDS = (("SIGINT", False), ("SIGTERM", False), ("SIGINT", True), ("SIGTERM", True))  # True: to the process group
ALL_KINDS = {(anchor, kind, group) for anchor in ANCHORS for kind, group in KINDS}
SURVIVOR_WAIT = 5.0  # [s] for every process of the run to end after the main one did


def _half(anchor: str, kind: str, group: bool) -> int:
    """0 or 1: the half of the 8 (anchor, signal, target) combinations that holds this one.

    Each half has each anchor, each signal and each target twice, and each pair of them once.
    """
    return (anchor == "workers") ^ (kind == "SIGTERM") ^ group


def signal_plan(command: str, trials: int) -> list[tuple[int, str, float, str, bool]]:
    """``(index, anchor, delay, kind, group)`` of ``trials`` trials: each anchor with each kind once, then drawn.

    The 8 that cover every kind at every anchor come first, one :func:`_half` of them and then the other:
    sweep's plan starts with half 0, tune's with half 1, so that the two small campaigns (4 trials each)
    cover every combination between them, and each command's has both signals to both targets at both
    anchors.
    """
    rng = random.Random(f"{SIGNAL_SEED}-{command}")
    cover = [(anchor, rng.uniform(0.0, LATEST_SIGNAL), *kind) for anchor in sorted(set(ANCHORS)) for kind in KINDS]
    rest = [(rng.choice(ANCHORS), rng.uniform(0.0, LATEST_SIGNAL), *rng.choice(KINDS))
            for _ in range(trials - len(cover))]  # fmt: skip
    first = sorted(COMMANDS).index(command) % 2
    cover.sort(key=lambda t: _half(t[0], t[2], t[3]) != first)  # (a stable sort: the order within each half stays)
    return [(i, *trial) for i, trial in enumerate((cover + rest)[:trials])]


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
    for field in (1, 3, 4):  # both anchors, both signals, to the process and to its group
        assert len({trial[field] for trial in plan}) == 2, plan
    if signal_campaign == "full":
        assert {(anchor, kind, group) for _, anchor, _, kind, group in plan} == ALL_KINDS  # every kind at every anchor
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
        if t.returncode == 0:  # the run ended before the signal: silent, and judged by its processes and files
            if t.stderr:
                problems.append(f"{where}: exit 0, stderr {t.stderr!r}")
        elif (t.returncode, t.stderr.splitlines()) != (code, [line]):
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
    assert {(anchor, kind, group) for _, anchor, _, kind, group in full[:8]} == ALL_KINDS


def test_the_small_cluster_campaigns_cover_every_kind_at_every_anchor_between_them() -> None:
    found = [
        (anchor, kind, group) for c in COMMANDS for _, anchor, _, kind, group in signal_plan(c, SIGNAL_TRIALS["small"])
    ]
    assert sorted(found) == sorted(ALL_KINDS)  # each once
