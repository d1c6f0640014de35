"""The Python API has one exception root: bad arguments raise AmfcPinError naming the argument."""

from __future__ import annotations

import numpy as np
import pytest

from amfc_pin import (
    AmfcDesign,
    AmfcPinError,
    ComputedTorqueController,
    DecoupledAmfc,
    NewtonEulerController,
    RunSpec,
    TrackingGains,
    load_puma600,
    run,
    simulate,
)
from amfc_pin.control.reference import ReferenceModel, ReferenceTrajectory
from amfc_pin.study.spec import build_controller

START = np.zeros(3)


class FixedTorque:
    """A controller that returns a fixed array, whatever it is given."""

    name = "fixed-torque"

    def __init__(self, torque: object) -> None:
        self.torque = torque

    def reset(self, q0: np.ndarray, qd0: np.ndarray) -> None:
        pass

    def step(self, t: float, q: np.ndarray, qd: np.ndarray) -> object:
        return self.torque

    def logs(self) -> dict[str, np.ndarray]:
        return {}


@pytest.fixture(scope="module")
def model():
    return load_puma600()


@pytest.fixture(scope="module")
def ctrl():
    return build_controller(RunSpec("amfc", duration=0.01))


def trajectory() -> ReferenceTrajectory:
    return ReferenceTrajectory(ReferenceModel(1.0, 3.0, 1e-3, 3), lambda t: np.zeros(3))


# (call, words the message must contain). Each of these raised a foreign exception or was accepted silently.
CASES = {
    "load_puma600(10**400)": (lambda m, c: load_puma600(10**400), ["payload [kg]", "finite number"]),
    "load_puma600(urdf=5)": (lambda m, c: load_puma600(0.0, 5), ["URDF path", "str"]),
    "simulate q0='abc'": (lambda m, c: simulate(m, c, 0.01, "abc"), ["q0", "3 numbers"]),
    "simulate q0 of 2": (lambda m, c: simulate(m, c, 0.01, [0.0, 0.0]), ["q0", "3 finite numbers"]),
    "simulate qd0 nan": (lambda m, c: simulate(m, c, 0.01, START, qd0=[np.nan, 0, 0]), ["qd0", "finite"]),
    "simulate substeps=True": (lambda m, c: simulate(m, c, 0.01, START, substeps=True), ["substeps", "integer"]),
    "simulate substeps=2.0": (lambda m, c: simulate(m, c, 0.01, START, substeps=2.0), ["substeps", "integer"]),
    "simulate 10.5 periods": (lambda m, c: simulate(m, c, 0.0105, START, ts=0.001), ["10.5", "whole number"]),
    "simulate ts='a'": (lambda m, c: simulate(m, c, 0.01, START, ts="a"), ["Ts [s]", "number"]),
    "simulate model='m'": (lambda m, c: simulate("m", c, 0.01, START), ["model", "pinocchio.Model"]),
    "simulate controller=object()": (lambda m, c: simulate(m, object(), 0.01, START), ["Controller protocol"]),
    "controller returns 2 torques": (
        lambda m, c: simulate(m, FixedTorque(np.zeros(2)), 0.01, START),
        ["'fixed-torque'", "shape (2,)", "(3,)"],
    ),
    "controller returns 1 torque": (  # would broadcast silently to every joint
        lambda m, c: simulate(m, FixedTorque(np.ones(1)), 0.01, START),
        ["'fixed-torque'", "shape (1,)"],
    ),
    "controller returns text": (
        lambda m, c: simulate(m, FixedTorque("x"), 0.01, START),
        ["'fixed-torque'", "not numbers"],
    ),
    "AmfcDesign(f='abc')": (lambda m, c: AmfcDesign(f="abc"), ["AMFC design matrix F", "number"]),
    "AmfcDesign(f=10**400)": (lambda m, c: AmfcDesign(f=10**400), ["AMFC design matrix F"]),
    "AmfcDesign(q_weights=(1, 2, 3))": (lambda m, c: AmfcDesign(q_weights=(1, 2, 3)), ["q_weights", "two numbers"]),
    "AmfcDesign(q_weights=(10**400, 1))": (lambda m, c: AmfcDesign(q_weights=(10**400, 1)), ["Q position weight"]),
    "AmfcDesign(form=3)": (lambda m, c: AmfcDesign(form=3), ["AMFC form", "decoupled, full"]),
    "RunSpec(controller=[1])": (lambda m, c: RunSpec([1]), ["unknown controller", "amfc"]),
    "RunSpec(payload=10**400)": (lambda m, c: RunSpec("amfc", payload=10**400), ["payload [kg]"]),
    "RunSpec(substeps=True)": (lambda m, c: RunSpec("amfc", substeps=True), ["substeps"]),
    "RunSpec(10.5 periods)": (lambda m, c: RunSpec("amfc", duration=0.0105), ["whole number"]),
    "RunSpec(command=None)": (lambda m, c: RunSpec("amfc", command=None), ["unknown command", "step, ramp"]),
    "run('x')": (lambda m, c: run("x"), ["RunSpec"]),
    "TrackingGains(k_p=10**400)": (lambda m, c: TrackingGains(k_p=10**400), ["k_p"]),
    "TrackingGains(k_v='x')": (lambda m, c: TrackingGains(k_v="x"), ["k_v"]),
    "DecoupledAmfc(trajectory='x')": (lambda m, c: DecoupledAmfc("x", np.eye(3)), ["ReferenceTrajectory"]),
    "DecoupledAmfc(D='abc')": (lambda m, c: DecoupledAmfc(trajectory(), "abc"), ["nominal inertia D"]),
    "DecoupledAmfc(design=1)": (lambda m, c: DecoupledAmfc(trajectory(), np.eye(3), 1), ["design", "AmfcDesign"]),
    "ComputedTorqueController(model='x')": (
        lambda m, c: ComputedTorqueController(trajectory(), "x"),
        ["model", "pinocchio.Model"],
    ),
    "NewtonEulerController(gains=1)": (lambda m, c: NewtonEulerController(trajectory(), m, 1), ["gains"]),
    "ReferenceModel(n=1.5)": (lambda m, c: ReferenceModel(1.0, 3.0, 1e-3, 1.5), ["n (number of joints)"]),
    "ReferenceModel(omega='x')": (lambda m, c: ReferenceModel(1.0, "x", 1e-3, 3), ["ω"]),
    "ReferenceTrajectory(command=3)": (lambda m, c: ReferenceTrajectory(ReferenceModel(1, 3, 1e-3, 3), 3), ["command"]),
}


@pytest.mark.parametrize("name", list(CASES))
def test_bad_argument_raises_amfc_pin_error_naming_it(name: str, model, ctrl) -> None:
    call, words = CASES[name]
    with pytest.raises(AmfcPinError) as caught:
        call(model, ctrl)
    message = str(caught.value)
    for word in words:
        assert word in message, (word, message)
    assert len(message) < 300, message  # a 400-digit integer is cut, not quoted whole


def test_the_root_is_a_value_error_and_a_whole_number_of_periods_still_runs(model, ctrl) -> None:
    assert issubclass(AmfcPinError, ValueError)
    result = simulate(model, ctrl, 0.0105, START, ts=0.0005)  # 21 periods: accepted, not rounded
    assert result.t.shape == (22,) and result.t[-1] == pytest.approx(0.0105, rel=1e-12)
