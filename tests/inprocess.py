"""``amfc-pin`` run in this process: the same entry function as the console script, without its start-up cost.

:func:`amfc_pin.cli.entry.main` is what ``console_main`` calls once the standard streams are set up;
run here, it installs its signal handling for the run and gives the previous handlers back.
"""

from __future__ import annotations

import contextlib
import io
import os
from dataclasses import dataclass
from pathlib import Path

from amfc_pin.cli.entry import main


@dataclass(frozen=True)
class Run:
    """What one in-process run did.

    Attributes:
        returncode: The exit code.
        stdout: Its standard output.
        stderr: Its standard error.
    """

    returncode: int
    stdout: str
    stderr: str


def run(*args: str, cwd: Path | str) -> Run:
    """Run ``amfc-pin ARGS`` in ``cwd`` (the current folder is given back afterwards, if it still exists)."""
    out, err = io.StringIO(), io.StringIO()
    here = os.getcwd()
    os.chdir(cwd)
    try:
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            code = main(list(args))
    finally:
        os.chdir(here)
    return Run(code, out.getvalue(), err.getvalue())


def refused(result: Run, *needles: str) -> str:
    """Exit 2 with one line ``amfc-pin: error: ...`` on stderr containing ``needles``; returns the line."""
    assert result.returncode == 2, (result.returncode, result.stderr)
    assert "Traceback" not in result.stderr, result.stderr
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1, result.stderr
    (line,) = lines
    assert line.startswith("amfc-pin: error: "), line
    for needle in needles:
        assert needle in line, (needle, line)
    return line
