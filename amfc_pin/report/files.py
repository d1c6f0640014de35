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
import glob
import io
import math
import os
import tempfile
from collections.abc import Callable, Iterable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING

from ..errors import AmfcPinError

if TYPE_CHECKING:
    from matplotlib.figure import Figure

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
    """Create the folder of ``path`` if needed and check, by writing a probe file, that it takes files.

    Also removes what a killed earlier run left of ``path`` (see :func:`remove_stale_temporaries`).

    Raises:
        AmfcPinError: naming the folder, if it cannot be created or written, or naming ``path`` if it
            is a folder, a link or a device.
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
    if path.is_dir():
        raise AmfcPinError(f"output path {str(path)!r} is a folder; give a file name")
    if os.path.lexists(path) and (path.is_symlink() or not path.is_file()):
        raise AmfcPinError(
            f"output path {str(path)!r} exists and is not a regular file (a link or a device);"
            " give a new file name or a regular file to replace"
        )
    try:  # os.access says yes to root even on a read-only file system: try it
        with tempfile.TemporaryFile(dir=folder):
            pass
    except OSError as exc:
        raise AmfcPinError(
            f"cannot write to folder {str(folder)!r} ({exc.strerror}); give an output path in a writable folder"
        ) from None
    remove_stale_temporaries(folder, [path.name])
    return path


def _temporary_prefix(name: str) -> str:
    """Temporary files of report ``name`` are ``.NAME.PID.XXXX.tmp``: the writer's process id tells a live one."""
    return f".{name}.{os.getpid()}."


def remove_stale_temporaries(folder: str | Path, names: Iterable[str]) -> None:
    """Delete the temporary files of reports ``names`` in ``folder`` whose writing process is gone.

    A run killed by SIGKILL cannot clean up after itself; the next run that writes the same report
    does. A temporary file of a process that is still running (another run writing the same report)
    is left alone.
    """
    folder = Path(folder)
    if not folder.is_dir():
        return
    for name in names:
        for stale in folder.glob(f".{glob.escape(name)}.*.tmp"):
            pid = stale.name[len(name) + 2 :].split(".", 1)[0]
            if pid.isdigit() and _alive(int(pid)):
                continue
            with contextlib.suppress(OSError):
                stale.unlink()


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def atomic_write(path: str | Path, write: Callable[[io.BufferedWriter], None]) -> Path:
    """Call ``write`` on a temporary file beside ``path``, then rename it onto ``path``.

    Raises:
        AmfcPinError: if the folder cannot be created or written, or the disk refuses the data.
    """
    path = prepare_folder(path)
    try:
        fd, tmp = tempfile.mkstemp(prefix=_temporary_prefix(path.name), suffix=".tmp", dir=path.parent)
    except OSError as exc:
        raise AmfcPinError(f"cannot write {str(path)!r}: {exc.strerror}") from None
    try:
        with os.fdopen(fd, "wb") as handle:
            write(handle)
            handle.flush()
            os.fsync(handle.fileno())
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    except OSError as exc:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise AmfcPinError(
            f"cannot write {str(path)!r}: {exc.strerror or exc}; the previous file is untouched"
        ) from None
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


def save_figure(figure: Figure, path: str | Path, dpi: int = 120) -> Path:
    """Save a matplotlib figure as PNG atomically; returns its path."""
    buffer = io.BytesIO()
    figure.savefig(buffer, format="png", dpi=dpi, metadata={"Software": None})
    data = buffer.getvalue()
    return atomic_write(path, lambda handle: handle.write(data))
