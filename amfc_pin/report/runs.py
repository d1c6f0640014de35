"""One run's reports: its per-joint summary (errors, peaks, saturation) and its time series as a CSV."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..study.result import RunResult
from .files import SERIES_FLOAT_FORMAT, write_csv

DRIVE_TEXT = {"ideal": "ideal (no friction, no rotor inertia)",
              "puma560": "puma560 (rotor inertia and friction: Corke & Armstrong-Hélouvry 1994)"}  # fmt: skip


def saturation_summary(result: RunResult, limit_text: str) -> str:
    """The per-joint table: errors [deg], commanded and applied peaks [N·m], the limit and its saturated share.

    A diverged run is summarized over the samples it kept (up to the divergence).

    Args:
        result: The run, with its time series.
        limit_text: How the torque limit is named (``none``, ``rated (97.6, 186.4, 89.4 N·m)``, …).
    """
    spec = result.spec
    metrics = result.per_joint_metrics(partial=True) or []
    applied = result.u_applied
    share = float(np.mean(result.saturated)) if result.saturated.size else 0.0
    shared = f"; saturated in {100 * share:.1f} % of the samples (any joint)"
    lines = [f"drive {DRIVE_TEXT.get(spec.drive, spec.drive)}; torque limit {limit_text}"
             + (shared if spec.torque_limit is not None else " (applied = commanded)"),
             f"{'joint':>5} {'max |x-q| [deg]':>16} {'rms [deg]':>10} {'max |u| [N·m]':>14} {'applied [N·m]':>14}"
             f" {'limit [N·m]':>12} {'saturated [%]':>14}"]  # fmt: skip
    for j, m in enumerate(metrics, start=1):
        peak = float(np.max(np.abs(applied[:, j - 1])))
        if spec.torque_limit is None:
            limit, saturated = "none", "—"
        else:
            bound = float(spec.torque_limit[j - 1])
            limit, saturated = f"{bound:g}", f"{100 * float(np.mean(np.abs(result.u[:, j - 1]) > bound)):.1f}"
        lines.append(f"{j:>5} {m.max_error_deg:>16.4f} {m.rms_error_deg:>10.4f} {m.max_abs_torque_nm:>14.1f}"
                     f" {peak:>14.1f} {limit:>12} {saturated:>14}")  # fmt: skip
    return "\n".join(lines)


def write_run_csv(path: str | Path, result: RunResult) -> Path:
    """The run's time series (docs/csv.md), ``status`` ``ok`` on each row, ``diverged`` on a diverged run's last.

    Columns ``t_s``, then per joint ``q``, ``qd``, ``u``, ``x``, ``r`` and ``u_applied``, then ``status``;
    written atomically, ``%.10g``.
    """
    n = result.n
    series = (("q", "rad", result.q), ("qd", "rad_s", result.qd), ("u", "nm", result.u), ("x", "rad", result.x),
              ("r", "rad", result.logs["r"]), ("u_applied", "nm", result.u_applied))  # fmt: skip
    columns = ["t_s"] + [f"{key}{i + 1}_{unit}" for key, unit, _ in series for i in range(n)] + ["status"]
    last = len(result.t) - 1
    rows = ((float(result.t[k]), *(float(v) for _, _, a in series for v in a[k]),
             "diverged" if result.diverged and k == last else "ok") for k in range(len(result.t)))  # fmt: skip
    return write_csv(path, columns, rows, SERIES_FLOAT_FORMAT)
