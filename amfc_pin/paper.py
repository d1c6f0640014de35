"""The paper's published numbers, for printing beside ours (never instead of ours)."""

from __future__ import annotations

# Table II: maximum position tracking error with a step command [deg], by load [kg];
# the paper prints rows for 2.5 and 5 kg only (READING.md "Scan errors").
TABLE_II: dict[float, tuple[float, float, float]] = {
    2.5: (0.712, 0.692, 0.458),
    5.0: (1.407, 0.959, 0.793),
}
# Table III: maximum position tracking error with a saturated ramp command [deg].
TABLE_III: dict[float, tuple[float, float, float]] = {
    0.0: (0.089, 0.303, 0.244),
    2.5: (0.259, 0.511, 0.467),
    5.0: (0.592, 0.734, 0.731),
}
PAPER_MAX_ERROR_DEG = {"step": TABLE_II, "ramp": TABLE_III}
PAPER_LOADS_KG = (0.0, 2.5, 5.0)  # Section III: no load, the 2.5 kg rated load, and 5 kg


def paper_max_error(command: str, payload: float, joint: int) -> float | None:
    """The paper's AMFC max error [deg] for ``command`` at ``payload`` [kg], joint 1-3, or None."""
    row = PAPER_MAX_ERROR_DEG.get(command, {}).get(float(payload))
    return None if row is None or not 1 <= joint <= len(row) else row[joint - 1]
