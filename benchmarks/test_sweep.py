"""Sweep speed: one compiled four-second PUMA AMFC run, and batches of them on 1 and 2 workers.

``compiled-loop``: :func:`amfc_pin.engine.loop.run_compiled` of the 5-kg step (metrics only), whose
result is checked against the Pinocchio path's. ``sweep``: :data:`RUNS` four-second runs with payloads
spread over 0 … 10 kg (:func:`amfc_pin.study.sweep.run_chunk`, so each run builds its controller and
plant as a sweep does), in this process (1 worker) and on a ``LocalCluster`` of 2 single-threaded
worker processes (started, and warmed up, outside the timer). Each row's ``runs_per_s`` and
``real_time_per_core`` are the figures the README sets beside its speed targets.
"""

from __future__ import annotations

import logging

import numpy as np
import pytest

from amfc_pin.engine.loop import run_compiled
from amfc_pin.plant.simulator import DEFAULT_TS
from amfc_pin.study.engine import compiled_problem
from amfc_pin.study.spec import RunSpec, joint_metrics, run
from amfc_pin.study.sweep import parse, run_chunk

RUNS = 100
DURATION_S = 4.0
SPEC = f"""
name = "bench"
[fixed]
controller = "amfc"
command = "step"
duration = {DURATION_S}
[axes]
payload = [{", ".join(f"{10.0 * i / (RUNS - 1):.6f}" for i in range(RUNS))}]
"""


def test_compiled_loop(benchmark) -> None:
    spec = RunSpec("amfc", "step", 5.0, duration=DURATION_S)
    problem = compiled_problem(spec)
    reference = joint_metrics(run(spec))
    benchmark.group = "compiled-loop-puma600"
    benchmark.extra_info.update(benchmark="compiled-loop", robot="puma600", n=3, controller="amfc",
                                simulated_s=DURATION_S, ts_s=spec.ts, workers=1)  # fmt: skip
    result = benchmark.pedantic(run_compiled, args=(problem, False), rounds=20, warmup_rounds=1)
    np.testing.assert_allclose(np.degrees(result.max_error), [m.max_error_deg for m in reference], rtol=1e-9)


@pytest.mark.parametrize("workers", [1, 2])
def test_sweep(benchmark, workers: int) -> None:
    spec = parse(SPEC)
    ids = spec.run_ids()
    benchmark.group = "sweep-puma600"
    benchmark.extra_info.update(benchmark="sweep", robot="puma600", n=3, controller="amfc", workers=workers,
                                runs=len(ids), simulated_s=DURATION_S * len(ids), ts_s=DEFAULT_TS)  # fmt: skip
    expected = run_chunk(spec, ids[:1])
    if workers == 1:
        rows = benchmark.pedantic(run_chunk, args=(spec, ids), rounds=3, warmup_rounds=1)
    else:
        from dask.distributed import Client, LocalCluster

        chunks = [ids[i : i + 10] for i in range(0, len(ids), 10)]
        with LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None,
                          silence_logs=logging.ERROR) as cluster, Client(cluster) as client:  # fmt: skip
            client.run(run_chunk, spec, ids[:2])  # every worker imports and loads its compiled code

            def batch() -> list:
                futures = client.map(run_chunk, [spec] * len(chunks), chunks, pure=False)
                return [row for part in client.gather(futures) for row in part]

            rows = benchmark.pedantic(batch, rounds=3, warmup_rounds=1)
    assert len(rows) == 3 * len(ids)
    assert rows[:3] == expected
