"""Figures (matplotlib, Agg backend): Figs 2-3, one run, Table IV against n, Slotine-Li's inferred payload."""

from __future__ import annotations

import math
import textwrap
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ..opcount.table import REFERENCES, CountRow
from ..paper import LOADS_KG, TABLE_IV
from ..plant.arms import CHAIN_SIZES
from ..plant.puma600 import WRIST_CENTRE_FRAME
from ..study.feasibility import FAILURE_ERROR_DEG, FAILURE_TORQUE_FACTOR
from ..study.payload import PAYLOAD_LINK, PayloadEstimate, subscript
from ..study.result import RunResult
from .files import save_figure

if TYPE_CHECKING:
    from matplotlib.figure import Figure

    from ..study.sweep import RunRecord, SweepSpec

LOAD_STYLES = dict(zip(LOADS_KG, (("-", "tab:blue"), ("--", "tab:orange"), ("-.", "tab:red")), strict=True))


TITLE_WIDTH = 90  # [characters] a one-axes title longer than this is wrapped (96 ran off an 11-inch figure)


def _figure(figsize: tuple[float, float]) -> Figure:
    """A Figure on the Agg canvas, outside pyplot's global state."""
    from matplotlib.figure import Figure

    return Figure(figsize=figsize)


def build_paper_figure(results: dict[float, RunResult], title: str) -> Figure:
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


def paper_figure(results: dict[float, RunResult], title: str, path: str | Path) -> Path:
    """Write :func:`build_paper_figure` as a PNG, atomically."""
    return save_figure(build_paper_figure(results, title), path)


def build_run_figure(
    result: RunResult,
    title: str,
    torque_limit: np.ndarray | None = None,
    diverged: tuple[float, int] | None = None,
    reference: str = "reference model x",
) -> Figure:
    """One run, every joint: reference and response [deg], error [deg], commanded and applied torque [N·m].

    The reference model's output is dashed, the response solid, one colour per joint. With a torque
    limit the applied torque has a panel of its own beside the commanded one, and both show the
    limits ±τ_max as dash-dotted lines; a diverged run is drawn up to its divergence, marked by a
    vertical line on every panel.

    Args:
        result: The run (or its part up to a divergence), with its time series.
        title: The figure's title (the run's conditions: controller, payload, drive, limit).
        torque_limit: Per-joint limit [N·m], shape (n,); None for none.
        diverged: (time [s], 1-based joint) of the divergence; None for a run that finished.
        reference: What x is, for the legend and the panel's title (e.g. ``trajectory x (walk.csv)``).
    """
    from matplotlib.lines import Line2D

    n = result.n
    limited = torque_limit is not None
    fig = _figure((11, 10.5 if limited else 8.5))
    outside = {"loc": "center left", "bbox_to_anchor": (1.01, 0.5), "fontsize": 8}  # legends beside: nothing covered
    axes = fig.subplots(4 if limited else 3, 1, sharex=True)
    x = result.x
    applied = result.u_applied
    joints = [Line2D([], [], color=f"C{i}", lw=2, label=f"joint {i + 1}") for i in range(n)]
    for i in range(n):
        color = f"C{i}"
        axes[0].plot(result.t, np.degrees(x[:, i]), color=color, lw=1.6, ls=(0, (5, 3)))
        axes[0].plot(result.t, np.degrees(result.q[:, i]), color=color, lw=1.0)
        axes[1].plot(result.t, np.degrees(x[:, i] - result.q[:, i]), color=color)
        axes[2].plot(result.t, result.u[:, i], color=color, lw=1.0)
        if limited:
            axes[3].plot(result.t, applied[:, i], color=color, lw=1.0)
            for ax in axes[2:]:
                for sign in (1.0, -1.0):
                    ax.axhline(sign * float(torque_limit[i]), color=color, lw=0.9, ls="-.", alpha=0.8)
    styles = [Line2D([], [], color="black", lw=1.6, ls=(0, (5, 3)), label=reference),
              Line2D([], [], color="black", lw=1.0, label="response q")]  # fmt: skip
    axes[0].legend(handles=joints + styles, **outside)
    axes[0].set(ylabel="angle [deg]", title=f"{reference} (dashed) and response q (solid)")
    axes[1].set(ylabel="error x - q [deg]")
    axes[1].legend(handles=joints, **outside)
    limit_line = [Line2D([], [], color="black", lw=0.9, ls="-.", label="limit ±τ_max")]
    if limited:
        axes[2].set(ylabel="commanded u [N·m]", title="commanded torque (the limits dash-dotted)")
        axes[3].set(ylabel="applied u [N·m]", xlabel="time [s]", title="applied torque: commanded, saturated")
        bound = 1.15 * float(np.max(torque_limit))
        axes[3].set_ylim(-bound, bound)
        for ax in axes[2:]:
            ax.legend(handles=joints + limit_line, **outside)
    else:
        axes[2].set(ylabel="torque u [N·m]", xlabel="time [s]", title="commanded torque = applied (no limit)")
        axes[2].legend(handles=joints, **outside)
    if diverged is not None:
        when, joint = diverged
        for ax in axes:
            ax.axvline(when, color="tab:red", lw=1.2, ls="--")
        axes[0].text(when, 0.5, f" diverged at t = {when:.3f} s (joint {joint}) ", color="tab:red", ha="right",
                     va="center", fontsize=9, rotation=90, transform=axes[0].get_xaxis_transform())  # fmt: skip
        axes[0].set_xlim(right=when + 0.02 * max(when, float(result.t[-1]) or 1.0))
    for ax in axes:
        ax.grid(True, alpha=0.3)
    fig.suptitle(textwrap.fill(title, TITLE_WIDTH, break_on_hyphens=False))
    fig.tight_layout()
    return fig


def run_figure(
    result: RunResult,
    title: str,
    path: str | Path,
    torque_limit: np.ndarray | None = None,
    diverged: tuple[float, int] | None = None,
    reference: str = "reference model x",
) -> Path:
    """Write :func:`build_run_figure` as a PNG, atomically; returns its path."""
    return save_figure(build_run_figure(result, title, torque_limit, diverged, reference), path)


def build_payload_figure(estimates: dict[float, PayloadEstimate], title: str) -> Figure:
    """Slotine-Li's estimate of the carrying link k over time, one line per load, the true point mass dashed.

    (a) Δm̂_k [kg] against m_p; (b) Δĥ_k along the payload's direction m_p p [kg·m] against
    m_p |p|; (c) the part of Δĥ_k across that direction [kg·m] (zero for the truth). On the PUMA,
    k = 3 and p = p_wc, the wrist centre.
    """
    fig = _figure((9, 8.5))
    axes = fig.subplots(3, 1, sharex=True)
    for payload, est in sorted(estimates.items()):
        style, color = LOAD_STYLES.get(payload, (":", "tab:gray"))
        label = f"{payload:g} kg"
        wanted = est.true_delta_first_moment
        norm = float(np.linalg.norm(wanted))
        along = est.first_moment_along() * norm if norm else np.zeros_like(est.t)
        axes[0].plot(est.t, est.delta_mass, ls=style, color=color, label=f"estimate, {label}")
        axes[0].axhline(est.true_delta_mass, color=color, lw=0.8, ls=(0, (2, 2)))
        axes[1].plot(est.t, along, ls=style, color=color, label=f"estimate, {label}")
        axes[1].axhline(norm, color=color, lw=0.8, ls=(0, (2, 2)))
        axes[2].plot(est.t, est.first_moment_across(), ls=style, color=color, label=label)
    first = next(iter(estimates.values()), None)
    link, frame = (PAYLOAD_LINK, WRIST_CENTRE_FRAME) if first is None else (first.link, first.frame)
    k = subscript(link)
    where, p, u = ("the wrist centre", "p_wc", "u_wc") if frame == WRIST_CENTRE_FRAME else (frame, "p", "u")
    axes[0].set(title=f"(a) link {link} mass: change of the estimate (true: dotted)", ylabel=f"Δm̂{k} [kg]")
    axes[1].set(title=f"(b) link {link} first moment along {where} (true: m_p |{p}|, dotted)",
                ylabel=f"Δĥ{k} · {u} [kg·m]")  # fmt: skip
    axes[2].set(title=f"(c) link {link} first moment across that direction", ylabel=f"|Δĥ{k},⊥| [kg·m]",
                xlabel="time [s]")  # fmt: skip
    for ax in axes:
        ax.grid(True, alpha=0.3)
        if estimates:
            ax.legend(fontsize=8)
    fig.suptitle(title)
    fig.tight_layout()
    return fig


def payload_figure(estimates: dict[float, PayloadEstimate], title: str, path: str | Path) -> Path:
    """Write :func:`build_payload_figure` as a PNG, atomically."""
    return save_figure(build_payload_figure(estimates, title), path)


_COLOURS = {  # one per controller, and for the paper-only methods
    "amfc": "tab:blue",
    "amfc-reference-model": "tab:cyan",
    "computed-torque": "tab:red",
    "newton-euler": "tab:green",
    "recursive-lagrangian": "tab:purple",
    "dubowsky-desforges": "tab:brown",
    "slotine-li": "tab:olive",
    "passivity": "tab:pink",
    "pd-gravity": "tab:gray",
}
_MARKERS = {"puma600": "o", "ur5": "s", "xarm7": "^"}


def plot_counts(rows: Sequence[CountRow]) -> Figure:
    """Multiplications and additions per step against n on log-log axes, Table IV's formulas dashed.

    Chains are lines, the named robots markers. Returns a matplotlib Figure (Agg; no pyplot state).
    """
    from matplotlib.figure import Figure
    from matplotlib.lines import Line2D
    from matplotlib.ticker import FixedLocator, NullFormatter, ScalarFormatter

    figure = Figure(figsize=(11, 5.6), layout="constrained")
    axes = figure.subplots(1, 2, sharex=True)
    chains = [row for row in rows if row.robot.startswith("chain-")]
    named = [row for row in rows if not row.robot.startswith("chain-")]
    n_all = sorted({row.n for row in rows}) or list(CHAIN_SIZES)
    n_line = np.arange(min(n_all), max(n_all) + 1)
    steps = list(dict.fromkeys(row.controller for row in rows))
    colours = {name: _COLOURS.get(name, f"C{i}") for i, name in enumerate(steps)}
    for axis, kind, index in ((axes[0], "multiplications", 0), (axes[1], "additions", 1)):
        for name in steps:
            mine = sorted((row.n, getattr(row.ops, kind)) for row in chains if row.controller == name)
            if mine:
                axis.plot(*zip(*mine, strict=True), color=colours[name], lw=1.8)
            for row in (row for row in named if row.controller == name):
                axis.plot(row.n, getattr(row.ops, kind), _MARKERS.get(row.robot, "D"), color=colours[name], ms=7)
        for key, formula in TABLE_IV.items():
            values = [formula.at(int(n))[index] for n in n_line]
            label = f"Table IV {formula.method}: {formula.text()}"
            axis.plot(n_line, values, "--", color=_COLOURS[key], lw=1.2, zorder=3, label=label)
        for formula in REFERENCES.values():
            values = [formula.at(int(n))[index] for n in n_line]
            label = f"{formula.method} (reference, RBDA Table 10.1): {formula.text()}"
            axis.plot(n_line, values, ":", color="black", lw=1.2, zorder=3, label=label)
        axis.set_xscale("log")
        axis.set_yscale("log")
        ticks = sorted({t for t in (2, 3, 5, 7, 10, 20, 30) if n_all[0] <= t <= n_all[-1]} | set(n_all[:1] + n_all[-1:])
                       | {row.n for row in named})  # fmt: skip
        axis.xaxis.set_major_locator(FixedLocator(ticks))
        axis.set_xlim(n_all[0] / 1.12, n_all[-1] * 1.12)  # markers at the ends stay inside the axes
        axis.xaxis.set_major_formatter(ScalarFormatter())
        axis.xaxis.set_minor_formatter(NullFormatter())
        axis.set_xlabel("number of joints n [-]")
        axis.set_ylabel(f"{kind} per control step [-]")
        axis.grid(True, which="both", alpha=0.3)
        axis.set_title(kind.capitalize())
    # One entry per controller, whether it is drawn as a chain line, as markers on the named robots, or both.
    handles: list = [Line2D([], [], color=colours[name], lw=1.8 if chains else 0, marker=None if chains else "o",
                            label=f"{name} (counted)") for name in steps]  # fmt: skip
    labels = [h.get_label() for h in handles]
    more, more_labels = axes[0].get_legend_handles_labels()  # Table IV's formulas and the reference
    handles += more
    labels += more_labels
    robots = [r for r in _MARKERS if any(row.robot == r for row in named)]
    handles += [Line2D([], [], ls="", marker=_MARKERS[r], color="k") for r in robots]
    labels += robots
    figure.legend(handles, labels, loc="outside lower center", ncol=3, fontsize=8)
    figure.suptitle("Operations per control step: counted by execution (solid, markers) vs Table IV (dashed)")
    return figure


def pareto_figure(
    fronts: dict[str, list[tuple[float, float]]],
    clouds: dict[str, list[tuple[float, float]]],
    title: str,
    infeasible: dict[str, list[tuple[float, float]]] | None = None,
) -> Figure:
    """Mean max error [deg] against peak torque [N·m]: every controller's designs without a failed run, and its front.

    Args:
        fronts: Per controller, the non-dominated (peak torque [N·m], mean max error [deg]) points.
        clouds: Per controller, every point of a design none of whose training runs failed (drawn faint).
        title: The figure's title (the conditions: torque limit, drive, budget, training set).
        infeasible: Per controller, its designs some training run of which failed; drawn (as crosses) for a
            controller with no design free of failures, so that it is on the figure at all.
    """
    fig = _figure((8.5, 6.8))
    ax = fig.subplots()
    styles = ("-", "--", "-.", ":")
    markers = ("o", "s", "^", "D", "v", "P")
    for i, (name, front) in enumerate(fronts.items()):
        color, style, marker = f"C{i}", styles[i % len(styles)], markers[i % len(markers)]
        cloud = clouds.get(name, [])
        if cloud:
            ax.scatter(*zip(*cloud, strict=True), s=10, color=color, alpha=0.25, linewidths=0)
        if front:
            ax.step(*zip(*front, strict=True), where="post", color=color, ls=style, lw=1.8, marker=marker, ms=4,
                    label=f"{name} ({len(cloud)} without a failed run)")  # fmt: skip
            continue
        crosses = (infeasible or {}).get(name, [])
        label = f"{name}: every design failed a run" + (f" (× {len(crosses)} of them)" if crosses else "")
        if crosses:
            ax.scatter(*zip(*crosses, strict=True), s=18, color=color, marker="x", alpha=0.6, label=label)
        else:
            ax.plot([], [], color=color, label=label)
    ax.set(xscale="log", yscale="log", xlabel="peak commanded torque, max over joints and training runs [N·m]",
           ylabel="mean max tracking error, feasible training scenarios [deg]",
           title=textwrap.fill(title, TITLE_WIDTH, break_on_hyphens=False))  # fmt: skip
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8, loc="upper center", bbox_to_anchor=(0.5, -0.11), ncol=3)  # below the axes: covers nothing
    fig.tight_layout()
    return fig


CLASS_TITLES = {
    "feasible": "feasible scenarios (need ≤ 80 % of rated)",
    "marginal": "marginal scenarios (need 80-100 % of rated)",
    "infeasible": "infeasible scenarios (need > 100 % of rated)",
}  # the scenario classes of amfc_pin.study.feasibility.scenario_class


GroupKey = tuple[str, str, int, str]  # (controller, drive, delay [samples], scenario class)


def _failed_band_ticks(ax: object, bottom: float, top: float, band: float) -> None:
    """Log ticks from ``bottom`` to ``top`` [deg] only, and one tick labelled ``failed`` at ``band``."""
    from matplotlib.ticker import FixedLocator, FuncFormatter

    first, last = math.floor(math.log10(bottom)), math.ceil(math.log10(top))
    decades = [10.0**k for k in range(first, last + 1) if bottom <= 10.0**k <= top]
    minor = [m * 10.0**k for k in range(first, last + 1) for m in range(2, 10) if bottom <= m * 10.0**k <= top]
    ax.yaxis.set_major_locator(FixedLocator([*decades, band]))
    ax.yaxis.set_minor_locator(FixedLocator(minor))
    ax.yaxis.set_major_formatter(FuncFormatter(
        lambda v, _: "failed" if v == band else f"$10^{{{round(math.log10(v))}}}$"))  # fmt: skip
    ax.yaxis.set_minor_formatter(FuncFormatter(lambda v, _: ""))


def evaluation_figure(errors: dict[GroupKey, list[float]], failed: dict[GroupKey, int], controllers: Sequence[str],
                      drives: Sequence[str], delays: Sequence[int],
                      title: str) -> Figure:  # fmt: skip
    """The distribution of max error [deg] per controller and drive: one panel per delay and scenario class.

    Args:
        errors: (controller, drive, delay, class) → the max error over joints of each run that did not
            fail [deg].
        failed: The same keys → how many runs failed; each group's count is drawn as a red cross in a
            band above the data, labelled with the count, so no failed run is dropped from view.
        controllers: Controller names, in order.
        drives: Drive names, in order.
        delays: Computation delays [samples], one row of panels each.
        title: The figure's title.
    """
    classes = [c for c in CLASS_TITLES if any(k[3] == c for k in (*errors, *failed))] or ["feasible"]
    fig = _figure((4.6 * len(classes) + 1.0, 3.9 * len(delays) + 1.2))
    axes = np.atleast_2d(fig.subplots(len(delays), len(classes), sharey=True, squeeze=False))
    width = 0.8 / max(1, len(drives))
    finite = [v for values in errors.values() for v in values if v > 0.0]
    low, high = (min(finite), max(finite)) if finite else (0.1, 10.0)
    band = high * 4.0  # [deg] the row of failed runs, above every scored run
    for row, delay in enumerate(delays):
        for col, label in enumerate(classes):
            ax = axes[row, col]
            for j, drive in enumerate(drives):
                offset = (j - (len(drives) - 1) / 2) * width
                for i, name in enumerate(controllers):
                    key = (name, drive, delay, label)
                    data = errors.get(key, [])
                    if data:
                        parts = ax.boxplot([data], positions=[i + offset], widths=width * 0.9, patch_artist=True,
                                           showfliers=True)  # fmt: skip
                        parts["boxes"][0].set(facecolor=f"C{j}", alpha=0.5)
                    count = failed.get(key, 0)
                    if count:
                        ax.scatter([i + offset], [band], marker="x", color="tab:red", s=40, zorder=3)
                        ax.annotate(str(count), (i + offset, band), xytext=(0, 5), textcoords="offset points",
                                    ha="center", fontsize=7, color="tab:red")  # fmt: skip
            keys = [(name, drive, delay, label) for name in controllers for drive in drives]
            if not any(failed.get(key, 0) for key in keys):
                ax.text(0.5, band, "none", transform=ax.get_yaxis_transform(), color="tab:red", fontsize=7,
                        ha="center", va="center")  # fmt: skip
            ax.axhline(high * 2.0, color="tab:red", lw=0.6, ls=":")
            ax.set_xticks(range(len(controllers)), controllers, rotation=30, ha="right", fontsize=8)
            ax.set(yscale="log", ylim=(low / 2.0, band * 3.0))
            _failed_band_ticks(ax, low / 2.0, high * 2.0, band)
            first = [(controllers[0], drive, delay, label) for drive in drives]
            runs = ", ".join(f"{key[1]} {len(errors.get(key, [])) + failed.get(key, 0)}" for key in first)
            ax.set_title(f"{CLASS_TITLES[label]}, delay {delay}\nruns per box: {runs}", fontsize=9)
            ax.grid(True, which="both", axis="y", alpha=0.3)
        axes[row, 0].set_ylabel(f"delay {delay} [samples]\nmax error over joints, per run [deg]", fontsize=8)
    handles = [ax.plot([], [], color=f"C{j}", lw=6, alpha=0.5, label=f"drive {drive}")[0]
               for j, drive in enumerate(drives)]  # fmt: skip
    bounds = f"diverged, max error > {FAILURE_ERROR_DEG:g}° or commanded |u| > {FAILURE_TORQUE_FACTOR:g}× rated"
    handles.append(ax.scatter([], [], marker="x", color="tab:red",
                              label=f"failed runs (counted, above the dotted line): {bounds}"))  # fmt: skip
    fig.text(0.5, 0.005, "boxes: quartiles and median of the runs that did not fail; whiskers to 1.5 × the"
             " interquartile range; circles beyond", ha="center", va="bottom", fontsize=7)  # fmt: skip
    fig.legend(handles=handles, loc="lower center", ncol=len(handles), fontsize=8, frameon=False,
               bbox_to_anchor=(0.5, 0.02))  # fmt: skip
    fig.suptitle(title)
    fig.tight_layout(rect=(0.0, 0.06, 1.0, 1.0))
    return fig


def _numeric(values: Sequence[str]) -> list[float] | None:
    try:
        return [float(v) for v in values]
    except ValueError:
        return None


def sweep_figure(spec: SweepSpec, recs: Sequence[RunRecord]) -> Figure:
    """A sweep's max error against each axis, per controller.

    Each panel holds one axis: the median over the other axes (solid) and the 95th percentile (dashed)
    of each run's max error over joints [deg]; diverged runs are counted in the legend. Monte-carlo
    axes drawn from a distribution are scatter plots of every run.
    """
    from ..study.sweep import column_name, discrete_axes

    panels = [a for a in discrete_axes(spec) if len(spec.axes[a]) > 1]
    panels += [a for a, v in spec.axes.items() if a != "controller" and not isinstance(v, list)]
    panels = panels or ["controller"]
    cols = min(3, len(panels))
    rows = math.ceil(len(panels) / cols)
    fig = _figure((5.0 * cols, 3.6 * rows + 0.6))
    axes = np.atleast_1d(fig.subplots(rows, cols, squeeze=False)).ravel()
    controllers = spec.controllers()
    colors = {c: f"C{i}" for i, c in enumerate(controllers)}
    for ax, axis in zip(axes, panels, strict=False):
        column = column_name(axis)
        for controller in controllers:
            mine = [r for r in recs if r.values.get("controller", controllers[0]) == controller]
            if axis != "controller" and not isinstance(spec.axes[axis], list):
                ok = [r for r in mine if r.max_error_deg is not None]
                ax.scatter([float(r.values[column]) for r in ok], [r.max_error_deg for r in ok], s=6, alpha=0.5,
                           color=colors[controller], label=controller)  # fmt: skip
                continue
            values = list(dict.fromkeys(r.values[column] for r in mine))
            xs = _numeric(values) if axis != "controller" else None
            positions = xs if xs is not None else list(range(len(values)))
            med, p95, div = [], [], 0
            for value in values:
                errors = [r.max_error_deg for r in mine if r.values[column] == value and r.max_error_deg is not None]
                div += sum(r.diverged for r in mine if r.values[column] == value)
                med.append(float(np.median(errors)) if errors else np.nan)
                p95.append(float(np.percentile(errors, 95)) if errors else np.nan)
            label = controller + (f" ({div} diverged)" if div else "")
            ax.plot(positions, med, "o-", color=colors[controller], label=label)
            ax.plot(positions, p95, "--", color=colors[controller], alpha=0.6)
            if xs is None:
                ax.set_xticks(positions, values, rotation=20, fontsize=8)
        ax.set(xlabel=axis_label(column), ylabel="max |x - q| over joints [deg]", yscale="log")
        ax.grid(True, which="both", alpha=0.3)
    # One legend (every panel counts every run, so the labels are the same): in a spare panel, else
    # beside the last panel's axes, so that it covers no line.
    handles, labels = axes[0].get_legend_handles_labels()
    spare = list(axes[len(panels) :])
    for ax in spare:
        ax.set_visible(False)
    if spare:
        spare[0].set_visible(True)
        spare[0].axis("off")
        spare[0].legend(handles, labels, loc="center", fontsize=9, title="controller")
    else:
        axes[len(panels) - 1].legend(handles, labels, loc="upper left", bbox_to_anchor=(1.02, 1.0), fontsize=7)
    fig.suptitle(f"{spec.name}: {len(recs)} runs ({spec.mode}); median solid, 95th percentile dashed")
    fig.tight_layout()
    return fig


AXIS_LABELS = {  # a sweep axis' column → its label with units
    "payload": "payload [kg]",
    "ts": "sampling period Ts [s]",
    "duration": "duration [s]",
    "omega": "reference ω [rad/s]",
    "noise_q": "position noise σ_q [rad]",
    "noise_qd": "velocity noise σ_q̇ [rad/s]",
    "encoder_counts": "encoder [counts/rev]",
    "delay": "control delay [samples]",
    "model_error": "believed-model parameter error [-] (relative)",
    "torque_limit": "torque limit [N·m]",
}


def axis_label(column: str) -> str:
    """A sweep column's axis label with its unit (a design field, e.g. ``design_f_prime``, as F' [-])."""
    if column in AXIS_LABELS:
        return AXIS_LABELS[column]
    if column.startswith("design"):
        field = column.split(".", 1)[-1].split("_", 1)[-1] if "." in column else column.removeprefix("design_")
        names = {"f_prime": "AMFC F' (eq. 10)", "m_prime": "AMFC M' (eq. 11)", "f": "AMFC F (eq. 10)",
                 "m": "AMFC M (eq. 11)"}  # fmt: skip
        return names.get(field, f"design {field}")
    return column


def stability_figure(spec: SweepSpec, recs: Sequence[RunRecord]) -> Figure:
    """Stable (o) and diverged (x) runs over the spec's ``figure.x`` and ``figure.y`` axes, with the boundary.

    A point is diverged if any run at it diverged. The boundary at each x lies between the largest
    stable y below the smallest diverged y and that diverged y (their geometric mean, on log axes).
    """
    from ..study.sweep import column_name

    cx, cy = column_name(spec.figure["x"]), column_name(spec.figure["y"])
    points: dict[tuple[float, float], bool] = {}
    for r in recs:
        key = (float(r.values[cx]), float(r.values[cy]))
        points[key] = points.get(key, False) or r.diverged
    fig = _figure((9.0, 5.5))
    ax = fig.subplots()
    stable = [k for k, d in points.items() if not d]
    broken = [k for k, d in points.items() if d]
    if stable:
        ax.scatter(*zip(*stable, strict=True), marker="o", color="tab:green", label="stable")
    if broken:
        ax.scatter(*zip(*broken, strict=True), marker="x", color="tab:red", s=50, label="diverged")
    boundary = []
    for x in sorted({k[0] for k in points}):
        ys = sorted((k[1], d) for k, d in points.items() if k[0] == x)
        first_bad = next((y for y, d in ys if d), None)
        if first_bad is None:
            continue
        below = [y for y, d in ys if not d and y < first_bad]
        if below:
            boundary.append((x, math.sqrt(below[-1] * first_bad) if below[-1] > 0 else 0.5 * first_bad))
    if boundary:
        ax.plot(*zip(*boundary, strict=True), "k-", lw=1.5, label="stability boundary")
    ax.set(xlabel=axis_label(cx), ylabel=axis_label(cy), xscale="log", yscale="log")
    from matplotlib.ticker import FixedLocator, NullFormatter, NullLocator

    xs = sorted({k[0] for k in points})
    if xs:  # a tick at each swept value, written as the spec writes it
        ax.xaxis.set_major_locator(FixedLocator(xs))
        ax.xaxis.set_major_formatter(lambda value, _: f"{value:g}")
        ax.xaxis.set_minor_locator(NullLocator())
        ax.xaxis.set_minor_formatter(NullFormatter())
    case = textwrap.fill(f"{spec.name}: {_case_text(spec)}", 70, break_on_hyphens=False)
    ax.set_title(f"{case}\n{len(recs)} runs, stable or diverged")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(loc="upper left", bbox_to_anchor=(1.02, 1.0))  # beside the axes: it covers no point
    fig.tight_layout()
    return fig


_CASE_UNITS = {"payload": "kg", "duration": "s", "ts": "s", "omega": "rad/s"}  # a fixed setting's unit


def _case_text(spec: SweepSpec) -> str:
    """The settings every run of the sweep shares, e.g. ``amfc, step command, payload 5 kg, duration 4 s``."""
    fixed = dict(spec.fixed)
    parts = [str(fixed.pop("controller"))] if "controller" in fixed else []
    if "command" in fixed:
        parts.append(f"{fixed.pop('command')} command")
    for key, value in fixed.items():
        unit = _CASE_UNITS.get(key)
        parts.append(f"{key} {value:g} {unit}" if unit and isinstance(value, (int, float)) else f"{key} {value}")
    if spec.designs != "default":
        parts.append(f"{spec.designs} designs")
    return ", ".join(parts)
