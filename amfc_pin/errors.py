"""One exception root for everything amfc-pin refuses or cannot finish, and the exit codes of its CLI."""

from __future__ import annotations

import enum


class ExitCode(enum.IntEnum):
    """The exit status of ``amfc-pin`` (the README's table lists the same)."""

    OK = 0
    BENCHMARK_FAILED = 1  # a benchmark failed or pytest did not run
    BAD_INPUT = 2  # one line ``amfc-pin: error: ...`` on stderr
    DIVERGED = 3  # a run diverged; a grid's reports are still written, the cell marked in ``status``
    STDOUT_FAILED = 4  # stdout could not be written (e.g. a full disk); the files were written
    INTERRUPTED = 130  # Ctrl-C (SIGINT)
    BROKEN_PIPE = 141  # stdout closed by its reader
    TERMINATED = 143  # SIGTERM


class AmfcPinError(ValueError):
    """Bad input or an impossible request; the message says what was wrong and what is accepted."""


class SimulationDiverged(AmfcPinError):
    """A closed-loop run left the finite, bounded state space.

    Attributes:
        time: Simulated time at which the divergence was detected [s].
        joint: 1-based index of the first offending joint.
        partial: The run up to the last finite sample before the divergence, where the simulator that
            raised keeps it (:class:`amfc_pin.plant.simulator.SimulationResult`), else None.
    """

    def __init__(self, message: str, time: float, joint: int) -> None:
        super().__init__(message)
        self.time = time
        self.joint = joint
        self.partial: object | None = None
