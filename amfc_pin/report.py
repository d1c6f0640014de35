"""Reports on disk: fixed float formatting, CSV and PNG written atomically.

Every file is written to a temporary name in its own folder, flushed to disk, then renamed into
place, so an interrupted run leaves either the previous complete file or none, never a part.

Float formatting (documented in the README): ``%.6g``, six significant digits, in reports;
``%.10g`` in time series (:data:`SERIES_FLOAT_FORMAT`); an empty field for a missing value (None
or NaN). The same inputs give the same bytes.
"""

from __future__ import annotations

import contextlib
import csv
import io
import math
import os
import tempfile
from collections.abc import Callable, Iterable, Sequence
from pathlib import Path

from .errors import AmfcPinError

FLOAT_FORMAT = ".6g"
SERIES_FLOAT_FORMAT = ".10g"


def fmt(value: object, float_format: str = FLOAT_FORMAT) -> str:
    """A CSV field: floats as ``float_format``, None or NaN as empty, anything else as ``str``."""
    if value is None:
        return ""
    if isinstance(value, float):
        return "" if math.isnan(value) else format(value, float_format)
    return str(value)


def prepare_folder(path: str | Path) -> Path:
    """Create the folder of ``path`` if needed and check it is writable.

    Raises:
        AmfcPinError: naming the folder, if it cannot be created or written.
    """
    path = Path(path)
    folder = path.parent if path.parent != Path("") else Path(".")
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except (FileExistsError, NotADirectoryError):
        raise AmfcPinError(
            f"cannot create folder {str(folder)!r} for {path.name!r}: a file is in the way; give a writable folder"
        ) from None
    except OSError as exc:
        raise AmfcPinError(f"cannot create folder {str(folder)!r} for {path.name!r}: {exc.strerror}") from None
    if not folder.is_dir() or not os.access(folder, os.W_OK | os.X_OK):
        raise AmfcPinError(f"cannot write to folder {str(folder)!r}; give an output path in a writable folder")
    if path.is_dir():
        raise AmfcPinError(f"output path {str(path)!r} is a folder; give a file name")
    if os.path.lexists(path) and (path.is_symlink() or not path.is_file()):
        raise AmfcPinError(
            f"output path {str(path)!r} exists and is not a regular file (a link or a device);"
            " give a new file name or a regular file to replace"
        )
    remove_stale_temporaries(folder, [path.name])
    return path


def remove_stale_temporaries(folder: str | Path, names: Iterable[str]) -> None:
    """Delete temporary files that a killed run (SIGKILL) left beside the reports ``names`` in ``folder``."""
    folder = Path(folder)
    if not folder.is_dir():
        return
    for name in names:
        for stale in folder.glob(f".{name}.*.tmp"):
            with contextlib.suppress(OSError):
                stale.unlink()


def atomic_write(path: str | Path, write: Callable[[io.BufferedWriter], None]) -> Path:
    """Call ``write`` on a temporary file beside ``path``, then rename it onto ``path``.

    Raises:
        AmfcPinError: if the folder cannot be created or written.
    """
    path = prepare_folder(path)
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    except OSError as exc:
        raise AmfcPinError(f"cannot write {str(path)!r}: {exc.strerror}") from None
    try:
        with os.fdopen(fd, "wb") as handle:
            write(handle)
            handle.flush()
            os.fsync(handle.fileno())
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise
    return path


def csv_text(columns: Sequence[str], rows: Iterable[Sequence[object]], float_format: str = FLOAT_FORMAT) -> str:
    """CSV text with a header row, newline line ends, fields formatted by :func:`fmt`."""
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(columns)
    for row in rows:
        writer.writerow([fmt(v, float_format) for v in row])
    return buffer.getvalue()


def write_csv(
    path: str | Path, columns: Sequence[str], rows: Iterable[Sequence[object]], float_format: str = FLOAT_FORMAT
) -> Path:
    """Write a CSV report atomically (floats as ``float_format``); returns its path."""
    text = csv_text(columns, list(rows), float_format).encode("utf-8")
    return atomic_write(path, lambda handle: handle.write(text))


def save_figure(figure, path: str | Path, dpi: int = 120) -> Path:
    """Save a matplotlib figure as PNG atomically; returns its path."""
    buffer = io.BytesIO()
    figure.savefig(buffer, format="png", dpi=dpi, metadata={"Software": None})
    data = buffer.getvalue()
    return atomic_write(path, lambda handle: handle.write(data))
