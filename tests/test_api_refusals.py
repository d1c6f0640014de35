"""The Python API refuses a bad argument with AmfcPinError naming it, never another exception.

A seeded set of calls: for each argument of the public entry points (``simulate``, the controllers,
``RunSpec``, ``load_puma600``), values that are wrong for it (of the wrong type, out of range, not
finite), drawn from a fixed list by a seeded generator. Each call must raise :class:`AmfcPinError`
(not a subclass's sibling: no AttributeError, TypeError or bare ValueError) whose message names the
argument.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np
import pytest

from amfc_pin import (
    AmfcPinError,
    PassivityController,
    PdGravityController,
    RunSpec,
    SlotineLiController,
    load_puma600,
    simulate,
)
from amfc_pin.control.reference import ReferenceModel, ReferenceTrajectory
from amfc_pin.study.spec import build_controller

SEED = 20260612  # the tests' seed (conftest.SEED)
PER_ARGUMENT = 3  # bad values drawn for each argument

_MODEL = load_puma600()
_CTRL = build_controller(RunSpec("amfc", duration=0.01))
_TRAJECTORY = ReferenceTrajectory(ReferenceModel(1.0, 3.0, 1e-3, 3), lambda t: np.zeros(3))


def _simulate(**bad: Any) -> Any:
    args: dict[str, Any] = {"model": _MODEL, "controller": _CTRL, "duration": 0.01, "q0": np.zeros(3)}
    return simulate(**{**args, **bad})


def _controller(kind: type) -> Callable[..., Any]:
    def call(**bad: Any) -> Any:
        return kind(**{"trajectory": _TRAJECTORY, "model": _MODEL, **bad})

    return call


def _runspec(**bad: Any) -> Any:
    return RunSpec(**{"controller": "amfc", **bad})


NOT_A_NUMBER = ["x", None, [1.0], object(), True, math.nan, math.inf, 10**400]
NOT_POSITIVE = [0.0, -1.0, -math.inf]
NOT_A_COUNT = ["3", 2.0, True, None, -1, 10**30]
NOT_AN_OBJECT = [None, "puma560", 5, 1.5, [1, 2], {"a": 1}]
NOT_AN_OPTION = NOT_AN_OBJECT[1:]  # None is accepted: the default

# argument -> (the call taking it, the name the message must hold, the wrong values it may be given)
ARGUMENTS: dict[str, tuple[Callable[..., Any], str, list[Any]]] = {
    "simulate.model": (_simulate, "model", ["m", None, 5, object()]),
    "simulate.controller": (_simulate, "controller", [None, "amfc", 5, object()]),
    "simulate.duration": (_simulate, "duration", [*NOT_A_NUMBER, *NOT_POSITIVE, 1e9]),
    "simulate.q0": (_simulate, "q0", ["abc", None, [0.0, 0.0], [math.nan, 0, 0], object()]),
    "simulate.qd0": (_simulate, "qd0", ["abc", [0.0], [math.inf, 0, 0], object()]),
    "simulate.ts": (_simulate, "ts", [*NOT_A_NUMBER, *NOT_POSITIVE, np.float32(0.001)]),
    "simulate.substeps": (_simulate, "substeps", [*NOT_A_COUNT, 0, 2**40]),
    "simulate.q_bound": (_simulate, "q_bound", [*NOT_A_NUMBER, *NOT_POSITIVE]),
    "simulate.torque_limit": (_simulate, "torque_limit", ["x", [1.0, 2.0], [-1.0, 1.0, 1.0], [object()] * 3, {}]),
    "simulate.drive": (_simulate, "drive", NOT_AN_OPTION),
    "simulate.sensor": (_simulate, "sensor", NOT_AN_OPTION),
    "SlotineLiController.model": (_controller(SlotineLiController), "model", NOT_AN_OBJECT),
    "SlotineLiController.trajectory": (_controller(SlotineLiController), "trajectory", NOT_AN_OBJECT),
    "SlotineLiController.gains": (_controller(SlotineLiController), "gains", ["x", 5, object()]),
    "SlotineLiController.theta0": (_controller(SlotineLiController), "θ̂(0)", ["x", [1.0], [[1], [1, 2]]]),
    "SlotineLiController.record": (_controller(SlotineLiController), "record", ["yes", 1, None]),
    "PassivityController.model": (_controller(PassivityController), "model", NOT_AN_OBJECT),
    "PassivityController.trajectory": (_controller(PassivityController), "trajectory", NOT_AN_OBJECT),
    "PassivityController.gains": (_controller(PassivityController), "gains", ["x", 5, object()]),
    "PdGravityController.model": (_controller(PdGravityController), "model", NOT_AN_OBJECT),
    "PdGravityController.trajectory": (_controller(PdGravityController), "trajectory", NOT_AN_OBJECT),
    "PdGravityController.gains": (_controller(PdGravityController), "gains", ["x", 5, object()]),
    "RunSpec.payload": (_runspec, "payload", [*NOT_A_NUMBER, -1.0]),
    "RunSpec.ts": (_runspec, "ts", [*NOT_A_NUMBER, *NOT_POSITIVE, np.float32(0.001)]),
    "RunSpec.duration": (_runspec, "duration", [*NOT_A_NUMBER, *NOT_POSITIVE, 0.0105]),
    "RunSpec.zeta": (_runspec, "zeta", [*NOT_A_NUMBER, *NOT_POSITIVE]),
    "RunSpec.omega": (_runspec, "omega", ["x", [1.0], True, math.nan, math.inf, *NOT_POSITIVE]),
    "RunSpec.substeps": (_runspec, "substeps", [v for v in NOT_A_COUNT if v is not None] + [0, 10**9]),
    "RunSpec.seed": (_runspec, "seed", [*NOT_A_COUNT]),
    "RunSpec.delay": (_runspec, "delay", [*NOT_A_COUNT, 4000, 9223372036854775807]),
    "RunSpec.encoder_counts": (_runspec, "encoder_counts", [*NOT_A_COUNT, 2]),
    "RunSpec.noise_q": (_runspec, "noise_q", [*NOT_A_NUMBER, -1e-3]),
    "RunSpec.noise_qd": (_runspec, "noise_qd", [*NOT_A_NUMBER, -1e-3]),
    "RunSpec.model_error": (_runspec, "model_error", [*NOT_A_NUMBER, -0.1, 0.95]),
    "RunSpec.torque_limit": (_runspec, "torque_limit", ["x", (1.0, 2.0), (0.0, 1.0, 1.0), [1.0, 1.0, 1.0]]),
    "RunSpec.start": (_runspec, "start", ["x", (0.0, 0.0), (math.nan, 0.0, 0.0), (100.0, 0.0, 0.0)]),
    "RunSpec.command": (_runspec, "command", ["jump", None, 5]),
    "RunSpec.belief": (_runspec, "belief", ["all", None, 5]),
    "RunSpec.drive": (_runspec, "drive", ["puma", None, 5]),
    "RunSpec.urdf": (_runspec, "urdf", [5, object()]),
    "load_puma600.payload": (lambda **bad: load_puma600(**bad), "payload", [*NOT_A_NUMBER, -1.0]),
}


def _cases() -> list[tuple[str, int]]:
    """(argument, index of a bad value): ``PER_ARGUMENT`` drawn per argument, seeded."""
    rng = np.random.default_rng(SEED)
    cases = []
    for name, (_, _, values) in ARGUMENTS.items():
        count = min(PER_ARGUMENT, len(values))
        cases.extend((name, int(i)) for i in sorted(rng.choice(len(values), size=count, replace=False)))
    return cases


CASES = _cases()


def test_the_seeded_set_is_large_enough() -> None:
    assert len(CASES) >= 100
    assert len(ARGUMENTS) >= 40


@pytest.mark.parametrize(("name", "index"), CASES, ids=[f"{n}[{i}]" for n, i in CASES])
def test_a_bad_argument_raises_amfc_pin_error_naming_it(name: str, index: int) -> None:
    call, word, values = ARGUMENTS[name]
    argument = name.split(".", 1)[1]
    value = values[index]
    with pytest.raises(AmfcPinError) as caught:
        call(**{argument: value})
    assert type(caught.value) is AmfcPinError, type(caught.value)
    message = str(caught.value)
    assert word.lower() in message.lower(), (word, message)
    assert "\n" not in message and len(message) < 400, message


@pytest.mark.parametrize("name", sorted({n.split(".")[0] for n in ARGUMENTS if "Controller" in n}))
def test_none_for_the_model_names_the_model(name: str) -> None:
    kind = {"SlotineLiController": SlotineLiController, "PassivityController": PassivityController,
            "PdGravityController": PdGravityController}[name]  # fmt: skip
    with pytest.raises(AmfcPinError, match=r"model must be a pinocchio\.Model"):
        kind(_TRAJECTORY, None)
    with pytest.raises(AmfcPinError, match="trajectory must be a ReferenceTrajectory"):
        kind(None, _MODEL)


@pytest.mark.parametrize(
    ("bad", "word"),
    [
        ({"torque_limit": "x"}, "torque_limit"),
        ({"drive": "puma560"}, "drive"),
        ({"sensor": 5}, "sensor"),
        ({"substeps": 2**40}, "substeps"),
    ],
    ids=["torque_limit='x'", "drive='puma560'", "sensor=5", "substeps=2**40"],
)
def test_the_campaigns_simulate_calls_name_their_argument(bad: dict[str, Any], word: str) -> None:
    with pytest.raises(AmfcPinError) as caught:
        _simulate(**bad)
    assert type(caught.value) is AmfcPinError
    assert str(caught.value).startswith(word), str(caught.value)
