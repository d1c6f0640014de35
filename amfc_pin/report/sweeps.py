"""Running a sweep into a folder, on Dask: chunks written as they complete, merged, resumable, summarized.

``runs.csv`` is byte-identical for any worker count or completion order. The folder's layout and the
execution: docs/architecture.md; the command: docs/sweeps.md.
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

from ..errors import AmfcPinError
from ..study.sweep import SUMMARY_COLUMNS, SweepSpec, records, run_chunk, summarize
from .files import atomic_write, csv_text, prepare_folder, remove_stale_temporaries, save_figure

PARTS = "parts"
OUTPUTS = ("runs.csv", "summary.csv", "summary.png", "spec.toml", "sweep.json")
MAX_CHUNK = 25  # runs per task: ~0.1-1 s of work, small enough for a fine-grained progress bar and resume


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


def _chunks(ids: Sequence[int], workers: int) -> list[list[int]]:
    size = max(1, min(MAX_CHUNK, math.ceil(len(ids) / (4 * max(1, workers)))))
    return [list(ids[i : i + size]) for i in range(0, len(ids), size)]


def _progress(total: int, initial: int, quiet: bool) -> Callable[[int], None] | None:
    if quiet or not sys.stderr.isatty():
        return None
    from tqdm import tqdm

    bar = tqdm(total=total, initial=initial, unit="run", file=sys.stderr, dynamic_ncols=True, smoothing=0.1)
    return bar.update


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
    workers: int = 1,
    scheduler: str | None = None,
    resume: bool = False,
    quiet: bool = False,
) -> SweepReport:
    """Run ``spec`` into ``out`` (see the module); returns what it did.

    Args:
        spec: The checked spec.
        out: The output folder.
        workers: 1 to run in this process; more for a LocalCluster of that many worker processes
            (ignored with ``scheduler``).
        scheduler: Address of an existing Dask scheduler (``tcp://HOST:PORT``), or None.
        resume: Run only the run ids no part in ``out`` holds.
        quiet: No progress on stderr (shown only on a terminal anyway).

    Raises:
        AmfcPinError: for a folder that holds another sweep, or one without ``resume``.
    """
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
    update = _progress(len(ids), len(ids) - len(missing), quiet)
    used = 1
    if missing:
        if scheduler is None and workers <= 1:
            for chunk in _chunks(missing, 1):
                _write_part(out, spec, run_chunk(spec, chunk))
                if update:
                    update(len(chunk))
        else:
            used = _run_on_dask(spec, out, missing, workers, scheduler, update)
    return _merge(spec, out, ids, len(missing), used, start)


def _run_on_dask(spec: SweepSpec, out: Path, missing: list[int], workers: int, scheduler: str | None,
                 update: Callable[[int], None] | None) -> int:  # fmt: skip
    import logging

    from dask.distributed import Client, LocalCluster, as_completed

    cluster = None
    if scheduler is None:
        cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None,
                               silence_logs=logging.ERROR)  # fmt: skip
        client = Client(cluster)
    else:
        try:
            client = Client(scheduler, timeout="10s")
        except OSError as exc:
            raise AmfcPinError(f"cannot reach the Dask scheduler at {scheduler}: {exc}") from None
    try:
        used = max(1, len(client.scheduler_info().get("workers", {})))
        prefix = f"amfc-sweep-{spec.digest()[:12]}"
        futures = [client.submit(run_chunk, spec, chunk, key=f"{prefix}-{chunk[0]}-{chunk[-1]}", retries=1)
                   for chunk in _chunks(missing, used)]  # fmt: skip
        for future in as_completed(futures):
            rows = future.result()
            _write_part(out, spec, rows)
            future.release()
            if update:
                update(len({r[0] for r in rows}))
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
    return used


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
    return os.cpu_count() or 1
