"""The robots the operation counts run on: the PUMA 600, two arms from example-robot-data, and chains.

``puma600`` is the paper's arm (:func:`amfc_pin.load_puma600`, unloaded); ``ur5`` (6 joints) and
``xarm7`` (7 joints) come from ``example_robot_data.load``; ``chain-N`` (N = 2 … 30) is a generated
serial chain of N revolute joints, so counts can be plotted against n.

Generated chains (issue 4's choice; nothing here is from the paper). Link k (k = 1 … N):

* Joint axis, cycling with k: z, y, x (Pinocchio's JointModelRZ, RY, RX), then a seeded random unit
  axis (JointModelRevoluteUnaligned), so every joint type the dynamics accept is exercised.
* Body: a uniform solid cylinder of radius :data:`CHAIN_RADIUS` along the link's x axis, length
  L_k ~ U(:data:`CHAIN_LENGTH`) and mass m_k ~ U(:data:`CHAIN_MASS`); centre of mass (L_k/2, 0, 0),
  central inertia diag(m r²/2, m(3r² + L²)/12, m(3r² + L²)/12), physically consistent by
  construction.
* Joint k sits at the far end of link k-1, (L_{k-1}, 0, 0), turned about that x axis by a twist
  α_k ~ U(:data:`CHAIN_TWIST`) (as a DH twist); joint 1 sits at the base origin, untwisted.
* Limits ±π [rad].

Link k's numbers come from ``numpy.random.default_rng((CHAIN_SEED, k))``, so chain-N is the first N
links of chain-(N+1): counts along the chains change by one link at a time.

Typical pose (where the AMFC's nominal inertia is taken): for ``puma600`` the paper's "typical
position" as this project reads it, :data:`amfc_pin.paper.TYPICAL_POSE_DEG`; otherwise the middle of
each joint's limits where both are finite, else the neutral configuration (0 for a revolute joint). For
``ur5`` and the chains that is the zero pose. Every model gets gravity 9.81 m/s² along -z.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio

from ..errors import AmfcPinError
from ..paper import TYPICAL_POSE_DEG
from .puma600 import GRAVITY, load_puma600

__all__ = ["CHAIN_SIZES", "NAMED_ROBOTS", "ROBOTS", "Robot", "build_chain", "load_robot"]

NAMED_ROBOTS = ("puma600", "ur5", "xarm7")
CHAIN_SIZES = tuple(range(2, 31))  # issue 4: chains of 2 … 30 joints
ROBOTS = NAMED_ROBOTS + tuple(f"chain-{n}" for n in CHAIN_SIZES)

CHAIN_SEED = 1983  # issue 4's choice (the paper's year): any fixed seed would do
CHAIN_LENGTH = (0.1, 0.4)  # [m] link length range, issue 4's choice (arm-sized links)
CHAIN_MASS = (0.5, 3.0)  # [kg] link mass range, issue 4's choice
CHAIN_RADIUS = 0.03  # [m] cylinder radius, issue 4's choice
CHAIN_TWIST = (-np.pi / 2, np.pi / 2)  # [rad] twist range between consecutive joints, issue 4's choice
CHAIN_LIMIT = np.pi  # [rad] joint limits ±π, issue 4's choice


@dataclass(frozen=True, eq=False)
class Robot:
    """A robot model to count operations on.

    Attributes:
        name: One of :data:`ROBOTS`.
        model: The Pinocchio model, gravity -9.81 m/s² along z.
        typical_pose: Joint positions [rad] at which the AMFC's nominal inertia is taken, shape (n,).
        n: Number of joints.
    """

    name: str
    model: pinocchio.Model
    typical_pose: np.ndarray
    n: int

    def __post_init__(self) -> None:
        if self.model.nv != self.n or self.typical_pose.shape != (self.n,):
            raise AmfcPinError(f"robot {self.name!r}: n = {self.n}, but the model has {self.model.nv} joints")


def _chain_link(k: int) -> tuple[pinocchio.JointModel, float, float, float, np.ndarray]:
    """Joint model, length [m], mass [kg], twist [rad] and random axis of chain link k ≥ 1."""
    rng = np.random.default_rng((CHAIN_SEED, k))
    length = rng.uniform(*CHAIN_LENGTH)
    mass = rng.uniform(*CHAIN_MASS)
    twist = rng.uniform(*CHAIN_TWIST)
    axis = rng.normal(size=3)
    axis /= np.linalg.norm(axis)
    kind = (k - 1) % 4
    joint = (
        pinocchio.JointModelRZ(),
        pinocchio.JointModelRY(),
        pinocchio.JointModelRX(),
        pinocchio.JointModelRevoluteUnaligned(axis),
    )[kind]
    return joint, length, mass, twist, axis


def build_chain(n: int) -> pinocchio.Model:
    """The generated serial chain of ``n`` revolute joints described in this module's docstring."""
    if not 1 <= n <= max(CHAIN_SIZES):
        raise AmfcPinError(f"a chain needs 1 … {max(CHAIN_SIZES)} joints, got {n}")
    model = pinocchio.Model()
    model.name = f"chain-{n}"
    parent, previous_length = 0, 0.0
    one = np.ones(1)
    for k in range(1, n + 1):
        joint, length, mass, twist, _ = _chain_link(k)
        rotation = np.eye(3) if k == 1 else pinocchio.utils.rotate("x", twist)
        placement = pinocchio.SE3(rotation, np.array([previous_length, 0.0, 0.0]))
        parent = model.addJoint(
            parent, joint, placement, f"joint{k}", 1e3 * one, 1e2 * one, -CHAIN_LIMIT * one, CHAIN_LIMIT * one
        )
        r2, l2 = CHAIN_RADIUS**2, length**2
        central = np.diag([mass * r2 / 2, mass * (3 * r2 + l2) / 12, mass * (3 * r2 + l2) / 12])
        body = pinocchio.Inertia(mass, np.array([length / 2, 0.0, 0.0]), central)
        model.appendBodyToJoint(parent, body, pinocchio.SE3.Identity())
        previous_length = length
    model.gravity.linear = GRAVITY
    return model


def _middle_of_limits(model: pinocchio.Model) -> np.ndarray:
    low, high = np.asarray(model.lowerPositionLimit), np.asarray(model.upperPositionLimit)
    pose = pinocchio.neutral(model)
    finite = np.isfinite(low) & np.isfinite(high)
    pose[finite] = 0.5 * (low[finite] + high[finite])
    return pose


def _accepted() -> str:
    return f"{', '.join(NAMED_ROBOTS)}, chain-{CHAIN_SIZES[0]} … chain-{CHAIN_SIZES[-1]}"


def load_robot(name: str) -> Robot:
    """Load one of :data:`ROBOTS` (a new model on every call).

    Raises:
        AmfcPinError: for a name not in :data:`ROBOTS`, listing the accepted ones.
    """
    if name not in ROBOTS:
        raise AmfcPinError(f"unknown robot {name!r}; accepted: {_accepted()}")
    if name == "puma600":
        model = load_puma600(0.0)
        pose = np.radians(TYPICAL_POSE_DEG)
    elif name in ("ur5", "xarm7"):
        import example_robot_data

        model = example_robot_data.load(name).model
        model.gravity.linear = GRAVITY
        pose = _middle_of_limits(model)
    else:
        model = build_chain(int(name.removeprefix("chain-")))
        pose = _middle_of_limits(model)
    return Robot(name, model, np.asarray(pose, dtype=float), model.nv)
