"""The controller registry: each controller module declares itself here once, and every command reads it.

A module ends with one :func:`register` call giving a :class:`ControllerType`; plug-ins register
through the entry points in :data:`PLUGIN_GROUP`. What an entry holds: docs/architecture.md.
"""

from __future__ import annotations

import dataclasses
import importlib
import importlib.metadata
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np
import pinocchio

from ..errors import AmfcPinError
from ..jit import MAT, VEC
from .base import Controller
from .reference import ReferenceTrajectory


@dataclass(frozen=True, eq=False)
class Setup:
    """What a controller is built from: only what a real controller could be told.

    Attributes:
        trajectory: Reference model and command: the desired motion.
        believed: The model the controller believes in (the unloaded arm by default; never the
            payload unless the run says ``belief = "true"``).
        typical_pose: Joint positions [rad] where fixed gains are computed from ``believed``.
        record: Keep per-step logs (reference state, command, adaptive gains).
        torque_limit: The actuators' torque limits τ_max [N·m], shape (n,): given only to a design
            that asks for anti-windup (``anti_windup = "conditional"``), from the run's limit; None
            for every other design, which is told nothing of the limit.
    """

    trajectory: ReferenceTrajectory
    believed: pinocchio.Model
    typical_pose: np.ndarray
    record: bool = True
    torque_limit: np.ndarray | None = None


@dataclass(frozen=True)
class StepInputs:
    """The measured and reference signals of one control step (for counting and timing a step).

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


class CountedDynamics(Protocol):
    """What a counted step is given (by :mod:`amfc_pin.opcount`): counting scalars and counted dynamics.

    Every method works on scalars that tally their operations; the dynamics are those of the
    controller's believed model, equal to Pinocchio's to rounding.
    """

    def wrap(self, array: np.ndarray) -> np.ndarray:
        """``array`` as an object array of counting scalars (costs nothing)."""
        ...

    def empty(self, n: int) -> np.ndarray:
        """An object array of ``n`` slots for counted outputs."""
        ...

    def rnea(self, q: Sequence[Any], qd: Sequence[Any], qdd: Sequence[Any]) -> list[Any]:
        """Inverse dynamics τ [N·m]."""
        ...

    def crba(self, q: Sequence[Any]) -> list[list[Any]]:
        """Joint-space inertia M(q) [kg·m²]."""
        ...

    def nonlinear_effects(self, q: Sequence[Any], qd: Sequence[Any]) -> list[Any]:
        """b(q, q̇) = C q̇ + g [N·m]."""
        ...

    def gravity(self, q: Sequence[Any]) -> list[Any]:
        """ĝ(q) [N·m], the generalized gravity torque."""
        ...

    def passivity_torque(
        self, q: Sequence[Any], qd: Sequence[Any], qd_r: Sequence[Any], qdd_r: Sequence[Any]
    ) -> list[Any]:
        """M(q) q̈_r + C(q, q̇) q̇_r + g(q) [N·m], C Christoffel-consistent (``computeCoriolisMatrix``'s)."""
        ...

    def slotine_li_torque(
        self,
        q: Sequence[Any],
        qd: Sequence[Any],
        qd_r: Sequence[Any],
        qdd_r: Sequence[Any],
        s: Sequence[Any],
        theta: np.ndarray,
        gain: np.ndarray,
    ) -> list[Any]:
        """Y_SL(q, q̇, q̇_r, q̈_r) θ̂ [N·m], then θ̂ ← θ̂ - diag(gain) Y_SLᵀ s.

        ``theta`` (10n floats, Pinocchio's parameter order) is θ̂: read, and updated in place with the
        counted result; ``gain`` (10n floats) is Ts Γ's diagonal in the same order. The counted code
        keeps θ̂ in its own link frames, as an implementation would; those conversions are not counted.
        """
        ...


@dataclass(frozen=True)
class TimedStep:
    """A controller's per-step computation, ready to time.

    Attributes:
        step: The timed call: the compiled code on preallocated inputs and outputs; returns the
            torque [N·m] (for the reference model, its next state [rad, rad/s]).
        reset: Restores any state ``step`` updates in place (e.g. adaptive gains).
    """

    step: Callable[[], np.ndarray]
    reset: Callable[[], None] = lambda: None


@dataclass(frozen=True)
class ExtraStep:
    """A computation counted and timed beside a controller's step, in a row of its own.

    Attributes:
        name: Its row's name (e.g. ``amfc-reference-model``).
        count: As :attr:`ControllerType.count`.
        timed: As :attr:`ControllerType.timed`.
        reference: ``reference(controller, inputs)``: what its first timed call must return.
    """

    name: str
    count: Callable[[Controller, StepInputs, CountedDynamics], np.ndarray]
    timed: Callable[[Controller, StepInputs, pinocchio.Model], TimedStep]
    reference: Callable[[Controller, StepInputs], np.ndarray]


STEP_TYPES = (VEC, VEC, VEC, VEC, MAT, MAT, MAT, VEC, VEC)
"""numba's types of ``kernel(q, qd, x, r, constants, state, chain, work, u)`` (:class:`CompiledStep`)."""


@dataclass(frozen=True)
class CompiledStep:
    """A controller's step in the compiled closed loop: one numba kernel and the arrays it runs on.

    The loop calls ``kernel(q, qd, x, r, constants, state, chain, work, u)`` once per sample, knowing
    nothing else of the controller:

    * ``q``, ``qd``: the measured positions [rad] and velocities [rad/s], shape (n,);
    * ``x``: the reference model's state [rad, rad/s], shape (2n,): positions, then velocities;
    * ``r``: the command [rad], shape (n,);
    * ``constants``: this object's ``constants``, read only;
    * ``state``: a copy of ``state`` made for the run, updated in place (adaptive gains, θ̂);
    * ``chain``: the believed model packed by :func:`amfc_pin.dynamics.chain.pack`, or an empty
      (0, P_WIDTH) array for a law that uses no model;
    * ``work``: ``work_size`` float64 values of scratch, zeroed once per run (a model-based step carves the
      chain's work arrays out of it with :func:`amfc_pin.dynamics.chain.work_views`);
    * ``u``: the output, the commanded torque [N·m], shape (n,).

    The kernel must not allocate; its numba types are :data:`STEP_TYPES`. The plant, the payload, the
    drive and the torque limit never reach it. A chain is checked against the believed model (1000
    states against ``pinocchio.aba``) before the run, as the plant is.

    Attributes:
        kernel: The numba function (:func:`amfc_pin.jit.njit`) of the signature above.
        constants: Its constants, C-contiguous float64, 2-D.
        state: Its initial state, C-contiguous float64, 2-D (copied for each run).
        chain: The packed believed chain, (n, P_WIDTH) or (0, P_WIDTH).
        work_size: Scratch values it needs [-].
        logs: ``logs(states)``: the controller's logs of a recorded run from its states, shape (K+1, *state.shape)
            for K samples: the initial state, then the state after each sample's call; the Pinocchio path's
            names and shapes (one row per sample). None for none beyond the loop's ``x`` and ``r``.
    """

    kernel: Any
    constants: np.ndarray
    state: np.ndarray
    chain: np.ndarray
    work_size: int = 0
    logs: Callable[[np.ndarray], dict[str, np.ndarray]] | None = None


@dataclass(frozen=True)
class ControllerType:
    """One registered controller.

    Attributes:
        name: Its name in the CSVs, the CLI and the reports (e.g. ``amfc``).
        summary: One line saying what it computes (the README's controller list).
        knows: What it is told of the plant (the README's "what each controller knows").
        design_type: Frozen dataclass of its gains or design, with units; ``design_type()`` is the
            shipped default.
        build: ``build(setup, design)``: the controller for one run.
        count: ``count(controller, inputs, dynamics)``: its step on counting scalars; returns the
            counted outputs (torque) as an object array.
        timed: ``timed(controller, inputs, model)``: its compiled step on ``inputs`` over preallocated
            buffers, ``model`` being the believed model.
        extra_steps: Computations counted and timed in rows of their own after the controller's
            (the AMFC's reference model, which the paper counts apart).
        needs: What it needs to know, for the README's table: (model structure, inertial parameters,
            gravity, joint acceleration).
        compiled: ``compiled(controller)``: its :class:`CompiledStep` for the compiled closed loop, or None
            (the run then takes the Pinocchio path, and its ``engine`` column says so).
    """

    name: str
    summary: str
    knows: str
    design_type: type
    build: Callable[[Setup, Any], Controller]
    count: Callable[[Controller, StepInputs, CountedDynamics], np.ndarray]
    timed: Callable[[Controller, StepInputs, pinocchio.Model], TimedStep]
    extra_steps: tuple[ExtraStep, ...] = ()
    needs: tuple[str, str, str, str] = ("?", "?", "?", "?")
    compiled: Callable[[Controller], CompiledStep] | None = None

    def default_design(self) -> Any:
        """The shipped design."""
        return self.design_type()

    def tunables(self, tops: Mapping[str, float] | None = None) -> dict[str, tuple[float, float]]:
        """The design fields ``tune`` searches: field name → (low, high) bounds, searched on a log scale.

        Args:
            tops: The largest value the sampled loop allows, per kind of :data:`SAMPLED_KINDS`: a field whose
                metadata says ``sampled = KIND`` has its box's top cut at ``tops[KIND]`` (in the field's unit,
                as the gain rule reads it). None: the declared boxes.

        Raises:
            AmfcPinError: when a cut leaves a field no box (the top below the declared low).
        """
        out = {}
        for f in dataclasses.fields(self.design_type):
            if "tune" not in f.metadata:
                continue
            low, high = (float(v) for v in f.metadata["tune"])
            kind = f.metadata.get("sampled")
            if tops is not None and kind in tops:
                high = min(high, float(tops[kind]))
                if high <= low:
                    raise AmfcPinError(f"controller {self.name!r}: at this sampling period {f.name} is stable only"
                                       f" up to {high:.4g}, below its search box's low {low:.4g}")  # fmt: skip
            out[f.name] = (low, high)
        return out

    def options(self) -> dict[str, dataclasses.Field]:
        """Its command-line options: flag → design field."""
        return {f.metadata["flag"]: f for f in dataclasses.fields(self.design_type) if "flag" in f.metadata}


SAMPLED_KINDS = ("damping", "rate")
"""Kinds of velocity feedback gain whose sampled loop bounds ``tune``'s box (field metadata ``sampled``):
``damping``, a gain K [N·m·s/rad] acting through the inertia (the loop's rate is Ts·λ(M⁻¹K)); ``rate``, a gain
[1/s] that the controller multiplies by its own inertia estimate (the loop's rate is Ts·K)."""


def scaled_design(design: Any, ratios: np.ndarray) -> Any:
    """``design`` for another arm: each field whose metadata says ``scale = "inertia"`` times m_i/m_ref.

    The default scaling rule: a gain in an inertia unit (N·m/rad, N·m·s/rad, the AMFC's F,
    F', M, M', Slotine-Li's Γ) is set for the PUMA, and on joint i of another arm it is multiplied by
    ``ratios[i]`` = m_i/m_ref, m_i = 1/(M⁻¹)_ii at the typical pose
    (:func:`amfc_pin.study.spec.inertia_ratios`). A scalar becomes one value
    per joint; a per-joint list is scaled entry by entry; an n×n matrix A becomes R^½ A R^½ (R =
    diag(ratios)); a field that takes one number only (``per_joint = False``) is multiplied by the
    geometric mean of the ratios. Gains in 1/s or 1/s² (Λ, the computed-torque K_p, K_v) stay as they are.

    Args:
        design: A controller's design dataclass.
        ratios: m_i/m_ref per joint [-], shape (n,), each > 0.
    """
    ratios = np.asarray(ratios, dtype=float)
    changes = {}
    for f in dataclasses.fields(design):
        if f.metadata.get("scale") != "inertia":
            continue
        value = getattr(design, f.name)
        if value is None and callable(getattr(design, "resolved", None)):
            value = design.resolved(f.name)  # e.g. the AMFC's F' = None: the form's default
        if value is None:
            continue
        if not f.metadata.get("per_joint", True):
            changes[f.name] = float(value) * float(np.exp(np.mean(np.log(ratios))))
            continue
        array = np.asarray(value, dtype=float)
        if (
            array.ndim > 2
            or (array.ndim and array.shape[0] != ratios.size)
            or (array.ndim == 2 and array.shape[1] != ratios.size)
        ):
            k = ratios.size
            raise AmfcPinError(f"design field {f.name} has shape {array.shape}; on a {k}-joint arm it takes one"
                               f" number, {k} values or a {k}×{k} matrix")  # fmt: skip
        if array.ndim == 2:
            root = np.sqrt(ratios)
            changes[f.name] = root[:, None] * array * root[None, :]
        else:
            changes[f.name] = tuple(float(v) for v in np.broadcast_to(array, ratios.shape) * ratios)
    return dataclasses.replace(design, **changes) if changes else design


_REGISTRY: dict[str, ControllerType] = {}
PLUGIN_GROUP = "amfc_pin.controllers"
"""Entry-point group of controller modules: ``NAME = "package.module"``; importing the module registers it."""


def load_plugins() -> None:
    """Import every controller module that an installed package declares in :data:`PLUGIN_GROUP`.

    Raises:
        AmfcPinError: naming the entry point, if its module fails to import.
    """
    for point in importlib.metadata.entry_points(group=PLUGIN_GROUP):
        try:
            importlib.import_module(point.value.split(":")[0])
        except Exception as exc:  # a broken plug-in is named, in one line, whatever it raised
            raise AmfcPinError(f"controller plug-in {point.name!r} ({point.value}) failed to import: {exc}") from None


def register(entry: ControllerType) -> ControllerType:
    """Add ``entry`` to the registry (replacing one of the same name); returns it."""
    if not entry.name or entry.name != entry.name.strip() or "," in entry.name:
        raise AmfcPinError(f"controller name {entry.name!r} must be a non-empty word without commas")
    if not (dataclasses.is_dataclass(entry.design_type) and entry.design_type.__dataclass_params__.frozen):
        raise AmfcPinError(f"controller {entry.name!r}: its design must be a frozen dataclass")
    _REGISTRY[entry.name] = entry
    return entry


def names() -> tuple[str, ...]:
    """The registered controllers' names, in registration order."""
    return tuple(_REGISTRY)


def get(name: str) -> ControllerType:
    """The registered controller ``name``.

    Raises:
        AmfcPinError: for an unknown name, listing the registered ones.
    """
    if isinstance(name, str) and name in _REGISTRY:
        return _REGISTRY[name]
    raise AmfcPinError(f"unknown controller {name!r}; accepted: {', '.join(_REGISTRY)}")


def step_names() -> tuple[str, ...]:
    """Every counted and timed step: each controller, then its extra steps, in registration order."""
    return tuple(name for entry in _REGISTRY.values() for name in (entry.name, *(e.name for e in entry.extra_steps)))


def step_owner(name: str) -> tuple[ControllerType, ExtraStep | None]:
    """The controller a step of :func:`step_names` belongs to, and the extra step (None for its own).

    Raises:
        AmfcPinError: for a name that is no step, listing the accepted ones.
    """
    for entry in _REGISTRY.values():
        if entry.name == name:
            return entry, None
        for extra in entry.extra_steps:
            if extra.name == name:
                return entry, extra
    raise AmfcPinError(f"unknown step {name!r}; accepted: {', '.join(step_names())}")


def takers(flag: str) -> tuple[str, ...]:
    """The controllers whose design has the command-line option ``flag``."""
    return tuple(name for name, entry in _REGISTRY.items() if flag in entry.options())
