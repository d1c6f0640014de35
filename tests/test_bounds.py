"""Bounds on sizes, and values that should be refused: each one line naming the key, at once."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from amfc_pin import RunSpec, load_puma600, simulate
from amfc_pin.errors import AmfcPinError
from amfc_pin.plant.arms import cached_robot
from amfc_pin.plant.simulator import MAX_RK4_STEPS, MAX_SAMPLES, MAX_SUBSTEPS
from amfc_pin.study import sweep
from amfc_pin.study.spec import build_controller

from cli_helpers import snapshot
from inprocess import refused, run

# --- The API: substeps and run lengths -------------------------------------------------------------


@pytest.fixture(scope="module")
def model():
    return load_puma600()


@pytest.fixture(scope="module")
def ctrl():
    return build_controller(RunSpec("amfc", duration=0.01))


@pytest.mark.parametrize("substeps", [10**9, 2**40, MAX_SUBSTEPS + 1])
def test_substeps_beyond_the_maximum_are_refused_at_once(substeps: int, model, ctrl) -> None:
    # Refused before any step: without the check, 2**40 substeps would run for hours, not fail.
    with pytest.raises(AmfcPinError, match=f"substeps must be an integer from 1 to {MAX_SUBSTEPS:,}"):
        simulate(model, ctrl, 0.01, np.zeros(3), substeps=substeps)
    with pytest.raises(AmfcPinError, match="substeps"):
        RunSpec("amfc", substeps=substeps)


def test_samples_times_substeps_beyond_the_maximum_are_refused(model, ctrl) -> None:
    steps = MAX_SAMPLES  # 200 s at 1 ms
    substeps = MAX_RK4_STEPS // steps + 1
    with pytest.raises(AmfcPinError, match="RK4 steps"):
        simulate(model, ctrl, steps * 1e-3, np.zeros(3), substeps=substeps)
    with pytest.raises(AmfcPinError, match="RK4 steps"):
        RunSpec("amfc", duration=steps * 1e-3, substeps=substeps)
    RunSpec("amfc", duration=steps * 1e-3, substeps=substeps - 1)  # the bound itself is accepted


@pytest.mark.parametrize("delay", [500, 1000, 9223372036854775807])
def test_a_delay_of_at_least_the_runs_samples_is_refused(delay: int) -> None:
    with pytest.raises(AmfcPinError, match="delay must be below the run's 500 samples"):
        RunSpec("amfc", duration=0.5, delay=delay)
    RunSpec("amfc", duration=0.5, delay=499)


def test_a_float32_period_is_refused_for_what_it_is(model, ctrl) -> None:
    with pytest.raises(AmfcPinError, match=r"Ts \[s\] is a float32, whose 0.001 is 0.0010000000474974513"):
        simulate(model, ctrl, 0.01, np.zeros(3), ts=np.float32(0.001))
    with pytest.raises(AmfcPinError, match="float32"):
        RunSpec("amfc", ts=np.float32(0.001))
    result = simulate(model, ctrl, 0.01, np.zeros(3), ts=np.float64(0.001))  # double precision: accepted
    assert result.t.shape == (11,)
    exact = simulate(model, ctrl, np.float32(0.0078125), np.zeros(3), ts=np.float32(0.00390625))  # 2⁻⁷, 2⁻⁸ s
    assert exact.t.shape == (3,)


# --- Sweep specs: one line naming the key ----------------------------------------------------------

MC = 'mode = "monte-carlo"\nsamples = 3\n[fixed]\nduration = 0.5\n[axes]\n'
GRID = "[fixed]\nduration = 0.5\n[axes]\n"
REFUSED_SPECS = {
    "delay of the run's length": (GRID + "delay = [500]", ["run 0 (delay = 500)", "delay must be below"]),
    "delay beyond the run's length": (GRID + "delay = [1000]", ["delay must be below the run's 500 samples"]),
    "huge delay": (GRID + "delay = [9223372036854775807]", ["axes.delay", "from 0 to 200,000"]),
    "huge encoder": (GRID + "encoder_counts = [9223372036854775807]", ["axes.encoder_counts"]),
    "uniform to inf": (MC + "payload = {uniform = [0.0, inf]}", ["axes.payload.uniform", "finite"]),
    "loguniform to inf": (MC + "omega = {loguniform = [1.0, inf]}", ["axes.omega.loguniform", "finite"]),
    "normal nan": (MC + "payload = {normal = [nan, 1.0]}", ["axes.payload.normal", "finite"]),
    "uniform spread beyond floats": (MC + "payload = {uniform = [-1e308, 1e308]}", ["axes.payload.uniform"]),
    "integers to the largest int": (MC + "delay = {integers = [0, 9223372036854775807]}", ["axes.delay.integers"]),
    "inf payload": (GRID + "payload = [inf]", ["axes.payload", "finite"]),
    "inf in a fixed value": ("[fixed]\nts = inf\n[axes]\npayload = [0.0]", ["fixed.ts", "finite"]),
    "boolean design F": (GRID + '"design.f" = [true]', ["axes.design.f", "a number", "True"]),
    "boolean fixed design F": ('[fixed]\n"design.f" = false\n[axes]\npayload = [0.0]', ["fixed.design.f"]),
    "number for a boolean": (GRID + '"design.coupled_adaptation" = [1.0]', ["design.coupled_adaptation", "true"]),
    "text for a design number": (GRID + '"design.f" = ["big"]', ["axes.design.f"]),
    "boolean payload": (GRID + "payload = [true]", ["axes.payload", "a number"]),
    "boolean delay": (GRID + "delay = [false]", ["axes.delay", "a whole number"]),
    "too many grid runs": (GRID + "\n".join(f"{a} = [{', '.join(str(i) for i in range(101))}]"
                                             for a in ("payload", "encoder_counts", "zeta")), ["1,030,301 runs"]),
    "monte-carlo samples": ('mode = "monte-carlo"\nsamples = 1000001\n[axes]\npayload = [0.0]', ["samples"]),
}  # fmt: skip


@pytest.mark.parametrize("name", list(REFUSED_SPECS))
def test_a_bad_sweep_value_is_refused_in_one_line_naming_the_key(name: str) -> None:
    text, needles = REFUSED_SPECS[name]
    with pytest.raises(AmfcPinError) as caught:
        sweep.parse(text)
    message = str(caught.value)
    assert "\n" not in message
    for needle in needles:
        assert needle in message, (needle, message)


@pytest.mark.parametrize("name", ["uniform to inf", "loguniform to inf", "huge delay", "huge encoder"])
def test_through_the_cli_the_spec_is_refused_before_anything_is_made(name: str, tmp_path: Path) -> None:
    text, needles = REFUSED_SPECS[name]
    (tmp_path / "bad.toml").write_text(text + "\n")
    before = snapshot(tmp_path)
    line = refused(run("sweep", "bad.toml", "--out", "out", "--workers", "1", cwd=tmp_path), *needles)
    assert len(line) < 300
    assert snapshot(tmp_path) == before


def test_a_grid_of_coupled_axes_checks_their_every_combination() -> None:
    # ts and duration only fail together: 0.01 s is not a whole number of 0.004 s periods.
    text = "[axes]\nts = [0.001, 0.004]\nduration = [0.004, 0.01]\npayload = [0.0, 1.0, 2.0]\n"
    with pytest.raises(AmfcPinError, match=r"run 9 \(ts = 0.004, duration = 0.01, payload = 0.0\).*whole number"):
        sweep.parse(text)


# --- Payload frames: the list of accepted frames is complete ----------------------------------------


def test_the_accepted_payload_frames_are_listed_completely_and_each_is_accepted() -> None:
    arm = cached_robot("ur5")
    with pytest.raises(AmfcPinError) as caught:
        RunSpec("amfc", robot="ur5", payload_frame="j1")
    message = str(caught.value)
    listed = message.split("accepted: ", 1)[1].split(" (the default", 1)[0].split(", ")
    on_joints = [f.name for f in arm.model.frames if f.parentJoint > 0]
    assert set(listed) == set(on_joints)
    for frame in listed:
        RunSpec("amfc", robot="ur5", payload_frame=frame, duration=0.01)  # every listed frame is accepted


# --- Counts on the command line ---------------------------------------------------------------------


def test_the_clis_bounds_are_the_librarys() -> None:
    from amfc_pin.cli import main

    assert main.MAX_RUNS == sweep.MAX_RUNS
    assert main.MAX_SEED == 2**32 - 1  # scipy.optimize.differential_evolution's largest seed


@pytest.mark.parametrize(
    ("args", "needles"),
    [
        (["tune", "--seed", str(2**32)], ["--seed takes a whole number from 0 to 4,294,967,295"]),
        (["tune", "--budget", "1000001"], ["--budget takes a whole number from 10 to 100,000"]),
        (["tune", "--workers", "1000000000"], ["--workers takes a whole number from 1 to 1,024"]),
        (["evaluate", "--workers", "0"], ["--workers"]),
        (["sweep", "robustness", "--out", "s", "--workers", "99999"], ["--workers"]),
        (["sweep", "robustness", "--out", "s", "--samples", "1000001"], ["--samples"]),
        (["sweep", "robustness", "--out", "s", "--limit", "1" * 5000], ["--limit", "..."]),
    ],
    ids=["seed", "budget", "tune workers", "evaluate workers", "sweep workers", "samples", "a 5000-digit limit"],
)
def test_a_count_beyond_its_bound_is_refused_before_anything_is_made(
    args: list[str], needles: list[str], tmp_path: Path
) -> None:
    line = refused(run(*args, cwd=tmp_path), *needles)
    assert len(line) < 300
    assert snapshot(tmp_path) == {}


def test_a_late_monte_carlo_draw_a_run_refuses_stops_the_sweep_in_one_line_its_parts_kept(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr(sweep, "MAX_DRAWS_CHECKED", 1)  # only the first draw is checked when the spec is read
    (tmp_path / "mc.toml").write_text('mode = "monte-carlo"\nseed = 7\nsamples = 40\n[fixed]\nduration = 0.01\n'
                                      "[axes]\npayload = {normal = [1.0, 0.5]}\n")  # fmt: skip
    spec = sweep.parse((tmp_path / "mc.toml").read_text())
    draws = [spec.axis_values(i)["payload"] for i in range(40)]
    first_bad = next(i for i, d in enumerate(draws) if d < 0)
    assert first_bad == 25  # seed 7: draw 25 is the first negative payload
    refused(run("sweep", "mc.toml", "--out", "s", "--workers", "1", "--quiet", cwd=tmp_path), "run 25", "payload [kg]")
    parts = sorted((tmp_path / "s" / "parts").glob("part-*.csv"))
    assert [p.name for p in parts] == ["part-00000000-00000009.csv", "part-00000010-00000019.csv"]  # chunks of 10
    resumed = run("sweep", "mc.toml", "--out", "s", "--workers", "1", "--resume", "--quiet", cwd=tmp_path)
    refused(resumed, "run 25")  # the same run refused again, the kept parts not run twice


def test_a_sensors_delay_of_at_least_the_runs_samples_is_refused_by_simulate(model, ctrl) -> None:
    from amfc_pin.plant.conditions import sensor

    with pytest.raises(AmfcPinError, match=r"sensor\.delay .* from 0 to 9"):
        simulate(model, ctrl, 0.01, np.zeros(3), sensor=sensor(3, 10, delay=10))
    result = simulate(model, ctrl, 0.01, np.zeros(3), sensor=sensor(3, 10, delay=9))
    assert result.t.shape == (11,)
