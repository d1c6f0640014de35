"""The compiled entry points compute what the kernels' Python source computes."""

from __future__ import annotations

import numpy as np
import pytest

from amfc_pin.control import kernels


@pytest.mark.parametrize("n", [3, 7])
def test_entry_points_equal_the_python_source(n: int, rng: np.random.Generator) -> None:
    v = lambda k=n: rng.normal(size=k)  # noqa: E731
    q, qd, x, r = v(), v(), v(2 * n), v()
    c8, k6 = rng.normal(size=(8, n)), rng.normal(size=(6, n))
    for fast, slow, args, out in (
        (kernels.amfc_law_call, kernels.amfc_law.py_func, (q, qd, x, r, c8), "k_int+u"),
        (kernels.reference_update_call, kernels.reference_update.py_func, (x, r, v(), rng.normal(size=(8, n))), "x"),
        (
            kernels.tracking_acceleration_call,
            kernels.tracking_acceleration.py_func,
            (q, qd, x, r, rng.normal(size=(4, n))),
            "a",
        ),
        (kernels.mass_times_plus_call, kernels.mass_times_plus.py_func, (rng.normal(size=(n, n)), q, qd), "u"),
    ):
        if out == "k_int+u":
            k_fast, k_slow, u_fast, u_slow = k6.copy(), k6.copy(), np.zeros(n), np.zeros(n)
            fast(*args, k_fast, u_fast)
            slow(*args, k_slow, u_slow)
            np.testing.assert_allclose(k_fast, k_slow, rtol=1e-14, atol=1e-14)
            np.testing.assert_allclose(u_fast, u_slow, rtol=1e-14, atol=1e-14)
        else:
            size = 2 * n if out == "x" else n
            o_fast, o_slow = np.zeros(size), np.zeros(size)
            fast(*args, o_fast)
            slow(*args, o_slow)
            np.testing.assert_allclose(o_fast, o_slow, rtol=1e-14, atol=1e-14)


def test_entry_point_refuses_another_dtype() -> None:
    n = 3
    with pytest.raises(TypeError):
        kernels.mass_times_plus_call(np.eye(n, dtype=np.float32), np.ones(n), np.ones(n), np.zeros(n))
