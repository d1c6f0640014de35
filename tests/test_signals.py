"""Signals are never lost: SIGINT and SIGTERM at seeded random moments of a run's first second.

Each trial starts ``amfc-pin reproduce --duration 40`` over a folder of complete earlier reports (a
study of a minute or more here, so every signal arrives long before the first write, on a machine many
times faster too) and sends SIGINT, SIGTERM, or SIGINT then
SIGTERM at once, at a seeded moment of the first second after the process started. No trial may exit
0, change an existing report or leave a temporary file behind. Once amfc-pin's handler is installed
(read from ``/proc/PID/status`` just before the signal is sent), a trial must end with exactly 130
(SIGINT first) or 143 and exactly one line on stderr.

Before the handler exists the signal meets the interpreter itself, for the first ~20 ms (Python's own
start-up and ``site``, which Pinocchio's ``cmeel.pth`` makes import ``pathlib``): SIGTERM kills the
process by its default action, silently; SIGINT is Python's own KeyboardInterrupt, which it reports
with its own traceback. amfc-pin cannot act before its first line runs, so for those trials only the
files are judged (and the exit: never 0). The exception: a SIGINT the interpreter itself reports and
drops before the handler exists (see INTERPRETER_SWALLOWED) lets the run go on to exit 0; at most one
such trial per campaign is counted, not judged.

The plan: first one trial of each kind in each stratum of :data:`STRATA` (12 trials: the first 2 ms,
before any interpreter has installed a handler; the interpreter's start-up, where it may drop a SIGINT;
the handler's installation on a loaded machine; well after it), then moments drawn uniformly from the
first second, kinds weighted 9:9:2. Every kind is thus sent both before and after the handler, in
every campaign. The small campaign (``pytest``) is those first 12 trials (~5 s); the full one
(``AMFC_PIN_SIGNAL_TRIALS=full``, run by ``.ci/run``) all 200 (~3 min on 2 cores), the count at which
the rare cases show: the interpreter's dropped SIGINTs (about 1 in 350 early SIGINTs) and a handler
that came late (with three trials at once on two cores, 15-25 % of the uniform trials land before it,
in the first ~100-500 ms; they must stay a minority).
"""

from __future__ import annotations

import random
import shutil
import signal
import subprocess
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import pytest

from cli_helpers import amfc_pin_executable, handler_installed, run_cli, snapshot

TRIALS = {"small": 12, "full": 200}  # by campaign (conftest.py's signal_campaign); small: the full one's start
SEED = 9  # any fixed seed: the moments are the same in every run
# [s] after the start: before any handler (an interpreter takes longer than 2 ms to start); the
# interpreter's start-up; the handler's installation (up to ~0.5 s on a loaded machine); after it.
STRATA = ((0.0, 0.002), (0.002, 0.1), (0.1, 0.5), (0.5, 1.0))
PARALLEL = 3  # trials at once: on 2 cores more would slow every start-up, and the handler's installation with it
KINDS = (("SIGINT", (signal.SIGINT,)), ("SIGTERM", (signal.SIGTERM,)), ("both", (signal.SIGINT, signal.SIGTERM)))
# Before amfc-pin's handler exists, Python's own SIGINT handler raises KeyboardInterrupt wherever the
# interpreter is, and in two places the interpreter reports it and drops it, so the run goes on as if
# no signal came: while CPython checks whether the script's path (argv[0]) is a zip archive, before
# any line of it runs (Modules/main.c, pymain_get_importer: "Failed checking if argv[0] is an import
# path entry"), and inside importlib's weakref callbacks during the start-up imports ("Exception
# ignored in: <function _get_module_lock.<locals>.cb ...>"). Nothing of amfc-pin can record either.
# Measured on this machine (2026-12-14): 1 in 400 and 2 in 300 SIGINTs sent 20-60 ms after the start.
# Such a trial (SIGINT before the handler, and Python's own report of the dropped KeyboardInterrupt on
# stderr) is counted, not judged.
INTERPRETER_SWALLOWED = ("Failed checking if argv[0] is an import path entry", "Exception ignored in")
MAX_SWALLOWED = 1  # per campaign: the full one sends ~6 SIGINTs that early, so ~0.02 such trials are expected
STUDY = ("reproduce", "--quiet", "--duration", "40")  # 40-s runs: far from its first write after 1 s
EXPECTED = {signal.SIGINT: (130, "amfc-pin: interrupted"), signal.SIGTERM: (143, "amfc-pin: terminated")}


@dataclass(frozen=True)
class Trial:
    index: int
    delay: float  # [s] after the process started
    kind: str
    handled: bool  # amfc-pin's handler was installed when the signal was sent
    returncode: int
    stderr: str
    files_kept: bool
    extra_files: tuple[str, ...]


def campaign_plan(trials: int) -> list[tuple[int, float, str]]:
    """``(index, delay, kind)`` of ``trials`` trials: one of each kind in each of :data:`STRATA`, then uniform."""
    rng = random.Random(SEED)
    cover = [(rng.uniform(low, high), kind) for kind, _ in KINDS for low, high in STRATA]
    rest = [(rng.uniform(0.0, 1.0), rng.choices([k for k, _ in KINDS], weights=(9, 9, 2))[0])
            for _ in range(trials - len(cover))]  # fmt: skip
    return [(i, delay, kind) for i, (delay, kind) in enumerate(cover + rest)]


def run_trial(index: int, delay: float, kind: str, folder: Path, reports: Path) -> Trial:
    out = folder / "out"
    shutil.copytree(reports, out)
    before = snapshot(out)
    start = time.monotonic()
    proc = subprocess.Popen([*amfc_pin_executable(), *STUDY, "--out", "out"], cwd=folder,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)  # fmt: skip
    time.sleep(max(0.0, start + delay - time.monotonic()))
    handled = handler_installed(proc.pid)
    for signum in dict(KINDS)[kind]:
        proc.send_signal(signum)
    _, stderr = proc.communicate(timeout=120)
    after = snapshot(out)
    kept = all(after.get(name) == data for name, data in before.items())
    extra = tuple(sorted(set(after) - set(before)))
    return Trial(index, delay, kind, handled, proc.returncode, stderr, kept, extra)


@pytest.fixture(scope="module")
def reports(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Complete reports of a short earlier run, which no interrupted run may change."""
    folder = tmp_path_factory.mktemp("earlier")
    proc = run_cli("reproduce", "--quiet", "--duration", "0.1", "--out", "out", "--workers", "1", cwd=folder)
    assert proc.returncode == 0, proc.stderr
    return folder / "out"


def test_the_small_campaign_is_the_start_of_the_full_one() -> None:
    assert campaign_plan(TRIALS["small"]) == campaign_plan(TRIALS["full"])[: TRIALS["small"]]


def test_no_signal_in_the_first_second_is_lost(reports: Path, tmp_path: Path, signal_campaign: str) -> None:
    plan = campaign_plan(TRIALS[signal_campaign])
    for kind, _ in KINDS:  # every kind, sent before any handler can exist and well after it
        delays = [delay for _, delay, k in plan if k == kind]
        assert min(delays) < STRATA[0][1] and max(delays) >= STRATA[-1][0], (kind, delays)
    folders = [tmp_path / f"trial{i:03d}" for i in range(len(plan))]
    for folder in folders:
        folder.mkdir()
    started = time.monotonic()
    with ThreadPoolExecutor(PARALLEL) as pool:
        trials = list(pool.map(lambda p: run_trial(*p, folders[p[0]], reports), plan))
    wall = time.monotonic() - started

    problems = []
    swallowed = [t for t in trials if not t.handled and t.kind == "SIGINT" and "KeyboardInterrupt" in t.stderr
                 and any(report in t.stderr for report in INTERPRETER_SWALLOWED)]  # fmt: skip
    for t in trials:
        state = "in place" if t.handled else "not yet"
        where = f"trial {t.index} ({t.kind} at {t.delay * 1e3:.0f} ms, handler {state})"
        if t in swallowed:
            continue
        if t.returncode == 0:
            problems.append(f"{where}: exit 0")
        if not t.files_kept or t.extra_files:
            problems.append(f"{where}: reports changed or files left: {t.extra_files}")
        if t.handled:
            first = dict(KINDS)[t.kind][0]
            code, line = EXPECTED[first]
            if t.returncode != code or t.stderr.strip().splitlines() != [line]:
                problems.append(f"{where}: exit {t.returncode}, stderr {t.stderr!r}")
    early = [t for t in trials if not t.handled]
    summary = (
        f"{signal_campaign} campaign: {len(plan)} trials in {wall:.0f} s; {len(early)} before amfc-pin's handler"
        f" (at most {max((t.delay for t in early), default=0) * 1e3:.0f} ms; exits"
        f" {sorted({t.returncode for t in early})}); exits after it"
        f" {sorted({t.returncode for t in trials if t.handled})}; {len(swallowed)} dropped by the interpreter"
    )
    print(summary)
    assert not problems, summary + "\n" + "\n".join(problems)
    assert len(swallowed) <= MAX_SWALLOWED, summary
    for kind, _ in KINDS:  # both paths were taken, for every kind
        assert {t.handled for t in trials if t.kind == kind} == {False, True}, (kind, summary)
    if signal_campaign == "full":
        # Most trials test amfc-pin itself; the interpreter's start-up, slower with trials in parallel, takes
        # 15-25 % of the uniform ones here.
        assert sum(t.handled for t in trials) >= len(trials) * 6 // 10, summary
