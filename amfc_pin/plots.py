"""Figures (matplotlib, Agg backend): the paper's Figs 2-3, and one run's time series."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from .report import save_figure
from .simulator import SimulationResult

if TYPE_CHECKING:
    from matplotlib.figure import Figure

LOAD_STYLES = {0.0: ("-", "tab:blue"), 2.5: ("--", "tab:orange"), 5.0: ("-.", "tab:red")}  # the paper's 3 loads


def _figure(figsize: tuple[float, float]) -> Figure:
    """A Figure on the Agg canvas, outside pyplot's global state."""
    from matplotlib.figure import Figure

    return Figure(figsize=figsize)


def build_paper_figure(results: dict[float, SimulationResult], title: str) -> Figure:
    """The paper's four panels for one command, AMFC at each load.

    (a) joint-2 command, reference model and response [deg]; (b) joint-2 position error x - q,
    magnified [deg]; (c) joint-2 control input [N·m]; (d) joint 3's adaptive feed-forward gain
    ΔK_r [N·m/rad]. Loads whose run diverged are absent; with none left, a note says so.
    """
    fig = _figure((11, 7.5))
    axes = fig.subplots(2, 2, sharex=True)
    (ax_a, ax_b), (ax_c, ax_d) = axes
    first = True
    for payload, res in sorted(results.items()):
        style, color = LOAD_STYLES.get(payload, (":", "tab:gray"))
        label = f"{payload:g} kg"
        t = res.t
        x, r = res.logs["x"], res.logs["r"]
        if first:
            ax_a.plot(t, np.degrees(r[:, 1]), color="black", lw=1.0, ls=(0, (6, 3)), label="command r₂")
            ax_a.plot(t, np.degrees(x[:, 1]), color="gray", lw=2.5, alpha=0.5, label="reference model x₂")
            first = False
        ax_a.plot(t, np.degrees(res.q[:, 1]), ls=style, color=color, lw=1.2, label=f"response q₂, {label}")
        ax_b.plot(t, np.degrees(x[:, 1] - res.q[:, 1]), ls=style, color=color, label=label)
        ax_c.plot(t, res.u[:, 1], ls=style, color=color, label=label)
        ax_d.plot(t, res.logs["delta_k_r"][:, 2], ls=style, color=color, label=label)
    ax_a.set(title="(a) joint 2: command, reference model, response", ylabel="joint 2 angle [deg]")
    ax_b.set(title="(b) joint 2 position error x₂ - q₂ (magnified)", ylabel="error [deg]")
    ax_c.set(title="(c) joint 2 control input", ylabel="torque u₂ [N·m]", xlabel="time [s]")
    ax_d.set(title="(d) joint 3 adaptive feed-forward gain", ylabel="ΔK_r,33 [N·m/rad]", xlabel="time [s]")
    for ax in axes.flat:
        ax.grid(True, alpha=0.3)
        if results:
            ax.legend(fontsize=8, title="load" if ax is not ax_a else None)
    if not results:
        fig.text(0.5, 0.5, "no run completed: every load diverged (see tracking.csv, status)", ha="center")
    fig.suptitle(title)
    fig.tight_layout()
    return fig


def paper_figure(results: dict[float, SimulationResult], title: str, path: str | Path) -> Path:
    """Write :func:`build_paper_figure` as a PNG, atomically."""
    return save_figure(build_paper_figure(results, title), path)


def run_figure(result: SimulationResult, title: str, path: str | Path) -> Path:
    """One run, every joint: reference and response [deg], error [deg], torque [N·m]."""
    n = result.q.shape[1]
    fig = _figure((9, 8))
    axes = fig.subplots(3, 1, sharex=True)
    x = result.logs["x"]
    for i in range(n):
        color = f"C{i}"
        axes[0].plot(result.t, np.degrees(x[:, i]), color=color, lw=2.5, alpha=0.4)
        axes[0].plot(result.t, np.degrees(result.q[:, i]), color=color, lw=1.0, label=f"joint {i + 1}")
        axes[1].plot(result.t, np.degrees(x[:, i] - result.q[:, i]), color=color, label=f"joint {i + 1}")
        axes[2].plot(result.t, result.u[:, i], color=color, label=f"joint {i + 1}")
    axes[0].set(ylabel="angle [deg]", title="reference model (thick) and response (thin)")
    axes[1].set(ylabel="error x - q [deg]")
    axes[2].set(ylabel="torque u [N·m]", xlabel="time [s]")
    for ax in axes:
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8)
    fig.suptitle(title)
    fig.tight_layout()
    return save_figure(fig, path)
