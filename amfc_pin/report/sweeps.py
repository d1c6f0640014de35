"""Running a sweep into a folder, on Dask: chunks written as they complete, merged, resumable, summarized.

``runs.csv`` is byte-identical for any worker count or completion order. The folder's layout and the
execution: docs/architecture.md; the command: docs/sweeps.md.
"""

from __future__ import annotations

import csv
import dataclasses
import functools
import io
import json
import math
import os
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from ..errors import AmfcPinError
from ..outputs import atomic_write, prepare_folder, prepare_outputs, remove_stale_temporaries, same_file
from ..study.batch import run_many
from ..study.executor import ClusterError, Executor
from ..study.result import RunResult
from ..study.sweep import SUMMARY_COLUMNS, SweepSpec, estimated_samples, records, result_rows, run_spec_of, summarize
from .files import csv_text, save_figure
from .progress import Progress

PARTS = "parts"
OUTPUTS = ("runs.csv", "summary.csv", "summary.png", "spec.toml", "sweep.json")


@dataclass(frozen=True)
class SweepReport:
    """What a sweep did.

    Attributes:
        total: Run ids of the sweep (after ``--limit``).
        ran: Runs computed by this call (the rest were already in parts).
        diverged: Runs that diverged.
        wall_s: Wall time of this call [s].
        workers: Worker processes used (1 in-process).
        outputs: Files written.
        simulated_s: The simulated time of the runs computed by this call [s] (their durations).
    """

    total: int
    ran: int
    diverged: int
    wall_s: float
    workers: int
    outputs: tuple[Path, ...]
    simulated_s: float = 0.0


def _parts_dir(out: Path) -> Path:
    return out / PARTS


def read_parts(out: Path, columns: Sequence[str], total: int | None = None) -> dict[int, list[list[str]]]:
    """Run id → its rows (text fields) from every part in ``out``; a run id in two parts is read once.

    Every part is checked whole before any is used: a damaged one is named, and nothing is replaced.

    Args:
        out: The sweep's folder.
        columns: runs.csv's columns (:meth:`SweepSpec.columns`).
        total: Run ids are 0 … total-1; None not to check the range.

    Raises:
        AmfcPinError: naming the part and what is wrong with it: not a regular file, not UTF-8 text,
            other columns (a part of another sweep), a row of the wrong length, a bad run id, joint,
            status or metric.
    """
    found: dict[int, list[list[str]]] = {}
    folder = _parts_dir(out)
    if not folder.is_dir():
        return found
    for path in sorted(folder.glob("part-*.csv")):
        for run_id, rows in _read_part(path, out, list(columns), total).items():
            found.setdefault(run_id, rows)
    return found


_NUMBERS = ("max_error_deg", "rms_error_deg", "max_abs_torque_nm")  # a finished run's metrics, never empty


def _read_part(path: Path, out: Path, columns: list[str], total: int | None) -> dict[int, list[list[str]]]:
    """One part's rows by run id, every field the merge and the summary read checked."""

    def damaged(what: str) -> AmfcPinError:
        return AmfcPinError(f"sweep part {str(path)!r} is damaged: {what}; remove it (--resume runs its runs again)")

    if path.is_symlink() or not path.is_file():
        raise damaged("it is not a regular file")
    try:
        text = path.read_bytes().decode("utf-8")
    except OSError as exc:
        raise damaged(f"it cannot be read ({exc.strerror})") from None
    except UnicodeDecodeError as exc:
        raise damaged(f"it is not UTF-8 text (byte {exc.start})") from None
    reader = csv.reader(io.StringIO(text, newline=""))
    try:
        header = next(reader, None)
        if header != columns:
            raise AmfcPinError(f"{path} is not a part of this sweep (its columns differ); remove {out} or --out")
        index = {name: i for i, name in enumerate(columns)}
        mine: dict[int, list[list[str]]] = {}
        for line, row in enumerate(reader, start=2):
            if len(row) != len(columns):
                raise damaged(f"line {line} has {len(row)} fields, not {len(columns)}")
            run_id = _whole(row[0])
            if run_id is None or (total is not None and run_id >= total):
                shown = "" if total is None else f" (0 … {total - 1})"
                raise damaged(f"line {line}: run_id {row[0]!r} is not a run id of this sweep{shown}")
            if _whole(row[index["joint"]]) in (None, 0):
                raise damaged(f"line {line}: joint {row[index['joint']]!r} is not a joint number ≥ 1")
            status = row[index["status"]]
            if status not in ("ok", "diverged"):
                raise damaged(f"line {line}: status {status!r} is neither ok nor diverged")
            if status == "ok":
                for name in _NUMBERS:
                    if not _finite(row[index[name]]):
                        raise damaged(f"line {line}: {name} {row[index[name]]!r} is not a number")
            mine.setdefault(run_id, []).append(row)
    except csv.Error as exc:
        raise damaged(f"it is not CSV ({exc})") from None
    return mine


def _whole(text: str) -> int | None:
    """``text`` as a whole number ≥ 0 written in digits, else None."""
    return int(text) if text.isascii() and text.isdigit() else None


def _finite(text: str) -> bool:
    try:
        return math.isfinite(float(text))
    except ValueError:
        return False


def _write_part(out: Path, spec: SweepSpec, rows: list[tuple[object, ...]]) -> None:
    ids = sorted({int(r[0]) for r in rows})  # type: ignore[call-overload]
    path = _parts_dir(out) / f"part-{ids[0]:08d}-{ids[-1]:08d}.csv"
    text = csv_text(spec.columns(), rows).encode("utf-8")
    atomic_write(path, lambda handle: handle.write(text))


def _check_folder(out: Path, spec: SweepSpec, resume: bool) -> dict[int, list[list[str]]]:
    """Refuse a folder holding another sweep, or one without ``resume``; returns the parts' runs (checked)."""
    meta = out / "sweep.json"
    parts = _parts_dir(out)
    has_parts = parts.is_dir() and any(parts.glob("part-*.csv"))
    if not (os.path.lexists(meta) or has_parts):
        return {}
    if not resume:
        raise AmfcPinError(
            f"{out} already holds a sweep; pass --resume to run only its missing runs, or give another --out"
        )
    try:
        stored = json.loads(meta.read_bytes().decode("utf-8"))
    except (OSError, ValueError):
        raise AmfcPinError(f"{meta} is missing or unreadable; it cannot be resumed: give another --out") from None
    if not isinstance(stored, dict) or not isinstance(stored.get("digest"), str):
        raise AmfcPinError(f"{meta} is not a sweep's record (a JSON object with its digest); it cannot be resumed:"
                           " give another --out")  # fmt: skip
    if stored["digest"] != spec.digest():
        raise AmfcPinError(f"{out} holds a sweep of another spec (or --limit/--samples); resume needs the same")
    return read_parts(out, spec.columns(), spec.total)


def run_sweep(
    spec: SweepSpec,
    out: Path,
    workers: int | Executor = 1,
    scheduler: str | None = None,
    resume: bool = False,
    quiet: bool = False,
    source: str | os.PathLike | None = None,
) -> SweepReport:
    """Run ``spec`` into ``out`` (see the module); returns what it did.

    Args:
        spec: The checked spec.
        out: The output folder.
        workers: An :class:`~amfc_pin.study.executor.Executor` (opened, so that a bad scheduler is
            refused before ``out`` exists), or a worker count for a new one: 1 runs in this process.
        scheduler: With a worker count: the address of an existing Dask scheduler, or None.
        resume: Run only the run ids no part in ``out`` holds.
        quiet: No progress on stderr (shown only on a terminal anyway).
        source: The spec's file, if it is one: no output may replace it, and if it is ``out/spec.toml``
            itself it is left as it is (it holds the very bytes the copy would).

    Nothing is made before every check has passed: the output paths, the folder's sweep and each of
    its parts. The folder, ``spec.toml`` (the spec's bytes, CRLF line ends kept), ``sweep.json`` and
    ``parts/`` are made when the first run starts.

    Raises:
        AmfcPinError: for a folder that holds another sweep, or one without ``resume``, or a damaged part.
        ClusterError: the cluster stopped the sweep (its finished parts are kept: ``resume`` goes on).
    """
    if not isinstance(workers, Executor):
        with Executor(workers, scheduler).open() as executor:
            return run_sweep(spec, out, executor, resume=resume, quiet=quiet, source=source)
    executor = workers
    start = time.perf_counter()
    out = Path(out)
    inputs = [] if source is None else [("SPEC.toml", source)]
    spec_is_copy = source is not None and same_file(out / "spec.toml", source)
    figures = ("stability.png",) if spec.figure["kind"] == "stability" else ()
    outputs = [name for name in (*OUTPUTS, *figures) if not (name == "spec.toml" and spec_is_copy)]
    prepare_outputs([(f"--out {name}", out / name) for name in outputs] + [("--out parts", _parts_dir(out) / "p")],
                    inputs, create=False)  # fmt: skip
    done = _check_folder(out, spec, resume)

    def begin() -> None:
        """Make the folder and its records: the first run is under way."""
        prepare_outputs([(f"--out {name}", out / name) for name in outputs], inputs)
        prepare_folder(_parts_dir(out) / "part.csv")
        remove_stale_temporaries(_parts_dir(out), [p.name for p in _parts_dir(out).glob("part-*.csv")])
        if not spec_is_copy:
            spec_bytes = spec.text.encode("utf-8")
            atomic_write(out / "spec.toml", lambda handle: handle.write(spec_bytes))
        meta = {"name": spec.name, "digest": spec.digest(), "mode": spec.mode, "runs": len(spec.run_ids())}
        meta_text = (json.dumps(meta, indent=2, sort_keys=True) + "\n").encode("utf-8")
        atomic_write(out / "sweep.json", lambda handle: handle.write(meta_text))

    ids = spec.run_ids()
    missing = [i for i in ids if i not in done]
    progress = Progress(spec.name, quiet=quiet)
    initial = len(ids) - len(missing)

    begun = []
    simulated = [0.0]

    def write(positions: list[int], results: list[RunResult]) -> None:
        if not begun:  # the first chunk is computed: now the folder is made
            begin()
            begun.append(True)
        simulated[0] += sum(float(result.spec.duration) for result in results)
        rows = [row for k, result in zip(positions, results, strict=True)
                for row in result_rows(spec, missing[k], result)]  # fmt: skip
        _write_part(out, spec, rows)

    def shown(i: int, total: int, run_id: int) -> None:
        progress.update(initial + i, len(ids), f"run {run_id}")

    used = 1
    if missing:
        try:
            run_many(missing, executor, spec.engine, progress=shown, on_chunk=write, keep=False,
                     spec_of=functools.partial(run_spec_of, spec),
                     samples=estimated_samples(spec, missing))  # fmt: skip
        except ClusterError as exc:
            progress.done()
            if not begun:
                raise ClusterError(f"{exc}; the sweep stopped before its first run finished") from None
            raise ClusterError(f"{exc}; the sweep stopped, its finished parts are kept in {_parts_dir(out)}:"
                               " run it again with --resume to go on") from None  # fmt: skip
        used = executor.used
    if not begun:
        begin()
    progress.done()
    report = _merge(spec, out, ids, len(missing), used, start)
    return dataclasses.replace(report, simulated_s=simulated[0])


def _merge(spec: SweepSpec, out: Path, ids: list[int], ran: int, workers: int, start: float) -> SweepReport:
    from .figures import stability_figure, sweep_figure

    columns = spec.columns()
    found = read_parts(out, columns, spec.total)
    lacking = [i for i in ids if i not in found]
    if lacking:
        raise AmfcPinError(f"{len(lacking)} runs are missing after the sweep (first: run {lacking[0]}); --resume them")
    rows = [row for i in ids for row in sorted(found[i], key=lambda r: int(r[columns.index("joint")]))]
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(columns)
    writer.writerows(rows)
    text = buffer.getvalue().encode("utf-8")
    outputs = [atomic_write(out / "runs.csv", lambda handle: handle.write(text))]
    recs = records(spec, (dict(zip(columns, row, strict=True)) for row in rows))
    summary = summarize(spec, recs)
    summary_text = csv_text(SUMMARY_COLUMNS, [s.fields() for s in summary]).encode("utf-8")
    outputs.append(atomic_write(out / "summary.csv", lambda handle: handle.write(summary_text)))
    outputs.append(save_figure(sweep_figure(spec, recs), out / "summary.png"))
    if spec.figure["kind"] == "stability":
        prepare_folder(out / "stability.png")
        outputs.append(save_figure(stability_figure(spec, recs), out / "stability.png"))
    diverged = sum(r.diverged for r in recs)
    return SweepReport(len(ids), ran, diverged, time.perf_counter() - start, workers, tuple(outputs))
