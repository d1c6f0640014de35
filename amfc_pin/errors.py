"""One exception root for everything amfc-pin refuses or cannot finish."""

from __future__ import annotations


class AmfcPinError(ValueError):
    """Bad input or an impossible request; the message says what was wrong and what is accepted."""


class SimulationDiverged(AmfcPinError):
    """A closed-loop run left the finite, bounded state space.

    Attributes:
        time: Simulated time at which the divergence was detected [s].
        joint: 1-based index of the first offending joint.
    """

    def __init__(self, message: str, time: float, joint: int) -> None:
        super().__init__(message)
        self.time = time
        self.joint = joint
