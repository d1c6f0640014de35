"""Progress on stderr for long runs: shown only on a terminal, and never with ``--quiet``."""

from __future__ import annotations

import sys
import time


class Progress:
    """One overwritten status line on stderr.

    Args:
        label: What is running (e.g. ``"reproduce"``).
        quiet: Show nothing.
    """

    def __init__(self, label: str, quiet: bool = False) -> None:
        self.label = label
        self.enabled = not quiet and sys.stderr.isatty()
        self.start = time.perf_counter()

    def update(self, i: int, total: int, what: object) -> None:
        """Say that item ``i`` (0-based) of ``total`` is starting."""
        if not self.enabled:
            return
        desc = what
        if hasattr(what, "controller"):
            desc = f"{what.controller} {what.command} {what.payload:g} kg"  # type: ignore[attr-defined]
        elapsed = time.perf_counter() - self.start
        sys.stderr.write(f"\r{self.label}: [{i + 1}/{total}] {desc} ({elapsed:.0f} s)\x1b[K")
        sys.stderr.flush()

    def done(self) -> None:
        """Clear the status line."""
        if self.enabled:
            sys.stderr.write("\r\x1b[K")
            sys.stderr.flush()
