"""The rows of tracking.csv: one run's metrics per joint, with what ran (its spec and its resolved design)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import astuple, dataclass, fields
from typing import Any

import numpy as np

from ..control import registry
from .spec import DEFAULT_ROBOT, JointMetrics, RunSpec, inertia_ratios

AMFC = "amfc"  # the paper's method: the published errors (Tables II-III) are its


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
    robot: str = DEFAULT_ROBOT

    def fields(self) -> tuple[object, ...]:
        """The CSV fields in :data:`TRACKING_COLUMNS` order."""
        return astuple(self)


TRACKING_COLUMNS = tuple(f.name for f in fields(TrackingRow))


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
    if not spec.arm.design_reference:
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


def tracking_rows(spec: RunSpec, metrics: Sequence[JointMetrics] | None, status: str,
                  saturated_fraction: float | None) -> list[TrackingRow]:  # fmt: skip
    """Rows of tracking.csv of one run, one per joint.

    Args:
        spec: What ran.
        metrics: Its per-joint metrics; None if it diverged (the metric fields are then empty).
        status: ``ok`` or ``diverged: <message>``.
        saturated_fraction: Share of samples with a command beyond a limit [-]; None if diverged.
    """
    arm = spec.arm
    design = design_text(spec)
    resolved = spec.resolved_design
    design_fields = resolved.report_fields() if hasattr(resolved, "report_fields") else {}
    paper_motion = spec.start is None and spec.goal is None and spec.reference is None
    published = arm.published_max_error if paper_motion else None
    rows = []
    for joint, m in enumerate(metrics or [None] * arm.n, start=1):
        paper = published(spec.command, spec.payload, joint) if published and spec.controller == AMFC else None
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
                status=status,
                believed_model=believed_model(spec),
                ts_s=float(spec.ts),
                omega_rad_s=spec.resolved_omega,
                zeta=float(spec.zeta),
                duration_s=float(spec.duration),
                urdf=spec.urdf or arm.urdf_text,
                torque_limit_nm=None if spec.torque_limit is None else float(spec.torque_limit[joint - 1]),
                saturated_fraction=saturated_fraction,
                drive=spec.drive,
                design=design,
                robot=spec.robot,
                **design_fields,
            )
        )
    return rows


__all__ = ["TRACKING_COLUMNS", "TrackingRow", "design_text", "design_values", "tracking_rows", "value_text"]
