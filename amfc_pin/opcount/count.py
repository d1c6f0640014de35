"""Table IV by execution: the operations each registered controller's step makes, counted by running its code.

Every input is wrapped in a counting scalar, so no work hides in an uncounted constant; each registry
entry's ``count`` says what its step is. docs/architecture.md and docs/methods.md.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from .. import signals
from ..control import registry
from ..control.base import Controller
from ..control.motion import Command
from ..control.reference import ReferenceModel, ReferenceTrajectory
from ..paper import OMEGA, ZETA
from ..plant.arms import Robot, load_robot
from ..plant.simulator import DEFAULT_TS
from . import adaptive
from .counting import Counted, OpCount, counting, unwrap, wrap
from .dynamics import ZERO, Chain, chain_from_model, crba, nonlinear_effects, rnea
from .table import CountRow

COMMAND_STEP = 0.1  # [rad] command r = typical pose + this, for checkable values only (a choice; counts ignore it)
SAMPLE_SEED = 0  # seed of the sample state (a choice; counts do not depend on it)


class CountedChain:
    """:class:`~amfc_pin.control.registry.CountedDynamics` of one robot: its chain on counting scalars."""

    def __init__(self, chain: Chain) -> None:
        self.chain = chain.map(Counted)
        self.frame_maps = adaptive.frame_maps(chain)
        """T_k per link: Pinocchio's parameters to the chain's turned frames (offline, not counted)."""

    def wrap(self, array: np.ndarray) -> np.ndarray:
        """``array`` as counting scalars."""
        return wrap(array)

    def empty(self, n: int) -> np.ndarray:
        """``n`` object slots."""
        return np.empty(n, dtype=object)

    def rnea(self, q: Sequence[Any], qd: Sequence[Any], qdd: Sequence[Any]) -> list[Any]:
        """Counted RNEA [N·m]."""
        return rnea(self.chain, q, qd, qdd)

    def crba(self, q: Sequence[Any]) -> list[list[Any]]:
        """Counted CRBA [kg·m²]."""
        return crba(self.chain, q)

    def nonlinear_effects(self, q: Sequence[Any], qd: Sequence[Any]) -> list[Any]:
        """Counted b(q, q̇) [N·m]."""
        return nonlinear_effects(self.chain, q, qd)

    def gravity(self, q: Sequence[Any]) -> list[Any]:
        """Counted ĝ(q) [N·m]: RNEA with structural-zero q̇, q̈ (:func:`~amfc_pin.opcount.adaptive.gravity`)."""
        return adaptive.gravity(self.chain, q)

    def passivity_torque(
        self, q: Sequence[Any], qd: Sequence[Any], qd_r: Sequence[Any], qdd_r: Sequence[Any]
    ) -> list[Any]:
        """Counted one-pass M q̈_r + C q̇_r + g [N·m] (:func:`~amfc_pin.opcount.adaptive.passivity_torque`)."""
        return adaptive.passivity_torque(self.chain, q, qd, qd_r, qdd_r)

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
        """Counted O(n) Y_SL θ̂ [N·m] and its update (:func:`~amfc_pin.opcount.adaptive.slotine_li_torque`).

        θ̂ and Ts Γ go into the turned frames (θ̂'_k = T_k θ̂_k, Γ'_k = T_k Γ_k T_kᵀ) as fresh
        counting scalars, uncounted: an implementation keeps them there. The updated θ̂' comes back
        into ``theta`` as floats in Pinocchio's order (T_k⁻¹ θ̂'_k), uncounted too.
        """
        return self._slotine_li(adaptive.slotine_li_torque, q, qd, qd_r, qdd_r, s, theta, gain)

    def slotine_li_torque_explicit(
        self,
        q: Sequence[Any],
        qd: Sequence[Any],
        qd_r: Sequence[Any],
        qdd_r: Sequence[Any],
        s: Sequence[Any],
        theta: np.ndarray,
        gain: np.ndarray,
    ) -> list[Any]:
        """As :meth:`slotine_li_torque`, with Y formed by the recursive regressor (O(n²); for comparison)."""
        return self._slotine_li(adaptive.slotine_li_torque_explicit, q, qd, qd_r, qdd_r, s, theta, gain)

    def _slotine_li(
        self, algorithm: Callable[..., list[Any]], q: Sequence[Any], qd: Sequence[Any], qd_r: Sequence[Any],
        qdd_r: Sequence[Any], s: Sequence[Any], theta: np.ndarray, gain: np.ndarray,
    ) -> list[Any]:  # fmt: skip
        maps = self.frame_maps
        turned = [list(wrap(t @ theta[10 * k : 10 * k + 10])) for k, t in enumerate(maps)]
        gains = [adaptive.turned_gain(t, gain[10 * k : 10 * k + 10], Counted) for k, t in enumerate(maps)]
        tau = algorithm(self.chain, q, qd, qd_r, qdd_r, s, turned, gains)
        for k, (t, link) in enumerate(zip(maps, turned, strict=True)):
            theta[10 * k : 10 * k + 10] = np.linalg.solve(t, unwrap([0.0 if v is ZERO else v for v in link]))
        return tau


def trajectory(robot: Robot) -> ReferenceTrajectory:
    """The counting runs' reference, started at (typical pose, rest).

    The paper's step model (ζ, ω), Ts = 1 ms, a step of :data:`COMMAND_STEP` from the typical pose.
    """
    pose = robot.typical_pose
    model = ReferenceModel(ZETA, OMEGA["step"], DEFAULT_TS, robot.n)
    traj = ReferenceTrajectory(model, Command("step", pose.copy(), pose + COMMAND_STEP))
    traj.reset(pose, np.zeros(robot.n))
    return traj


def build_controllers(robot: Robot) -> dict[str, Controller]:
    """Every registered controller on ``robot`` with its default design, reset to (typical pose, 0).

    Each has its own reference trajectory (:func:`trajectory`) and believes ``robot.model``.
    """
    pose, zero = robot.typical_pose, np.zeros(robot.n)
    controllers = {}
    for name in registry.names():
        entry = registry.get(name)
        setup = registry.Setup(trajectory(robot), robot.model, pose, record=False)
        controllers[name] = entry.build(setup, entry.default_design())
        controllers[name].reset(pose, zero)
    return controllers


def sample_inputs(traj: ReferenceTrajectory, seed: int = SAMPLE_SEED) -> registry.StepInputs:
    """A seeded measured state near the trajectory's current state, and its reference signals."""
    rng = np.random.default_rng(seed)
    n = traj.model.n
    x = traj.x.copy()
    return registry.StepInputs(
        q=x[:n] + rng.normal(0.0, 0.05, n),
        qd=x[n:] + rng.normal(0.0, 0.2, n),
        x=x,
        r=traj.r.copy(),
        r_next=np.asarray(traj.command(traj.model.ts), dtype=float),
    )


def count_step(
    name: str, controllers: dict[str, Controller], chain: Chain, inputs: registry.StepInputs
) -> tuple[OpCount, np.ndarray]:
    """Run step ``name`` (:func:`~amfc_pin.control.registry.step_names`) on counting scalars.

    Args:
        name: A controller's name, or one of its extra steps' (``amfc-reference-model``).
        controllers: From :func:`build_controllers`.
        chain: The robot's dynamics constants, :func:`~amfc_pin.opcount.dynamics.chain_from_model` (floats).
        inputs: The step's signals.

    Returns:
        The counts, and the step's output as floats: torque [N·m] (n,), or for
        ``amfc-reference-model`` the next reference state [rad, rad/s] (2n,).
    """
    entry, extra = registry.step_owner(name)
    count = entry.count if extra is None else extra.count
    dynamics = CountedChain(chain)
    with counting() as ops:
        out = count(controllers[entry.name], inputs, dynamics)
    return ops, unwrap(out)


def count_robot(robot: Robot) -> list[CountRow]:
    """One :class:`~amfc_pin.opcount.table.CountRow` per step of every registered controller on ``robot``."""
    controllers = build_controllers(robot)
    chain = chain_from_model(robot.model)
    inputs = sample_inputs(trajectory(robot))
    return [
        CountRow(robot.name, robot.n, name, count_step(name, controllers, chain, inputs)[0])
        for name in registry.step_names()
    ]


def count_table(names: Sequence[str], progress: Callable[[str], None] | None = None) -> list[CountRow]:
    """Count every step on every robot of ``names`` (in order); ``progress(name)`` before each."""
    rows: list[CountRow] = []
    for name in names:
        signals.check()  # a safe point between robots
        if progress is not None:
            progress(name)
        rows.extend(count_robot(load_robot(name)))
    return rows
