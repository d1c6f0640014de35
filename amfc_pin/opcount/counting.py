"""Counting scalars: a float that tallies every arithmetic operation done on it (Table IV, by execution).

Run scalar code on :class:`Counted` values inside ``with counting() as ops:``; ``ops`` holds the
multiplications, additions, divisions and sqrt/trig calls. What counts as what: docs/architecture.md.
"""

from __future__ import annotations

import contextlib
import math
from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np

from ..errors import AmfcPinError

__all__ = ["Counted", "OpCount", "cos", "counting", "sin", "sqrt", "unwrap", "wrap"]


@dataclass
class OpCount:
    """Operations tallied in one :func:`counting` block.

    Attributes:
        multiplications: Products ``a * b``.
        additions: Sums and differences ``a + b``, ``a - b``.
        divisions: Quotients ``a / b``.
        sqrt_trig: Calls of :func:`sin`, :func:`cos` and :func:`sqrt`.
    """

    multiplications: int = 0
    additions: int = 0
    divisions: int = 0
    sqrt_trig: int = 0

    @property
    def other(self) -> int:
        """Divisions plus square roots and trigonometric calls."""
        return self.divisions + self.sqrt_trig

    def __add__(self, other: OpCount) -> OpCount:
        if not isinstance(other, OpCount):
            return NotImplemented
        return OpCount(
            self.multiplications + other.multiplications,
            self.additions + other.additions,
            self.divisions + other.divisions,
            self.sqrt_trig + other.sqrt_trig,
        )


_OPEN: list[OpCount] = []  # the counters of the open counting() blocks, innermost last


@contextlib.contextmanager
def counting() -> Iterator[OpCount]:
    """Count the operations on :class:`Counted` values made inside the block.

    Yields:
        The :class:`OpCount` that the block's operations add to.
    """
    ops = OpCount()
    _OPEN.append(ops)
    try:
        yield ops
    finally:
        if not _OPEN or _OPEN[-1] is not ops:  # pragma: no cover - only if blocks interleave
            raise AmfcPinError("counting() blocks must nest; one was closed out of order")
        _OPEN.pop()


def _closed() -> AmfcPinError:
    return AmfcPinError("arithmetic on Counted outside a `with counting():` block would go uncounted; open one")


def _count_mul() -> None:
    if not _OPEN:
        raise _closed()
    for ops in _OPEN:
        ops.multiplications += 1


def _count_add() -> None:
    if not _OPEN:
        raise _closed()
    for ops in _OPEN:
        ops.additions += 1


def _count_div() -> None:
    if not _OPEN:
        raise _closed()
    for ops in _OPEN:
        ops.divisions += 1


def _count_sqrt_trig() -> None:
    if not _OPEN:
        raise _closed()
    for ops in _OPEN:
        ops.sqrt_trig += 1


def _value(other: object) -> float | None:
    """The float behind an operand, or None for a type Counted does not combine with."""
    if isinstance(other, Counted):
        return other.value
    if isinstance(other, (int, float)) and not isinstance(other, bool):
        return float(other)
    return None


def _new(value: float) -> Counted:
    out = object.__new__(Counted)
    out.value = value
    return out


class Counted:
    """A float whose arithmetic is tallied by the open :func:`counting` blocks.

    Combines with other :class:`Counted`, ``int`` and ``float``; with anything else it returns
    ``NotImplemented``, so a type that knows better (e.g. a structural zero) can take over.

    Args:
        value: The number wrapped.
    """

    __slots__ = ("value",)

    def __init__(self, value: float) -> None:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise AmfcPinError(f"Counted wraps an int or float, got {type(value).__name__}")
        self.value = float(value)

    def __repr__(self) -> str:
        return f"Counted({self.value!r})"

    def __bool__(self) -> bool:
        raise TypeError("a Counted has no truth value: a branch on it would hide an uncounted comparison")

    def __neg__(self) -> Counted:
        return _new(-self.value)

    def __pos__(self) -> Counted:
        return self

    def __add__(self, other: object) -> Counted:
        o = _value(other)
        if o is None:
            return NotImplemented
        _count_add()
        return _new(self.value + o)

    def __radd__(self, other: object) -> Counted:
        o = _value(other)
        if o is None:
            return NotImplemented
        _count_add()
        return _new(o + self.value)

    def __sub__(self, other: object) -> Counted:
        o = _value(other)
        if o is None:
            return NotImplemented
        _count_add()
        return _new(self.value - o)

    def __rsub__(self, other: object) -> Counted:
        o = _value(other)
        if o is None:
            return NotImplemented
        _count_add()
        return _new(o - self.value)

    def __mul__(self, other: object) -> Counted:
        o = _value(other)
        if o is None:
            return NotImplemented
        _count_mul()
        return _new(self.value * o)

    def __rmul__(self, other: object) -> Counted:
        o = _value(other)
        if o is None:
            return NotImplemented
        _count_mul()
        return _new(o * self.value)

    def __truediv__(self, other: object) -> Counted:
        o = _value(other)
        if o is None:
            return NotImplemented
        _count_div()
        return _new(self.value / o)

    def __rtruediv__(self, other: object) -> Counted:
        o = _value(other)
        if o is None:
            return NotImplemented
        _count_div()
        return _new(o / self.value)


def sin(x: Counted | float) -> Counted | float:
    """Sine of x [rad]; one ``sqrt_trig`` if x is :class:`Counted`, plain ``math.sin`` otherwise."""
    if isinstance(x, Counted):
        _count_sqrt_trig()
        return _new(math.sin(x.value))
    return math.sin(x)


def cos(x: Counted | float) -> Counted | float:
    """Cosine of x [rad]; one ``sqrt_trig`` if x is :class:`Counted`, plain ``math.cos`` otherwise."""
    if isinstance(x, Counted):
        _count_sqrt_trig()
        return _new(math.cos(x.value))
    return math.cos(x)


def sqrt(x: Counted | float) -> Counted | float:
    """√x; one ``sqrt_trig`` if x is :class:`Counted`, plain ``math.sqrt`` otherwise."""
    if isinstance(x, Counted):
        _count_sqrt_trig()
        return _new(math.sqrt(x.value))
    return math.sqrt(x)


def wrap(array: np.ndarray | float) -> np.ndarray:
    """An object array of the same shape holding each entry as a fresh :class:`Counted`."""
    values = np.asarray(array, dtype=float)
    out = np.empty(values.shape, dtype=object)
    for index, v in np.ndenumerate(values):
        out[index] = _new(float(v))
    return out


def unwrap(array: object) -> np.ndarray:
    """A float array of the values behind an array (or nested sequence) of :class:`Counted` or numbers."""
    items = np.asarray(array, dtype=object)
    out = np.empty(items.shape, dtype=float)
    for index, v in np.ndenumerate(items):
        value = _value(v)
        if value is None:
            raise AmfcPinError(f"cannot unwrap a {type(v).__name__}; expected Counted, int or float entries")
        out[index] = value
    return out
