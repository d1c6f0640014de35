"""The closed-loop simulator's wall time per simulated second: the PUMA 600 at Ts = 1 ms, 5 kg payload.

Times :func:`amfc_pin.simulate` on the plant and controller :func:`amfc_pin.study.spec.run` builds
(their construction is set up outside the timer), and checks the run is the same as ``run``'s; and the
same path without a control law, its floor.
"""

from __future__ import annotations

import numpy as np
import pinocchio
import pytest

from amfc_pin.control import registry
from amfc_pin.errors import SimulationDiverged
from amfc_pin.plant.simulator import simulate
from amfc_pin.study.spec import RunSpec, build_controller, run

SIMULATED_S = 1.0  # [s]
TS = 1e-3  # [s]
PAYLOAD_KG = 5.0  # [kg] the paper's heaviest payload
ROUNDS = 20
WARMUP_ROUNDS = 1


@pytest.mark.parametrize("controller", registry.names())
def test_simulator(benchmark, controller: str) -> None:
    spec = RunSpec(controller, "step", PAYLOAD_KG, ts=TS, duration=SIMULATED_S)
    plant, drive = spec.plant()
    q0 = spec.motion().start
    reference = run(spec)
    options = {"ts": spec.ts, "substeps": spec.resolved_substeps(plant, drive), "drive": drive}

    def setup() -> tuple[tuple, dict]:
        return (plant, build_controller(spec), spec.duration, q0), options

    benchmark.group = "simulator-puma600"
    benchmark.extra_info.update(
        benchmark="simulator",
        robot="puma600",
        n=plant.nv,
        controller=controller,
        simulated_s=SIMULATED_S,
        ts_s=TS,
        payload_kg=PAYLOAD_KG,
    )
    result = benchmark.pedantic(simulate, setup=setup, rounds=ROUNDS, warmup_rounds=WARMUP_ROUNDS)
    np.testing.assert_array_equal(result.q, reference.q)
    np.testing.assert_array_equal(result.u, reference.u)
    assert result.t[-1] == pytest.approx(SIMULATED_S, abs=TS)
    if not benchmark.disabled:
        benchmark.extra_info["real_time_factor"] = SIMULATED_S / benchmark.stats.stats.median


# The Pinocchio path's own floor on the same run, beside the controllers: "held torque" is ``simulate`` with a
# controller that returns one fixed torque (the gravity torque at the start, so the arm stays near it) and
# does nothing else, the loop's cost without a control law; "aba only" is the four ``pinocchio.aba`` calls of
# each sampling period's RK4 step alone, at the run's start state, what the path cannot do without.
FLOOR_CASES = ("held torque", "aba only")


class HeldTorque:
    """A controller that returns the same torque [N·m] at every step: the Pinocchio path's floor."""

    name = "held-torque"

    def __init__(self, tau: np.ndarray) -> None:
        self.tau = tau

    def reset(self, q0: np.ndarray, qd0: np.ndarray) -> None:
        pass

    def step(self, t: float, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        return self.tau

    def logs(self) -> dict[str, np.ndarray]:
        return {}


def aba_calls_per_period(plant: pinocchio.Model, options: dict, q0: np.ndarray, torque: np.ndarray,
                         monkeypatch: pytest.MonkeyPatch) -> int:  # fmt: skip
    """How many times :func:`simulate` calls ``pinocchio.aba`` a sampling period, counted on a 10-period run."""
    calls = 0
    aba = pinocchio.aba

    def counted(*args: object) -> np.ndarray:
        nonlocal calls
        calls += 1
        return aba(*args)

    with monkeypatch.context() as patch:
        patch.setattr(pinocchio, "aba", counted)
        simulate(plant, HeldTorque(torque), 10 * options["ts"], q0, **options)
    assert calls % 10 == 0, calls
    return calls // 10


@pytest.mark.parametrize("case", FLOOR_CASES)
def test_simulator_floor(benchmark, monkeypatch, case: str) -> None:
    spec = RunSpec("amfc", "step", PAYLOAD_KG, ts=TS, duration=SIMULATED_S)
    plant, drive = spec.plant()
    q0 = spec.motion().start
    substeps = spec.resolved_substeps(plant, drive)
    data = plant.createData()
    gravity = pinocchio.computeGeneralizedGravity(plant, data, q0).copy()
    benchmark.group = "simulator-floor-puma600"
    benchmark.extra_info.update(benchmark="simulator-floor", robot="puma600", n=plant.nv, controller="none",
                                case=case, simulated_s=SIMULATED_S, ts_s=TS, payload_kg=PAYLOAD_KG)  # fmt: skip
    periods = round(SIMULATED_S / TS)
    options = {"ts": spec.ts, "substeps": substeps, "drive": drive}
    if case == "held torque":
        result = benchmark.pedantic(simulate, args=(plant, HeldTorque(gravity), SIMULATED_S, q0), kwargs=options,
                                    rounds=ROUNDS, warmup_rounds=WARMUP_ROUNDS)  # fmt: skip
        assert len(result.t) == periods + 1
        np.testing.assert_array_equal(result.u, np.broadcast_to(gravity, result.u.shape))
        # held at the gravity torque the arm stays near its start (the drive adds no friction here)
        assert np.max(np.abs(result.q - q0)) < 0.1  # [rad]
    else:
        qd0 = np.zeros(plant.nv)
        aba = pinocchio.aba
        per_period = aba_calls_per_period(plant, options, q0, gravity, monkeypatch)
        assert per_period == 4 * substeps  # one RK4 step: four stages (the path's ABA calls, as counted)

        def calls() -> np.ndarray:
            for _ in range(periods * substeps):
                a = aba(plant, data, q0, qd0, gravity)
                a = aba(plant, data, q0, qd0, gravity)
                a = aba(plant, data, q0, qd0, gravity)
                a = aba(plant, data, q0, qd0, gravity)
            return a

        a = benchmark.pedantic(calls, rounds=ROUNDS, warmup_rounds=WARMUP_ROUNDS)
        np.testing.assert_allclose(a, 0.0, atol=1e-9)  # gravity held at rest: no acceleration [rad/s²]
    if not benchmark.disabled:
        benchmark.extra_info["real_time_factor"] = SIMULATED_S / benchmark.stats.stats.median


# How the closed-loop cost grows with n: the same 1000 sampling periods on a 6-, a 7- and a
# 12-joint arm, each controller with its default (scaled) design, the arm's rated payload (1 kg on the
# chain, which has none). The generated chain-12 runs at Ts = 0.1 ms, where the AMFC's fixed gains
# (from D_ii at the typical pose) are stable on it; at 1 ms they are not (docs/methods.md).
ARMS = {"ur5": (1e-3, 5.0), "panda": (1e-3, 3.0), "chain-12": (1e-4, 1.0)}  # robot: (Ts [s], payload [kg])
STEPS = 1000
ARM_ROUNDS = 5


@pytest.mark.parametrize("controller", registry.names())
@pytest.mark.parametrize("robot", list(ARMS))
def test_simulator_on_arms(benchmark, robot: str, controller: str) -> None:
    ts, payload = ARMS[robot]
    spec = RunSpec(controller, "step", payload, ts=ts, duration=STEPS * ts, robot=robot)
    plant, drive = spec.plant()
    q0 = spec.motion().start
    try:
        reference = run(spec)
    except SimulationDiverged as exc:  # e.g. a plug-in whose gains carry no inertia scaling
        pytest.skip(f"{controller} diverges on {robot} with its default design: {exc}")
    options = {"ts": spec.ts, "substeps": spec.resolved_substeps(plant, drive), "drive": drive}

    def setup() -> tuple[tuple, dict]:
        return (plant, build_controller(spec), spec.duration, q0), options

    benchmark.group = f"simulator-{robot}"
    benchmark.extra_info.update(benchmark="simulator", robot=robot, n=plant.nv, controller=controller,
                                simulated_s=spec.duration, ts_s=ts, payload_kg=payload)  # fmt: skip
    result = benchmark.pedantic(simulate, setup=setup, rounds=ARM_ROUNDS, warmup_rounds=WARMUP_ROUNDS)
    np.testing.assert_array_equal(result.q, reference.q)
    assert len(result.t) == STEPS + 1
    if not benchmark.disabled:
        benchmark.extra_info["real_time_factor"] = spec.duration / benchmark.stats.stats.median
