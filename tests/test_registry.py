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
from collections.abc import Iterator
from concurrent.futures import Future, ThreadPoolExecutor
from pathlib import Path
from typing import NamedTuple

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


# A pytest plug-in for the benchmarks' run of the bench test: each benchmark times one round and warms up
# none. What is timed, and every row's making from pytest-benchmark's report, are as in a full bench.
ONE_ROUND = """
def pytest_collection_modifyitems(items):
    for module in {item.module for item in items}:
        for name, value in list(vars(module).items()):
            if name.endswith("ROUNDS") and type(value) is int:
                setattr(module, name, 0 if "WARMUP" in name else 1)
"""


class ToyRun(NamedTuple):
    """One ``python -m amfc_pin`` run that sees the toy: the process and the folder it ran in."""

    proc: subprocess.CompletedProcess[str]
    folder: Path


def _bench_env(plugin: dict[str, str], folder: Path) -> dict[str, str]:
    # The PUMA's and the step benchmarks of the toy and of the three controllers checked below (pytest's -k,
    # through the variable that pytest reads, reaches the benchmarks' pytest run), one round each (the plug-in
    # above, from the same variable); the whole bench, with its rounds, runs in .ci/run.
    (folder / "one_round.py").write_text(ONE_ROUND, encoding="utf-8")
    only = " or ".join(("toy-pd", "slotine-li", "passivity", "pd-gravity"))
    options = f"{plugin.get('PYTEST_ADDOPTS', '')} -p one_round -k '({only}) and not arms'".strip()
    return dict(plugin, PYTEST_ADDOPTS=options, PYTHONPATH=os.pathsep.join([str(folder), plugin["PYTHONPATH"]]))


def _broken_env(plugin: dict[str, str], folder: Path) -> dict[str, str]:
    broken = folder / "broken"
    broken.mkdir()
    info = broken / "broken-0.1.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: broken\nVersion: 0.1\n", encoding="utf-8")
    (info / "entry_points.txt").write_text(f"[{registry.PLUGIN_GROUP}]\nbroken = no_such_module\n", encoding="utf-8")
    return dict(plugin, PYTHONPATH=os.pathsep.join([str(broken), plugin["PYTHONPATH"].split(os.pathsep)[0]]))


@pytest.fixture(scope="module")
def toy_runs(plugin: dict[str, str], tmp_path_factory: pytest.TempPathFactory) -> Iterator[dict[str, Future[ToyRun]]]:
    """The module's processes, each in a folder of its own, two at a time (one core each), the bench first."""
    runs = {
        "bench": (_bench_env, ("bench", "--quiet", "--out", "b.csv")),
        "compare": (None, ("compare", "--controllers", "amfc,toy-pd", "--payloads", "0", "--duration", "0.5",
                           "--toy-kp", "500", "--out", "c.csv")),
        "opcount": (None, ("opcount", "--robots", "puma600,chain-5", "--out", "o.csv")),
        "refused": (None, ("simulate", "--controller", "amfc", "--toy-kp", "1")),
        "broken": (_broken_env, ("simulate", "--duration", "0.01")),
    }  # fmt: skip

    def start(name: str) -> ToyRun:
        folder = tmp_path_factory.mktemp(name)
        make_env, args = runs[name]
        env = plugin if make_env is None else make_env(plugin, folder)
        return ToyRun(amfc_pin(env, folder, *args, timeout=600), folder)

    with ThreadPoolExecutor(2) as pool:
        yield {name: pool.submit(start, name) for name in runs}


def test_the_toy_appears_in_compare(toy_runs) -> None:
    proc, folder = toy_runs["compare"].result()
    assert proc.returncode == 0, proc.stderr
    toy = [r for r in rows(folder / "c.csv") if r["controller"] == "toy-pd"]
    assert [r["joint"] for r in toy] == ["1", "2", "3"] and all(r["status"] == "ok" for r in toy)
    assert all(float(r["max_error_deg"]) > 0 for r in toy)


def test_the_toy_is_counted_by_execution_in_opcount(toy_runs) -> None:
    proc, folder = toy_runs["opcount"].result()
    assert proc.returncode == 0, proc.stderr
    toy = {r["robot"]: r for r in rows(folder / "o.csv") if r["controller"] == "toy-pd"}
    # Per joint: 2 subtractions, 2 products, 1 sum.
    assert {k: (r["multiplications"], r["additions"]) for k, r in toy.items()} == {
        "puma600": ("6", "9"),
        "chain-5": ("10", "15"),
    }


def test_the_toy_is_timed_in_bench(toy_runs) -> None:
    proc, folder = toy_runs["bench"].result()
    assert proc.returncode == 0, proc.stderr + proc.stdout
    table = rows(folder / "b.csv")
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


def test_an_option_of_the_toy_is_refused_for_the_others(toy_runs) -> None:
    proc = toy_runs["refused"].result().proc
    assert proc.returncode == 2
    assert proc.stderr.strip() == "amfc-pin: error: --toy-kp is an option of toy-pd only; amfc does not take it"


def test_the_toy_is_not_registered_here() -> None:
    # Only the subprocesses that see the plug-in have it: the registry is not changed for other tests.
    assert "toy-pd" not in registry.names()
    with pytest.raises(AmfcPinError, match="unknown controller 'toy-pd'; accepted: amfc, computed-torque"):
        registry.get("toy-pd")


def test_a_broken_plugin_is_one_line(toy_runs) -> None:
    proc = toy_runs["broken"].result().proc  # the toy, and a plug-in whose module does not exist
    assert proc.returncode == 2, proc.stderr
    expected = "controller plug-in 'broken' (no_such_module) failed to import: No module named 'no_such_module'"
    assert proc.stderr.strip().splitlines() == [f"amfc-pin: error: {expected}"]


def test_register_refuses_a_design_that_is_not_a_frozen_dataclass() -> None:
    entry = registry.get("amfc")
    with pytest.raises(AmfcPinError, match="frozen dataclass"):
        registry.register(registry.ControllerType("x", "", "", dict, entry.build, entry.count, entry.timed))
    assert "x" not in registry.names()
