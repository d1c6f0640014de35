"""Table IV by execution: the operations each controller's step makes, counted by running its code.

Every controller's per-step arithmetic runs on counting scalars (:mod:`amfc_pin.counting`), with
every input wrapped — state, reference, command, gains, kernel constants, model constants — so no
work hides in an uncounted constant:

* ``amfc``: the decoupled AMFC law alone, :func:`amfc_pin.kernels.amfc_law` (its uncompiled
  ``py_func``: the very lines the compiled step runs);
* ``amfc-reference-model``: the reference model's update, :func:`amfc_pin.kernels.reference_update`
  (the trajectory generator, counted apart as the paper does);
* ``computed-torque``: :func:`~amfc_pin.kernels.tracking_acceleration` + CRBA + nonLinearEffects
  (:mod:`amfc_pin.dynamics`) + :func:`~amfc_pin.kernels.mass_times_plus`;
* ``newton-euler``: :func:`~amfc_pin.kernels.tracking_acceleration` + RNEA.

Kernel constants come from the controllers themselves, built as the experiment builds them (ζ = 1,
ω = 3 rad/s, Ts = 1 ms; nominal inertia at the robot's typical pose). The counts do not depend on
the state (the code has no data-dependent branch); the state only makes the values checkable.
"""

from __future__ import annotations

import sys
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from .commands import Command
from .controllers.amfc import AmfcController, nominal_inertia
from .controllers.computed_torque import ComputedTorqueController
from .controllers.newton_euler import NewtonEulerController
from .counting import Counted, OpCount, counting, unwrap, wrap
from .dynamics import Chain, chain_from_model, crba, nonlinear_effects, rnea
from .errors import AmfcPinError
from .kernels import amfc_law, mass_times_plus, reference_update, tracking_acceleration
from .reference import DEFAULT_OMEGA, DEFAULT_ZETA, ReferenceModel, ReferenceTrajectory
from .report import save_figure, write_csv
from .robots import CHAIN_SIZES, NAMED_ROBOTS, ROBOTS, Robot, load_robot
from .simulator import DEFAULT_TS

if TYPE_CHECKING:
    from matplotlib.figure import Figure

__all__ = [
    "COLUMNS",
    "CONTROLLERS",
    "PAPER",
    "CountRow",
    "PaperFormula",
    "StepInputs",
    "build_controllers",
    "command",
    "count_robot",
    "count_step",
    "count_table",
    "format_table",
    "plot_counts",
    "sample_inputs",
    "write_counts_csv",
    "write_table4",
]

CONTROLLERS = ("amfc", "amfc-reference-model", "computed-torque", "newton-euler")
COMMAND_STEP = 0.1  # [rad] command r = typical pose + this, for checkable values only (issue 4's choice)
SAMPLE_SEED = 0  # seed of the sample state (issue 4's choice; counts do not depend on it)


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


PAPER = {  # Table IV of Kim & Shin (1983)
    "newton-euler": PaperFormula("Newton-Euler", (150, -48), (131, -48)),
    "amfc": PaperFormula("Kim-Shin (AMFC)", (14, 0), (13, 0)),
    "recursive-lagrangian": PaperFormula("recursive Lagrangian", (412, -277), (320, -201)),
    "dubowsky-desforges": PaperFormula("Dubowsky-DesForges", (33, 0), (26, 0)),
}
"""Table IV's formulas; keys ``newton-euler`` and ``amfc`` sit beside the rows we count."""

PAPER_ONLY = ("recursive-lagrangian", "dubowsky-desforges")  # Table IV methods not implemented here

COLUMNS = (
    "robot",
    "n",
    "controller",
    "multiplications",
    "additions",
    "other_ops",
    "paper_multiplications",
    "paper_additions",
    "divisions",
    "sqrt_trig",
    "paper_method",
    "paper_recursive_lagrangian_multiplications",
    "paper_recursive_lagrangian_additions",
    "paper_dubowsky_desforges_multiplications",
    "paper_dubowsky_desforges_additions",
)
"""CSV columns: ``other_ops`` = divisions + sqrt_trig (square roots and sin/cos calls); ``paper_*``
is Table IV's formula at n for the method named in ``paper_method`` (empty where the paper has none
for this controller); the last four are Table IV's other methods at n, on every row."""


@dataclass(frozen=True)
class CountRow:
    """The counted operations of one controller's step on one robot.

    Attributes:
        robot: Robot name.
        n: Number of joints.
        controller: One of :data:`CONTROLLERS`.
        ops: The counts.
    """

    robot: str
    n: int
    controller: str
    ops: OpCount

    @property
    def paper(self) -> PaperFormula | None:
        """Table IV's formula for this controller, if the paper gives one."""
        return PAPER.get(self.controller)

    def csv_row(self) -> tuple[object, ...]:
        """The row's fields in :data:`COLUMNS` order."""
        paper = self.paper
        pm, pa = paper.at(self.n) if paper else (None, None)
        others = [v for key in PAPER_ONLY for v in PAPER[key].at(self.n)]
        o = self.ops
        return (
            self.robot,
            self.n,
            self.controller,
            o.multiplications,
            o.additions,
            o.other,
            pm,
            pa,
            o.divisions,
            o.sqrt_trig,
            paper.method if paper else None,
            *others,
        )


@dataclass(frozen=True)
class StepInputs:
    """The measured and reference signals of one control step.

    Attributes:
        q: Measured positions [rad], shape (n,).
        qd: Measured velocities [rad/s], shape (n,).
        x: Reference-model state [rad, rad/s], shape (2n,).
        r: Command now [rad], shape (n,).
        r_next: Command one sampling period on [rad], shape (n,).
    """

    q: np.ndarray
    qd: np.ndarray
    x: np.ndarray
    r: np.ndarray
    r_next: np.ndarray


def _trajectory(robot: Robot) -> ReferenceTrajectory:
    pose = robot.typical_pose
    model = ReferenceModel(DEFAULT_ZETA, DEFAULT_OMEGA["step"], DEFAULT_TS, robot.n)
    return ReferenceTrajectory(model, Command("step", pose.copy(), pose + COMMAND_STEP))


def build_controllers(robot: Robot) -> dict[str, Any]:
    """The three controllers on ``robot``, as the experiment builds them, reset to (typical pose, 0).

    Returns:
        ``{"amfc": AmfcController, "computed-torque": ..., "newton-euler": ...}``; each has its own
        reference trajectory (ζ = 1, ω = 3 rad/s, Ts = 1 ms, a step of :data:`COMMAND_STEP`).
    """
    pose, zero = robot.typical_pose, np.zeros(robot.n)
    controllers = {
        "amfc": AmfcController(_trajectory(robot), nominal_inertia(robot.model, pose), record=False),
        "computed-torque": ComputedTorqueController(_trajectory(robot), robot.model, record=False),
        "newton-euler": NewtonEulerController(_trajectory(robot), robot.model, record=False),
    }
    for controller in controllers.values():
        controller.reset(pose, zero)
    return controllers


def sample_inputs(trajectory: ReferenceTrajectory, seed: int = SAMPLE_SEED) -> StepInputs:
    """A seeded measured state near the trajectory's current state, and its reference signals."""
    rng = np.random.default_rng(seed)
    n = trajectory.model.n
    x = trajectory.x.copy()
    return StepInputs(
        q=x[:n] + rng.normal(0.0, 0.05, n),
        qd=x[n:] + rng.normal(0.0, 0.2, n),
        x=x,
        r=trajectory.r.copy(),
        r_next=np.asarray(trajectory.command(trajectory.model.ts), dtype=float),
    )


def _objects(values: Iterable[object]) -> np.ndarray:
    items = list(values)
    out = np.empty(len(items), dtype=object)
    out[:] = items
    return out


def count_step(name: str, controllers: dict[str, Any], chain: Chain, inputs: StepInputs) -> tuple[OpCount, np.ndarray]:
    """Run controller ``name``'s step on counting scalars.

    Args:
        name: One of :data:`CONTROLLERS`.
        controllers: From :func:`build_controllers` (their kernel constants are used).
        chain: The robot's dynamics constants, :func:`~amfc_pin.dynamics.chain_from_model` (floats).
        inputs: The step's signals.

    Returns:
        The counts, and the step's output as floats: torque [N·m] (n,), or for
        ``amfc-reference-model`` the next reference state [rad, rad/s] (2n,).
    """
    n = inputs.q.shape[0]
    q, qd, x, r = wrap(inputs.q), wrap(inputs.qd), wrap(inputs.x), wrap(inputs.r)
    amfc = controllers["amfc"]
    if name == "amfc":
        c, state, u = wrap(amfc.kernel_constants), wrap(amfc.initial_kernel_state()), np.empty(n, dtype=object)
        with counting() as ops:
            amfc_law.py_func(q, qd, x, r, c, state, u)
        return ops, unwrap(u)
    if name == "amfc-reference-model":
        coefficients, r_next = wrap(amfc.trajectory.model.per_joint_coefficients()), wrap(inputs.r_next)
        x_out = np.empty(2 * n, dtype=object)
        with counting() as ops:
            reference_update.py_func(x, r, r_next, coefficients, x_out)
        return ops, unwrap(x_out)
    if name not in ("computed-torque", "newton-euler"):
        raise AmfcPinError(f"unknown controller {name!r}; accepted: {', '.join(CONTROLLERS)}")
    c, counted_chain = wrap(controllers[name].kernel_constants), chain.map(Counted)
    a, u = np.empty(n, dtype=object), np.empty(n, dtype=object)
    with counting() as ops:
        tracking_acceleration.py_func(q, qd, x, r, c, a)
        if name == "newton-euler":
            u[:] = rnea(counted_chain, q, qd, a)
        else:
            m = np.array(crba(counted_chain, q), dtype=object)
            b = _objects(nonlinear_effects(counted_chain, q, qd))
            mass_times_plus.py_func(m, a, b, u)
    return ops, unwrap(u)


def count_robot(robot: Robot) -> list[CountRow]:
    """One :class:`CountRow` per controller of :data:`CONTROLLERS` on ``robot``."""
    controllers = build_controllers(robot)
    chain = chain_from_model(robot.model)
    inputs = sample_inputs(controllers["amfc"].trajectory)
    return [
        CountRow(robot.name, robot.n, name, count_step(name, controllers, chain, inputs)[0]) for name in CONTROLLERS
    ]


def count_table(names: Sequence[str], progress: Callable[[str], None] | None = None) -> list[CountRow]:
    """Count every controller on every robot of ``names`` (in order); ``progress(name)`` before each."""
    rows: list[CountRow] = []
    for name in names:
        if progress is not None:
            progress(name)
        rows.extend(count_robot(load_robot(name)))
    return rows


def write_counts_csv(path: str | Path, rows: Sequence[CountRow]) -> Path:
    """Write ``rows`` as CSV (:data:`COLUMNS`), atomically; returns the path."""
    return write_csv(path, COLUMNS, [row.csv_row() for row in rows])


def write_table4(path: str | Path) -> Path:
    """Table IV for the named robots (:data:`~amfc_pin.robots.NAMED_ROBOTS`) as CSV at ``path``."""
    return write_counts_csv(path, count_table(NAMED_ROBOTS))


def format_table(rows: Sequence[CountRow]) -> str:
    """Rows as text in Table IV's style, Table IV's formula at n beside our counts."""
    head = (
        f"{'robot':<10}{'n':>3}  {'controller':<22}{'mult.':>7}{'add.':>7}{'other':>7}   "
        f"{'Table IV method':<22}{'formula':<21}{'mult.':>7}{'add.':>7}"
    )
    lines = ["Operations per control step, counted by running the code, beside Table IV (Kim & Shin 1983)", head]
    lines.append("-" * len(head))

    def paper_part(formula: PaperFormula, n: int) -> str:
        pm, pa = formula.at(n)
        return f"{formula.method:<22}{formula.text():<21}{pm:>7}{pa:>7}"

    for i, row in enumerate(rows):
        o = row.ops
        ours = f"{row.robot:<10}{row.n:>3}  {row.controller:<22}{o.multiplications:>7}{o.additions:>7}{o.other:>7}   "
        lines.append((ours + paper_part(row.paper, row.n)) if row.paper else ours.rstrip())
        last_of_robot = i + 1 == len(rows) or rows[i + 1].robot != row.robot
        if last_of_robot:
            for key in PAPER_ONLY:
                blank = f"{row.robot:<10}{row.n:>3}  {'(paper only)':<22}{'':>21}   "
                lines.append(blank + paper_part(PAPER[key], row.n))
    lines.append("other = divisions + square roots and sin/cos calls (Table IV counts only mult. and add.)")
    return "\n".join(lines) + "\n"


_COLOURS = {  # one per controller, and for the paper-only methods
    "amfc": "tab:blue",
    "amfc-reference-model": "tab:cyan",
    "computed-torque": "tab:red",
    "newton-euler": "tab:green",
    "recursive-lagrangian": "tab:purple",
    "dubowsky-desforges": "tab:brown",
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
    for axis, kind, index in ((axes[0], "multiplications", 0), (axes[1], "additions", 1)):
        for name in CONTROLLERS:
            mine = sorted((row.n, getattr(row.ops, kind)) for row in chains if row.controller == name)
            if mine:
                axis.plot(*zip(*mine, strict=True), color=_COLOURS[name], lw=1.8, label=f"{name} (counted)")
            for row in (row for row in named if row.controller == name):
                axis.plot(row.n, getattr(row.ops, kind), _MARKERS.get(row.robot, "D"), color=_COLOURS[name], ms=7)
        for key, formula in PAPER.items():
            values = [formula.at(int(n))[index] for n in n_line]
            label = f"Table IV {formula.method}: {formula.text()}"
            axis.plot(n_line, values, "--", color=_COLOURS[key], lw=1.2, zorder=3, label=label)
        axis.set_xscale("log")
        axis.set_yscale("log")
        axis.xaxis.set_major_locator(FixedLocator([2, 3, 5, 7, 10, 20, 30]))
        axis.xaxis.set_major_formatter(ScalarFormatter())
        axis.xaxis.set_minor_formatter(NullFormatter())
        axis.set_xlabel("number of joints n [-]")
        axis.set_ylabel(f"{kind} per control step [-]")
        axis.grid(True, which="both", alpha=0.3)
        axis.set_title(kind.capitalize())
    handles, labels = axes[0].get_legend_handles_labels()
    robots = [r for r in _MARKERS if any(row.robot == r for row in named)]
    handles += [Line2D([], [], ls="", marker=_MARKERS[r], color="k") for r in robots]
    labels += robots
    figure.legend(handles, labels, loc="outside lower center", ncol=4, fontsize=8)
    figure.suptitle("Operations per control step: counted by execution (solid, markers) vs Table IV (dashed)")
    return figure


def command(out: Path | None, plot: Path | None, quiet: bool, robots: Sequence[str] | None = None) -> int:
    """Count every controller on each robot, print the table, write the CSV and the plot.

    Args:
        out: CSV path, or None for no CSV.
        plot: PNG path, or None for no plot.
        quiet: No progress on stderr (progress is shown only when stderr is a terminal anyway).
        robots: Robot names; None for all of :data:`~amfc_pin.robots.ROBOTS` (puma600, ur5, xarm7,
            chain-2 … chain-30).

    Returns:
        0 (exit status).

    Raises:
        AmfcPinError: for an unknown robot name (before any file is written).
    """
    names = ROBOTS if robots is None else tuple(robots)
    for name in names:
        if name not in ROBOTS:
            load_robot(name)  # raises, listing the accepted names
    show = not quiet and sys.stderr.isatty()

    def progress(name: str) -> None:
        sys.stderr.write(f"\rcounting operations on {name:<10}")
        sys.stderr.flush()

    rows = count_table(names, progress if show else None)
    if show:
        sys.stderr.write("\r" + " " * 40 + "\r")
        sys.stderr.flush()
    sys.stdout.write(format_table(rows))
    if out is not None:
        write_counts_csv(out, rows)
    if plot is not None:
        save_figure(plot_counts(rows), plot)
    return 0
