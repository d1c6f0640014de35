"""A controller defined only here, with a compiled step, runs compiled in ``sweep`` and ``tune``, as shipped ones do.

It is registered through :func:`amfc_pin.control.registry.register` alone, as a user's module would
register it; nothing in the package names it.
"""

from __future__ import annotations

import csv
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

import numba
import numpy as np
import pytest

from amfc_pin.control import registry
from amfc_pin.control.reference import ReferenceTrajectory
from amfc_pin.dynamics.chain import P_WIDTH
from amfc_pin.study.result import run
from amfc_pin.study.spec import RunSpec
from amfc_pin.study.tune import tune

from cli_helpers import run_cli

NAME = "test-plugin-pd"  # a name no shipped controller has
TRAJECTORY_ATOL = 1e-9  # [rad]: the two plants differ in rounding only (RNEA + CRBA + Cholesky against ABA)
DURATION = 0.5  # [s]


@dataclass(frozen=True)
class PluginGains:
    """PD gains of the plug-in: K_p [N·m/rad] and K_d [N·m·s/rad], each tunable on a log scale."""

    k_p: float = field(default=400.0, metadata={"tune": (50.0, 5000.0)})
    k_d: float = field(default=40.0, metadata={"tune": (5.0, 500.0)})


@numba.njit
def plugin_kernel(q, qd, x, r, constants, state, chain, work, u):
    """U = K_p (x - q) + K_d (ẋ - q̇) [N·m]; ``state`` counts the calls (a run's own copy)."""
    n = q.shape[0]
    for i in range(n):
        u[i] = constants[0, 0] * (x[i] - q[i]) + constants[0, 1] * (x[n + i] - qd[i])
    state[0, 0] += 1.0


class PluginPd:
    """The same law on the Pinocchio path, in numpy."""

    name = NAME

    def __init__(self, trajectory: ReferenceTrajectory, gains: PluginGains) -> None:
        self.trajectory, self.gains = trajectory, gains

    def reset(self, q0: np.ndarray, qd0: np.ndarray) -> None:
        self.trajectory.reset(q0, qd0)
        self.x: list[np.ndarray] = []
        self.r: list[np.ndarray] = []

    def step(self, t: float, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        x, n = self.trajectory.x, q.shape[0]
        u = self.gains.k_p * (x[:n] - q) + self.gains.k_d * (x[n:] - qd)
        self.x.append(x.copy())
        self.r.append(np.array(self.trajectory.command(t), dtype=float))
        self.trajectory.advance()
        return u

    def logs(self) -> dict[str, np.ndarray]:
        return {"x": np.array(self.x), "r": np.array(self.r)}


def plugin_step(ctrl: PluginPd) -> registry.CompiledStep:
    constants = np.array([[ctrl.gains.k_p, ctrl.gains.k_d]])
    return registry.CompiledStep(plugin_kernel, constants, np.zeros((1, 1)), np.zeros((0, P_WIDTH)))


@pytest.fixture
def plugin(monkeypatch: pytest.MonkeyPatch) -> Iterator[str]:
    """The plug-in, registered for one test: the registry is given back as it was afterwards."""
    monkeypatch.setattr(registry, "_REGISTRY", dict(registry._REGISTRY))
    shipped = registry.get("pd-gravity")
    registry.register(registry.ControllerType(
        name=NAME, summary="a PD defined in a test", knows="nothing of the plant", design_type=PluginGains,
        build=lambda setup, gains: PluginPd(setup.trajectory, gains), count=shipped.count, timed=shipped.timed,
        compiled=plugin_step,
    ))  # fmt: skip
    yield NAME
    assert NAME in registry.names()


def test_the_plugin_is_not_registered_outside_its_fixture() -> None:
    assert NAME not in registry.names()


def test_its_compiled_trajectory_is_the_pinocchio_paths(plugin: str) -> None:
    spec = RunSpec(plugin, "step", 2.5, duration=DURATION, torque_limit=(60.0, 120.0, 40.0), noise_q=1e-4, seed=3)
    fast, slow = run(spec, "compiled"), run(spec, "pinocchio")
    assert (fast.engine, slow.engine) == ("compiled", "pinocchio")
    assert fast.status == slow.status == "ok" and fast.q.shape == slow.q.shape == (int(DURATION / spec.ts) + 1, 3)
    np.testing.assert_allclose(fast.q, slow.q, rtol=0, atol=TRAJECTORY_ATOL)
    np.testing.assert_allclose(fast.x, slow.x, rtol=0, atol=TRAJECTORY_ATOL)
    assert np.any(fast.saturated)  # the limit binds: the saturation path is compared too
    assert np.max(np.abs(fast.q - fast.q[0])) > 0.1  # [rad] the arm moved: the comparison is not of two rests


def test_a_sweep_runs_it_compiled(plugin: str, tmp_path: Path) -> None:
    (tmp_path / "spec.toml").write_text(
        f'name = "plugin"\n[fixed]\ncontroller = "{plugin}"\nduration = {DURATION}\n'
        "[axes]\npayload = [0.0, 5.0]\ndelay = [0, 2]\n",
        encoding="utf-8",
    )
    proc = run_cli("sweep", "spec.toml", "--out", "s", "--workers", "1", "--quiet", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    with (tmp_path / "s" / "runs.csv").open(newline="", encoding="utf-8") as handle:
        rows = list(csv.DictReader(handle))
    assert len(rows) == 4 * 3  # four runs × three joints
    assert {row["engine"] for row in rows} == {"compiled"}
    assert {row["status"] for row in rows} == {"ok"}
    assert all("1000 states" in row["plant_check"] for row in rows)
    # The rows hold the compiled loop's metrics of the very runs: one run again, alone, gives them.
    alone = run(RunSpec(plugin, "step", 5.0, duration=DURATION, delay=2, seed=int(rows[-1]["seed"])), arrays=False)
    ours = [float(row["max_error_deg"]) for row in rows[-3:]]
    assert ours == pytest.approx([m.max_error_deg for m in alone.per_joint_metrics()], rel=1e-5)


def test_tune_runs_it_compiled(plugin: str) -> None:
    base = RunSpec(plugin, duration=DURATION)
    trials = tune(plugin, base, budget=10, workers=1)
    assert len(trials) == 10
    assert {t.engine for t in trials} == {"compiled"}
    assert all(set(t.values) == {"k_p", "k_d"} for t in trials)
    assert len({t.objective for t in trials}) > 1  # the designs differ, and so do their errors
