"""The robots: the PUMA 600, example-robot-data arms, any serial-arm URDF, and generated chains.

:func:`load_robot` takes ``puma600``, ``ur5``, ``xarm7`` and other example-robot-data names, a URDF
path, or ``chain-N``. The generated chains, typical poses and reduced models: docs/architecture.md.
"""

from __future__ import annotations

import functools
import os
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio

from ..errors import AmfcPinError
from ..paper import GOAL_POSE_DEG, LOADS_KG, START_POSE_DEG, TYPICAL_POSE_DEG, paper_max_error
from .drive import DRIVES, RATED_TORQUE_NM
from .puma600 import GRAVITY, REVOLUTE_JOINT_TYPES, WRIST_CENTRE_FRAME, load_puma600, load_urdf

__all__ = ["CHAIN_SIZES", "NAMED_ROBOTS", "RATED_PAYLOAD_KG", "ROBOTS", "Robot", "build_chain", "load_robot",
           "with_payload"]  # fmt: skip

NAMED_ROBOTS = ("puma600", "ur5", "xarm7")
CHAIN_SIZES = tuple(range(2, 31))  # chains of 2 … 30 joints
ROBOTS = NAMED_ROBOTS + tuple(f"chain-{n}" for n in CHAIN_SIZES)

CHAIN_SEED = 1983  # the paper's year: any fixed seed would do
CHAIN_LENGTH = (0.1, 0.4)  # [m] link length range, our choice (arm-sized links)
CHAIN_MASS = (0.5, 3.0)  # [kg] link mass range, our choice
CHAIN_RADIUS = 0.03  # [m] cylinder radius, our choice
CHAIN_TWIST = (-np.pi / 2, np.pi / 2)  # [rad] twist range between consecutive joints, our choice
CHAIN_LIMIT = np.pi  # [rad] joint limits ±π, our choice

# Point-to-point motions on any arm (our choices): start and goal drawn uniformly in a box of
# ±MOTION_HALF_SPAN_DEG about the typical pose, kept MOTION_MARGIN_DEG inside each joint's limits,
# and at least MOTION_MIN_DISTANCE_DEG apart on some joint (the PUMA's held-out rule).
MOTION_SEED = 1986  # the held-out motions' seed (any fixed seed would do); study.evaluate.SPLIT_SEEDS draws the rest
DEFAULT_MOTION_SEED = 1983  # the default run's motion: another seed, so never a held-out one
MOTION_HALF_SPAN_DEG = 45.0  # [deg]
MOTION_MARGIN_DEG = 10.0  # [deg]
MOTION_MIN_DISTANCE_DEG = 20.0  # [deg]
HELD_OUT_MOTIONS = 12  # held-out (test) motions per arm: a choice, half the PUMA's, to bound the run time
SCENARIO_PAYLOAD_FRACTIONS = (0.25, 0.75, 1.5)  # [-] of the rated payload: the studies' payloads on an arm

# The PUMA's study defaults (our choices): its motions drawn in a box of joints 1-3, 24 held-out motions (at
# least 20, with at least 20 feasible), and payloads none of which is one of the paper's cells (0, 2.5, 5 kg).
PUMA_MOTION_BOX_DEG = ((-150.0, -30.0), (-200.0, -110.0), (60.0, 160.0))  # [deg]
PUMA_HELD_OUT_MOTIONS = 24
PUMA_SCENARIO_PAYLOADS_KG = (1.0, 4.0, 7.5)  # [kg]

# [kg] rated payloads, from the makers' datasheets: the PUMA 560's 2.5 kg (Unimation, "PUMA Mark II
# Robot 500 Series Equipment Manual", 1985; the paper's 2.5 kg load), UR5 5 kg (Universal Robots, "UR5
# Technical specifications"), Franka Emika Panda 3 kg ("Panda datasheet", 2019), UFactory xArm 7 3.5 kg
# ("xArm User Manual", 2020). Other arms: none known (a payload range must then be given).
RATED_PAYLOAD_KG = {"puma600": LOADS_KG[1], "ur5": 5.0, "ur5_limited": 5.0, "ur5_gripper": 5.0, "panda": 3.0,
                    "panda_collision": 3.0, "xarm7": 3.5}  # fmt: skip


@dataclass(frozen=True, eq=False)
class Robot:
    """A robot model: to count operations on, and to run in closed loop.

    Attributes:
        name: ``puma600``, an example-robot-data name, ``chain-N``, or the URDF's path.
        model: The unloaded Pinocchio model of the arm's joints, gravity -9.81 m/s² along z.
        typical_pose: Joint positions [rad] at which the AMFC's nominal inertia is taken, shape (n,).
        n: Number of joints.
        tool_frame: The frame the payload hangs at by default.
        rated_torque: Rated torque per joint [N·m], or None when the model gives none.
        rated_payload: Rated payload [kg] (:data:`RATED_PAYLOAD_KG`), or None when unknown.
        locked: Names of the joints locked out of the arm (a gripper's).
        drives: The drive trains it takes (:data:`~amfc_pin.plant.drive.DRIVES`): ``ideal``, and the
            PUMA's ``puma560`` on the PUMA.
        design_reference: Whether the controllers' designs are set for this arm (the PUMA): its runs
            use a design as given, every other arm's scale its inertia-unit gains per joint.
        replaceable_urdf: Whether a run may give another URDF of this arm (``RunSpec.urdf``: the PUMA's,
            with the same joints and wrist-centre frame).
        movable_payload: Whether the payload may hang at a frame other than :attr:`tool_frame`.
        motion_poses: The default motion's start and goal [rad]; None for the first seeded
            point-to-point motion inside its limits (:meth:`default_motion`).
        payloads: The payloads [kg] a comparison runs by default; None for 0, ½ and 1 × the rated
            payload (0 alone without one) (:attr:`default_payloads`).
        published_max_error: ``published_max_error(command, payload [kg], joint)``: a published max
            tracking error [deg] of the AMFC on the default motion (the paper's Tables II-III on the
            PUMA), None where there is none; None for an arm without any.
        source: What tracking.csv's ``urdf`` column says of the shipped model (``shipped`` on the
            PUMA); empty for the arm's name.
        in_titles: Whether figure titles and summary lines name the arm and its motion (not on the
            PUMA, the default arm, whose lines stay the paper's).
        motion_box_deg: Low and high [deg] per joint of the box its seeded motions are drawn in; None
            for :data:`MOTION_HALF_SPAN_DEG` about the typical pose, inside the limits (:func:`motion_box`).
        held_out_motions: How many seeded motions its held-out (test) split has.
        scenario_payloads: The payloads [kg] of its seeded studies (tune's and evaluate's scenarios);
            None for :data:`SCENARIO_PAYLOAD_FRACTIONS` of the rated payload (of 1 kg without one).
    """

    name: str
    model: pinocchio.Model
    typical_pose: np.ndarray
    n: int
    tool_frame: str = ""
    rated_torque: tuple[float, ...] | None = None
    rated_payload: float | None = None
    locked: tuple[str, ...] = ()
    drives: tuple[str, ...] = ("ideal",)
    design_reference: bool = False
    replaceable_urdf: bool = False
    movable_payload: bool = True
    motion_poses: tuple[np.ndarray, np.ndarray] | None = None
    payloads: tuple[float, ...] | None = None
    published_max_error: Callable[[str, float, int], float | None] | None = None
    source: str = ""
    in_titles: bool = True
    motion_box_deg: tuple[tuple[float, float], ...] | None = None
    held_out_motions: int = HELD_OUT_MOTIONS
    scenario_payloads: tuple[float, ...] | None = None

    def __post_init__(self) -> None:
        if self.model.nv != self.n or self.typical_pose.shape != (self.n,):
            raise AmfcPinError(f"robot {self.name!r}: n = {self.n}, but the model has {self.model.nv} joints")

    @property
    def limits(self) -> tuple[np.ndarray, np.ndarray]:
        """Lower and upper joint limits [rad], shape (n,) each."""
        return np.asarray(self.model.lowerPositionLimit, float), np.asarray(self.model.upperPositionLimit, float)

    @property
    def joint_names(self) -> tuple[str, ...]:
        """The arm's joints, base to tool."""
        return tuple(self.model.names[1:])

    @property
    def default_payloads(self) -> tuple[float, ...]:
        """The payloads [kg] a comparison runs by default (:attr:`payloads`, or 0, ½ and 1 × rated, or 0)."""
        if self.payloads is not None:
            return self.payloads
        rated = self.rated_payload
        return (0.0,) if rated is None else (0.0, rated / 2, rated)

    @property
    def study_payloads(self) -> tuple[float, ...]:
        """The payloads [kg] of its seeded studies: :attr:`scenario_payloads`, or fractions of the rated one."""
        if self.scenario_payloads is not None:
            return self.scenario_payloads
        rated = 1.0 if self.rated_payload is None else self.rated_payload
        return tuple(f * rated for f in SCENARIO_PAYLOAD_FRACTIONS)

    @property
    def urdf_text(self) -> str:
        """tracking.csv's ``urdf`` value for the shipped model: :attr:`source`, or the arm's name."""
        return self.source or self.name

    def default_motion(self) -> tuple[np.ndarray, np.ndarray]:
        """Start and goal [rad] of the arm's default motion: :attr:`motion_poses`, else a seeded one.

        Raises:
            AmfcPinError: if the joint limits leave no room for a motion (:func:`point_to_point`).
        """
        if self.motion_poses is not None:
            start, goal = self.motion_poses
            return start.copy(), goal.copy()
        return point_to_point(self, 1, DEFAULT_MOTION_SEED)[0]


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
    # The tool frame: the far end of the last link, where a payload is carried.
    tip = pinocchio.Frame("tool", parent, 0, pinocchio.SE3(np.eye(3), np.array([previous_length, 0.0, 0.0])),
                          pinocchio.FrameType.BODY)  # fmt: skip
    model.addFrame(tip)
    model.gravity.linear = GRAVITY
    return model


def _middle_of_limits(model: pinocchio.Model) -> np.ndarray:
    low, high = np.asarray(model.lowerPositionLimit), np.asarray(model.upperPositionLimit)
    pose = pinocchio.neutral(model)
    finite = np.isfinite(low) & np.isfinite(high)
    pose[finite] = 0.5 * (low[finite] + high[finite])
    return pose


def motion_box(robot: Robot) -> tuple[np.ndarray, np.ndarray]:
    """The box [rad] the point-to-point motions of ``robot`` are drawn in: its own, or this module's rule."""
    if robot.motion_box_deg is not None:
        low, high = np.radians(np.array(robot.motion_box_deg)).T
        return low, high
    low, high = robot.limits
    margin, span = np.radians(MOTION_MARGIN_DEG), np.radians(MOTION_HALF_SPAN_DEG)
    lo = np.maximum(low + margin, robot.typical_pose - span)
    hi = np.minimum(high - margin, robot.typical_pose + span)
    return lo, np.maximum(hi, lo)


def point_to_point(robot: Robot, count: int, seed: int = MOTION_SEED) -> list[tuple[np.ndarray, np.ndarray]]:
    """``count`` seeded (start, goal) pairs [rad] inside :func:`motion_box`, at least the stated distance apart."""
    rng = np.random.default_rng(seed)
    low, high = motion_box(robot)
    out: list[tuple[np.ndarray, np.ndarray]] = []
    for _ in range(1000 * count):
        if len(out) == count:
            break
        start, goal = rng.uniform(low, high), rng.uniform(low, high)
        if np.degrees(np.max(np.abs(goal - start))) >= MOTION_MIN_DISTANCE_DEG:
            out.append((start, goal))
    if len(out) < count:
        raise AmfcPinError(f"robot {robot.name!r}: its joint limits leave no room for motions of"
                           f" {MOTION_MIN_DISTANCE_DEG:g}° at {MOTION_MARGIN_DEG:g}° from the limits")  # fmt: skip
    return out


def _accepted() -> str:
    return (f"{', '.join(NAMED_ROBOTS)}, chain-{CHAIN_SIZES[0]} … chain-{CHAIN_SIZES[-1]}, any other"
            " example-robot-data arm (e.g. panda, ur10, z1), or the path of a URDF of revolute joints")  # fmt: skip


def _example_robot_names() -> tuple[str, ...]:
    from example_robot_data.robots_loader import ROBOTS as LOADERS

    return tuple(sorted(LOADERS))


def is_path(name: str) -> bool:
    """Whether ``--robot NAME`` names a file: a folder separator, the ending ``.urdf``, or a path that exists."""
    return os.sep in name or "/" in name or name.lower().endswith(".urdf") or os.path.exists(name)


def load_robot(name: str) -> Robot:
    """Load a robot (a new model on every call): a :data:`ROBOTS` name, an example-robot-data arm, or a URDF.

    Raises:
        AmfcPinError: for an unknown name (listing the accepted ones), a model that is not a serial
            arm of revolute joints with finite limits (naming the joint), or a bad URDF.
    """
    if not isinstance(name, str) or not name:
        raise AmfcPinError(f"unknown robot {name!r}; accepted: {_accepted()}")
    if name == "puma600":
        return puma600_robot()
    if name.startswith("chain-") and name in ROBOTS:
        model = build_chain(int(name.removeprefix("chain-")))
        return _arm(name, model, rated=False)
    if is_path(name):
        path = Path(name)
        if not path.is_file():
            what = "a folder" if path.is_dir() else "not a file"
            raise AmfcPinError(f"robot {name!r} is {what}; accepted: {_accepted()}")
        return _arm(name, load_urdf(path, joints=None), rated=True)
    if name not in _example_robot_names():
        raise AmfcPinError(f"unknown robot {name!r}; accepted: {_accepted()}")
    import example_robot_data

    loaded = example_robot_data.load(name)
    return _arm(name, loaded.model, rated=True)


def puma600_robot() -> Robot:
    """The paper's arm and its defaults: Kim & Shin's motion, loads and Tables II-III, the PUMA 560's drive."""
    model = load_puma600(0.0)
    return Robot("puma600", model, np.radians(TYPICAL_POSE_DEG).astype(float), model.nv, WRIST_CENTRE_FRAME,
                 tuple(RATED_TORQUE_NM), RATED_PAYLOAD_KG["puma600"], drives=DRIVES, design_reference=True,
                 replaceable_urdf=True, movable_payload=False,
                 motion_poses=(np.radians(START_POSE_DEG), np.radians(GOAL_POSE_DEG)), payloads=LOADS_KG,
                 published_max_error=paper_max_error, source="shipped", in_titles=False,
                 motion_box_deg=PUMA_MOTION_BOX_DEG, held_out_motions=PUMA_HELD_OUT_MOTIONS,
                 scenario_payloads=PUMA_SCENARIO_PAYLOADS_KG)  # fmt: skip


@functools.lru_cache(maxsize=16)
def _cached(name: str) -> Robot:
    return load_robot(name)


def cached_robot(name: str) -> Robot:
    """:func:`load_robot`, once per process and name (the model must not be changed: copy it first)."""
    return _cached(name)


GRIPPER_WORDS = ("finger", "gripper")  # a joint whose name holds one of these is the end effector's, not the arm's
MAX_GRIPPER_DEPTH = 3  # joints: a branch deeper than this beyond the arm is another limb, not a gripper


def _serial_chain(name: str, model: pinocchio.Model) -> list[int]:
    """Joint ids from the base to the last joint before a branch or a gripper joint.

    Raises:
        AmfcPinError: if what would be locked holds a chain deeper than :data:`MAX_GRIPPER_DEPTH`
            joints (a tree, a second arm), naming where it branches.
    """
    children: dict[int, list[int]] = {j: [] for j in range(model.njoints)}
    for j in range(1, model.njoints):
        children[model.parents[j]].append(j)

    def gripper(j: int) -> bool:
        return any(word in model.names[j].lower() for word in GRIPPER_WORDS)

    def depth(j: int) -> int:
        return 1 + max((depth(c) for c in children[j]), default=0)

    chain, joint = [], 0
    while len(children[joint]) == 1 and not gripper(children[joint][0]):
        joint = children[joint][0]
        chain.append(joint)
    beyond = max((depth(c) for c in children[joint]), default=0)
    if beyond > MAX_GRIPPER_DEPTH:
        where = model.names[joint] if joint else "the base"
        raise AmfcPinError(f"robot {name!r} branches at {where} into chains of up to {beyond} joints; --robot takes a"
                           f" serial arm (what follows its last joint, e.g. a gripper, may branch, ≤"
                           f" {MAX_GRIPPER_DEPTH} joints deep)")  # fmt: skip
    return chain


_JOINT_KINDS = {"JointModelFreeFlyer": "floating", "JointModelPlanar": "planar", "JointModelSpherical": "spherical"}


def _arm(name: str, model: pinocchio.Model, rated: bool) -> Robot:
    """The arm of ``model``: the serial chain kept, the rest locked; checked, with gravity along -z."""
    chain = _serial_chain(name, model)
    if not chain:
        raise AmfcPinError(f"robot {name!r} has no arm joint before a branch or a gripper joint; --robot takes a"
                           " serial arm: one chain of revolute joints from a fixed base")  # fmt: skip
    for j in chain:
        kind = model.joints[j].shortname()
        if kind not in REVOLUTE_JOINT_TYPES:
            what = _JOINT_KINDS.get(kind) or (
                "prismatic" if "Prismatic" in kind or kind.startswith("JointModelP")
                else "continuous (no limits)" if "RUB" in kind or "RevoluteUnbounded" in kind else kind
            )  # fmt: skip
            raise AmfcPinError(f"robot {name!r}: joint {model.names[j]!r} is {what}; --robot takes arms of revolute"
                               " joints with limits (type=\"revolute\")")  # fmt: skip
    locked_ids = [j for j in range(1, model.njoints) if j not in chain]
    locked = tuple(model.names[j] for j in locked_ids)
    if locked_ids:
        model = pinocchio.buildReducedModel(model, locked_ids, pinocchio.neutral(model))
    model.gravity.linear = GRAVITY
    _check_masses(name, model)
    low, high = np.asarray(model.lowerPositionLimit), np.asarray(model.upperPositionLimit)
    bad = [model.names[i + 1] for i in range(model.nv) if not (np.isfinite(low[i]) and np.isfinite(high[i])
                                                               and low[i] < high[i])]  # fmt: skip
    if bad:
        raise AmfcPinError(f"robot {name!r}: joint {bad[0]!r} has no finite limits (lower < upper); --robot needs them")
    effort = np.asarray(model.effortLimit, dtype=float)
    given = rated and bool(np.all(np.isfinite(effort) & (effort > 0.0) & (effort < 1e30)))
    tool = _tool_frame(model)
    return Robot(name, model, _middle_of_limits(model), model.nv, tool,
                 tuple(map(float, effort)) if given else None, RATED_PAYLOAD_KG.get(name), locked)  # fmt: skip


def _check_masses(name: str, model: pinocchio.Model) -> None:
    """Refuse a negative or non-finite mass, and a mass matrix that is not positive definite at mid-limits."""
    for j in range(1, model.njoints):
        inertia = model.inertias[j]
        mass = inertia.mass
        if not np.isfinite(mass) or mass < 0.0:
            raise AmfcPinError(f"robot {name!r}: the link of joint {model.names[j]!r} has mass {mass:g} kg")
        moments = np.linalg.eigvalsh(inertia.inertia)
        a, b, c = moments
        if mass > 0.0 and (not np.all(np.isfinite(moments)) or a < -1e-12 * abs(c) or a + b < c - 1e-9 * abs(c)):
            raise AmfcPinError(f"robot {name!r}: the link of joint {model.names[j]!r} has principal moments {a:.4g},"
                               f" {b:.4g}, {c:.4g} kg·m², not a physical body (each ≥ 0, a + b ≥ c)")  # fmt: skip
    m = pinocchio.crba(model, model.createData(), _middle_of_limits(model))
    m = np.triu(m) + np.triu(m, 1).T  # the upper triangle is CRBA's
    if not np.all(np.isfinite(m)) or np.linalg.eigvalsh(m)[0] <= 1e-12 * max(1.0, float(np.abs(m).max())):
        raise AmfcPinError(f"robot {name!r}: the mass matrix at mid-limits is not positive definite (a joint"
                           " moves nothing, or a link has no inertia)")  # fmt: skip


def _tool_frame(model: pinocchio.Model) -> str:
    """The body frame the last joint carries farthest from its axis' origin (ur5 ``tool0``, panda ``panda_hand_tcp``).

    Ties go to the later frame (the URDF's tool flange usually comes last); without a body frame, the
    joint's own name (its origin).
    """
    last = model.njoints - 1
    best, reach = model.names[last], -1.0
    for frame in model.frames:
        if frame.parentJoint == last and frame.type == pinocchio.FrameType.BODY:
            distance = float(np.linalg.norm(frame.placement.translation))
            if distance >= reach - 1e-12:
                best, reach = frame.name, max(reach, distance)
    return best


def with_payload(robot: Robot, payload: float, frame: str | None = None) -> pinocchio.Model:
    """A copy of ``robot.model`` with a point mass of ``payload`` [kg] at ``frame`` (default the tool frame).

    Raises:
        AmfcPinError: for a frame the model does not have (listing some it has).
    """
    model = pinocchio.Model(robot.model)
    name = frame or robot.tool_frame
    check_frame(robot, name)
    if payload > 0.0:
        if model.existFrame(name):
            f = model.frames[model.getFrameId(name)]
            joint, lever = f.parentJoint, f.placement.translation.copy()
        else:  # the last joint's own frame
            joint, lever = model.getJointId(name), np.zeros(3)
        model.inertias[joint] = model.inertias[joint] + pinocchio.Inertia(float(payload), lever, np.zeros((3, 3)))
    return model


def check_frame(robot: Robot, frame: str) -> None:
    """Refuse a payload frame ``robot`` does not have, naming the body frames it has."""
    model = robot.model
    if (model.existFrame(frame) and model.frames[model.getFrameId(frame)].parentJoint > 0) or (
        frame == robot.tool_frame
    ):
        return
    names = [f.name for f in model.frames if f.type == pinocchio.FrameType.BODY and f.parentJoint > 0]
    shown = ", ".join(names[-6:]) or robot.tool_frame
    raise AmfcPinError(f"--payload-frame: robot {robot.name!r} has no frame {frame!r} on its joints; accepted:"
                       f" {'… ' if len(names) > 6 else ''}{shown} (the default is {robot.tool_frame})")  # fmt: skip
