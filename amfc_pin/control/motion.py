"""Command inputs r(t) for the reference model: the paper's step and saturated ramp (footnote 1)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import AmfcPinError
from ..paper import COMMANDS, GOAL_POSE_DEG, RAMP_T, START_POSE_DEG
from ..validate import choice, finite_number


@dataclass(frozen=True)
class Command:
    """A joint-space command r(t) from ``start`` to ``goal``.

    Attributes:
        kind: ``"step"`` (r = goal for t ≥ 0) or ``"ramp"`` (footnote 1: r = start + c·t/T for
            t < T, then goal, with c = goal - start).
        start: Start pose [rad], shape (n,).
        goal: Goal pose [rad], shape (n,).
        ramp_time: Footnote 1's T [s]; used by the ramp only.
    """

    kind: str
    start: np.ndarray
    goal: np.ndarray
    ramp_time: float = RAMP_T

    def __post_init__(self) -> None:
        choice(self.kind, "command", COMMANDS)
        finite_number(self.ramp_time, "ramp time T [s]", minimum=0.0, strict=True)
        if np.shape(self.start) != np.shape(self.goal):
            raise AmfcPinError("command start and goal poses must have the same number of joints")

    def __call__(self, t: float) -> np.ndarray:
        """r(t) [rad] at time ``t`` [s] ≥ 0."""
        if self.kind == "step":
            return self.goal.copy()
        fraction = min(t / self.ramp_time, 1.0)
        return self.start + (self.goal - self.start) * fraction

    def samples_exact(self) -> bool:
        """Whether :meth:`samples` gives, to the bit, what calling the command at each time gives.

        True for float64 poses: both then compute each entry by the same float64 operations.
        """
        poses = (self.start, self.goal)
        return all(isinstance(p, np.ndarray) and p.dtype == np.float64 and p.ndim == 1 for p in poses)

    def samples(self, t: np.ndarray) -> np.ndarray:
        """The command at each time of ``t`` [s] ≥ 0, (len(t), n) [rad]: one row per time, as :meth:`__call__` gives."""
        if self.kind == "step":
            return np.broadcast_to(self.goal, (len(t), len(self.goal))).copy()
        fraction = np.minimum(t / self.ramp_time, 1.0)
        return self.start + (self.goal - self.start) * fraction[:, None]


def paper_command(kind: str) -> Command:
    """The paper's command of ``kind`` between its start and goal poses (Section III)."""
    return Command(kind, np.radians(START_POSE_DEG), np.radians(GOAL_POSE_DEG))
