"""The paper's study as a grid of runs, and its results: tracking.csv rows, Tables II and III."""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import astuple, dataclass, fields
from typing import Any

import numpy as np

from ..control import registry
from ..errors import SimulationDiverged
from ..paper import LOADS_KG, paper_max_error
from ..plant.simulator import SimulationResult
from .engine import run_outcome
from .executor import Executor
from .spec import PUMA, JointMetrics, RunSpec, inertia_ratios, joint_metrics, run

AMFC = "amfc"  # the paper's method: Tables II-III and Figs 2-3 report it


@dataclass(frozen=True)
class TrackingRow:
    """One row of tracking.csv (and of ``compare --out``): one run's metrics for one joint.

    The field names are the CSV's columns, in order (:data:`TRACKING_COLUMNS`).

    Attributes:
        controller: Registered controller name.
        command: ``step`` or ``ramp``; a user's trajectory is ``trajectory:NAME``.
        payload_kg: True payload [kg], never told to the controller.
        joint: 1-based joint index.
        max_error_deg: max_k |x_i - q_i| [deg]; None if the run diverged.
        rms_error_deg: RMS of x_i - q_i [deg]; None if diverged.
        max_abs_torque_nm: max_k |u_i| [N·m]; None if diverged.
        paper_max_error_deg: The paper's Table II/III value for the AMFC, None where it has none.
        status: ``ok`` or ``diverged: <message>``.
        believed_model: What the controller was told of the plant.
        ts_s: Sampling period [s].
        omega_rad_s: Reference-model ω [rad/s].
        zeta: Reference-model ζ [-].
        duration_s: Run length [s].
        amfc_form: AMFC rows: ``decoupled`` or ``full``; None for the others.
        amfc_design: AMFC rows: the design matrices used.
        q_weights: AMFC rows: Q's position and velocity weights.
        urdf: ``shipped``, or the plant's URDF path; on an arm other than the PUMA, ``--robot``'s value
            (an example-robot-data name, ``chain-N`` or a URDF path).
        torque_limit_nm: This joint's torque limit [N·m]; None (empty) for none.
        saturated_fraction: Share of the run's samples in which any joint's command exceeded its
            limit [-]; 0 without a limit, None if the run diverged.
        drive: The plant's drive train, ``ideal`` or ``puma560``.
        design: Every field of the design that ran, resolved, as ``name=value`` pairs
            (:func:`design_text`, e.g. ``k_p=9 k_v=6``).
        robot: The arm: ``puma600``, an example-robot-data name, ``chain-N`` or a URDF path.
    """

    controller: str
    command: str
    payload_kg: float
    joint: int
    max_error_deg: float | None
    rms_error_deg: float | None
    max_abs_torque_nm: float | None
    paper_max_error_deg: float | None
    status: str
    believed_model: str
    ts_s: float
    omega_rad_s: float
    zeta: float
    duration_s: float
    amfc_form: str | None = None
    amfc_design: str | None = None
    q_weights: str | None = None
    urdf: str = "shipped"
    torque_limit_nm: float | None = None
    saturated_fraction: float | None = None
    drive: str = "ideal"
    design: str = ""
    robot: str = PUMA

    def fields(self) -> tuple[object, ...]:
        """The CSV fields in :data:`TRACKING_COLUMNS` order."""
        return astuple(self)


TRACKING_COLUMNS = tuple(f.name for f in fields(TrackingRow))


@dataclass(frozen=True)
class Cell:
    """One run of the study and its outcome.

    Attributes:
        spec: What was run.
        metrics: Per-joint metrics, or None if the run diverged.
        status: ``ok`` or ``diverged: <message>``.
        result: The time series, kept only where a figure needs it (None otherwise, and if diverged).
        saturated_fraction: Share of samples with a command beyond a limit [-]; None if diverged.
        engine: ``pinocchio`` or ``compiled``: which closed loop ran it.
    """

    spec: RunSpec
    metrics: list[JointMetrics] | None
    status: str
    result: SimulationResult | None = None
    saturated_fraction: float | None = None
    engine: str = "pinocchio"


def run_cell(spec: RunSpec, keep_result: bool = False, engine: str = "pinocchio") -> Cell:
    """Run one cell; a divergence is recorded in its status instead of stopping the study.

    Args:
        spec: The run.
        keep_result: Keep its time series (on Pinocchio's loop, whatever ``engine`` says).
        engine: ``pinocchio``, or ``auto`` for the compiled loop where the controller has a compiled
            step (:func:`amfc_pin.study.engine.run_outcome`; the same run to about 1e-9 rad).
    """
    if engine != "pinocchio" and not keep_result:
        outcome = run_outcome(spec, engine)
        if outcome.metrics is None:
            status = (f"diverged: simulation diverged at t = {outcome.diverged_time_s:.4f} s:"
                      f" joint {outcome.diverged_joint} ({outcome.engine} loop)")  # fmt: skip
            return Cell(spec, None, status, engine=outcome.engine)
        return Cell(spec, outcome.metrics, "ok", None, outcome.saturated_fraction, outcome.engine)
    try:
        result = run(spec)
    except SimulationDiverged as exc:
        return Cell(spec, None, f"diverged: {exc}")
    return Cell(spec, joint_metrics(result), "ok", result if keep_result else None, result.saturated_fraction)


def run_grid(
    specs: Iterable[RunSpec],
    progress: Callable[[int, int, RunSpec], None] | None = None,
    keep_result: Callable[[RunSpec], bool] = lambda spec: False,
    workers: int | Executor = 1,
    engine: str = "pinocchio",
) -> list[Cell]:
    """Run every spec, calling ``progress(i, total, spec)`` as each starts (in-process) or ends (on a cluster).

    Only the time series that ``keep_result(spec)`` asks for are kept (the figures' runs): the rest
    are reduced to their metrics at once, so a long study's memory stays that of a few runs. The
    runs go to ``workers``, an :class:`~amfc_pin.study.executor.Executor` (or a worker count for a
    new one); each run is a pure function of its spec, so the cells (returned in ``specs`` order)
    are the same for any worker count.
    """
    items = [(spec, bool(keep_result(spec)), engine) for spec in specs]
    shown = None if progress is None else (lambda i, total, item: progress(i, total, item[0]))
    if isinstance(workers, Executor):
        return workers.map(_run_item, items, shown)
    with Executor(workers) as executor:
        return executor.map(_run_item, items, shown)


def _run_item(item: tuple[RunSpec, bool, str]) -> Cell:
    """:func:`run_cell` of one (spec, keep the time series, engine) item of a batch."""
    return run_cell(*item)


def paper_study(base: RunSpec | None = None, designs: dict[str, object] | None = None) -> list[RunSpec]:
    """The reproduction: every registered controller × step, ramp × 0, 2.5, 5 kg.

    The AMFC (the paper's method) believes the unloaded model; every other controller runs twice,
    with the unloaded and with the true model.

    Args:
        base: The settings every run shares (Ts, duration, ω, ζ, URDF).
        designs: A design per controller name; the others run with their defaults.
    """
    base = base or RunSpec(AMFC, "step")
    designs = designs or {}
    specs = []
    for command in ("step", "ramp"):
        for controller in registry.names():
            design = designs.get(controller)
            for belief in ("unloaded",) if controller == AMFC else ("unloaded", "true"):
                for payload in LOADS_KG:
                    specs.append(base.replace(controller=controller, command=command, payload=payload, belief=belief,
                                              design=design))  # fmt: skip
    return specs


def believed_model(spec: RunSpec) -> str:
    """What the controller was told of the plant: ``unloaded`` or ``true`` (the payload included).

    The AMFC is told the believed model's inertia D at the typical pose only (for K_y, K_r); the
    model-based controllers the whole believed model.
    """
    return spec.belief


def design_values(spec: RunSpec) -> dict[str, Any]:
    """Every field of the design that ``spec`` runs, resolved: what the controller is built from.

    A field left to a default that depends on the run is resolved (the model-based K_p = ω², K_v = 2ζω;
    the AMFC's F', M' by its form); on an arm other than the PUMA the design is the one scaled by the
    inertia rule (:func:`amfc_pin.control.registry.scaled_design`).
    """
    design = spec.resolved_design
    if spec.robot != PUMA:
        design = registry.scaled_design(design, inertia_ratios(spec.believed(), spec.arm.typical_pose))
    resolve = getattr(design, "resolved_values", None)
    if callable(resolve):
        return dict(resolve(spec.resolved_omega, float(spec.zeta)))
    by_form = getattr(design, "resolved", None)
    values = {}
    for f in fields(design):
        value = getattr(design, f.name)
        if value is None and callable(by_form):
            value = by_form(f.name)
        values[f.name] = value
    return values


def value_text(value: object) -> str:
    """A design value as one token: ``%.6g`` numbers, ``a,b,c`` per joint, ``a,b;c,d`` a matrix, ``none``."""
    if value is None:
        return "none"
    if isinstance(value, (bool, np.bool_)):
        return "true" if value else "false"
    if isinstance(value, str):
        return value
    array = np.asarray(value, dtype=float)
    if array.ndim == 0:
        return f"{float(array):.6g}"
    if array.ndim == 1:
        return ",".join(f"{v:.6g}" for v in array)
    return ";".join(",".join(f"{v:.6g}" for v in row) for row in array.reshape(array.shape[0], -1))


def design_text(spec: RunSpec) -> str:
    """The design ``spec`` runs as ``name=value`` pairs, e.g. ``k_p=9 k_v=6`` (:func:`design_values`)."""
    return " ".join(f"{name}={value_text(value)}" for name, value in design_values(spec).items())


def tracking_rows(cells: Iterable[Cell]) -> list[TrackingRow]:
    """Rows of tracking.csv, one per cell and joint."""
    rows = []
    for cell in cells:
        spec = cell.spec
        design = design_text(spec)
        design_fields = spec.resolved_design.report_fields() if hasattr(spec.resolved_design, "report_fields") else {}
        paper_motion = (spec.controller == AMFC and spec.robot == "puma600" and spec.start is None and spec.goal is None
                        and spec.reference is None)  # fmt: skip
        for joint, m in enumerate(cell.metrics or [None] * spec.arm.n, start=1):
            paper = paper_max_error(spec.command, spec.payload, joint) if paper_motion else None
            rows.append(
                TrackingRow(
                    controller=spec.controller,
                    command=spec.motion_label,
                    payload_kg=float(spec.payload),
                    joint=joint,
                    max_error_deg=None if m is None else m.max_error_deg,
                    rms_error_deg=None if m is None else m.rms_error_deg,
                    max_abs_torque_nm=None if m is None else m.max_abs_torque_nm,
                    paper_max_error_deg=paper,
                    status=cell.status,
                    believed_model=believed_model(spec),
                    ts_s=float(spec.ts),
                    omega_rad_s=spec.resolved_omega,
                    zeta=float(spec.zeta),
                    duration_s=float(spec.duration),
                    urdf=spec.urdf or ("shipped" if spec.robot == "puma600" else spec.robot),
                    torque_limit_nm=None if spec.torque_limit is None else float(spec.torque_limit[joint - 1]),
                    saturated_fraction=cell.saturated_fraction,
                    drive=spec.drive,
                    design=design,
                    robot=spec.robot,
                    **design_fields,
                )
            )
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
        if spec.controller != AMFC or spec.command != command:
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


def format_tracking(rows: list[TrackingRow]) -> str:
    """tracking.csv rows as an aligned text table (the command column as wide as its longest, a trajectory's name)."""
    cw = max([8] + [len(r.command) + 2 for r in rows])
    header = f"{'controller':<16}{'command':<{cw}}{'model':<10}{'load':>6}{'joint':>6}{'max err':>10}{'rms err':>10}"
    header += f"{'max |u|':>10}{'paper':>8}  status"
    units = f"{'':<16}{'':<{cw}}{'':<10}{'[kg]':>6}{'':>6}{'[deg]':>10}{'[deg]':>10}{'[N·m]':>10}{'[deg]':>8}"
    lines = [header, units]

    def num(v: object, width: int, digits: int) -> str:
        return f"{'—':>{width}}" if v is None else f"{v:>{width}.{digits}f}"

    for r in rows:
        lines.append(
            f"{r.controller:<16}{r.command:<{cw}}{r.believed_model:<10}{r.payload_kg:>6g}{r.joint:>6}"
            f"{num(r.max_error_deg, 10, 4)}{num(r.rms_error_deg, 10, 4)}{num(r.max_abs_torque_nm, 10, 1)}"
            f"{num(r.paper_max_error_deg, 8, 3)}  {r.status}"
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
        if c.spec.controller == AMFC and c.spec.command == command and c.result is not None
    }
