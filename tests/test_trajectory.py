"""A user's trajectory (RunSpec(reference=...)): the derivation rule, the AMFC's command, both engines, refusals."""

from __future__ import annotations

import numpy as np
import pytest

import amfc_pin
from amfc_pin.control import registry
from amfc_pin.control.amfc import AmfcDesign
from amfc_pin.control.reference import ReferenceModel, SampledReference
from amfc_pin.errors import AmfcPinError
from amfc_pin.plant.simulator import MAX_SAMPLES
from amfc_pin.study.result import run
from amfc_pin.study.spec import RunSpec
from amfc_pin.study.trajectory import (
    MAX_TRAJECTORY_SAMPLES,
    MIN_SAMPLES,
    Trajectory,
    derivative,
    second_derivative,
)

TS = 1e-3  # [s]
# Feeding a built-in run's own reference back: every controller is given the very state (x_k, ẋ_k), and
# r_k = x_k + (ẍ_k + 2ζω ẋ_k)/ω² recovers the logged command from ẍ_k = ω²(r_k - x_k) - 2ζω ẋ_k to a few
# ulp (bit for bit on these runs); 1e-12 rad leaves room for such ulps through 2000 steps of a stable loop.
ROUND_TRIP_ATOL = 1e-12  # [rad]
# The two engines on one trajectory: the plants differ in rounding only (RNEA + CRBA + Cholesky against ABA),
# as in test_compiled; a few hundred steps grow that to ~1e-15 rad.
ENGINE_ATOL = 1e-9  # [rad]
START = np.radians([-30.0, -120.0, 30.0])  # [rad] the paper's start pose (Section III)
AMPLITUDE = np.array([0.3, 0.15, -0.24])  # [rad]
OMEGA_T = 2 * np.pi * 1.5  # [rad/s] the trajectory's angular frequency


def compiled_cases() -> list[tuple[str, object]]:
    """Every registered controller (its default design), and the AMFC's full form."""
    return [(name, None) for name in registry.names()] + [("amfc", AmfcDesign(form="full"))]


def sine(samples: int = 2001, ts: float = TS, exact: bool = False) -> Trajectory:
    """x = start + a·sin(Ω t) on the PUMA's three joints; ``exact`` gives ẋ and ẍ in closed form."""
    t = np.arange(samples) * ts
    x = START + AMPLITUDE * np.sin(OMEGA_T * t)[:, None]
    if not exact:
        return Trajectory(t, x, name="sine")
    xd = AMPLITUDE * OMEGA_T * np.cos(OMEGA_T * t)[:, None]
    xdd = -AMPLITUDE * OMEGA_T**2 * np.sin(OMEGA_T * t)[:, None]
    return Trajectory(t, x, xd, xdd, name="sine")


# --- the derivation rule -------------------------------------------------------------------------


@pytest.mark.parametrize("ts", [1e-3, 4e-3])
@pytest.mark.parametrize("w", [2.0, 10.0])
def test_derived_derivatives_are_second_order_within_their_stated_bounds(ts: float, w: float) -> None:
    t = np.arange(round(1.0 / ts) + 1) * ts
    x = np.sin(w * t + 0.3)[:, None]
    # Taylor remainders of the stencils: ẋ ≤ Ts²/3 max|x‴| (one-sided ends; Ts²/6 inside), ẍ ≤ 11/12 Ts² max|x⁗|.
    assert np.max(np.abs(derivative(x, ts)[:, 0] - w * np.cos(w * t + 0.3))) <= ts**2 / 3 * w**3
    assert np.max(np.abs(second_derivative(x, ts)[:, 0] + w**2 * np.sin(w * t + 0.3))) <= 11 / 12 * ts**2 * w**4


def test_the_rule_is_exact_for_a_cubic_and_uses_what_is_given() -> None:
    t = np.arange(50) * TS
    x = (1.0 + 2.0 * t - 3.0 * t**2 + 0.5 * t**3)[:, None]
    xd_true = (2.0 - 6.0 * t + 1.5 * t**2)[:, None]
    xdd_true = (-6.0 + 3.0 * t)[:, None]
    xd, xdd = Trajectory(t, x).derivatives(TS)
    np.testing.assert_allclose(xdd, xdd_true, rtol=0, atol=1e-6)  # a cubic's second difference is exact (rounding)
    # ẋ's stencils are exact for a quadratic; x‴ = 3 leaves Ts²/3 · 3 = Ts² at the ends (and rounding).
    np.testing.assert_allclose(xd, xd_true, rtol=0, atol=TS**2 * (1 + 1e-6))
    given = Trajectory(t, x, xd_true)
    assert given.derived == ("xdd",)
    np.testing.assert_array_equal(given.derivatives(TS)[0], xd_true)
    np.testing.assert_allclose(given.derivatives(TS)[1], xdd_true, rtol=0, atol=1e-9)  # d/dt of a quadratic: exact
    assert Trajectory(t, x, xd_true, xdd_true).derived == ()


# --- the AMFC's command ------------------------------------------------------------------------------


def test_the_command_gives_back_the_acceleration_every_controller_reads() -> None:
    model = ReferenceModel(1.0, 3.0, TS, 3)
    traj = sine(exact=True)
    r = model.command_for(traj.x, traj.xd, traj.xdd)
    # What tracking_acceleration and the sliding kernels compute from (x, ẋ, r): eq. (3)'s ẍ.
    read = model.omega**2 * (r - traj.x) - 2 * model.zeta * model.omega * traj.xd
    np.testing.assert_allclose(read, traj.xdd, rtol=0, atol=1e-12)


@pytest.mark.parametrize("omega", [3.0, 5.0, 20.0])
def test_the_reference_model_driven_by_the_command_reproduces_the_trajectory(omega: float) -> None:
    model = ReferenceModel(1.0, omega, TS, 3)
    traj = sine(exact=True)
    r = model.command_for(traj.x, traj.xd, traj.xdd)
    state, worst = np.concatenate([traj.x[0], traj.xd[0]]), 0.0
    for k in range(traj.samples - 1):
        state = model.a_d @ state + model.b_d0 @ r[k] + model.b_d1 @ r[k + 1]  # eq. (4), matrix form
        worst = max(worst, float(np.max(np.abs(state[:3] - traj.x[k + 1]))))
    # The model is exact for an r linear between samples; the true r(t) departs from that by ≤ Ts²/8 max|r̈|,
    # and a critically damped model's impulse response is ≥ 0 with unit integral, so the output departs by no
    # more (measured: 13 to 55 % of the bound).
    r_dd = np.max(np.abs(np.diff(r, 2, axis=0))) / TS**2
    assert worst <= TS**2 / 8 * r_dd


def test_inverting_the_discrete_model_for_the_positions_alone_would_be_unstable() -> None:
    # Why the command is eq. (3) solved at each sample, with the samples as the model's state, rather than
    # r_{k+1} from x_{k+1} = a_d x_k + b_d0 r_k + b_d1 r_{k+1}: the first-order-hold model's transfer from r to
    # the position has a zero at about -3.73, so that recursion multiplies any rounding by 3.7 per sample.
    c = ReferenceModel(1.0, 3.0, TS, 1).per_joint_coefficients()[:, 0]
    _, a_pv, _, a_vv, b0_p, b1_p, b0_v, b1_v = c
    numerator = np.polyadd(np.polymul([1.0, -a_vv], [b1_p, b0_p]), a_pv * np.array([b1_v, b0_v]))
    assert np.max(np.abs(np.roots(numerator))) == pytest.approx(3.73, abs=0.01)


@pytest.mark.parametrize("command", ["step", "ramp"])
@pytest.mark.parametrize(("controller", "design"), compiled_cases(), ids=lambda v: getattr(v, "form", v))
def test_a_built_in_runs_own_reference_fed_back_reproduces_it(controller: str, design: object, command: str) -> None:
    built_in = RunSpec(controller, command, 2.5, duration=2.0, design=design)
    original = run(built_in, "pinocchio")
    again = built_in.replace(command="step", omega=built_in.resolved_omega, reference=original.trajectory())
    for engine in ("pinocchio", "compiled"):
        fed = run(again, engine)
        assert fed.status == "ok" and fed.engine == engine
        np.testing.assert_array_equal(fed.x, original.x)  # the reference state, bit for bit
        np.testing.assert_allclose(fed.logs["r"], original.logs["r"], rtol=0, atol=1e-14)  # [rad]
        atol = ROUND_TRIP_ATOL if engine == "pinocchio" else ENGINE_ATOL
        np.testing.assert_allclose(fed.q, original.q, rtol=0, atol=atol)
        np.testing.assert_allclose(fed.u, original.u, rtol=1e-9, atol=1e-6)  # [N·m]


# --- both engines ---------------------------------------------------------------------------------


@pytest.mark.parametrize("robot", ["puma600", "ur5"])
@pytest.mark.parametrize(("controller", "design"), compiled_cases(), ids=lambda v: getattr(v, "form", v))
def test_both_engines_run_a_trajectory_alike(controller: str, design: object, robot: str) -> None:
    arm = RunSpec(controller, robot=robot).arm
    t = np.arange(801) * TS
    low, high = arm.limits
    middle, span = (low + high) / 2, np.minimum(high - low, 2.0) / 2
    # Inside the limits, every joint moving at 0.5 Hz: slow enough that every design finishes under these conditions
    # (the AMFC's, with a 2-sample delay, diverges at 1.5 Hz), so the whole trajectories are compared.
    x = middle + 0.3 * span * np.sin(np.pi * t[:, None] + np.arange(arm.n))
    conditions = dict(payload=2.0, noise_q=2e-4, noise_qd=2e-3, encoder_counts=4096, delay=2, model_error=0.2, seed=7)
    if robot == "puma600":
        conditions.update(payload=5.0, drive="puma560")
    spec = RunSpec(controller, robot=robot, design=design, reference=Trajectory(t, x, name="wave"), **conditions)
    free = run(spec, "compiled")
    limit = tuple(float(0.6 * p) for p in np.max(np.abs(free.u), axis=0))  # it binds on every joint
    spec = spec.replace(torque_limit=limit)
    fast, slow = run(spec, "compiled"), run(spec, "pinocchio")
    assert fast.status == slow.status == "ok" and (fast.engine, slow.engine) == ("compiled", "pinocchio")
    assert np.any(slow.saturated)
    np.testing.assert_array_equal(fast.x, slow.x)
    np.testing.assert_array_equal(fast.x, x)  # the user's samples, on both
    np.testing.assert_allclose(fast.q, slow.q, rtol=0, atol=ENGINE_ATOL)
    np.testing.assert_allclose(fast.qd, slow.qd, rtol=1e-7, atol=1e3 * ENGINE_ATOL)
    np.testing.assert_allclose(fast.u, slow.u, rtol=1e-6, atol=1e-6)  # [N·m]: high gains amplify rounding
    np.testing.assert_array_equal(fast.saturated, slow.saturated)


def test_the_result_holds_the_users_samples_and_the_run_is_as_long() -> None:
    traj = sine(exact=True)
    result = amfc_pin.run(RunSpec("amfc", payload=2.5, reference=traj))
    assert result.engine == "compiled" and result.spec.duration == pytest.approx(2.0)
    np.testing.assert_array_equal(result.t, traj.t)
    np.testing.assert_array_equal(result.x, traj.x)
    np.testing.assert_array_equal(result.xd, traj.xd)
    np.testing.assert_array_equal(result.q[0], traj.x[0])  # the plant starts on the trajectory
    np.testing.assert_array_equal(result.qd[0], traj.xd[0])
    assert max(m.max_error_deg for m in result.per_joint_metrics()) < 1.0  # the AMFC tracks it
    (row, *_) = result.metrics()
    assert row.command == "trajectory:sine" and row.paper_max_error_deg is None
    back = result.trajectory()
    np.testing.assert_array_equal(back.xdd, traj.xdd)


def test_a_trajectory_given_without_derivatives_runs_on_its_derived_ones() -> None:
    exact, derived = sine(exact=True), sine()
    spec = RunSpec("computed-torque", payload=0.0, duration=None, reference=derived)
    np.testing.assert_array_equal(spec.reference_trajectory().states[:, 3:], derivative(derived.x, TS))
    a, b = run(spec), run(spec.replace(reference=exact))
    xd, xdd = derived.derivatives(TS)
    # The plant is the believed model (no payload): computed torque's error obeys ë + K_v ė + K_p e = δẍ + K_v δẋ,
    # critically damped (K_p = ω² = 9, K_v = 6), so the two runs differ by at most (max|δẍ| + K_v max|δẋ|)/K_p.
    bound = (np.max(np.abs(xdd - exact.xdd)) + 6.0 * np.max(np.abs(xd - exact.xd))) / 9.0
    assert 0 < np.max(np.abs(a.q - b.q)) <= bound


def test_the_sampled_reference_is_what_the_controllers_read() -> None:
    spec = RunSpec("amfc", reference=sine(exact=True))
    ref = spec.reference_trajectory()
    assert isinstance(ref, SampledReference)
    ref.reset(np.zeros(3), np.zeros(3))
    for k in range(3):
        np.testing.assert_array_equal(ref.x, ref.states[k])
        np.testing.assert_array_equal(ref.r, ref.commands[k])
        ref.advance()


# --- refusals -------------------------------------------------------------------------------------


def _refused(needle: str, **fields: object) -> str:
    with pytest.raises(AmfcPinError) as caught:
        RunSpec("amfc", **fields)  # type: ignore[arg-type]
    message = str(caught.value)
    assert needle in message and "\n" not in message, message
    return message


def test_a_reference_that_is_no_trajectory_is_refused() -> None:
    _refused("reference must be an amfc_pin.Trajectory", reference=np.zeros((10, 3)))


@pytest.mark.parametrize(
    ("needle", "t", "x", "extra"),
    [
        ("t must be 1-D", np.zeros((10, 1)), np.zeros((10, 3)), {}),
        ("x must have shape (samples, joints)", np.arange(10) * TS, np.zeros(10), {}),
        ("x has 9 samples and t 10", np.arange(10) * TS, np.zeros((9, 3)), {}),
        ("xd must have x's shape", np.arange(10) * TS, np.zeros((10, 3)), {"xd": np.zeros((10, 2))}),
        ("xdd must have x's shape", np.arange(10) * TS, np.zeros((10, 3)), {"xdd": np.zeros(10)}),
        ("x must be an array of numbers", np.arange(10) * TS, "abc", {}),
        ("3 samples; from 4", np.arange(3) * TS, np.zeros((3, 3)), {}),
        ("x at sample 4 is not finite", np.arange(10) * TS, np.where(np.arange(10)[:, None] == 4, np.nan, 0.0), {}),
        ("xd at sample 0 is not finite", np.arange(10) * TS, np.zeros((10, 3)), {"xd": np.full((10, 3), np.inf)}),
        ("t starts at 0.5 s", 0.5 + np.arange(10) * TS, np.zeros((10, 3)), {}),
        ("t must increase", np.r_[0.0, 2e-3, 1e-3, 3e-3], np.zeros((4, 3)), {}),
        ("name must be a str", np.arange(10) * TS, np.zeros((10, 3)), {"name": 3}),
    ],
)
def test_a_malformed_trajectory_is_refused_naming_the_argument(needle: str, t: object, x: object, extra: dict) -> None:
    with pytest.raises(AmfcPinError) as caught:
        Trajectory(t, x, **extra)  # type: ignore[arg-type]
    assert needle in str(caught.value) and str(caught.value).startswith("reference: "), str(caught.value)


def test_too_many_samples_are_refused_at_the_projects_bound() -> None:
    assert MAX_TRAJECTORY_SAMPLES == MAX_SAMPLES + 1 and MIN_SAMPLES == 4
    samples = MAX_TRAJECTORY_SAMPLES + 1
    with pytest.raises(AmfcPinError, match="200,002 samples; from 4 to 200,001"):
        Trajectory(np.arange(samples) * TS, np.zeros((samples, 1)))


@pytest.mark.parametrize(
    ("needle", "fields"),
    [
        ("sampled every 2 ms; this run's Ts is 1 ms", {"reference": sine(ts=2e-3)}),
        ("sampled every 1 ms; this run's Ts is 4 ms", {"reference": sine(), "ts": 4e-3}),
        ("reference: 3 joints; robot 'ur5' has 6", {"reference": sine(), "robot": "ur5"}),
        ("command 'ramp': a reference replaces the command", {"reference": sine(), "command": "ramp"}),
        ("start: a reference starts and ends where its samples do", {"reference": sine(), "start": tuple(START)}),
        ("goal: a reference starts", {"reference": sine(), "goal": tuple(START)}),
        ("duration 4.0: the run lasts as long as its reference, 2 s", {"reference": sine(), "duration": 4.0}),
    ],
)
def test_a_trajectory_that_does_not_fit_the_run_is_refused(needle: str, fields: dict) -> None:
    _refused(needle, **fields)


def test_jittered_timestamps_and_positions_outside_the_limits_are_refused() -> None:
    traj = sine()
    t = traj.t.copy()
    t[57] += 2e-6 * TS  # past the 1e-6 Ts tolerance
    _refused("timestamps must be uniform at Ts = 1 ms: t[57]", reference=Trajectory(t, traj.x))
    t[57] = traj.t[57] + 0.5e-6 * TS  # within it
    RunSpec("amfc", reference=Trajectory(t, traj.x))
    x = traj.x.copy()
    x[100, 1] = np.radians(600.0)
    _refused("joint 2 at t = 0.1 s is 600°, outside puma600's limits [-540, 540]°", reference=Trajectory(traj.t, x))


def test_a_run_with_a_reference_has_no_command_motion() -> None:
    spec = RunSpec("amfc", reference=sine())
    with pytest.raises(AmfcPinError, match="a run with a reference has no step or ramp command"):
        spec.motion()
    assert spec.motion_label == "trajectory:sine"
    assert "sha1" in repr(spec.reference) and repr(sine()) == repr(spec.reference)  # a content key for the caches
    assert repr(sine(exact=True)) != repr(spec.reference)
    assert spec.replace(reference=sine(samples=1001)).duration == pytest.approx(1.0)  # a new reference's length
    assert spec.replace(reference=None).duration == 4.0  # back to the command, and its default length


def test_the_api_pages_trajectory_example_runs_as_written() -> None:
    from pathlib import Path

    text = (Path(__file__).parents[1] / "docs" / "api.md").read_text(encoding="utf-8")
    section = text.split("### A trajectory of one's own")[1]
    snippet = section.split("```python\n")[1].split("```")[0]
    scope: dict[str, object] = {}
    exec(compile(snippet, "docs/api.md", "exec"), scope)
    results = scope["results"]
    assert list(results) == ["amfc", "computed-torque"]
    assert all(r.status == "ok" and r.spec.reference is scope["wave"] for r in results.values())


def test_a_trajectory_run_pickles_for_the_workers_and_its_figure_names_it() -> None:
    import pickle

    spec = pickle.loads(pickle.dumps(RunSpec("amfc", reference=sine())))  # as the executor sends it
    assert repr(spec.reference) == repr(sine()) and spec.duration == pytest.approx(2.0)
    fig = run(spec).plot()
    assert fig.axes[0].get_title().startswith("trajectory x (sine)")
    assert "trajectory:sine" in fig._suptitle.get_text()


@pytest.fixture
def restored_registry():
    """The registry as it was, after a test that registers a controller of its own."""
    saved = dict(registry._REGISTRY)
    yield
    registry._REGISTRY.clear()
    registry._REGISTRY.update(saved)


def test_a_controller_without_a_compiled_step_runs_a_trajectory_on_pinocchio(restored_registry) -> None:
    import dataclasses

    registry.register(dataclasses.replace(registry.get("pd-gravity"), name="pd-plain", compiled=None))
    spec = RunSpec("pd-plain", reference=sine())
    result = amfc_pin.run(spec)
    assert result.engine == "pinocchio" and result.status == "ok"
    np.testing.assert_array_equal(result.x, spec.reference.x)
    np.testing.assert_allclose(result.q, amfc_pin.run(spec.replace(controller="pd-gravity")).q, rtol=0, atol=1e-9)
    with pytest.raises(AmfcPinError, match="has no compiled step"):
        amfc_pin.run(spec, "compiled")
