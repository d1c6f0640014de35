"""Small input checks shared by the API and the CLI; each raises :class:`AmfcPinError`."""

from __future__ import annotations

import math
from numbers import Real

from .errors import AmfcPinError


def finite_number(value: object, name: str, *, minimum: float | None = None, strict: bool = False) -> float:
    """Return ``value`` as a float, refusing non-numbers, NaN, infinities and values below ``minimum``.

    Args:
        value: The number to check.
        name: What it is, with its unit, for the message (e.g. ``"payload [kg]"``).
        minimum: Smallest accepted value, or None for no bound.
        strict: If True, ``minimum`` itself is refused too (``value > minimum``).
    """
    if isinstance(value, bool) or not isinstance(value, Real):
        raise AmfcPinError(f"{name} must be a number, got {value!r}")
    x = float(value)
    if not math.isfinite(x):
        raise AmfcPinError(f"{name} must be finite, got {x!r}")
    if minimum is not None and (x <= minimum if strict else x < minimum):
        relation = ">" if strict else "≥"
        raise AmfcPinError(f"{name} must be {relation} {minimum:g}, got {x:g}")
    return x


def choice(value: str, name: str, accepted: tuple[str, ...]) -> str:
    """Return ``value`` if it is one of ``accepted``; otherwise say which names are."""
    if value not in accepted:
        raise AmfcPinError(f"unknown {name} {value!r}; accepted: {', '.join(accepted)}")
    return value
