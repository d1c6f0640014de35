import math

import numpy as np
import pytest

from amfc_pin.errors import AmfcPinError
from amfc_pin.opcount.counting import Counted, OpCount, cos, counting, sin, sqrt, unwrap, wrap


def test_each_operation_counts_once_in_its_own_tally():
    a, b, c, d, e = (Counted(v) for v in (2.0, 3.0, 5.0, 7.0, 4.0))
    with counting() as ops:
        y = a * b + c - d / e  # 1 mult, 2 add, 1 div
    assert y.value == 2.0 * 3.0 + 5.0 - 7.0 / 4.0
    assert ops == OpCount(multiplications=1, additions=2, divisions=1, sqrt_trig=0)
    assert ops.other == 1


def test_mixed_with_plain_numbers_counts_and_negation_is_free():
    x = Counted(1.5)
    with counting() as ops:
        y = 2.0 * x  # reflected multiplication
        z = 1 - y  # reflected subtraction, int operand
        w = -z  # negation: free
        v = 3.0 / w  # reflected division
        u = +v  # free
    assert u.value == pytest.approx(3.0 / -(1 - 3.0))
    assert ops == OpCount(1, 1, 1, 0)


def test_dot_product_of_n_terms_is_n_mults_and_n_minus_1_adds():
    n = 5
    a, b = wrap(np.arange(1.0, n + 1)), wrap(np.full(n, 2.0))
    with counting() as ops:
        acc = a[0] * b[0]
        for i in range(1, n):
            acc = acc + a[i] * b[i]
    assert acc.value == 2.0 * (1 + 2 + 3 + 4 + 5)
    assert (ops.multiplications, ops.additions, ops.other) == (n, n - 1, 0)


def test_sqrt_and_trig_count_on_counted_and_are_plain_math_on_floats():
    x = Counted(0.3)
    with counting() as ops:
        values = (sin(x).value, cos(x).value, sqrt(x).value)
        plain = (sin(0.3), cos(0.3), sqrt(0.3))
    assert values == plain == (math.sin(0.3), math.cos(0.3), math.sqrt(0.3))
    assert all(isinstance(v, float) for v in plain)
    assert ops == OpCount(0, 0, 0, 3)


def test_nested_blocks_count_in_every_open_block():
    x = Counted(1.0)
    with counting() as outer:
        x = x + x
        with counting() as inner:
            x = x * x
        x = x - 1.0
    assert inner == OpCount(1, 0, 0, 0)
    assert outer == OpCount(1, 2, 0, 0)
    assert outer + inner == OpCount(2, 2, 0, 0)


@pytest.mark.parametrize(
    "cast",
    [float, int, bool, lambda x: range(x), lambda x: x**2, lambda x: x < 1.0, lambda x: math.sin(x)],
    ids=["float", "int", "bool", "index", "pow", "compare", "math.sin"],
)
def test_casts_and_uncounted_operations_raise(cast):
    with counting(), pytest.raises(TypeError):
        cast(Counted(0.5))


def test_an_array_of_counted_cannot_become_a_float_array():
    with pytest.raises(TypeError):
        np.asarray(wrap(np.ones(3)), dtype=float)


def test_arithmetic_outside_a_counting_block_raises():
    with pytest.raises(AmfcPinError, match="counting"):
        Counted(1.0) + 1.0
    with pytest.raises(AmfcPinError, match="counting"):
        sin(Counted(1.0))


def test_wrap_and_unwrap_round_trip_any_shape():
    a = np.arange(6.0).reshape(2, 3) - 2.5
    w = wrap(a)
    assert w.dtype == object and w.shape == (2, 3)
    assert all(isinstance(v, Counted) for v in w.flat)
    np.testing.assert_array_equal(unwrap(w), a)
    np.testing.assert_array_equal(unwrap([[Counted(1.0), 2.0]]), [[1.0, 2.0]])
    with pytest.raises(AmfcPinError):
        unwrap([object()])
    with pytest.raises(AmfcPinError):
        Counted("1.0")
