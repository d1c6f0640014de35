"""Never lose a user's file, never crash on a hostile environment: the CLI as users run it.

Each test runs ``amfc-pin`` and checks the exit code, the one stderr line (or none), and that every
file that existed before is byte-identical afterwards. Refusals run in this process
(:func:`cli_helpers.run_cli`); what only a process can show (its environment at start-up, a closed or
full stdout, signals, ``python -m``) runs the console script in a process of its own: those processes
start from one module fixture (:func:`launched`), two at a time, each in a folder of its own, and each
test checks its own.
"""

from __future__ import annotations

import os
import subprocess
import sys
from collections.abc import Callable, Iterator
from concurrent.futures import Future, ThreadPoolExecutor
from pathlib import Path
from typing import NamedTuple

import pytest

from amfc_pin.outputs import temporary_name

from cli_helpers import CliRun, amfc_pin_executable, assert_kept, assert_stderr_lines, cli, run_cli, snapshot

SHORT = ("--duration", "0.05", "--payloads", "0", "--controllers", "amfc,newton-euler", "--quiet")  # ~0.1 s


def refused(proc: subprocess.CompletedProcess[str] | CliRun, *needles: str) -> str:
    """Exit 2 with one line ``amfc-pin: error: ...`` containing ``needles``."""
    assert proc.returncode == 2, (proc.returncode, proc.stderr)
    (line,) = assert_stderr_lines(proc)
    assert line.startswith("amfc-pin: error: "), line
    for needle in needles:
        assert needle in line, (needle, line)
    return line


def make_work(folder: Path) -> Path:
    """``folder`` with a user's files in it: a model, a CSV, a folder, a link to the folder."""
    from amfc_pin import puma600_urdf_path

    (folder / "g.urdf").write_bytes(puma600_urdf_path().read_bytes())
    (folder / "f").write_text("a user's file, not a folder\n")
    (folder / "o.csv").write_text("the user's previous table\n")
    (folder / "sub").mkdir()
    (folder / "sub" / "tracking.csv").write_bytes(puma600_urdf_path().read_bytes())  # a model, oddly named
    (folder / "here").symlink_to(".")
    return folder


@pytest.fixture
def work(tmp_path: Path) -> Path:
    """A folder with a user's files in it (:func:`make_work`)."""
    return make_work(tmp_path)


class Launched(NamedTuple):
    """One process of a test below, run from :func:`launched`: the process, its folder, the folder before it."""

    proc: subprocess.CompletedProcess[str]
    work: Path
    before: dict[str, bytes | None]


@pytest.fixture(scope="module")
def launched(tmp_path_factory: pytest.TempPathFactory) -> Iterator[dict[str, Future[Launched]]]:
    """The module's processes (:func:`launches`), each in a :func:`make_work` folder of its own, two at a time
    (each uses one core), the longest first; each test waits for its own and checks it."""
    plans = launches()

    def start(name: str) -> Launched:
        work = make_work(tmp_path_factory.mktemp("".join(c if c.isalnum() else "_" for c in name)[:30]))
        prepare, command = plans[name]
        before = snapshot(work) if prepare is None else prepare(work)
        return Launched(command(work), work, before)

    with ThreadPoolExecutor(2) as pool:
        yield {name: pool.submit(start, name) for name in plans}


@pytest.fixture(scope="module")
def reference(tmp_path_factory: pytest.TempPathFactory) -> bytes:
    """What ``compare SHORT --out`` writes in an ordinary environment."""
    folder = tmp_path_factory.mktemp("reference")
    proc = run_cli("compare", *SHORT, "--out", "ref.csv", cwd=folder)
    assert proc.returncode == 0 and proc.stderr == "", proc.stderr
    return (folder / "ref.csv").read_bytes()


# --- Data loss ------------------------------------------------------------------------------------

REFUSED_PATHS = [
    (["compare", "--out", "f/"], ["'f/'", "names a folder"]),
    (["compare", "--out", "sub/."], ["names a folder"]),
    (["simulate", "--csv", "new/"], ["names a folder"]),
    (["compare", "--urdf", "g.urdf", "--out", "g.urdf"], ["--out 'g.urdf' is the input --urdf"]),
    (["compare", "--urdf", "g.urdf", "--out", "sub/../g.urdf"], ["is the input --urdf"]),
    (["compare", "--urdf", "g.urdf", "--out", "here/g.urdf"], ["is the input --urdf"]),  # through a link
    (["simulate", "--urdf", "here/g.urdf", "--plot", "g.urdf"], ["--plot 'g.urdf' is the input --urdf"]),
    (["reproduce", "--urdf", "sub/tracking.csv", "--out", "here/sub"], ["--out tracking.csv", "is the input --urdf"]),
    (["simulate", "--csv", "o.csv", "--plot", "sub/../o.csv"], ["--csv and --plot name the same file"]),
    (["simulate", "--csv", "o.csv", "--plot", "here/o.csv"], ["--csv and --plot name the same file"]),
    (["opcount", "--out", "x.csv", "--plot", "./x.csv"], ["--out and --plot name the same file"]),
    (["simulate", "--csv", "new1/x.csv", "--plot", "/dev/null"], ["--plot '/dev/null'", "not a regular file"]),
    (["simulate", "--csv", "new1/x.csv", "--plot", "/proc/amfc-pin/x.png"], ["cannot create folder"]),
    (["compare", "--out", "new1/deeper/" + "n" * 230 + ".csv"], ["too long"]),
]


@pytest.mark.parametrize(("args", "needles"), REFUSED_PATHS, ids=[" ".join(a)[:60] for a, _ in REFUSED_PATHS])
def test_outputs_never_replace_inputs_or_each_other_and_a_refusal_makes_nothing(
    args: list[str], needles: list[str], work: Path
) -> None:
    before = snapshot(work)
    refused(run_cli(*args, "--quiet", cwd=work), *needles)
    assert snapshot(work) == before  # nothing changed and nothing made: no new1/, no temporary


def _stale_temporaries(work: Path) -> dict[str, bytes | None]:
    """The user's look-alikes, a dead and a live run's temporary of o.csv; ``before`` but for what the run replaces."""
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    users = [".o.csv.backup.tmp", ".o.csv.12345.abcd.tmp", ".amfc-pin.o.csv.tmp", f".amfc-pin.{dead.pid}.o.csv.tmp"]
    for name in users:
        (work / name).write_text("the user's own\n")
    stale = temporary_name("o.csv").replace(f".{os.getpid()}.", f".{dead.pid}.", 1)
    # This test's process is alive: another run writing o.csv (so the run must be a process of its own).
    live = temporary_name("o.csv")
    other = temporary_name("p.csv").replace(f".{os.getpid()}.", f".{dead.pid}.", 1)  # another report's
    for name in (stale, live, other):
        (work / name).write_text("partial\n")
    (work / "stale").write_text(stale)  # (for the test to read)
    return {k: v for k, v in snapshot(work).items() if k not in (stale, "o.csv")}


def test_stale_temporaries_are_removed_only_when_amfc_pin_made_them_and_their_writer_is_dead(launched) -> None:
    proc, work, before = launched["stale temporaries"].result()
    assert proc.returncode == 0 and proc.stderr == "", proc.stderr
    assert not (work / (work / "stale").read_text()).exists()
    assert_kept(before, work)  # the user's .o.csv.backup.tmp and the rest survive


def test_the_temporary_pattern_is_one_and_whole() -> None:
    from amfc_pin.outputs import is_temporary

    name = temporary_name("o.csv")
    assert is_temporary(name, "o.csv") == os.getpid()
    assert is_temporary(name, "p.csv") is None
    for other in (".o.csv.backup.tmp", f".o.csv.{os.getpid()}.abcd.tmp", name + ".tmp2", name[1:], "x" + name):
        assert is_temporary(other) is None, other


# --- Crashes with tracebacks ----------------------------------------------------------------------


def _no_numba_cache(work: Path) -> dict[str, str]:
    # The read-only installation's stand-in: numba finds no writable cache folder anywhere (its only
    # locator points under a regular file, as HOME does), the case that raised "cannot cache function".
    return {
        "NUMBA_CACHE_LOCATOR_CLASSES": "UserProvidedCacheLocator",
        "NUMBA_CACHE_DIR": str(work / "f" / "numba-cache"),
        "HOME": str(work / "f"),
    }


def test_an_unwritable_numba_cache_compiles_in_memory(launched, reference: bytes) -> None:
    proc, work, before = launched["no numba cache"].result()
    assert proc.returncode == 0, proc.stderr
    assert assert_stderr_lines(proc, most=0) == []
    assert (work / "new.csv").read_bytes() == reference
    assert_kept(before, work)
    proc, work, before = launched["no numba cache, bad input"].result()
    refused(proc, "payload [kg]")  # bad input: one line too
    assert_kept(before, work)


def test_numba_disable_jit_runs_the_python_kernels_and_writes_the_same_bytes(launched, reference: bytes) -> None:
    proc, work, before = launched["numba disabled"].result()
    assert proc.returncode == 0 and proc.stderr == "", proc.stderr
    assert (work / "nojit.csv").read_bytes() == reference
    assert_kept(before, work)


@pytest.mark.parametrize(
    ("redirect", "code", "line"),
    [
        (">&-", 0, None),  # closed: as if to /dev/null (the user threw the table away)
        (">/dev/full", 4, "amfc-pin: error: cannot write to stdout (No space left on device)"),
    ],
    ids=["closed", "full"],
)
def test_a_closed_or_full_stdout_still_writes_the_files(
    redirect: str, code: int, line: str | None, launched, reference: bytes
) -> None:
    proc, work, before = launched[f"stdout {redirect}"].result()
    assert proc.returncode == code, proc.stderr
    lines = assert_stderr_lines(proc)
    assert lines == ([] if line is None else [lines[0]]) and (line is None or lines[0].startswith(line)), lines
    assert (work / "out.csv").read_bytes() == reference
    assert_kept(before, work)


def test_a_closed_stdout_is_never_a_report_file(launched) -> None:
    # With fd 1 closed, the first file opened would get it; a print must never land in a report.
    proc, work, _ = launched["closed stdout, reports"].result()
    assert proc.returncode == 0 and proc.stderr == "", proc.stderr
    text = (work / "run.csv").read_text()
    assert text.startswith("t_s,") and "wrote" not in text and "joint" not in text
    assert (work / "run.png").read_bytes().startswith(b"\x89PNG")


def test_an_ascii_only_stdout_gets_ascii_fallbacks(launched) -> None:
    proc, work, before = launched["ascii"].result()
    assert proc.returncode == 0 and proc.stderr == "", proc.stderr
    assert "max |u| [N*m]" in proc.stdout and "wrote run.csv" in proc.stdout
    assert (work / "run.csv").read_text().startswith("t_s,q1_rad")
    assert_kept(before, work)
    error, work, before = launched["ascii, bad input"].result()
    refused(error, "payload [kg] must be >= 0")  # stderr too, not "\u2265"
    assert_kept(before, work)


def test_a_bad_mplbackend_does_not_matter(launched) -> None:
    proc, work, before = launched["bad MPLBACKEND"].result()
    assert proc.returncode == 0 and proc.stderr == "", proc.stderr
    assert (work / "run.png").read_bytes().startswith(b"\x89PNG")
    assert_kept(before, work)


# --- Lost signals (the random-moment trials are in test_signals.py) --------------------------------

SWALLOWED_SIGINT = """
import os, signal, sys
import amfc_pin.study.batch as study

class Swallows:
    def __del__(self):  # as a library's callback does: the exception raised in it is "ignored"
        os.kill(os.getpid(), signal.SIGINT)
        for _ in range(1000):
            pass

real = study.run_one
def run_one(*args, **kwargs):
    Swallows()  # the signal's exception is raised and swallowed inside __del__
    return real(*args, **kwargs)
study.run_one = run_one

from amfc_pin.cli.entry import console_main
sys.argv = ["amfc-pin", *sys.argv[1:]]
sys.exit(console_main())
"""


def test_a_signal_whose_exception_a_callback_swallows_still_ends_the_run(launched) -> None:
    proc, work, before = launched["swallowed SIGINT"].result()
    assert proc.returncode == 130, (proc.returncode, proc.stderr)
    assert assert_stderr_lines(proc) == ["amfc-pin: interrupted"]
    assert snapshot(work) == before  # o.csv not replaced, no temporary left


SIGINT_THEN_SIGTERM_IN_A_WRITE = """
import os, signal, sys
real_fsync = os.fsync

def fsync(fd):  # both signals arrive at once, in the middle of writing a report
    real_fsync(fd)
    signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT, signal.SIGTERM})
    os.kill(os.getpid(), signal.SIGINT)
    os.kill(os.getpid(), signal.SIGTERM)
    signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT, signal.SIGTERM})
    for _ in range(1000):
        pass
os.fsync = fsync

from amfc_pin.cli.entry import console_main
sys.argv = ["amfc-pin", *sys.argv[1:]]
sys.exit(console_main())
"""


def test_sigint_then_sigterm_during_a_write_leaves_no_temporary(launched) -> None:
    proc, work, before = launched["SIGINT then SIGTERM"].result()
    # Both are pending when the mask lifts, in whatever order the handlers then run: SIGINT wins.
    assert (proc.returncode, assert_stderr_lines(proc)) == (130, ["amfc-pin: interrupted"]), proc.stderr
    assert snapshot(work) == before  # the old o.csv, and no .amfc-pin.*.tmp


# --- Entry points -----------------------------------------------------------------------------------


ENTRY_COMMANDS = (("--version",), ("simulate", "--payload", "-1"), ("frobnicate",), ("compare", *SHORT))  # none writes
MODULE = (sys.executable, "-m", "amfc_pin")


def _by_module(args: tuple[str, ...]) -> Callable[[Path], subprocess.CompletedProcess[str]]:
    env = dict(os.environ, PYTHONWARNINGS="error")
    return lambda work: subprocess.run([*MODULE, *args], cwd=work, capture_output=True, text=True, env=env, timeout=60)


def test_python_dash_m_and_run_cli_work_like_the_console_script(work: Path, launched) -> None:
    # run_cli, the in-process runner of the other tests, is held to the console script here too.
    assert amfc_pin_executable() != list(MODULE)  # the console script is installed, so this compares two
    for args in ENTRY_COMMANDS:
        by_module = launched[f"python -m amfc_pin {' '.join(args)}"].result().proc
        by_script = launched[f"amfc-pin {' '.join(args)}"].result().proc
        in_process = run_cli(*args, cwd=work)
        answers = {(p.returncode, p.stdout, p.stderr) for p in (by_module, by_script, in_process)}
        assert len(answers) == 1, (args, answers)
    assert by_module.returncode == 0 and "amfc" in by_module.stdout


BENCH_WITHOUT_PYTEST = """
import sys
sys.modules["pytest"] = None  # as if pytest were not installed: importing it fails, find_spec says None
from amfc_pin.cli.entry import console_main
sys.argv = ["amfc-pin", *sys.argv[1:]]
sys.exit(console_main())
"""


def test_bench_without_pytest_says_so_in_one_line(launched) -> None:
    proc, work, before = launched["bench without pytest"].result()
    refused(proc, "pytest", 'pip install "amfc-pin[test]"')
    assert snapshot(work) == before  # no new/ either


def _script(code: str, *args: str) -> Callable[[Path], subprocess.CompletedProcess[str]]:
    return lambda work: subprocess.run([sys.executable, "-c", code, *args], cwd=work, capture_output=True, text=True,
                                       timeout=60)  # fmt: skip


def _cli(*args: str, **options: object) -> Callable[[Path], subprocess.CompletedProcess[str]]:
    def command(work: Path) -> subprocess.CompletedProcess[str]:
        env = options.get("env")
        return cli(*args, cwd=work, env=env(work) if callable(env) else env, stdout_to=options.get("stdout_to"))

    return command


Prepare = Callable[[Path], dict[str, bytes | None]] | None


def launches() -> dict[str, tuple[Prepare, Callable[[Path], subprocess.CompletedProcess[str]]]]:
    """The processes the tests above check, by name: what prepares the folder (None: its snapshot) and the run.

    The longest first (numba compiling every kernel in memory, or running none compiled).
    """
    found: dict[str, tuple[Prepare, Callable[[Path], subprocess.CompletedProcess[str]]]] = {
        "no numba cache": (None, _cli("compare", *SHORT, "--out", "new.csv", env=_no_numba_cache)),
        "numba disabled": (None, _cli("compare", *SHORT, "--out", "nojit.csv", env={"NUMBA_DISABLE_JIT": "1"})),
        "no numba cache, bad input": (None, _cli("simulate", "--payload", "-1", env=_no_numba_cache)),
        "stale temporaries": (_stale_temporaries, _cli("compare", *SHORT, "--out", "o.csv")),
        "stdout >&-": (None, _cli("compare", *SHORT, "--out", "out.csv", stdout_to=">&-")),
        "stdout >/dev/full": (None, _cli("compare", *SHORT, "--out", "out.csv", stdout_to=">/dev/full")),
        "closed stdout, reports": (None, _cli("simulate", "--duration", "0.05", "--csv", "run.csv", "--plot",
                                              "run.png", stdout_to=">&-")),
        "ascii": (None, _cli("simulate", "--duration", "0.05", "--csv", "run.csv", env={"PYTHONIOENCODING": "ascii"})),
        "ascii, bad input": (None, _cli("simulate", "--payload", "-1", env={"PYTHONIOENCODING": "ascii"})),
        "bad MPLBACKEND": (None, _cli("simulate", "--duration", "0.05", "--plot", "run.png",
                                      env={"MPLBACKEND": "no-such-backend"})),
        "swallowed SIGINT": (None, _script(SWALLOWED_SIGINT, "compare", *SHORT, "--out", "o.csv")),
        "SIGINT then SIGTERM": (None, _script(SIGINT_THEN_SIGTERM_IN_A_WRITE, "compare", *SHORT, "--out", "o.csv")),
        "bench without pytest": (None, _script(BENCH_WITHOUT_PYTEST, "bench", "--out", "new/bench.csv")),
    }  # fmt: skip
    for args in ENTRY_COMMANDS:
        found[f"python -m amfc_pin {' '.join(args)}"] = (None, _by_module(args))
        found[f"amfc-pin {' '.join(args)}"] = (None, _cli(*args))
    return found
