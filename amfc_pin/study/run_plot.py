"""The figure of one :class:`~amfc_pin.study.result.RunResult`: angles, tracking error, torques (matplotlib, Agg).

It sits beside the result rather than in ``report/`` so that ``RunResult.plot()`` can call it without an
import from a room above; matplotlib is imported on first use only.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from ..errors import AmfcPinError

if TYPE_CHECKING:
    from matplotlib.figure import Figure


def plot_run(result: Any, joints: list[int] | None = None) -> Figure:
    """Three panels of ``result`` against time [s], one colour per joint.

    (1) reference model x (a user's trajectory: its samples) (thick, pale) and response q (thin) [deg];
    (2) error x - q [deg];
    (3) commanded u (dashed) and applied torque (solid) [N·m], with the torque limits as dotted lines.
    The title names the controller, robot, drive, limit and engine; a divergence is marked by a
    vertical line at its time and named in the title.

    Args:
        result: The run, a :class:`~amfc_pin.study.result.RunResult` (not imported here: it imports this module).
        joints: 1-based joints to draw; None for all.

    Returns:
        A matplotlib Figure on the Agg canvas, outside pyplot's state (``fig.savefig(path)`` writes it).

    Raises:
        AmfcPinError: for a joint outside 1 … n.
    """
    from matplotlib.figure import Figure

    n = result.n
    chosen = list(range(1, n + 1)) if joints is None else list(joints)
    for j in chosen:
        if isinstance(j, bool) or not isinstance(j, (int, np.integer)) or not 1 <= j <= n:
            raise AmfcPinError(f"joints are 1 … {n} for this {n}-joint arm, got {j!r}")
    spec = result.spec
    fig = Figure(figsize=(9, 8))
    angle, error, torque = fig.subplots(3, 1, sharex=True)
    limit = spec.torque_limit
    for j in chosen:
        i, color = j - 1, f"C{(j - 1) % 10}"
        angle.plot(result.t, np.degrees(result.x[:, i]), color=color, lw=3.0, alpha=0.35)
        angle.plot(result.t, np.degrees(result.q[:, i]), color=color, lw=1.0, label=f"joint {j}")
        error.plot(result.t, np.degrees(result.x[:, i] - result.q[:, i]), color=color, label=f"joint {j}")
        torque.plot(result.t, result.u[:, i], color=color, lw=0.8, ls="--")
        torque.plot(result.t, result.u_applied[:, i], color=color, lw=1.2, label=f"joint {j}")
        if limit is not None:
            for sign in (1.0, -1.0):
                torque.axhline(sign * limit[i], color=color, lw=0.8, ls=":")
    what = "reference model x" if spec.reference is None else f"trajectory x ({spec.reference.name or 'given'})"
    angle.set(ylabel="angle [deg]", title=f"{what} (thick) and response q (thin)")
    error.set(ylabel="error x - q [deg]")
    shown = "commanded u (dashed), applied (solid)" + (", limits (dotted)" if limit is not None else "")
    torque.set(ylabel="torque [N·m]", xlabel="time [s]", title=shown)
    for ax in (angle, error, torque):
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8, loc="best")
        if result.diverged and result.diverged_time is not None:
            ax.axvline(result.diverged_time, color="black", lw=1.0, ls="-.")
    limit_text = "no limit" if limit is None else "limit " + ", ".join(f"{v:g}" for v in limit) + " N·m"
    title = f"{spec.controller} on {spec.robot}, {spec.motion_label}, {spec.payload:g} kg, drive {spec.drive}"
    title += f", {limit_text}"
    title += f" ({result.engine})"
    if result.diverged:
        title += f"\ndiverged at t = {result.diverged_time:.4f} s, joint {result.diverged_joint}"
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    return fig


__all__ = ["plot_run"]
