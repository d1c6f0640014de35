"""Running a sweep into a folder, on Dask: chunks written as they complete, merged, resumable, summarized.

Layout of ``DIR`` (``amfc-pin sweep SPEC.toml --out DIR``):

* ``spec.toml``: a copy of the spec; ``sweep.json``: its fingerprint and size (what ``--resume`` checks);
* ``parts/part-FIRST-LAST.csv``: the rows of one completed chunk of run ids, each file written
  atomically (:func:`amfc_pin.report.files.write_csv`) as soon as its chunk completes, so an interrupted
  sweep (Ctrl-C, SIGKILL of the client, a lost worker) keeps every chunk that finished;
* ``runs.csv``: every part merged, one row per run × joint in run-id order: byte-identical for any worker
  count, scheduler or completion order, since each run is a pure function of (spec, run id);
* ``summary.csv`` and ``summary.png`` (and ``stability.png`` for a stability map).

Execution: :class:`amfc_pin.study.executor.Executor`, in this process, on a local Dask cluster or on
the cluster at ``scheduler``. Dask reschedules the chunk of a worker that died; a chunk's rows are
written once, by the client, when its result arrives, so nothing is counted twice. ``resume`` runs
only the run ids no part holds, then merges.
"""

from __future__ import annotations

import csv
import functools
import io
import json
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from ..errors import AmfcPinError
from ..study.executor import ClusterError, Executor, available_cores
from ..study.sweep import SUMMARY_COLUMNS, SweepSpec, records, run_rows, summarize
from .files import atomic_write, csv_text, prepare_folder, remove_stale_temporaries, save_figure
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
    """

    total: int
    ran: int
    diverged: int
    wall_s: float
    workers: int
    outputs: tuple[Path, ...]


def _parts_dir(out: Path) -> Path:
    return out / PARTS


def read_parts(out: Path, columns: Sequence[str]) -> dict[int, list[list[str]]]:
    """Run id → its rows (text fields) from every part in ``out``; a run id in two parts is read once.

    Raises:
        AmfcPinError: if a part's header is not ``columns`` (a part of another sweep).
    """
    found: dict[int, list[list[str]]] = {}
    folder = _parts_dir(out)
    if not folder.is_dir():
        return found
    for path in sorted(folder.glob("part-*.csv")):
        with path.open(newline="", encoding="utf-8") as handle:
            reader = csv.reader(handle)
            header = next(reader, None)
            if header != list(columns):
                raise AmfcPinError(f"{path} is not a part of this sweep (its columns differ); remove {out} or --out")
            mine: dict[int, list[list[str]]] = {}
            for row in reader:
                mine.setdefault(int(row[0]), []).append(row)
        for run_id, rows in mine.items():
            found.setdefault(run_id, rows)
    return found


def _write_part(out: Path, spec: SweepSpec, rows: list[tuple[object, ...]]) -> None:
    ids = sorted({int(r[0]) for r in rows})  # type: ignore[call-overload]
    path = _parts_dir(out) / f"part-{ids[0]:08d}-{ids[-1]:08d}.csv"
    text = csv_text(spec.columns(), rows).encode("utf-8")
    atomic_write(path, lambda handle: handle.write(text))


def _check_folder(out: Path, spec: SweepSpec, resume: bool) -> None:
    meta = out / "sweep.json"
    parts = _parts_dir(out)
    has_parts = parts.is_dir() and any(parts.glob("part-*.csv"))
    if not (meta.exists() or has_parts):
        return
    if not resume:
        raise AmfcPinError(
            f"{out} already holds a sweep; pass --resume to run only its missing runs, or give another --out"
        )
    try:
        stored = json.loads(meta.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        raise AmfcPinError(f"{meta} is missing or unreadable; it cannot be resumed: give another --out") from None
    if stored.get("digest") != spec.digest():
        raise AmfcPinError(f"{out} holds a sweep of another spec (or --limit/--samples); resume needs the same")


def run_sweep(
    spec: SweepSpec,
    out: Path,
    workers: int | Executor = 1,
    scheduler: str | None = None,
    resume: bool = False,
    quiet: bool = False,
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

    Raises:
        AmfcPinError: for a folder that holds another sweep, or one without ``resume``.
        ClusterError: the cluster stopped the sweep (its finished parts are kept: ``resume`` goes on).
    """
    if not isinstance(workers, Executor):
        with Executor(workers, scheduler).open() as executor:
            return run_sweep(spec, out, executor, resume=resume, quiet=quiet)
    executor = workers
    start = time.perf_counter()
    out = Path(out)
    for name in OUTPUTS:
        prepare_folder(out / name)
    _check_folder(out, spec, resume)
    prepare_folder(_parts_dir(out) / "part.csv")
    remove_stale_temporaries(_parts_dir(out), [p.name for p in _parts_dir(out).glob("part-*.csv")])
    spec_text = spec.text.encode("utf-8")
    atomic_write(out / "spec.toml", lambda handle: handle.write(spec_text))
    meta = {"name": spec.name, "digest": spec.digest(), "mode": spec.mode, "runs": len(spec.run_ids())}
    meta_text = (json.dumps(meta, indent=2, sort_keys=True) + "\n").encode("utf-8")
    atomic_write(out / "sweep.json", lambda handle: handle.write(meta_text))

    ids = spec.run_ids()
    done = read_parts(out, spec.columns())
    missing = [i for i in ids if i not in done]
    progress = Progress(spec.name, quiet=quiet)
    initial = len(ids) - len(missing)

    def write(chunk: list[int], rows: list[list[tuple[object, ...]]]) -> None:
        _write_part(out, spec, [row for run in rows for row in run])

    def shown(i: int, total: int, run_id: int) -> None:
        progress.update(initial + i, len(ids), f"run {run_id}")

    used = 1
    if missing:
        try:
            executor.map(functools.partial(run_rows, spec), missing, shown, write, keep=False)
        except ClusterError as exc:
            progress.done()
            raise ClusterError(f"{exc}; the sweep stopped, its finished parts are kept in {_parts_dir(out)}:"
                               " run it again with --resume to go on") from None  # fmt: skip
        used = executor.used
    progress.done()
    return _merge(spec, out, ids, len(missing), used, start)


def _merge(spec: SweepSpec, out: Path, ids: list[int], ran: int, workers: int, start: float) -> SweepReport:
    from .figures import stability_figure, sweep_figure

    columns = spec.columns()
    found = read_parts(out, columns)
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


def default_workers() -> int:
    """One worker per core."""
    return available_cores()
