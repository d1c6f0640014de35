"""The PUMA 600 plant: the shipped URDF (``models/puma600.urdf``) in Pinocchio, plus an unknown payload.

Also the URDF loading and checks that any arm goes through (:func:`load_urdf`, :func:`check_inertias`), and
:func:`shipped_path`, which finds the files kept at the repository's top (``models/``, ``benchmarks/``) both
in a checkout and in an installed wheel.
"""

from __future__ import annotations

import contextlib
import os
import sys
import tempfile
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pinocchio

from ..dynamics.chain import REVOLUTE_JOINT_TYPES
from ..errors import AmfcPinError
from ..validate import finite_number

PUMA600_JOINTS = ("joint1", "joint2", "joint3")
WRIST_CENTRE_FRAME = "wrist_centre"  # massless frame D4 = 0.43307 m along z3 (READING.md "Kinematics")
GRAVITY = np.array([0.0, 0.0, -9.81])  # [m/s²] along -z of the base frame (READING.md "Kinematics")


PACKAGE_DATA = Path(__file__).resolve().parents[1] / "_data"  # where the wheel puts models/ and benchmarks/
CHECKOUT = Path(__file__).resolve().parents[2]  # the repository's top, in a checkout (an editable install)


def shipped_path(relative: str) -> Path:
    """A file or folder the repository keeps at its top level, e.g. ``models/puma600.urdf`` or ``benchmarks``.

    The wheel carries them as package data (``amfc_pin/_data/``, pyproject's wheel ``sources``); a
    checkout (an editable install) has them beside the package. The package data is looked at first.

    Args:
        relative: The path from the repository's top, with ``/`` separators.

    Raises:
        AmfcPinError: if neither place has it, naming both.
    """
    for root in (PACKAGE_DATA, CHECKOUT):
        path = root / relative
        if path.exists():
            return path
    raise AmfcPinError(
        f"{relative} not found in the package ({PACKAGE_DATA}) nor in a checkout ({CHECKOUT}); reinstall amfc-pin"
    )


def puma600_urdf_path() -> Path:
    """Path of the shipped PUMA 600 URDF, ``models/puma600.urdf`` (see :func:`shipped_path`)."""
    path = shipped_path("models/puma600.urdf")
    if not path.is_file():
        raise AmfcPinError(f"puma600.urdf at {path} is not a file; reinstall amfc-pin")
    return path


@contextlib.contextmanager
def _captured_native_stderr() -> Iterator[list[str]]:
    """Capture what C++ code (urdfdom) writes to file descriptor 2; yields a list that receives it."""
    captured: list[str] = []
    sys.stderr.flush()
    saved = os.dup(2)
    with tempfile.TemporaryFile(mode="w+b") as sink:
        os.dup2(sink.fileno(), 2)
        try:
            yield captured
        finally:
            os.dup2(saved, 2)
            os.close(saved)
            sink.seek(0)
            captured.append(sink.read().decode("utf-8", "replace"))


def _link_name(model: pinocchio.Model, joint_id: int) -> str:
    for frame in model.frames:
        if frame.type == pinocchio.FrameType.BODY and frame.parentJoint == joint_id:
            return f"link {frame.name!r} (joint {model.names[joint_id]!r})"
    return f"link of joint {model.names[joint_id]!r}"


def check_inertias(model: pinocchio.Model) -> None:
    """Refuse a model with a non-physical body: mass ≤ 0, a principal moment ≤ 0, or a triangle violation.

    Raises:
        AmfcPinError: naming the first offending link (its joint) and the numbers.
    """
    for joint_id in range(1, model.njoints):
        inertia = model.inertias[joint_id]
        name = _link_name(model, joint_id)
        if not np.isfinite(inertia.mass) or inertia.mass <= 0.0:
            raise AmfcPinError(f"{name} has mass {inertia.mass:g} kg; a positive finite mass is required")
        moments = np.linalg.eigvalsh(inertia.inertia)
        if not np.all(np.isfinite(moments)) or moments[0] <= 0.0:
            raise AmfcPinError(
                f"{name} has principal moments {np.array2string(moments, precision=4)} kg·m²; all must be positive"
            )
        a, b, c = moments
        slack = 1e-12 * c  # rounding of a thin rod's 0 + I = I
        if a + b < c - slack:
            raise AmfcPinError(f"{name} breaks the triangle inequality: {a:.4g} + {b:.4g} < {c:.4g} kg·m²")


def load_urdf(path: str | Path, joints: tuple[str, ...] | None = PUMA600_JOINTS) -> pinocchio.Model:
    """Load and validate a URDF arm model.

    Args:
        path: URDF file.
        joints: Names of the revolute joints the model must have, in order; None to take any joints
            as parsed (:func:`amfc_pin.plant.arms.load_robot` then checks and reduces them).

    Raises:
        AmfcPinError: if the file is missing or does not parse, lacks the joints, or has a
            non-physical inertia.
    """
    if not isinstance(path, (str, os.PathLike)):
        raise AmfcPinError(f"URDF path must be a str or a path, got {type(path).__name__}")
    path = Path(path)
    if path.is_dir():
        raise AmfcPinError(f"URDF {str(path)!r} is a folder; give the path of a URDF file")
    if not path.is_file():
        raise AmfcPinError(f"URDF {str(path)!r} does not exist; give the path of a URDF file")
    try:
        str(path).encode("utf-8")
    except UnicodeEncodeError:
        raise AmfcPinError(f"URDF path {str(path)!r} is not valid UTF-8; rename the file") from None
    try:
        with _captured_native_stderr() as native:
            model = pinocchio.buildModelFromUrdf(str(path))
    except (ValueError, RuntimeError):
        detail = next((line.strip() for line in "".join(native).splitlines() if "Error=" in line), "")
        detail = detail.replace("Error:", "").strip()
        raise AmfcPinError(f"URDF {str(path)!r} does not parse as URDF XML{': ' + detail if detail else ''}") from None
    names = tuple(model.names[1:])
    if joints is None:
        return model
    if names != joints:
        raise AmfcPinError(f"URDF {str(path)!r} has joints {list(names)}; expected exactly {list(joints)}")
    for joint_id, name in enumerate(names, start=1):
        kind = model.joints[joint_id].shortname()
        if kind not in REVOLUTE_JOINT_TYPES:
            raise AmfcPinError(
                f'URDF {str(path)!r}: joint {name!r} is {kind}; each joint must be revolute (type="revolute")'
            )
    check_inertias(model)
    model.gravity.linear = GRAVITY
    m = pinocchio.crba(model, model.createData(), pinocchio.neutral(model))
    if not np.all(np.isfinite(m)) or np.linalg.eigvalsh(m)[0] <= 1e-12 * max(1.0, float(np.abs(m).max())):
        raise AmfcPinError(
            f"URDF {str(path)!r}: the mass matrix at q = 0 is not positive definite; check each joint's axis"
            " (a zero axis moves nothing)"
        )
    return model


def load_puma600(payload: float = 0.0, urdf: str | Path | None = None) -> pinocchio.Model:
    """The three-joint PUMA 600 with a point mass of ``payload`` at the wrist centre.

    No controller is ever given ``payload``: adapting to it unknown is the paper's point.

    Args:
        payload: Point mass at the wrist centre [kg]; any finite value ≥ 0.
        urdf: Another URDF to load instead of the shipped ``puma600.urdf`` (same joints and frame).

    Returns:
        The Pinocchio model, gravity -9.81 m/s² along base z.

    Raises:
        AmfcPinError: for a negative or non-finite payload, or a bad URDF.
    """
    mass = finite_number(payload, "payload [kg]", minimum=0.0)
    model = load_urdf(puma600_urdf_path() if urdf is None else urdf)
    if not model.existFrame(WRIST_CENTRE_FRAME):
        raise AmfcPinError(f"URDF has no {WRIST_CENTRE_FRAME!r} frame; it is where the payload sits")
    parent = model.frames[model.getFrameId(WRIST_CENTRE_FRAME)].parentJoint
    if parent != model.njoints - 1:
        raise AmfcPinError(
            f"URDF frame {WRIST_CENTRE_FRAME!r} hangs on joint {model.names[parent]!r}; the payload's point must be"
            f" carried by the last joint, {model.names[model.njoints - 1]!r}"
        )
    if mass > 0.0:
        frame = model.frames[model.getFrameId(WRIST_CENTRE_FRAME)]
        point = pinocchio.Inertia(mass, frame.placement.translation.copy(), np.zeros((3, 3)))
        model.inertias[frame.parentJoint] = model.inertias[frame.parentJoint] + point
    return model
