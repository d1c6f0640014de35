"""Reports on disk: fixed float formatting, CSV and PNG, each written atomically (:mod:`amfc_pin.outputs`)."""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING

from ..outputs import atomic_write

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
