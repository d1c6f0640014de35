"""Running ``amfc-pin``: in this process through the CLI's entry function, or as the real console script.

:func:`run_cli` is the everyday way: a refusal, a small study, any check of exit code, output lines
and files. :func:`cli` starts a new interpreter on the console script, for what only a process can
show: signals, closed or full stdout, ``python -m``, variables read at import, plug-ins on
``PYTHONPATH``.
"""

from __future__ import annotations

import contextlib
import io
import os
import shutil
import signal
import subprocess
import sys
import tempfile
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path


@dataclass(frozen=True)
class CliRun:
    """One in-process run of ``amfc-pin``, read as a :class:`subprocess.CompletedProcess` is.

    Attributes:
        args: The arguments, without the program name.
        returncode: The exit code :func:`amfc_pin.cli.entry.main` returned.
        stdout: Everything written to stdout (``sys.stdout`` and file descriptor 1).
        stderr: Everything written to stderr (``sys.stderr`` and file descriptor 2).
    """

    args: tuple[str, ...]
    returncode: int
    stdout: str
    stderr: str


@contextlib.contextmanager
def _descriptor_captured(fd: int) -> Iterator[list[str]]:
    """What native code writes to file descriptor ``fd`` goes to a list instead (filled when the block ends)."""
    captured: list[str] = []
    saved = os.dup(fd)
    with tempfile.TemporaryFile() as sink:
        os.dup2(sink.fileno(), fd)
        try:
            yield captured
        finally:
            os.dup2(saved, fd)
            os.close(saved)
            sink.seek(0)
            captured.append(sink.read().decode("utf-8", errors="replace"))


def run_cli(*args: str, cwd: Path) -> CliRun:
    """Run ``amfc-pin ARGS`` in this process, in ``cwd``, with stdout and stderr captured.

    The same entry function as the console script's (:func:`amfc_pin.cli.entry.main`, with its signal
    handling installed for the run and removed after it); stderr is not a terminal, so no progress is
    shown. What it leaves out is what the console script does to the process: opening closed file
    descriptors, the ASCII fallback of the streams, a closed or full stdout, the exit on a signal. An
    exception that the CLI does not turn into an exit code propagates (the console script would print
    its traceback). The working folder is restored afterwards.

    Args:
        args: The arguments.
        cwd: Folder to run in.
    """
    from amfc_pin.cli.entry import main

    handlers = [signal.getsignal(signum) for signum in (signal.SIGINT, signal.SIGTERM)]
    out, err = io.StringIO(), io.StringIO()
    sys.stdout.flush()
    sys.stderr.flush()
    with contextlib.ExitStack() as stack:
        native_out = stack.enter_context(_descriptor_captured(1))
        native_err = stack.enter_context(_descriptor_captured(2))
        stack.enter_context(contextlib.chdir(cwd))
        stack.enter_context(contextlib.redirect_stdout(out))
        stack.enter_context(contextlib.redirect_stderr(err))
        try:
            code = main(list(args))
        except BaseException as exc:
            exc.add_note(f"amfc-pin {' '.join(args)}\nstdout: {out.getvalue()}\nstderr: {err.getvalue()}")
            raise
    assert [signal.getsignal(signum) for signum in (signal.SIGINT, signal.SIGTERM)] == handlers  # given back
    return CliRun(tuple(args), code, out.getvalue() + "".join(native_out), err.getvalue() + "".join(native_err))


def amfc_pin_executable() -> list[str]:
    """The installed console script next to this interpreter, else ``python -m amfc_pin``."""
    script = Path(sys.executable).with_name("amfc-pin")
    if script.exists():
        return [str(script)]
    found = shutil.which("amfc-pin")
    return [found] if found else [sys.executable, "-m", "amfc_pin"]


def cli(
    *args: str, cwd: Path, timeout: float = 120, env: dict[str, str] | None = None, stdout_to: str | None = None
) -> subprocess.CompletedProcess[str]:
    """Run the console script ``amfc-pin ARGS`` in a new process in ``cwd``, stderr not a terminal (no progress).

    Slower than :func:`run_cli` by an interpreter's start-up and its imports (~0.8 s): for what only a
    process shows (exit on a signal, closed or full stdout, environment variables, ``python -m``).

    Args:
        args: The arguments.
        cwd: Folder to run in.
        timeout: Seconds before the run is killed.
        env: Variables to set on top of this process's environment.
        stdout_to: A shell redirection of stdout instead of a pipe: ``">&-"`` (closed), ``">/dev/full"``.
    """
    full_env = dict(os.environ, PYTHONWARNINGS="error", **(env or {}))
    command = [*amfc_pin_executable(), *args]
    if stdout_to is not None:
        command = ["sh", "-c", f'exec "$@" {stdout_to}', "sh", *command]
    return subprocess.run(command, cwd=cwd, capture_output=True, text=True, timeout=timeout, env=full_env)


def snapshot(folder: Path) -> dict[str, bytes | None]:
    """Every file (its bytes) and folder (None) under ``folder``, by relative path; links are not followed."""
    found: dict[str, bytes | None] = {}
    for path in sorted(folder.rglob("*")):
        key = str(path.relative_to(folder))
        found[key] = None if path.is_dir() and not path.is_symlink() else (
            ("-> " + os.readlink(path)).encode() if path.is_symlink() else path.read_bytes())  # fmt: skip
    return found


def assert_kept(before: dict[str, bytes | None], folder: Path) -> None:
    """Every file and folder of ``before`` is still under ``folder``, byte for byte."""
    after = snapshot(folder)
    for key, value in before.items():
        assert key in after, f"{key} is gone"
        assert after[key] == value, f"{key} was changed"


def assert_stderr_lines(proc: subprocess.CompletedProcess[str] | CliRun, most: int = 1) -> list[str]:
    """No traceback, at most ``most`` lines on stderr; returns them."""
    assert "Traceback" not in proc.stderr and "Exception ignored" not in proc.stderr, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) <= most, proc.stderr
    return lines


def write_bad_urdfs(folder: Path) -> None:
    """Broken variants of the shipped PUMA 600 URDF, one fault each, into ``folder``."""
    from amfc_pin import puma600_urdf_path

    good = puma600_urdf_path().read_text(encoding="utf-8")
    (folder / "garbled.urdf").write_text(good[: len(good) // 2])  # cut mid-element
    start = good.index('  <joint name="joint3"')
    end = good.index('  <joint name="wrist_centre_joint"')
    two = good[:start] + good[end:].replace('<parent link="link3"/>', '<parent link="link2"/>')
    (folder / "two_joints.urdf").write_text(two)
    assert 'ixx="0.24740000000000006"' in good
    (folder / "triangle.urdf").write_text(good.replace('ixx="0.24740000000000006"', 'ixx="5.0"'))
    assert '<mass value="11.36"/>' in good
    (folder / "negative_mass.urdf").write_text(good.replace('<mass value="11.36"/>', '<mass value="-11.36"/>'))
    prismatic = good.replace('<joint name="joint2" type="revolute">', '<joint name="joint2" type="prismatic">')
    assert prismatic != good
    (folder / "prismatic.urdf").write_text(prismatic)
    (folder / "zero_axis.urdf").write_text(good.replace('<axis xyz="0 0 1"/>', '<axis xyz="0 0 0"/>'))
    moved = good.replace(
        '<parent link="link3"/>\n    <child link="wrist_centre"/>',
        '<parent link="link1"/>\n    <child link="wrist_centre"/>',
    )
    assert moved != good
    (folder / "wrist_on_link1.urdf").write_text(moved)


def handler_installed(pid: int) -> bool:
    """SIGTERM is caught by process ``pid``: amfc-pin's handler is in place (it installs SIGINT's first)."""
    try:
        status = Path(f"/proc/{pid}/status").read_text()
    except OSError:
        return False
    caught = next(int(line.split()[1], 16) for line in status.splitlines() if line.startswith("SigCgt:"))
    return bool(caught & (1 << (signal.SIGTERM - 1)))


def descendants(pid: int) -> set[int]:
    """Every live descendant of ``pid`` (from /proc/*/stat's ppid)."""
    parents: dict[int, int] = {}
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            text = stat.read_text()
        except OSError:
            continue
        fields = text[text.rindex(")") + 2 :].split()
        if fields[0] != "Z":
            parents[int(stat.parent.name)] = int(fields[1])
    found, frontier = set(), {pid}
    while frontier:
        frontier = {child for child, parent in parents.items() if parent in frontier} - found
        found |= frontier
    return found


def session_members(sid: int) -> list[int]:
    """The live (not zombie) processes of session ``sid``."""
    members = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            fields = (entry / "stat").read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[3]) == sid and fields[0] not in ("Z", "X"):
            members.append(int(entry.name))
    return members
