"""Progress on stderr for long runs, never with ``--quiet``.

On a terminal: one overwritten status line. Elsewhere (a log file, a pipe, CI): one line each time
another tenth of the items is reached, or :data:`EVERY_S` has passed since the last line, whichever
comes first, and a last line when the command's runs are done.
"""

from __future__ import annotations

import sys
import time

EVERY_S = 10.0  # [s] longest silence between two progress lines off a terminal
STEPS = 10  # lines per command off a terminal: one per tenth of the items


class Progress:
    """Progress of a command's items on stderr.

    Args:
        label: What is running (e.g. ``"reproduce"``).
        quiet: Show nothing.
    """

    def __init__(self, label: str, quiet: bool = False) -> None:
        self.label = label
        self.quiet = quiet
        self.tty = sys.stderr.isatty()
        self.enabled = not quiet and self.tty
        self.start = time.perf_counter()
        self._last_line = self.start  # [s] perf_counter of the last line off a terminal
        self._last_step = 0  # tenths of the items reported so far
        self._total = 0
        self._done = 0

    def update(self, i: int, total: int, what: object) -> None:
        """Say that item ``i`` (0-based) of ``total`` is starting: ``i`` items are behind."""
        if self.quiet:
            return
        desc = what
        if hasattr(what, "controller"):
            motion = getattr(what, "motion_label", getattr(what, "command", ""))
            desc = f"{what.controller} {motion} {what.payload:g} kg"  # type: ignore[attr-defined]
        now = time.perf_counter()
        elapsed = now - self.start
        if self.tty:
            sys.stderr.write(f"\r{self.label}: [{i + 1}/{total}] {desc} ({elapsed:.0f} s)\x1b[K")
            sys.stderr.flush()
            return
        if i < self._done:  # a new batch (tune's next controller): count it afresh
            self._last_step = 0
        self._total, self._done = total, i
        step = STEPS * self._done // total if total > 0 else 0
        if step > self._last_step or (now - self._last_line >= EVERY_S and self._done > 0):
            self._line(now)
            self._last_step = max(self._last_step, step)

    def done(self) -> None:
        """Clear the status line (on a terminal), or say that every item is done."""
        if self.quiet:
            return
        if self.tty:
            sys.stderr.write("\r\x1b[K")
            sys.stderr.flush()
        elif self._total:
            self._done = self._total
            self._line(time.perf_counter())

    def _line(self, now: float) -> None:
        """One line off a terminal: ``label: 40 % (12/30, 5 s)``."""
        percent = 100 * self._done // self._total
        sys.stderr.write(f"{self.label}: {percent} % ({self._done}/{self._total}, {now - self.start:.0f} s)\n")
        sys.stderr.flush()
        self._last_line = now
