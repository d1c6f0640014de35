"""Plant conditions: sensor noise, encoder quantization, delay, believed-model error; defaults unchanged."""

from __future__ import annotations

import math

import numpy as np
import pytest

from amfc_pin.errors import AmfcPinError
from amfc_pin.plant.conditions import perturbed_model, sensor
from amfc_pin.plant.puma600 import load_puma600
from amfc_pin.plant.simulator import simulate
from amfc_pin.study.spec import RunSpec, build_controller, run


class Recorder:
    """A controller that records what it is given and commands a fixed torque (so the motion ignores the sensor)."""

    name = "recorder"

    def __init__(self, model) -> None:
        self.seen: list[tuple[np.ndarray, np.ndarray]] = []

    def reset(self, q0, qd0) -> None:
        self.seen = []

    def step(self, t, q, qd):
        self.seen.append((np.array(q), np.array(qd)))
        return np.array([0.0, 5.0, -3.0])

    def logs(self):
        return {}


def test_defaults_are_todays_run() -> None:
    spec = RunSpec("amfc", "step", 5.0, duration=0.5)
    assert spec.sensor() is None
    assert perturbed_model(load_puma600(0.0), 0.0, 3) is not None
    result = run(spec)
    same = run(spec.replace(seed=12345))  # the seed alone changes nothing: only noise and model error draw
    np.testing.assert_array_equal(result.q, same.q)


def test_delay_gives_the_measurement_d_samples_old() -> None:
    model = load_puma600(0.0)
    true = Recorder(model)
    simulate(model, true, 0.02, np.zeros(3))
    delayed = Recorder(model)
    simulate(model, delayed, 0.02, np.zeros(3), sensor=sensor(3, 20, delay=3))
    truth = [q for q, _ in true.seen]  # the same motion: the torque ignores the measurement
    for k, (q, _) in enumerate(delayed.seen):
        np.testing.assert_array_equal(q, truth[max(k - 3, 0)])


def test_quantization_rounds_to_the_encoder_step_and_noise_is_seeded() -> None:
    model = load_puma600(0.0)
    counts = 1000
    rec = Recorder(model)
    simulate(model, rec, 0.05, np.array([0.1234, -0.5, 0.3]), sensor=sensor(3, 50, counts=counts))
    step = 2 * math.pi / counts
    for q, _ in rec.seen:
        np.testing.assert_allclose(q / step, np.round(q / step), atol=1e-9)
    a = sensor(3, 100, sigma_q=1e-3, sigma_qd=1e-2, seed=4)
    b = sensor(3, 100, sigma_q=1e-3, sigma_qd=1e-2, seed=4)
    c = sensor(3, 100, sigma_q=1e-3, sigma_qd=1e-2, seed=5)
    np.testing.assert_array_equal(a.noise, b.noise)
    assert not np.array_equal(a.noise, c.noise)
    assert np.std(a.noise[0]) == pytest.approx(1e-3, rel=0.2)
    assert np.std(a.noise[1]) == pytest.approx(1e-2, rel=0.2)


def test_noise_degrades_tracking_and_is_reproducible() -> None:
    base = RunSpec("amfc", "step", 2.5, duration=1.0)
    noisy = base.replace(noise_q=1e-3, noise_qd=1e-2, seed=3)
    a, b = run(noisy), run(noisy)
    np.testing.assert_array_equal(a.q, b.q)
    assert not np.array_equal(a.q, run(base).q)
    assert not np.array_equal(a.q, run(noisy.replace(seed=4)).q)


def test_model_error_perturbs_each_link_within_bounds_and_stays_physical() -> None:
    model = load_puma600(0.0)
    wrong = perturbed_model(model, 0.3, seed=11)
    for k in range(1, model.njoints):
        m0, m1 = model.inertias[k].mass, wrong.inertias[k].mass
        assert m1 != m0 and abs(m1 / m0 - 1) <= 0.3
        h0 = m0 * np.asarray(model.inertias[k].lever)
        h1 = m1 * np.asarray(wrong.inertias[k].lever)
        nonzero = np.abs(h0) > 1e-12
        assert np.all(np.abs(h1[nonzero] / h0[nonzero] - 1) <= 0.3 + 1e-12)
        assert np.linalg.eigvalsh(wrong.inertias[k].inertia)[0] > 0
    assert model.inertias[2].mass == load_puma600(0.0).inertias[2].mass  # the original is untouched
    again = perturbed_model(model, 0.3, seed=11)
    assert all(again.inertias[k] == wrong.inertias[k] for k in range(1, model.njoints))
    ctrl = build_controller(RunSpec("amfc", model_error=0.3, seed=11))
    plain = build_controller(RunSpec("amfc"))
    assert not np.array_equal(ctrl.kernel_constants, plain.kernel_constants) or not np.array_equal(
        ctrl.initial_kernel_state(), plain.initial_kernel_state()
    )


@pytest.mark.parametrize(
    ("changes", "needle"),
    [
        ({"noise_q": -1.0}, "noise_q"),
        ({"noise_qd": float("nan")}, "noise_qd"),
        ({"delay": 1.5}, "delay"),
        ({"delay": -1}, "delay"),
        ({"encoder_counts": 2}, "encoder_counts"),
        ({"model_error": 0.95}, "model_error"),
        ({"seed": True}, "seed"),
    ],
)
def test_bad_conditions_are_refused(changes: dict, needle: str) -> None:
    with pytest.raises(AmfcPinError, match=needle):
        RunSpec("amfc", **changes)
