"""One run's result, from either engine: its spec, its arrays named by what they hold, its metrics.

:func:`run` runs a :class:`~amfc_pin.study.spec.RunSpec` on the compiled loop where its controller has
a compiled step (else on Pinocchio) and returns a :class:`RunResult`; a diverged run returns its
samples up to the divergence instead of raising. ``run(spec, arrays=False)`` keeps the metrics only,
as a batch does (:mod:`amfc_pin.study.batch`).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from ..errors import AmfcPinError, SimulationDiverged
from ..plant.simulator import SimulationResult
from .engine import ENGINES, compiled_problem
from .rows import TrackingRow, tracking_rows
from .spec import JointMetrics, RunSpec, joint_metrics
from .spec import run as run_pinocchio
from .trajectory import Trajectory

if TYPE_CHECKING:
    import pandas
    from matplotlib.figure import Figure

    from ..engine.loop import CompiledResult, LoopProblem

STATUSES = ("ok", "diverged")


@dataclass(frozen=True, eq=False)
class RunResult:
    """One closed-loop run: what was run, on which engine, and its time series, sampled at t_k = k·Ts.

    With N + 1 samples recorded (fewer when the run diverged: the samples up to the divergence) and
    n joints. A result that kept its metrics only (``run(spec, arrays=False)``, a batch's) has every
    array None and empty ``logs`` (:attr:`has_arrays` is False); its metrics are the same.

    Attributes:
        spec: What was run, its ``design`` resolved (the registry's default where none was given).
        engine: ``compiled`` or ``pinocchio``.
        status: ``ok`` or ``diverged``.
        t: Sample times, shape (N+1,) [s].
        q: Joint positions, shape (N+1, n) [rad].
        qd: Joint velocities, shape (N+1, n) [rad/s].
        x: The reference model's positions, shape (N+1, n) [rad]; with ``spec.reference``, its samples.
        xd: The reference model's velocities, shape (N+1, n) [rad/s]; with ``spec.reference``, its
            (given or derived) velocities.
        u: The commanded torque, shape (N+1, n) [N·m].
        u_applied: The torque applied to the plant (``u`` saturated at the spec's torque limit),
            shape (N+1, n) [N·m].
        saturated: Whether any joint's command exceeded its limit, per sample, shape (N+1,).
        joint_names: The arm's joints, base to tool.
        logs: What the controller recorded, each of first dimension N+1: on Pinocchio the
            controller's own logs (the AMFC's adaptive gains among them); on the compiled loop
            ``x`` (reference state [rad, rad/s], (N+1, 2n)) and ``r`` (command [rad], (N+1, n)).
        diverged_time: When the run diverged [s]; None if it did not.
        diverged_joint: The 1-based joint that diverged; None if none.
        message: What diverged, as :class:`~amfc_pin.errors.SimulationDiverged` says it; empty if ok.
        plant_check: The compiled chains' checks against ``pinocchio.aba``; empty on Pinocchio.
        engine_metrics: Per-joint metrics as the engine computed them (the compiled loop's own, as a
            sweep's, or those of a result that kept no arrays); None to compute them from the arrays
            (:meth:`per_joint_metrics`).
        engine_saturation: The share of saturated samples as the engine counted it [-]; None to
            compute it from ``saturated`` (:attr:`saturated_fraction`).
    """

    spec: RunSpec
    engine: str
    status: str
    t: np.ndarray | None
    q: np.ndarray | None
    qd: np.ndarray | None
    x: np.ndarray | None
    xd: np.ndarray | None
    u: np.ndarray | None
    u_applied: np.ndarray | None
    saturated: np.ndarray | None
    joint_names: tuple[str, ...]
    logs: dict[str, np.ndarray] = field(default_factory=dict)
    diverged_time: float | None = None
    diverged_joint: int | None = None
    message: str = ""
    plant_check: str = ""
    engine_metrics: tuple[JointMetrics, ...] | None = field(default=None, repr=False)
    engine_saturation: float | None = field(default=None, repr=False)
    _rows: list[TrackingRow] | None = field(default=None, init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if self.status not in STATUSES:
            raise AmfcPinError(f"status must be one of {', '.join(STATUSES)}, got {self.status!r}")
        if self.t is None and (self.engine_metrics is None and self.status == "ok"):
            raise AmfcPinError("a RunResult without arrays needs its engine_metrics")

    # ---------------------------------------------------------------------------------------------
    # Constructors
    # ---------------------------------------------------------------------------------------------

    @classmethod
    def from_simulation(cls, spec: RunSpec, result: SimulationResult) -> RunResult:
        """A finished Pinocchio run (:func:`amfc_pin.study.spec.run`'s result)."""
        return cls._from_pinocchio(spec, result, "ok")

    @classmethod
    def from_diverged(cls, spec: RunSpec, exc: SimulationDiverged) -> RunResult:
        """A Pinocchio run that diverged: the samples of ``exc.partial`` (none if it holds none)."""
        partial = exc.partial
        if not isinstance(partial, SimulationResult):
            n = spec.arm.n
            empty = np.empty((0, n))
            partial = SimulationResult(np.empty(0), empty, empty, empty, {"x": np.empty((0, 2 * n))}, empty,
                                       np.zeros(0, dtype=bool))  # fmt: skip
        return cls._from_pinocchio(spec, partial, "diverged", float(exc.time), int(exc.joint), str(exc))

    @classmethod
    def _from_pinocchio(cls, spec: RunSpec, result: SimulationResult, status: str, time: float | None = None,
                        joint: int | None = None, message: str = "") -> RunResult:  # fmt: skip
        n = result.q.shape[1]
        reference = result.logs.get("x")
        if not isinstance(reference, np.ndarray) or reference.shape != (result.t.shape[0], 2 * n):
            raise AmfcPinError(f"controller {spec.controller!r} logs no reference state x of shape"
                               f" ({result.t.shape[0]}, {2 * n}) [rad, rad/s]; a RunResult needs it")  # fmt: skip
        return cls(
            spec=_resolved(spec),
            engine="pinocchio",
            status=status,
            t=result.t,
            q=result.q,
            qd=result.qd,
            x=reference[:, :n],
            xd=reference[:, n:],
            u=result.u,
            u_applied=result.u if result.applied is None else result.applied,
            saturated=np.zeros(result.t.shape[0], dtype=bool) if result.saturated is None else result.saturated,
            joint_names=spec.arm.joint_names,
            logs=dict(result.logs),
            diverged_time=time,
            diverged_joint=joint,
            message=message,
        )

    @classmethod
    def from_compiled(cls, spec: RunSpec, result: CompiledResult, problem: LoopProblem) -> RunResult:
        """A compiled run, recorded (``run_compiled(problem, record=True)``), cut at its divergence if any.

        The compiled loop records the samples up to the one it stopped at: all N+1 when finished, the
        sample whose torque was not finite included, the state that left the bound excluded (as on
        Pinocchio); later rows are zero and are dropped here.
        """
        from ..engine.loop import STATUS_OK, STATUS_TORQUE  # the compiled loop's own: loaded with it

        if result.t is None or result.q is None or result.qd is None or result.u is None or result.x is None:
            raise AmfcPinError("a RunResult needs a recorded compiled run: run_compiled(problem, record=True)")
        n = result.q.shape[1]
        ok = result.status == STATUS_OK
        rows = result.t.shape[0] if ok else result.step + (1 if result.status == STATUS_TORQUE else 0)
        u = result.u[:rows]
        limit = problem.drive[4]  # [N·m] per joint, inf for none
        reference = result.x[:rows]
        metrics, time, joint, message = _compiled_outcome(spec, result, problem)
        return cls(
            spec=_resolved(spec),
            engine="compiled",
            status="ok" if ok else "diverged",
            t=result.t[:rows],
            q=result.q[:rows],
            qd=result.qd[:rows],
            x=reference[:, :n],
            xd=reference[:, n:],
            u=u,
            u_applied=np.minimum(np.maximum(u, -limit), limit),  # the loop's saturation
            saturated=np.any((u > limit) | (u < -limit), axis=1),
            joint_names=spec.arm.joint_names,
            logs=_compiled_logs(spec, result, problem, rows),
            diverged_time=time,
            diverged_joint=joint,
            message=message,
            plant_check="; ".join(check.summary() for check in result.checks),
            engine_metrics=metrics,
        )

    @classmethod
    def from_compiled_metrics(cls, spec: RunSpec, result: CompiledResult, problem: LoopProblem) -> RunResult:
        """A compiled run that kept its metrics only (``run_compiled(problem, record=False)``): no arrays."""
        from ..engine.loop import STATUS_OK

        ok = result.status == STATUS_OK
        metrics, time, joint, message = _compiled_outcome(spec, result, problem)
        return cls(spec=_resolved(spec), engine="compiled", status="ok" if ok else "diverged", t=None, q=None,
                   qd=None, x=None, xd=None, u=None, u_applied=None, saturated=None, joint_names=spec.arm.joint_names,
                   diverged_time=time, diverged_joint=joint, message=message,
                   plant_check="; ".join(check.summary() for check in result.checks), engine_metrics=metrics,
                   engine_saturation=result.saturated_fraction if ok else None)  # fmt: skip

    @classmethod
    def from_metrics(cls, spec: RunSpec, metrics: Sequence[JointMetrics] | None, saturated_fraction: float = 0.0,
                     engine: str = "pinocchio", message: str = "simulation diverged") -> RunResult:  # fmt: skip
        """A metrics-only result made from given per-joint metrics, as a test plants a run.

        Args:
            spec: What ran.
            metrics: One :class:`~amfc_pin.study.spec.JointMetrics` per joint; None for a diverged run.
            saturated_fraction: Share of samples with a command beyond a limit [-] (ignored if diverged).
            engine: ``compiled`` or ``pinocchio``.
            message: A diverged run's :attr:`message` (its tracking rows say ``diverged: <message>``).
        """
        if engine not in ("compiled", "pinocchio"):
            raise AmfcPinError(f"engine must be compiled or pinocchio, got {engine!r}")
        ok = metrics is not None
        return cls(spec=_resolved(spec), engine=engine, status="ok" if ok else "diverged", t=None, q=None, qd=None,
                   x=None, xd=None, u=None, u_applied=None, saturated=None, joint_names=spec.arm.joint_names,
                   message="" if ok else message, engine_metrics=tuple(metrics) if ok else None,
                   engine_saturation=float(saturated_fraction) if ok else None)  # fmt: skip

    def without_arrays(self) -> RunResult:
        """This result with its metrics only: every array and log dropped, the metrics kept (computed first)."""
        if not self.has_arrays:
            return self
        metrics = self.per_joint_metrics()
        return dataclasses.replace(self, t=None, q=None, qd=None, x=None, xd=None, u=None, u_applied=None,
                                   saturated=None, logs={}, engine_metrics=None if metrics is None else tuple(metrics),
                                   engine_saturation=self.saturated_fraction)  # fmt: skip

    # ---------------------------------------------------------------------------------------------
    # Views
    # ---------------------------------------------------------------------------------------------

    @property
    def design(self) -> Any:
        """The controller's design (``spec.design``).

        On an arm other than the PUMA, as given: the run scales it per joint by inertia
        (:func:`amfc_pin.control.registry.scaled_design`).
        """
        return self.spec.design

    @property
    def n(self) -> int:
        """Number of joints."""
        return len(self.joint_names)

    @property
    def has_arrays(self) -> bool:
        """Whether the result holds its time series (False for a batch's metrics-only result)."""
        return self.t is not None

    @property
    def diverged(self) -> bool:
        """Whether the run diverged."""
        return self.status == "diverged"

    @property
    def saturated_fraction(self) -> float | None:
        """Share of the samples in which any joint's command exceeded its limit [-]; None if diverged."""
        if self.diverged:
            return None
        if self.engine_saturation is not None or self.saturated is None:
            return self.engine_saturation
        return float(np.mean(self.saturated)) if self.saturated.size else 0.0

    def raise_if_diverged(self) -> RunResult:
        """Return this result if the run finished.

        Raises:
            SimulationDiverged: if it diverged, with its time [s], 1-based joint and the partial run.
        """
        if self.diverged:
            raise SimulationDiverged(self.message, float(self.diverged_time or 0.0), int(self.diverged_joint or 0),
                                     self)  # fmt: skip
        return self

    def per_joint_metrics(self, partial: bool = False) -> list[JointMetrics] | None:
        """Max and RMS error x - q [deg] and max |u| [N·m] per joint; None if the run diverged.

        On Pinocchio, :func:`amfc_pin.study.spec.joint_metrics` of the run (as tracking.csv); on the
        compiled loop, the loop's own (as a sweep's runs.csv); the two agree to rounding.

        Args:
            partial: For a diverged run that kept its samples, the metrics of the samples up to the
                divergence (``simulate``'s summary) instead of None.
        """
        if self.diverged:
            if not (partial and self.has_arrays and self.t.size):
                return None
            logs = {"x": np.hstack([self.x, self.xd])}
            return joint_metrics(SimulationResult(self.t, self.q, self.qd, self.u, logs))
        if self.engine_metrics is not None or not self.has_arrays:
            return list(self.engine_metrics or ())
        logs = {"x": np.hstack([self.x, self.xd])}
        return joint_metrics(SimulationResult(self.t, self.q, self.qd, self.u, logs))

    def metrics(self) -> list[TrackingRow]:
        """This run's rows of tracking.csv, one per joint (:class:`~amfc_pin.study.rows.TrackingRow`).

        The very rows ``reproduce`` and ``compare`` write for the same spec: the same fields, the
        metrics empty (None) and ``status`` ``diverged: <message>`` when the run diverged. Computed
        once, then kept (a batch computes them where the run ran).
        """
        if self._rows is None:
            status = f"diverged: {self.message}" if self.diverged else "ok"
            rows = tracking_rows(self.spec, self.per_joint_metrics(), status, self.saturated_fraction)
            object.__setattr__(self, "_rows", rows)
        return list(self._rows)

    def _require_arrays(self, what: str) -> None:
        if not self.has_arrays:
            raise AmfcPinError(f"RunResult.{what} needs the time series, and this result kept its metrics only;"
                               " run it with amfc_pin.run(result.spec)")  # fmt: skip

    def to_pandas(self) -> pandas.DataFrame:
        """The time series as a DataFrame, one row per sample, columns named with their units.

        Columns (joints numbered from 1, as the CSVs): ``t_s``, ``q{i}_rad``, ``qd{i}_rad_s``,
        ``x{i}_rad``, ``xd{i}_rad_s``, ``r{i}_rad`` (the command, where the controller logs it),
        ``u{i}_nm`` (commanded), ``u_applied{i}_nm``, ``saturated``.
        ``DataFrame.attrs`` holds ``controller``, ``robot``, ``engine``, ``status``, ``joint_names``
        and, when diverged, ``diverged_time_s`` and ``diverged_joint``.

        Raises:
            AmfcPinError: if pandas is not installed (``pip install pandas``), or the result kept its
                metrics only.
        """
        self._require_arrays("to_pandas()")
        try:
            import pandas
        except ImportError:
            raise AmfcPinError("RunResult.to_pandas() needs pandas: pip install pandas") from None
        columns: dict[str, np.ndarray] = {"t_s": self.t}
        series = [("q", self.q, "rad"), ("qd", self.qd, "rad_s"), ("x", self.x, "rad"), ("xd", self.xd, "rad_s")]
        command = self.logs.get("r")
        if isinstance(command, np.ndarray) and command.shape == self.q.shape:
            series.append(("r", command, "rad"))
        series += [("u", self.u, "nm"), ("u_applied", self.u_applied, "nm")]
        for name, values, unit in series:
            for i in range(self.n):
                columns[f"{name}{i + 1}_{unit}"] = values[:, i]
        columns["saturated"] = self.saturated
        frame = pandas.DataFrame(columns)
        frame.attrs.update(controller=self.spec.controller, robot=self.spec.robot, engine=self.engine,
                           status=self.status, joint_names=list(self.joint_names))  # fmt: skip
        if self.diverged:
            frame.attrs.update(diverged_time_s=self.diverged_time, diverged_joint=self.diverged_joint)
        return frame

    def trajectory(self) -> Trajectory:
        """The motion this run tracked, as a :class:`~amfc_pin.study.trajectory.Trajectory` of t, x, ẋ and ẍ.

        ẍ [rad/s²] is the reference's own: for a run with a ``reference``, its (given or derived) ẍ;
        otherwise the reference model's at each sample, ẍ = ω²(r - x) - 2ζω ẋ (eq. 3) from the logged
        command r. ``spec.replace(reference=result.trajectory())`` runs it again as a user's trajectory.

        Raises:
            AmfcPinError: if the run diverged (its samples stop short) or logs no command r.
        """
        if self.diverged:
            raise AmfcPinError("a diverged run's reference stops at the divergence; trajectory() needs a finished run")
        if self.spec.reference is not None:
            _, xdd = self.spec.reference.derivatives(float(self.spec.ts))
        else:
            command = self.logs.get("r")
            if not isinstance(command, np.ndarray) or command.shape != self.x.shape:
                raise AmfcPinError(f"controller {self.spec.controller!r} logs no command r; trajectory() needs it")
            model = self.spec.reference_trajectory().model
            xdd = model.omega**2 * (command - self.x) - 2.0 * model.zeta * model.omega * self.xd
        return Trajectory(self.t, self.x, self.xd, xdd, name=self.spec.motion_label)

    def plot(self, joints: list[int] | None = None) -> Figure:
        """A figure of the run (:func:`amfc_pin.study.run_plot.plot_run`): angles, error, torques.

        Args:
            joints: 1-based joints to draw; None for all.

        Raises:
            AmfcPinError: for a result that kept its metrics only, or a joint outside 1 … n.
        """
        self._require_arrays("plot()")
        from .run_plot import plot_run

        return plot_run(self, joints)


def _compiled_divergence(spec: RunSpec, result: CompiledResult, problem: LoopProblem) -> str:
    """What diverged in a compiled run, worded as :class:`~amfc_pin.errors.SimulationDiverged` words it."""
    from ..engine.loop import STATUS_TORQUE

    time, joint = result.step * problem.ts, result.joint + 1
    if result.status == STATUS_TORQUE:
        what = f"torque from {spec.controller} is not finite"
    else:
        what = f"state is not finite or past the bound ±{problem.q_bound:.3g} rad"
    return f"simulation diverged at t = {time:.4f} s: joint {joint} {what}"


def _compiled_logs(spec: RunSpec, result: CompiledResult, problem: LoopProblem, rows: int) -> dict[str, np.ndarray]:
    """The loop's ``x`` and ``r`` for the ``rows`` samples kept, and the controller's own from its states (copies).

    Raises:
        AmfcPinError: for a step's log named ``x`` or ``r``, or not of one row per sample.
    """
    logs = {"x": result.x[:rows], "r": problem.commands[:rows]}
    if problem.step.logs is None or result.states is None:
        return logs
    for name, value in problem.step.logs(result.states[: rows + 1]).items():
        value = np.array(value, dtype=np.float64)
        if name in logs or value.ndim < 1 or value.shape[0] != rows:
            raise AmfcPinError(f"controller {spec.controller!r}: its compiled step's log {name!r} has shape"
                               f" {value.shape}; one row per sample ({rows}) and a name other than x and r are"
                               " accepted")  # fmt: skip
        logs[name] = value
    return logs


def _compiled_outcome(spec: RunSpec, result: CompiledResult, problem: LoopProblem
                      ) -> tuple[tuple[JointMetrics, ...] | None, float | None, int | None, str]:  # fmt: skip
    """A compiled run's per-joint metrics (None if it diverged), divergence time [s], 1-based joint and message."""
    from ..engine.loop import STATUS_OK

    if result.status == STATUS_OK:
        metrics = tuple(JointMetrics(float(np.degrees(e)), float(np.degrees(r)), float(m)) for e, r, m in
                        zip(result.max_error, result.rms_error, result.max_torque, strict=True))  # fmt: skip
        return metrics, None, None, ""
    return None, result.step * problem.ts, result.joint + 1, _compiled_divergence(spec, result, problem)


def _resolved(spec: RunSpec) -> RunSpec:
    """``spec`` with its design resolved (the registry's default where it gives none)."""
    return spec if spec.design is not None else spec.replace(design=spec.resolved_design)


def run(spec: RunSpec, engine: str = "auto", arrays: bool = True) -> RunResult:
    """Run ``spec`` and return its :class:`RunResult`; a divergence is a result (``status`` ``diverged``).

    Args:
        spec: The run.
        engine: ``auto`` (the compiled loop where the controller has a compiled step, else
            Pinocchio), ``compiled`` (refuse a controller without one) or ``pinocchio``. Both
            engines give the same trajectory to rounding.
        arrays: Keep the time series; False keeps the metrics only (the compiled loop then records
            nothing), as a batch's runs do.

    Raises:
        AmfcPinError: for a spec that is not a RunSpec, an unknown engine, ``compiled`` for a controller
            without a compiled step, or a compiled plant that fails its check against ``pinocchio.aba``.
    """
    if not isinstance(spec, RunSpec):
        raise AmfcPinError(f"a run is described by a RunSpec, got {type(spec).__name__}")
    if engine not in ENGINES:
        raise AmfcPinError(f"unknown engine {engine!r}; accepted: {', '.join(ENGINES)}")
    if engine != "pinocchio":
        problem = compiled_problem(spec)
        if problem is not None:
            from ..engine.loop import run_compiled  # only a compiled run loads the compiled loop

            if not arrays:
                return RunResult.from_compiled_metrics(spec, run_compiled(problem, record=False), problem)
            return RunResult.from_compiled(spec, run_compiled(problem, record=True), problem)
        if engine == "compiled":
            raise AmfcPinError(f"controller {spec.controller!r} (this design) has no compiled step; use engine auto")
    try:
        result = RunResult.from_simulation(spec, run_pinocchio(spec))
    except SimulationDiverged as exc:
        result = RunResult.from_diverged(spec, exc)
    return result if arrays else result.without_arrays()


__all__ = ["STATUSES", "RunResult", "run"]
