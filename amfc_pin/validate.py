"""Small input checks shared by the API and the CLI; each raises :class:`AmfcPinError`."""

from __future__ import annotations

import math
from numbers import Integral, Real
from typing import TYPE_CHECKING

from .errors import AmfcPinError

if TYPE_CHECKING:
    import numpy as np


def finite_number(
    value: object, name: str, *, minimum: float | None = None, strict: bool = False, exact: bool = False
) -> float:
    """Return ``value`` as a float, refusing non-numbers, NaN, infinities and values below ``minimum``.

    Args:
        value: The number to check.
        name: What it is, with its unit, for the message (e.g. ``"payload [kg]"``).
        minimum: Smallest accepted value, or None for no bound.
        strict: If True, ``minimum`` itself is refused too (``value > minimum``).
        exact: If True, a float of less than double precision (numpy's float32, float16) that is not
            the decimal it shows is refused (float32 0.001 is 0.0010000000474974513), which matters
            where whole numbers of periods are counted; one that is (float32 0.5) is accepted.
    """
    if isinstance(value, bool) or not isinstance(value, Real):
        raise AmfcPinError(f"{name} must be a number, got {short(value)}")
    if exact and _reduced_precision(value) and float(str(value)) != float(value):  # type: ignore[arg-type]
        raise AmfcPinError(
            f"{name} is a {type(value).__name__}, whose {value!s} is {float(value)!r} in double precision"  # type: ignore[arg-type]
            " (periods are counted in double precision); give a Python float or a float64"
        )
    try:
        x = float(value)
    except (OverflowError, ValueError, TypeError):  # e.g. 10**400: an int beyond every float
        raise AmfcPinError(f"{name} must be a finite number, got {short(value)}") from None
    if not math.isfinite(x):
        raise AmfcPinError(f"{name} must be finite, got {x!r}")
    if minimum is not None and (x <= minimum if strict else x < minimum):
        relation = ">" if strict else "≥"
        raise AmfcPinError(f"{name} must be {relation} {minimum:g}, got {x:g}")
    return x


def _reduced_precision(value: object) -> bool:
    """A numpy float of fewer bytes than a double."""
    itemsize = getattr(value, "itemsize", None)
    return type(value).__module__ == "numpy" and isinstance(itemsize, int) and itemsize < 8


def integer(value: object, name: str, *, minimum: int, maximum: int | None = None) -> int:
    """Return ``value`` as an int, refusing booleans, non-integers and values outside ``minimum`` … ``maximum``.

    Args:
        value: The integer to check (an ``int`` or a numpy integer).
        name: What it is, for the message (e.g. ``"substeps"``).
        minimum: Smallest accepted value.
        maximum: Largest accepted value, or None for no bound.
    """
    accepted = f"≥ {minimum}" if maximum is None else f"from {minimum} to {maximum:,}"
    if isinstance(value, bool) or not isinstance(value, Integral):
        raise AmfcPinError(f"{name} must be an integer {accepted}, got {short(value)}")
    if value < minimum or (maximum is not None and value > maximum):
        raise AmfcPinError(f"{name} must be an integer {accepted}, got {short(int(value))}")
    return int(value)


def instance(value: object, name: str, kind: type | tuple[type, ...], accepted: str, *, optional: bool = False) -> None:
    """Refuse ``value`` unless it is a ``kind`` (or None, if ``optional``), naming ``name`` and what is accepted.

    Args:
        value: The argument.
        name: Its name as the caller wrote it (e.g. ``"model"``).
        kind: The accepted type or types.
        accepted: What is accepted, in words (e.g. ``"a pinocchio.Model (the believed model)"``).
        optional: None is accepted too.
    """
    if (value is None and optional) or (value is not None and isinstance(value, kind)):
        return
    raise AmfcPinError(f"{name} must be {accepted}{' or None' if optional else ''}, got {type(value).__name__}")


def whole_periods(duration: float, ts: float, max_samples: int) -> int:
    """The number of sampling periods in ``duration``, refusing a fraction of one and runs too long.

    Args:
        duration: Run length [s], finite and > 0.
        ts: Sampling period [s], finite and > 0.
        max_samples: Largest accepted number of periods.

    Raises:
        AmfcPinError: unless ``duration / ts`` is a whole number (to 1e-9 relative) from 1 to
            ``max_samples``; the run is never rounded to a length nobody asked for.
    """
    periods = duration / ts
    if not 1.0 - 1e-9 <= periods <= max_samples:
        raise AmfcPinError(
            f"duration {duration:g} s at Ts = {ts:g} s is {periods:.3g} samples;"
            f" between 1 and {max_samples:,} are accepted"
        )
    if abs(periods - round(periods)) > 1e-9 * max(1.0, periods):
        raise AmfcPinError(
            f"duration {duration:g} s is {periods:.6g} sampling periods of {ts:g} s;"
            " a whole number of periods is accepted"
        )
    return round(periods)


def short(value: object) -> str:
    """``repr(value)``, cut to 60 characters (a 400-digit integer is not a message)."""
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def choice(value: str, name: str, accepted: tuple[str, ...]) -> str:
    """Return ``value`` if it is one of ``accepted``; otherwise say which names are."""
    if not isinstance(value, str) or value not in accepted:
        raise AmfcPinError(f"unknown {name} {short(value)}; accepted: {', '.join(accepted)}")
    return value


def float_array(value: object, name: str) -> np.ndarray:
    """``value`` as a float array, or refused naming ``name`` (text, ragged lists, objects)."""
    import numpy as np

    try:
        return np.asarray(value, dtype=float)
    except (TypeError, ValueError, OverflowError):
        raise AmfcPinError(f"{name} must be an array of numbers, got {short(value)}") from None
