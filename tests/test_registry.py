"""The registry is the one factory: a controller declared in one module appears in compare, opcount and bench.

The toy controller below (a plain PD on the reference model) lives in this test alone: it is written
to a temporary folder as a module with an entry point in the ``amfc_pin.controllers`` group, the way a
user's package would declare one, and no file of the project changes.
"""

from __future__ import annotations

import csv
import os
import subprocess
import sys
from pathlib import Path

import pytest

from amfc_pin.control import registry
from amfc_pin.errors import AmfcPinError

TOY = '''
"""A toy PD controller on the reference model: u = K_p (x - q) + K_d (xdot - qdot)."""
from dataclasses import dataclass, field

import numpy as np

from amfc_pin.control import registry


@dataclass(frozen=True)
class ToyGains:
    """Gains of the toy."""

    k_p: float = field(default=400.0, metadata={"flag": "--toy-kp", "kind": "number", "help": "toy K_p [N·m/rad]"})
    k_d: float = 40.0  # [N·m·s/rad]


class ToyPd:
    name = "toy-pd"

    def __init__(self, trajectory, gains):
        self.trajectory, self.gains = trajectory, gains
        self._x = []

    def reset(self, q0, qd0):
        self.trajectory.reset(q0, qd0)
        self._x = []

    def step(self, t, q, qd):
        x, n = self.trajectory.x, self.trajectory.model.n
        u = law(q, qd, x, np.array([self.gains.k_p, self.gains.k_d]), np.empty(n))
        self._x.append(x.copy())
        self.trajectory.advance()
        return u

    def logs(self):
        return {"x": np.array(self._x)}


def law(q, qd, x, k, u):
    n = q.shape[0]
    for i in range(n):
        u[i] = k[0] * (x[i] - q[i]) + k[1] * (x[n + i] - qd[i])
    return u


def count(ctrl, inputs, dyn):
    k = dyn.wrap(np.array([ctrl.gains.k_p, ctrl.gains.k_d]))
    return law(dyn.wrap(inputs.q), dyn.wrap(inputs.qd), dyn.wrap(inputs.x), k, dyn.empty(inputs.q.shape[0]))


def timed(ctrl, inputs, model):
    k, u = np.array([ctrl.gains.k_p, ctrl.gains.k_d]), np.empty(inputs.q.shape[0])
    return registry.TimedStep(lambda: law(inputs.q, inputs.qd, inputs.x, k, u))


registry.register(registry.ControllerType(
    name="toy-pd", summary="a toy PD", knows="nothing", design_type=ToyGains,
    build=lambda setup, gains: ToyPd(setup.trajectory, gains), count=count, timed=timed,
))
'''


@pytest.fixture(scope="module")
def plugin(tmp_path_factory) -> dict[str, str]:
    """A folder holding the toy's module and its distribution metadata; the environment that sees it."""
    folder = tmp_path_factory.mktemp("plugin")
    (folder / "toy_pd.py").write_text(TOY, encoding="utf-8")
    info = folder / "toy_pd-0.1.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: toy-pd\nVersion: 0.1\n", encoding="utf-8")
    (info / "entry_points.txt").write_text(f"[{registry.PLUGIN_GROUP}]\ntoy-pd = toy_pd\n", encoding="utf-8")
    path = os.pathsep.join(filter(None, [str(folder), os.environ.get("PYTHONPATH")]))
    return dict(os.environ, PYTHONPATH=path, PYTHONWARNINGS="error")


def amfc_pin(env: dict[str, str], cwd: Path, *args: str, timeout: float = 300) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "amfc_pin", *args], cwd=cwd, env=env, capture_output=True,
                          text=True, timeout=timeout)  # fmt: skip


def rows(path: Path) -> list[dict[str, str]]:
    with path.open(newline="", encoding="utf-8") as handle:
        return list(csv.DictReader(handle))


def test_the_toy_appears_in_compare(plugin, tmp_path) -> None:
    proc = amfc_pin(plugin, tmp_path, "compare", "--controllers", "amfc,toy-pd", "--payloads", "0", "--duration",
                    "0.5", "--toy-kp", "500", "--out", "c.csv")  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    toy = [r for r in rows(tmp_path / "c.csv") if r["controller"] == "toy-pd"]
    assert [r["joint"] for r in toy] == ["1", "2", "3"] and all(r["status"] == "ok" for r in toy)
    assert all(float(r["max_error_deg"]) > 0 for r in toy)


def test_the_toy_is_counted_by_execution_in_opcount(plugin, tmp_path) -> None:
    proc = amfc_pin(plugin, tmp_path, "opcount", "--robots", "puma600,chain-5", "--out", "o.csv")
    assert proc.returncode == 0, proc.stderr
    toy = {r["robot"]: r for r in rows(tmp_path / "o.csv") if r["controller"] == "toy-pd"}
    # Per joint: 2 subtractions, 2 products, 1 sum.
    assert {k: (r["multiplications"], r["additions"]) for k, r in toy.items()} == {
        "puma600": ("6", "9"),
        "chain-5": ("10", "15"),
    }


# A pytest plug-in for the benchmarks' run of the bench test: each benchmark times one round and warms up
# none. What is timed, and every row's making from pytest-benchmark's report, are as in a full bench.
ONE_ROUND = """
def pytest_collection_modifyitems(items):
    for module in {item.module for item in items}:
        for name, value in list(vars(module).items()):
            if name.endswith("ROUNDS") and type(value) is int:
                setattr(module, name, 0 if "WARMUP" in name else 1)
"""


def test_the_toy_is_timed_in_bench(plugin, tmp_path) -> None:
    # The PUMA's and the step benchmarks of the toy and of the three controllers checked below (pytest's -k,
    # through the variable that pytest reads, reaches the benchmarks' pytest run), one round each (the plug-in
    # above, from the same variable); the whole bench, with its rounds, runs in .ci/run.
    (tmp_path / "one_round.py").write_text(ONE_ROUND, encoding="utf-8")
    only = " or ".join(("toy-pd", "slotine-li", "passivity", "pd-gravity"))
    options = f"{plugin.get('PYTEST_ADDOPTS', '')} -p one_round -k '({only}) and not arms'".strip()
    path = os.pathsep.join([str(tmp_path), plugin["PYTHONPATH"]])
    env = dict(plugin, PYTEST_ADDOPTS=options, PYTHONPATH=path)
    proc = amfc_pin(env, tmp_path, "bench", "--quiet", "--out", "b.csv", timeout=600)
    assert proc.returncode == 0, proc.stderr + proc.stdout
    table = rows(tmp_path / "b.csv")
    kinds = {(r["benchmark"], r["robot"]) for r in table if r["controller"] == "toy-pd"}
    assert {("step", "puma600"), ("controller-step", "ur5"), ("simulator", "puma600")} <= kinds
    # Slotine-Li, passivity and PD + gravity get every kind of row at n = 3, 6, 7 (the simulator: the PUMA).
    wanted = {(b, r) for b in ("step", "controller-step") for r in ("puma600", "ur5", "xarm7")} | {
        ("simulator", "puma600")
    }
    for name in ("slotine-li", "passivity", "pd-gravity"):
        assert wanted <= {(r["benchmark"], r["robot"]) for r in table if r["controller"] == name}, name
        assert all(float(r["median_us"]) > 0 for r in table if r["controller"] == name)
    assert {r["rounds"] for r in table} == {"1"}  # (the plug-in took effect)


def test_an_option_of_the_toy_is_refused_for_the_others(plugin, tmp_path) -> None:
    proc = amfc_pin(plugin, tmp_path, "simulate", "--controller", "amfc", "--toy-kp", "1")
    assert proc.returncode == 2
    assert proc.stderr.strip() == "amfc-pin: error: --toy-kp is an option of toy-pd only; amfc does not take it"


def test_the_toy_is_not_registered_here() -> None:
    # Only the subprocesses that see the plug-in have it: the registry is not changed for other tests.
    assert "toy-pd" not in registry.names()
    with pytest.raises(AmfcPinError, match="unknown controller 'toy-pd'; accepted: amfc, computed-torque"):
        registry.get("toy-pd")


def test_a_broken_plugin_is_one_line(plugin, tmp_path) -> None:
    folder = Path(plugin["PYTHONPATH"].split(os.pathsep)[0])
    broken = tmp_path / "broken"
    broken.mkdir()
    info = broken / "broken-0.1.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: broken\nVersion: 0.1\n", encoding="utf-8")
    (info / "entry_points.txt").write_text(f"[{registry.PLUGIN_GROUP}]\nbroken = no_such_module\n", encoding="utf-8")
    env = dict(plugin, PYTHONPATH=os.pathsep.join([str(broken), str(folder)]))
    proc = amfc_pin(env, tmp_path, "simulate", "--duration", "0.01")
    assert proc.returncode == 2, proc.stderr
    expected = "controller plug-in 'broken' (no_such_module) failed to import: No module named 'no_such_module'"
    assert proc.stderr.strip().splitlines() == [f"amfc-pin: error: {expected}"]


def test_register_refuses_a_design_that_is_not_a_frozen_dataclass() -> None:
    entry = registry.get("amfc")
    with pytest.raises(AmfcPinError, match="frozen dataclass"):
        registry.register(registry.ControllerType("x", "", "", dict, entry.build, entry.count, entry.timed))
    assert "x" not in registry.names()
