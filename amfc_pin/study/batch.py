"""Many runs as one batch: :func:`run_many` gives one :class:`~amfc_pin.study.result.RunResult` per spec, in order.

Every grid command's runs go through it, on the one executor (:mod:`amfc_pin.study.executor`), in chunks.
Each run is reduced to its metrics where it ran, so a batch carries arrays only for the runs a figure needs.
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Sequence
from typing import Any, TypeVar

from .executor import Executor
from .result import RunResult, run
from .spec import RunSpec

T = TypeVar("T")


def run_one(spec: RunSpec, engine: str = "auto", arrays: bool = False) -> RunResult:
    """One run of a batch: :func:`~amfc_pin.study.result.run`, its tracking rows computed here.

    Args:
        spec: The run.
        engine: ``auto``, ``compiled`` or ``pinocchio`` (:func:`~amfc_pin.study.result.run`).
        arrays: Keep its time series; False keeps its metrics only.
    """
    result = run(spec, engine, arrays)
    result.metrics()  # computed on the worker, and kept in the result sent back
    return result


def _run_item(item: tuple[RunSpec, bool], engine: str) -> RunResult:
    return run_one(item[0], engine, item[1])


def _run_made(item: Any, spec_of: Callable[[Any], RunSpec], engine: str) -> RunResult:
    return run_one(spec_of(item), engine, False)


def run_many(
    specs: Sequence[RunSpec],
    executor: Executor | int = 1,
    engine: str = "auto",
    keep_arrays: Callable[[RunSpec], bool] | None = None,
    progress: Callable[[int, int, Any], None] | None = None,
    on_chunk: Callable[[list[int], list[RunResult]], None] | None = None,
    keep: bool = True,
    spec_of: Callable[[Any], RunSpec] | None = None,
    samples: int | None = None,
) -> list[RunResult]:
    """Run every spec on ``executor`` and return their results in ``specs`` order.

    Each run is a pure function of its spec, so the results are the same for any worker count. A
    result keeps its metrics only (:attr:`RunResult.has_arrays` False) unless ``keep_arrays(spec)``
    asks for its time series (a figure's run), so a long batch's memory and transfer stay small.

    Args:
        specs: The runs; with ``spec_of``, the items it makes each run's spec from, on the worker
            (a sweep's run ids: nothing of the batch is built before it starts).
        executor: An :class:`~amfc_pin.study.executor.Executor`, or a worker count for a new one
            (1 runs in this process).
        engine: ``auto`` (compiled where the controller has a compiled step), ``compiled`` or
            ``pinocchio`` (:func:`~amfc_pin.study.result.run`).
        keep_arrays: Which runs keep their time series; None for none.
        progress: ``progress(i, total, item)``: in-process as run ``i`` starts, on a cluster as runs end.
        on_chunk: ``on_chunk(positions, results)`` in this process as each chunk completes (in
            completion order), ``positions`` indices into ``specs``.
        keep: Keep the results and return them; False returns ``[]`` (``on_chunk`` has had them).
        spec_of: Makes a run's spec from an item of ``specs``; None when ``specs`` are the specs.
        samples: The batch's sampling periods in all, with ``spec_of`` (where a batch runs depends on
            its work: :meth:`~amfc_pin.study.executor.Executor.in_process`); counted from ``specs`` without.

    Raises:
        AmfcPinError: what a run raised (a compiled plant that fails its check, an engine refused).
        ClusterError: the cluster stopped the batch.
    """
    if spec_of is not None:
        fn: Callable[[Any], RunResult] = functools.partial(_run_made, spec_of=spec_of, engine=engine)
        items: list[Any] = list(specs)
    else:
        fn = functools.partial(_run_item, engine=engine)
        items = [(spec, bool(keep_arrays(spec)) if keep_arrays else False) for spec in specs]
        samples = sum(spec.steps for spec in specs)
    shown = progress
    if progress is not None and spec_of is None:
        shown = lambda i, total, item: progress(i, total, item[0])  # noqa: E731
    if isinstance(executor, Executor):
        return executor.map(fn, items, shown, on_chunk, keep, samples)
    with Executor(executor) as own:
        return own.map(fn, items, shown, on_chunk, keep, samples)


def any_diverged(results: Sequence[RunResult]) -> bool:
    """True if a run of the batch diverged."""
    return any(result.diverged for result in results)


__all__ = ["any_diverged", "run_many", "run_one"]
