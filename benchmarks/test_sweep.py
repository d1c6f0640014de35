"""Sweep speed: the compiled loop alone, and batches of runs through :class:`amfc_pin.study.executor.Executor`.

``compiled-loop``: :func:`amfc_pin.engine.loop.run_compiled` of the 5-kg step (metrics only), checked
against the Pinocchio path's; case ``pool``: the same, repeated, in one process and in two at once (what
the machine gives per core with both cores busy, no Dask). ``sweep`` rows (each run builds its controller
and plant as ``amfc-pin sweep`` does, through :func:`amfc_pin.study.sweep.run_rows`), told apart by their
``case``:

- ``amfc-100``: 100 four-second AMFC runs, payloads 0 … 10 kg, on 1 worker and 2;
- ``robustness``: the shipped robustness sweep (every controller, 1620 four-second runs), on 1 worker and 2,
  the cluster started and one whole round run outside the timer (each worker has then built and checked the
  plants its runs meet: a sweep's first round pays that too, about 1.7x a later round's time here): the
  throughput per core, and what a second worker adds;
- ``mixed-90``: 90 two-second runs (AMFC, computed torque, PD + gravity) in-process and on the default
  executor (the CLI's without ``--workers``: one worker per core, in-process for a batch of little work), a local
  cluster, when it starts, starting inside the timer, as a new user's command pays it.
"""

from __future__ import annotations

import functools
import importlib.resources
import multiprocessing
from concurrent.futures import ProcessPoolExecutor

import numpy as np
import pytest

from amfc_pin.bench.cases import compiled_runs, join_pool
from amfc_pin.control import registry
from amfc_pin.engine.loop import run_compiled
from amfc_pin.plant.simulator import DEFAULT_TS
from amfc_pin.study.engine import compiled_problem
from amfc_pin.study.executor import SMALL_WORK_SAMPLES, Executor, available_cores, start_method
from amfc_pin.study.spec import RunSpec, joint_metrics, run
from amfc_pin.study.sweep import SweepSpec, estimated_samples, parse, run_rows

DURATION_S = 4.0  # [s] of each amfc-100 and robustness run
RUNS = 100
AMFC_100 = f"""
name = "amfc-100"
[fixed]
controller = "amfc"
command = "step"
duration = {DURATION_S}
[axes]
payload = [{", ".join(f"{10.0 * i / (RUNS - 1):.6f}" for i in range(RUNS))}]
"""
MIXED_DURATION_S = 2.0  # [s]
MIXED_90 = f"""
name = "mixed-90"
[fixed]
command = "step"
duration = {MIXED_DURATION_S}
[axes]
controller = ["amfc", "computed-torque", "pd-gravity"]
payload = [{", ".join(f"{10.0 * i / 29:.6f}" for i in range(30))}]
"""


def _spec(case: str) -> SweepSpec:
    if case == "robustness":
        shipped = importlib.resources.files("amfc_pin.study").joinpath("sweeps", "robustness.toml")  # in a wheel too
        return parse(shipped.read_text(encoding="utf-8"))
    return parse({"amfc-100": AMFC_100, "mixed-90": MIXED_90}[case])


WARM_UP_RUNS = 32  # runs spread over a sweep, run before it is timed: the grid's first axis is often the controller

LABELS = {"amfc-100": "amfc", "robustness": "all", "mixed-90": "3 controllers"}  # the ``controller`` column


def _simulated_s(spec: SweepSpec) -> float:
    """The simulated time of every run of ``spec`` [s]."""
    return sum(spec.run_spec(i).duration for i in spec.run_ids())


def test_compiled_loop(benchmark) -> None:
    spec = RunSpec("amfc", "step", 5.0, duration=DURATION_S)
    problem = compiled_problem(spec)
    reference = joint_metrics(run(spec))
    benchmark.group = "compiled-loop-puma600"
    benchmark.extra_info.update(benchmark="compiled-loop", robot="puma600", n=3, controller="amfc",
                                simulated_s=DURATION_S, ts_s=spec.ts, workers=1)  # fmt: skip
    result = benchmark.pedantic(run_compiled, args=(problem, False), rounds=20, warmup_rounds=1)
    np.testing.assert_allclose(np.degrees(result.max_error), [m.max_error_deg for m in reference], rtol=1e-9)


POOL_RUNS = 40  # compiled 4-s runs per process and round: about 0.2 s here, against a pool's ~1 ms per task


@pytest.mark.parametrize("processes", [1, 2])
def test_compiled_loop_pool(benchmark, processes: int) -> None:
    # The same run in one process, or in two at once (a process pool made as the local cluster makes its
    # workers; no Dask): per core, what this machine gives when both cores are busy, beside the sweeps.
    spec = RunSpec("amfc", "step", 5.0, duration=DURATION_S)
    reference = np.radians([m.max_error_deg for m in joint_metrics(run(spec))])
    benchmark.group = "compiled-loop-puma600"
    benchmark.extra_info.update(benchmark="compiled-loop", robot="puma600", n=3, controller="amfc", case="pool",
                                simulated_s=processes * POOL_RUNS * DURATION_S, ts_s=spec.ts,
                                workers=processes)  # fmt: skip
    context = multiprocessing.get_context(start_method())
    start = context.Barrier(processes)
    with ProcessPoolExecutor(processes, mp_context=context, initializer=join_pool, initargs=(start,)) as pool:

        def round_() -> list[tuple[int, np.ndarray]]:
            return list(pool.map(compiled_runs, [spec] * processes, [POOL_RUNS] * processes))

        results = benchmark.pedantic(round_, rounds=10, warmup_rounds=1)
    assert len({pid for pid, _ in results}) == processes  # each task in its own process, at once
    for _, worst in results:
        np.testing.assert_allclose(worst, reference, rtol=1e-9)


def _check(spec: SweepSpec, rows: list, expected: list) -> None:
    """Every run gave its rows, the first few those of a run in this process, and every controller with a
    compiled step (every shipped one; a plug-in may have none) ran on the compiled engine."""
    ids = spec.run_ids()
    assert len(rows) == len(ids)
    assert rows[: len(expected)] == expected
    compiled = {name for name in registry.names() if registry.get(name).compiled is not None}
    at = list(spec.columns()).index("engine")
    engines = {row[at] for run_id, part in zip(ids, rows, strict=True) for row in part
               if spec.run_spec(run_id).controller in compiled}  # fmt: skip
    assert engines == {"compiled"}, f"{spec.name}: engines {engines}"


@pytest.mark.parametrize("workers", [1, 2])
@pytest.mark.parametrize("case", ["amfc-100", "robustness"])
def test_sweep(benchmark, case: str, workers: int, long_commands: bool) -> None:
    if case == "robustness" and not long_commands:
        pytest.skip("the robustness sweep (1620 runs) runs with --commands (amfc-pin bench --commands)")
    spec = _spec(case)
    ids = spec.run_ids()
    fn = functools.partial(run_rows, spec)
    benchmark.group = f"sweep-{case}"
    benchmark.extra_info.update(benchmark="sweep", robot="puma600", n=3, controller=LABELS[case], case=case,
                                workers=workers, runs=len(ids), simulated_s=_simulated_s(spec),
                                ts_s=DEFAULT_TS)  # fmt: skip
    expected = [fn(i) for i in ids[:2]]
    rounds, warmup = 3, 1  # robustness: about 9 s a round on 1 worker
    with Executor(workers) as executor:
        # a cluster starts; its workers load the code of every controller and condition (a spread of the runs)
        executor.map(fn, ids[:: max(1, len(ids) // WARM_UP_RUNS)])
        rows = benchmark.pedantic(executor.map, args=(fn, ids), rounds=rounds, warmup_rounds=warmup)
        assert executor.used == min(workers, available_cores())
    _check(spec, rows, expected)


@pytest.mark.parametrize("where", ["in-process", "default"])
def test_sweep_cold(benchmark, where: str) -> None:
    spec = _spec("mixed-90")
    ids = spec.run_ids()
    fn = functools.partial(run_rows, spec)
    workers = 1 if where == "in-process" else available_cores()  # the CLI's default --workers
    benchmark.group = "sweep-mixed-90"
    benchmark.extra_info.update(benchmark="sweep", robot="puma600", n=3, controller=LABELS["mixed-90"],
                                case=f"mixed-90 {where}", workers=workers, runs=len(ids),
                                simulated_s=_simulated_s(spec), ts_s=DEFAULT_TS)  # fmt: skip
    expected = [fn(i) for i in ids[:2]]
    samples = estimated_samples(spec, ids)

    def batch() -> tuple[list, int]:
        # as the CLI without --workers: a local cluster, when the work asks for one, starts and stops in the timer
        with Executor(workers, automatic=where == "default") as executor:
            return executor.map(fn, ids, samples=samples), executor.used

    rows, used = benchmark.pedantic(batch, rounds=3, warmup_rounds=1)
    assert used == (1 if samples < SMALL_WORK_SAMPLES else min(workers, available_cores()))
    benchmark.extra_info["workers"] = used  # the workers it ran on (the default may run it in-process)
    _check(spec, rows, expected)
