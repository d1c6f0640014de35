"""Kim & Shin (1983): every number this project takes from the paper, in one place.

Ours stand beside these, never in place of them. Where the paper is silent and a value had to be
chosen for one of its concepts (the "typical position"), the choice sits here too, marked as ours.
"""

from __future__ import annotations

from dataclasses import dataclass

# --- Section III: the motion --------------------------------------------------------------------
START_POSE_DEG = (-60.0, -180.0, 90.0)  # [deg] Section III, "Responses for the Step Input": the flat pose
GOAL_POSE_DEG = (-120.0, -135.0, 135.0)  # [deg] the raised pose
RAMP_T = 2.0  # [s] footnote 1's T, Section III "Responses for the Saturated Ramp Input"
COMMANDS = ("step", "ramp")
LOADS_KG = (0.0, 2.5, 5.0)  # [kg] Section III: no load, the 2.5 kg rated load, and 5 kg

# --- Section III, items (2)-(3): the reference model and Q -----------------------------------------
ZETA = 1.0  # [-] ζ_i, item (3)
OMEGA = {"step": 3.0, "ramp": 5.0}  # [rad/s] ω_i, item (3)
# Item (2) (READING.md: the scan lost one 10): weight 10 on each position error, 1 on each velocity error.
Q_POSITION_WEIGHT = 10.0
Q_VELOCITY_WEIGHT = 1.0

# Section II computes K_y, K_r at a "typical position" and does not say which. Ours (a choice):
# the midpoint of the paper's motion, (-90°, -157.5°, 112.5°).
TYPICAL_POSE_DEG = (-90.0, -157.5, 112.5)  # [deg]

# --- Tables II and III: the AMFC's maximum position tracking error [deg], by load [kg] ---------------
# Table II (step): the paper prints rows for 2.5 and 5 kg only (READING.md "Scan errors").
TABLE_II: dict[float, tuple[float, float, float]] = {
    2.5: (0.712, 0.692, 0.458),
    5.0: (1.407, 0.959, 0.793),
}
# Table III (saturated ramp).
TABLE_III: dict[float, tuple[float, float, float]] = {
    0.0: (0.089, 0.303, 0.244),
    2.5: (0.259, 0.511, 0.467),
    5.0: (0.592, 0.734, 0.731),
}
PAPER_MAX_ERROR_DEG = {"step": TABLE_II, "ramp": TABLE_III}


def paper_max_error(command: str, payload: float, joint: int) -> float | None:
    """The paper's AMFC max error [deg] for ``command`` at ``payload`` [kg], joint 1-3, or None."""
    row = PAPER_MAX_ERROR_DEG.get(command, {}).get(float(payload))
    return None if row is None or not 1 <= joint <= len(row) else row[joint - 1]


# --- Table IV: operations per control step ---------------------------------------------------------
@dataclass(frozen=True)
class PaperFormula:
    """Table IV's count for one method: a·n + b multiplications, c·n + d additions per control step.

    Attributes:
        method: The method's name as Table IV gives it.
        multiplications: (a, b).
        additions: (c, d).
    """

    method: str
    multiplications: tuple[int, int]
    additions: tuple[int, int]

    def at(self, n: int) -> tuple[int, int]:
        """(multiplications, additions) for ``n`` joints."""
        (a, b), (c, d) = self.multiplications, self.additions
        return a * n + b, c * n + d

    def text(self) -> str:
        """The formulas as printed, e.g. ``150n-48 / 131n-48``."""

        def one(slope: int, offset: int) -> str:
            return f"{slope}n" + (f"{offset:+d}" if offset else "")

        return f"{one(*self.multiplications)} / {one(*self.additions)}"


TABLE_IV = {
    "newton-euler": PaperFormula("Newton-Euler", (150, -48), (131, -48)),
    "amfc": PaperFormula("Kim-Shin (AMFC)", (14, 0), (13, 0)),
    "recursive-lagrangian": PaperFormula("recursive Lagrangian", (412, -277), (320, -201)),
    "dubowsky-desforges": PaperFormula("Dubowsky-DesForges", (33, 0), (26, 0)),
}
"""Table IV's formulas; keys ``newton-euler`` and ``amfc`` sit beside the rows we count."""
TABLE_IV_ONLY = ("recursive-lagrangian", "dubowsky-desforges")  # Table IV methods not implemented here
