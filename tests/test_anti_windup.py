"""Anti-windup, a design variant of both adaptive laws: off is the paper's law; conditional holds a winding update."""

from __future__ import annotations

import dataclasses
import hashlib

import numpy as np
import pytest
from test_compiled import ROBOTS, SENSOR, assert_same_run

from amfc_pin.control import registry
from amfc_pin.control.amfc import AmfcDesign, DecoupledAmfc
from amfc_pin.control.kernels import amfc_step, full_amfc_step
from amfc_pin.control.slotine_li import SlotineLiGains, slotine_li_step
from amfc_pin.engine import loop
from amfc_pin.errors import AmfcPinError
from amfc_pin.paper import TYPICAL_POSE_DEG
from amfc_pin.plant.drive import RATED_TORQUE_NM
from amfc_pin.study.engine import compiled_problem, compiled_step
from amfc_pin.study.result import run as run_result
from amfc_pin.study.spec import RunSpec, build_controller, run

from cli_helpers import run_cli

# (controller, design with anti_windup "off") of both adaptive laws, both AMFC forms.
LAWS = {"amfc": ("amfc", AmfcDesign()), "amfc-full": ("amfc", AmfcDesign(form="full")),
        "slotine-li": ("slotine-li", SlotineLiGains())}  # fmt: skip
OFF_KERNELS = {"amfc": amfc_step, "amfc-full": full_amfc_step, "slotine-li": slotine_li_step}

# SHA-256 (first 16 hex digits) of the off law's runs on the 5 kg step, rated limits, 0.5 s, made by the law
# as it was before the variant existed (commit eff7c2f) on this project's pinned stack (numba, Pinocchio,
# NumPy): the Pinocchio path's commanded torques and adaptive-state logs, the compiled loop's commanded
# torques and final adaptive state. A change of the plant's integration or of a library's rounding changes
# them too; a change of the law must not.
PAPER_LAW = {
    "amfc": ("80488f7da2ea754a", "7d215d9002ec400e", "e6c2bdb4eab66ebf", "5b8d23aede2372b3"),
    "amfc-full": ("c822eca1a1f1d4ff", "dd9caf1511024569", "4e342e9456e3936a", "4327b9d51b7c7138"),
    "slotine-li": ("30609aca9583ca7d", "fa8ac7c566245249", "9ca996414d48c858", "de2778233d37dcf2"),
}


def digest(array: np.ndarray) -> str:
    """The first 16 hex digits of the SHA-256 of ``array``'s float64 bytes."""
    return hashlib.sha256(np.ascontiguousarray(array, dtype=np.float64).tobytes()).hexdigest()[:16]


def with_windup(design: object, mode: str) -> object:
    return dataclasses.replace(design, anti_windup=mode)


def saturating(case: str, mode: str = "off", duration: float = 0.5) -> RunSpec:
    """The 5 kg step under rated limits: the paper design's limit binds from the first samples."""
    name, design = LAWS[case]
    return RunSpec(name, "step", 5.0, duration=duration, torque_limit=tuple(RATED_TORQUE_NM),
                   design=with_windup(design, mode))  # fmt: skip


def compiled_run_with_state(spec: RunSpec) -> tuple[np.ndarray, np.ndarray]:
    """The compiled loop's commanded torques (N+1, n) [N·m] and its adaptive state after the run."""
    result = loop.run_compiled(compiled_problem(spec))
    assert result.status == loop.STATUS_OK and result.u is not None and result.state is not None
    return result.u, result.state


@pytest.mark.parametrize("case", list(LAWS))
def test_off_is_the_paper_law_bit_for_bit_on_both_engines(case: str) -> None:
    spec = saturating(case)
    assert spec.resolved_design.anti_windup == registry.get(spec.controller).default_design().anti_windup == "off"
    assert compiled_problem(spec).step.kernel is OFF_KERNELS[case]
    ref = run(spec)
    assert ref.saturated.sum() > 100  # the limit binds: windup would show
    logs = np.hstack([ref.logs[k] for k in sorted(ref.logs) if k.startswith("delta") or k == "theta"])
    u, state = compiled_run_with_state(spec)
    assert (digest(ref.u), digest(logs), digest(u), digest(state)) == PAPER_LAW[case]


@pytest.mark.parametrize("case", list(LAWS))
def test_conditional_with_an_unreachable_limit_is_off_to_the_bit(case: str) -> None:
    """τ_max = ∞ never holds an increment: the variant's kernels then compute the paper's law, bit for bit."""
    off = saturating(case)
    torques, states = [], []
    for mode, limit in (("off", None), ("conditional", np.full(3, np.inf))):
        spec = off.replace(design=with_windup(off.resolved_design, mode))
        setup = registry.Setup(spec.reference_trajectory(), spec.believed(), np.radians(TYPICAL_POSE_DEG),
                               torque_limit=limit)  # fmt: skip
        controller = registry.get(spec.controller).build(setup, spec.resolved_design)
        step = registry.get(spec.controller).compiled(controller)
        rng = np.random.default_rng(3)
        controller.reset(spec.motion().start, np.zeros(3))
        state, work, u = step.state.copy(), np.zeros(max(step.work_size, 1)), np.zeros(3)
        path, compiled = [], []
        for _ in range(200):
            q = spec.motion().start + rng.normal(0.0, 0.3, 3)
            qd = rng.normal(0.0, 2.0, 3)
            x, r = controller.trajectory.x.copy(), controller.trajectory.r.copy()
            step.kernel(q, qd, x, r, step.constants, state, step.chain, work, u)
            compiled.append(u.copy())
            path.append(np.array(controller.step(0.0, q, qd)))
        torques.append((np.array(path), np.array(compiled)))
        states.append(state.copy())
    assert np.array_equal(torques[0][0], torques[1][0]) and np.array_equal(torques[0][1], torques[1][1])
    assert np.array_equal(states[0], states[1])
    assert np.max(np.abs(torques[0][1])) > 0.0


CONDITIONAL_CASES = [("amfc", AmfcDesign(anti_windup="conditional")),
                     ("amfc", AmfcDesign(form="full", anti_windup="conditional")),
                     ("slotine-li", SlotineLiGains(anti_windup="conditional"))]  # fmt: skip


@pytest.mark.parametrize("robot", ["puma600", "ur5"])
@pytest.mark.parametrize(("controller", "design"), CONDITIONAL_CASES, ids=["amfc", "amfc-full", "slotine-li"])
def test_conditional_runs_alike_on_both_engines_where_the_limit_binds(controller: str, design: object,
                                                                      robot: str) -> None:  # fmt: skip
    spec = RunSpec(controller, "step", design=design, duration=0.3, robot=robot, **ROBOTS[robot], **SENSOR)
    off = spec.replace(design=with_windup(design, "off"))  # no limit: its peaks set the binding one
    peak = np.max(np.abs(loop.run_compiled(compiled_problem(off)).u), axis=0)
    limited = spec.replace(torque_limit=tuple(float(0.6 * p) for p in peak))
    assert assert_same_run(limited) > 0  # to 1e-9 rad, sample by sample, with the limit binding
    # The variant acted: its run is not the paper law's under the same limit.
    paper = loop.run_compiled(compiled_problem(limited.replace(design=with_windup(design, "off"))))
    assert not np.array_equal(loop.run_compiled(compiled_problem(limited)).u, paper.u)


@pytest.mark.parametrize(("controller", "design"), CONDITIONAL_CASES, ids=["amfc", "amfc-full", "slotine-li"])
def test_a_conditional_step_is_built_for_its_own_limit(controller: str, design: object) -> None:
    # The told limit is part of the step: two runs that differ only in it never share one (a process keeps steps).
    spec = RunSpec(controller, "step", 5.0, design=design, duration=0.3)
    for share in (0.5, 0.25):  # the first run's step is built and kept before the second asks for its own
        limited = spec.replace(torque_limit=tuple(share * v for v in RATED_TORQUE_NM))
        assert assert_same_run(limited) > 0
    paper = spec.replace(design=with_windup(design, "off"))  # told nothing: one step for any limit
    one, other = (compiled_step(paper.replace(torque_limit=tuple(share * v for v in RATED_TORQUE_NM)))
                  for share in (0.5, 0.25))  # fmt: skip
    assert one is other


@pytest.mark.parametrize("case", list(LAWS))
def test_conditional_integration_stops_the_windup_of_the_5_kg_step(case: str) -> None:
    """Rated limits, 4 s: the paper design's AMFC commands ~20 800 N·m off; conditional stays near the limit."""
    off = run_result(saturating(case, "off", duration=4.0), "compiled", arrays=False)
    on = run_result(saturating(case, "conditional", duration=4.0), "compiled", arrays=False)
    assert off.status == on.status == "ok"
    peak_off = max(m.max_abs_torque_nm for m in off.per_joint_metrics())
    peak_on = max(m.max_abs_torque_nm for m in on.per_joint_metrics())
    assert peak_on < peak_off
    if case.startswith("amfc"):  # the AMFC's integral gains wind up by two decades; held, the peak is ~2× rated
        assert peak_off > 50 * max(RATED_TORQUE_NM)
        assert peak_on < 2 * max(RATED_TORQUE_NM)
    assert on.saturated_fraction < off.saturated_fraction


def test_conditional_without_a_torque_limit_is_refused_in_one_line(tmp_path) -> None:
    for controller, design in CONDITIONAL_CASES:
        with pytest.raises(AmfcPinError, match=r"anti_windup 'conditional' needs a torque limit"):
            build_controller(RunSpec(controller, design=design))
    spec = RunSpec("amfc")
    setup = registry.Setup(spec.reference_trajectory(), spec.believed(), np.zeros(3), torque_limit=np.ones(3))
    with pytest.raises(AmfcPinError, match=r"told only to anti_windup 'conditional'"):
        registry.get("amfc").build(setup, AmfcDesign())
    with pytest.raises(AmfcPinError, match=r"anti_windup.*'off', 'conditional'|accepted"):
        AmfcDesign(anti_windup="clamp")
    with pytest.raises(AmfcPinError, match=r"anti_windup"):
        SlotineLiGains(anti_windup="clamp")
    proc = run_cli("simulate", "--duration", "0.01", "--anti-windup", "conditional", "--quiet", cwd=tmp_path)
    assert proc.returncode != 0 and len(proc.stderr.strip().splitlines()) == 1, proc.stderr
    assert "--anti-windup 'conditional' needs a torque limit" in proc.stderr  # the flag as the user typed it


def test_the_variant_is_stated_in_the_design_text_and_the_registry() -> None:
    assert "anti-windup" not in AmfcDesign().summary()  # off: tracking.csv's amfc_design text is unchanged
    assert AmfcDesign(anti_windup="conditional").summary().endswith(" anti-windup=conditional")
    for name in ("amfc", "slotine-li"):
        entry = registry.get(name)
        assert "--anti-windup" in entry.options() and "torque limits" in entry.knows
    assert set(registry.takers("--anti-windup")) == {"amfc", "slotine-li"}
    assert isinstance(build_controller(RunSpec("amfc", torque_limit=(1.0, 2.0, 3.0))), DecoupledAmfc)
