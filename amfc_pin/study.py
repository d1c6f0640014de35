"""The paper's study as a grid of runs, and its reports: tracking.csv, Tables II and III."""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass, replace

from .controllers.amfc import Q_POSITION_WEIGHT, Q_VELOCITY_WEIGHT, default_design
from .errors import SimulationDiverged
from .experiment import JointMetrics, RunSpec, joint_metrics, run
from .paper import PAPER_LOADS_KG, paper_max_error
from .reference import DEFAULT_OMEGA
from .simulator import SimulationResult

TRACKING_COLUMNS = (
    "controller",
    "command",
    "payload_kg",
    "joint",
    "max_error_deg",
    "rms_error_deg",
    "max_abs_torque_nm",
    "paper_max_error_deg",
    "status",
    "believed_model",
    "ts_s",
    "omega_rad_s",
    "zeta",
    "duration_s",
    "amfc_form",
    "amfc_design",
    "q_weights",
    "urdf",
)


@dataclass(frozen=True)
class Cell:
    """One run of the study and its outcome.

    Attributes:
        spec: What was run.
        metrics: Per-joint metrics, or None if the run diverged.
        status: ``ok`` or ``diverged: <message>``.
        result: The time series, kept only where a figure needs it (None otherwise, and if diverged).
    """

    spec: RunSpec
    metrics: list[JointMetrics] | None
    status: str
    result: SimulationResult | None = None


def run_cell(spec: RunSpec, keep_result: bool = False) -> Cell:
    """Run one cell; a divergence is recorded in its status instead of stopping the study."""
    try:
        result = run(spec)
    except SimulationDiverged as exc:
        return Cell(spec, None, f"diverged: {exc}")
    return Cell(spec, joint_metrics(result), "ok", result if keep_result else None)


def run_grid(
    specs: Iterable[RunSpec],
    progress: Callable[[int, int, RunSpec], None] | None = None,
    keep_result: Callable[[RunSpec], bool] = lambda spec: False,
) -> list[Cell]:
    """Run every spec in order, calling ``progress(i, total, spec)`` before each.

    Only the time series that ``keep_result(spec)`` asks for are kept (the figures' runs): the rest
    are reduced to their metrics at once, so a long study's memory stays that of a few runs.
    """
    specs = list(specs)
    cells = []
    for i, spec in enumerate(specs):
        if progress is not None:
            progress(i, len(specs), spec)
        cells.append(run_cell(spec, keep_result(spec)))
    return cells


def paper_study(base: RunSpec | None = None) -> list[RunSpec]:
    """The reproduction: AMFC, and both baselines with the unloaded and the true model, × step, ramp × 0, 2.5, 5 kg."""
    base = base or RunSpec("amfc", "step")
    specs = []
    for command in ("step", "ramp"):
        for controller, beliefs in (("amfc", ("unloaded",)), ("computed-torque", ("unloaded", "true")),
                                    ("newton-euler", ("unloaded", "true"))):  # fmt: skip
            for belief in beliefs:
                for payload in PAPER_LOADS_KG:
                    specs.append(replace(base, controller=controller, command=command, payload=payload, belief=belief))
    return specs


def believed_model(spec: RunSpec) -> str:
    """What the controller was told of the plant: ``none`` for the AMFC, else ``unloaded``/``true``."""
    return "none" if spec.controller == "amfc" else spec.belief


def tracking_rows(cells: Iterable[Cell]) -> list[tuple[object, ...]]:
    """Rows of tracking.csv (:data:`TRACKING_COLUMNS`), one per cell and joint."""
    rows = []
    for cell in cells:
        spec = cell.spec
        omega = DEFAULT_OMEGA[spec.command] if spec.omega is None else spec.omega
        for joint, m in enumerate(cell.metrics or [None] * 3, start=1):
            paper = paper_max_error(spec.command, spec.payload, joint) if spec.controller == "amfc" else None
            values = (None, None, None) if m is None else (m.max_error_deg, m.rms_error_deg, m.max_abs_torque_nm)
            amfc = spec.controller == "amfc"
            q_pos, q_vel = spec.q_weights or (Q_POSITION_WEIGHT, Q_VELOCITY_WEIGHT)
            q_text = f"{q_pos:g} {q_vel:g}"
            design = (spec.design or default_design(spec.form)).summary() if amfc else None
            rows.append(
                (spec.controller, spec.command, float(spec.payload), joint, *values, paper, cell.status,
                 believed_model(spec), float(spec.ts), float(omega), float(spec.zeta), float(spec.duration),
                 spec.form if amfc else None, design, q_text if amfc else None, spec.urdf or "shipped")
            )  # fmt: skip
    return rows


TABLE_COLUMNS = (
    "load_kg",
    "joint1_deg",
    "joint1_paper_deg",
    "joint2_deg",
    "joint2_paper_deg",
    "joint3_deg",
    "joint3_paper_deg",
)


def paper_table_rows(cells: Iterable[Cell], command: str) -> list[tuple[object, ...]]:
    """Table II (step) or III (ramp) in the paper's layout: AMFC max error [deg] beside the paper's."""
    rows = []
    for cell in cells:
        spec = cell.spec
        if spec.controller != "amfc" or spec.command != command:
            continue
        metrics = cell.metrics
        row: list[object] = [float(spec.payload)]
        for joint in (1, 2, 3):
            row += [None if metrics is None else metrics[joint - 1].max_error_deg,
                    paper_max_error(command, spec.payload, joint)]  # fmt: skip
        rows.append(tuple(row))
    return rows


def format_paper_table(title: str, rows: list[tuple[object, ...]]) -> str:
    """A printable table: load rows, per joint ``ours (paper)`` and our share of the paper's value."""
    lines = [title, f"{'load [kg]':>9} | " + " | ".join(f"{'joint ' + str(j) + ' [deg]':>24}" for j in (1, 2, 3))]
    lines.append("-" * len(lines[1]))
    for row in rows:
        cells = []
        for j in range(3):
            ours, paper = row[1 + 2 * j], row[2 + 2 * j]
            text = "diverged" if ours is None else f"{ours:.3f}"
            if paper is not None and ours is not None:
                text += f" (paper {paper:.3f}, {100 * ours / paper:3.0f}%)"
            elif paper is None:
                text += " (paper —)"
            cells.append(f"{text:>24}")
        lines.append(f"{row[0]:>9g} | " + " | ".join(cells))
    return "\n".join(lines)


def format_tracking(rows: list[tuple[object, ...]]) -> str:
    """tracking.csv rows as an aligned text table."""
    header = f"{'controller':<16}{'command':<8}{'model':<10}{'load':>6}{'joint':>6}{'max err':>10}{'rms err':>10}"
    header += f"{'max |u|':>10}{'paper':>8}  status"
    units = f"{'':<16}{'':<8}{'':<10}{'[kg]':>6}{'':>6}{'[deg]':>10}{'[deg]':>10}{'[N·m]':>10}{'[deg]':>8}"
    lines = [header, units]

    def num(v: object, width: int, digits: int) -> str:
        return f"{'—':>{width}}" if v is None else f"{v:>{width}.{digits}f}"

    for r in rows:
        lines.append(
            f"{r[0]:<16}{r[1]:<8}{r[9]:<10}{r[2]:>6g}{r[3]:>6}{num(r[4], 10, 4)}{num(r[5], 10, 4)}"
            f"{num(r[6], 10, 1)}{num(r[7], 8, 3)}  {r[8]}"
        )
    return "\n".join(lines)


def any_diverged(cells: Iterable[Cell]) -> bool:
    """True if a cell of the grid diverged."""
    return any(c.metrics is None for c in cells)


def amfc_results(cells: Iterable[Cell], command: str) -> dict[float, SimulationResult]:
    """The AMFC runs of ``command`` that completed, by payload [kg]."""
    return {
        float(c.spec.payload): c.result
        for c in cells
        if c.spec.controller == "amfc" and c.spec.command == command and c.result is not None
    }
