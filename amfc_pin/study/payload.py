"""The payload Slotine-Li infers: the carrying link's estimated mass and first moment against the true point mass.

A payload is a point mass m_p at a frame on joint k, at p in joint k's frame (the paper's: the wrist
centre, on joint 3). It changes link k's parameters by Δm_k = m_p and Δh_k = m_p p (and its inertia by
m_p [p]×ᵀ[p]×); nothing else. Slotine-Li logs θ̂ at every step (``logs()["theta"]``);
:func:`payload_estimate` reads the change of link k's part of it since θ̂(0), against that truth.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np
import pinocchio

from ..errors import AmfcPinError
from ..paper import LOADS_KG
from ..plant.puma600 import WRIST_CENTRE_FRAME
from ..plant.simulator import SimulationResult
from .spec import RunSpec, run

PAYLOAD_LINK = 3  # the paper's payload hangs on link 3, at the wrist centre
CONTROLLER = "slotine-li"
SUBSCRIPTS = str.maketrans("0123456789", "₀₁₂₃₄₅₆₇₈₉")


def subscript(link: int) -> str:
    """``link`` in subscript digits (3 → ``₃``), for Δm̂₃ and Δĥ₃."""
    return str(link).translate(SUBSCRIPTS)


def link_parameters(theta: np.ndarray, link: int = PAYLOAD_LINK) -> np.ndarray:
    """Link ``link``'s (1-based) ten parameters from θ̂ (..., 10n): (m, h_x, h_y, h_z, I_xx … I_zz)."""
    theta = np.asarray(theta, dtype=float)
    return theta[..., 10 * (link - 1) : 10 * link]


def wrist_centre(model: pinocchio.Model, frame: str = WRIST_CENTRE_FRAME) -> np.ndarray:
    """p: ``frame`` (by default the PUMA's wrist centre, p_wc) in its joint's frame [m] (its placement)."""
    return np.array(model.frames[model.getFrameId(frame)].placement.translation, dtype=float)


def carrying_link(model: pinocchio.Model, frame: str = WRIST_CENTRE_FRAME) -> int:
    """The link (1-based joint number) whose parameters a payload at ``frame`` changes: the frame's joint."""
    return int(model.frames[model.getFrameId(frame)].parentJoint)


@dataclass(frozen=True)
class PayloadEstimate:
    """How far Slotine-Li's estimate of the carrying link k has moved toward the true payload, over one run.

    Attributes:
        payload_kg: The true payload m_p [kg] (never told to the controller).
        command: The run's command, ``step`` or ``ramp``.
        t: Sample times [s], shape (N+1,).
        delta_mass: m̂_k(t) - m̂_k(0) [kg], shape (N+1,).
        delta_first_moment: ĥ_k(t) - ĥ_k(0) [kg·m], in joint k's frame, shape (N+1, 3).
        true_delta_mass: m_p [kg].
        true_delta_first_moment: m_p p [kg·m], shape (3,).
        link: k, the link carrying the payload (3 on the PUMA).
        frame: The frame the payload hangs at (the PUMA's ``wrist_centre``).
    """

    payload_kg: float
    command: str
    t: np.ndarray
    delta_mass: np.ndarray
    delta_first_moment: np.ndarray
    true_delta_mass: float
    true_delta_first_moment: np.ndarray
    link: int = PAYLOAD_LINK
    frame: str = WRIST_CENTRE_FRAME

    def mass_fraction(self) -> np.ndarray:
        """Δm̂₃(t) / m_p [-] (NaN without a payload): 1 is the true mass."""
        if self.true_delta_mass == 0.0:
            return np.full_like(self.delta_mass, np.nan)
        return self.delta_mass / self.true_delta_mass

    def first_moment_along(self) -> np.ndarray:
        """Δĥ₃(t) projected on m_p p_wc, as a fraction of it [-] (NaN without a payload)."""
        wanted = self.true_delta_first_moment
        norm2 = float(wanted @ wanted)
        if norm2 == 0.0:
            return np.full(self.t.shape, np.nan)
        return self.delta_first_moment @ wanted / norm2

    def first_moment_across(self) -> np.ndarray:
        """|Δĥ₃(t) - its part along m_p p_wc| [kg·m]: how far off the payload's direction it moved."""
        along = self.first_moment_along()
        wanted = self.true_delta_first_moment
        if not np.any(wanted):
            return np.linalg.norm(self.delta_first_moment, axis=1)
        return np.linalg.norm(self.delta_first_moment - along[:, None] * wanted, axis=1)


def payload_estimate(
    result: SimulationResult,
    payload: float,
    believed: pinocchio.Model,
    command: str = "step",
    frame: str = WRIST_CENTRE_FRAME,
) -> PayloadEstimate:
    """The carrying link's estimate over a Slotine-Li run, against a point mass ``payload`` [kg] at ``frame``.

    Args:
        result: A Slotine-Li run with logs (``theta``: θ̂ used at each step).
        payload: The plant's true payload m_p [kg].
        believed: The model the controller was built on (its frame; θ̂(0) is the run's first log).
        command: The run's command (for the figure's title).
        frame: The frame the payload hangs at (default the PUMA's wrist centre).

    Raises:
        AmfcPinError: if the run has no θ̂ log (not a Slotine-Li run, or built without records), or
            ``believed`` has no frame ``frame``.
    """
    if not isinstance(frame, str) or not believed.existFrame(frame):
        raise AmfcPinError(f"frame {frame!r} is not a frame of the believed model")
    k = carrying_link(believed, frame)
    theta = result.logs.get("theta")
    if theta is None or theta.ndim != 2 or theta.shape[1] < 10 * k:
        raise AmfcPinError("the run has no θ̂ log (logs['theta']); run slotine-li with records kept")
    link = link_parameters(theta, k)
    delta = link - link[0]
    return PayloadEstimate(
        payload_kg=float(payload),
        command=command,
        t=np.asarray(result.t, dtype=float),
        delta_mass=delta[:, 0].copy(),
        delta_first_moment=delta[:, 1:4].copy(),
        true_delta_mass=float(payload),
        true_delta_first_moment=float(payload) * wrist_centre(believed, frame),
        link=k,
        frame=frame,
    )


def payload_runs(base: RunSpec | None = None, loads: Iterable[float] = LOADS_KG) -> dict[float, PayloadEstimate]:
    """Slotine-Li on ``base``'s settings at each load, and the payload it infers, by load [kg].

    Args:
        base: Command, Ts, duration, design, belief... of the runs (its controller must be
            ``slotine-li``); default the paper's step at Ts = 1 ms, believing the unloaded arm.
        loads: The true payloads [kg].

    Raises:
        AmfcPinError: for a base spec of another controller.
        SimulationDiverged: if a run diverges.
    """
    base = base or RunSpec(CONTROLLER)
    if base.controller != CONTROLLER:
        raise AmfcPinError(f"the payload estimate is Slotine-Li's; the run is {base.controller!r}")
    out = {}
    frame = base.payload_frame or base.arm.tool_frame
    for load in loads:
        spec = base.replace(payload=float(load))
        out[float(load)] = payload_estimate(run(spec), spec.payload, spec.believed(), spec.command, frame)
    return out


def format_estimates(estimates: dict[float, PayloadEstimate]) -> str:
    """The end-of-run estimates as a text table: Δm̂_k, Δĥ_k along and across the payload's direction."""
    k = subscript(next(iter(estimates.values())).link if estimates else PAYLOAD_LINK)
    lines = [
        f"{'load':>6}  {f'Δm̂{k} end':>9}  {'true':>6}  {'fraction':>8}  {'peak':>6}  {f'Δĥ{k} along':>10}"
        f"  {'across':>8}",
        f"{'[kg]':>6}  {'[kg]':>9}  {'[kg]':>6}  {'[-]':>8}  {'[-]':>6}  {'[-]':>10}  {'[kg·m]':>8}",
    ]
    for load, est in sorted(estimates.items()):
        fraction, along = est.mass_fraction(), est.first_moment_along()

        def num(values: np.ndarray, pick: str) -> str:
            if np.all(np.isnan(values)):
                return "—"
            return f"{(values[-1] if pick == 'end' else np.nanmax(values)):.3f}"

        lines.append(
            f"{load:>6g}  {est.delta_mass[-1]:>9.3f}  {est.true_delta_mass:>6.3g}  {num(fraction, 'end'):>8}"
            f"  {num(fraction, 'peak'):>6}  {num(along, 'end'):>10}  {est.first_moment_across()[-1]:>8.3f}"
        )
    return "\n".join(lines)
