"""The compiled plant against ``pinocchio.aba``: 1000 seeded states to 1e-10 relative before a chain is used."""

from __future__ import annotations

import functools
import hashlib
import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import pinocchio

from ..dynamics.chain import V_TAU, _forward_dynamics, extract, make_work, pack
from ..errors import AmfcPinError
from ..jit import MAT, entry_point, njit

CHECK_STATES = 1000  # seeded states of the check against pinocchio.aba
CHECK_RTOL = 1e-10  # accepted relative error: rounding is ~cond(M)·ε ≤ 1e-12 for these arms; any real
# parameter error (1e-6 in one mass) shows at ~1e-7
CHECK_SEED = 13  # seed of the check's states


@njit
def fd_states(p: np.ndarray, w: np.ndarray, mm: np.ndarray, v: np.ndarray, qs: np.ndarray, qds: np.ndarray,
              taus: np.ndarray, qdds: np.ndarray) -> None:  # fmt: skip
    """Q̈ = M(q)⁻¹ (τ - b(q, q̇)) [rad/s²] of the chain ``p``, no friction, at each row of the states.

    Rows of ``qs``, ``qds``, ``taus`` [rad, rad/s, N·m] go to the same row of ``qdds``; ``p`` is
    :func:`~amfc_pin.dynamics.chain.pack`'s.
    """
    for s in range(qs.shape[0]):
        for i in range(qs.shape[1]):
            v[V_TAU, i] = taus[s, i]
        _forward_dynamics(p, w, mm, v, qs[s], qds[s], qdds[s])


@functools.cache
def _fd_states() -> Callable[..., None]:
    """:func:`fd_states`' entry point, compiled (or loaded from numba's cache) on first use."""
    return entry_point(fd_states, MAT, MAT, MAT, MAT, MAT, MAT, MAT, MAT)


@dataclass(frozen=True)
class PlantCheck:
    """The compiled forward dynamics of one chain against ``pinocchio.aba``: what was checked and found.

    Attributes:
        states: Seeded states compared.
        seed: Seed of ``numpy.random.default_rng`` that drew them.
        rtol: Accepted relative error [-].
        worst_rel_error: Worst state's max_i |q̈_c,i - q̈_pin,i| / max_i |q̈_pin,i| [-].
        pinocchio_vs_exact: The same error of ``pinocchio.aba`` against the exact q̈ (for scale) [-].
    """

    states: int
    seed: int
    rtol: float
    worst_rel_error: float
    pinocchio_vs_exact: float

    def summary(self) -> str:
        """One line for a report's metadata, e.g. ``aba 1000 states seed 13 rtol 1e-10 worst 3.1e-15``."""
        return f"aba {self.states} states seed {self.seed} rtol {self.rtol:g} worst {self.worst_rel_error:.2g}"


def check_against_pinocchio(model: pinocchio.Model, packed: np.ndarray, states: int = CHECK_STATES,
                            seed: int = CHECK_SEED, rtol: float = CHECK_RTOL, speed: float = 2.0,
                            acceleration: float = 10.0) -> PlantCheck:  # fmt: skip
    """Compare the compiled forward dynamics of ``packed`` with ``pinocchio.aba`` on ``model`` (armature, no friction).

    States: q uniform in [-π, π] [rad], q̇ in ±``speed`` [rad/s], and τ = ``pinocchio.rnea``(q, q̇, a)
    for a uniform in ±``acceleration`` [rad/s²]: the exact answer is q̈ = a, never near zero, so the
    relative error of every state is meaningful.

    Raises:
        AmfcPinError: if a state's error exceeds ``rtol`` or is not finite ("the compiled plant disagrees").
    """
    packed = np.ascontiguousarray(packed, dtype=np.float64)  # the kernel's entry point reads C order only
    n = packed.shape[0]
    if model.nv != n or states < 1:
        raise AmfcPinError(f"the model has {model.nv} joints, the compiled chain {n}; {states} states asked")
    rng = np.random.default_rng(seed)
    data = model.createData()
    w, mm, v = make_work(n)
    qs = rng.uniform(-math.pi, math.pi, (states, n))
    qds = rng.uniform(-speed, speed, (states, n))
    accs = rng.uniform(-acceleration, acceleration, (states, n))
    taus, refs, outs = np.empty((3, states, n))
    rnea, aba = pinocchio.rnea, pinocchio.aba
    for s in range(states):
        taus[s] = rnea(model, data, qs[s], qds[s], accs[s])
        refs[s] = aba(model, data, qs[s], qds[s], taus[s])
    _fd_states()(packed, w, mm, v, qs, qds, taus, outs)
    scale = np.max(np.abs(refs), axis=1)
    errors = np.max(np.abs(outs - refs), axis=1) / scale
    exact = np.max(np.abs(refs - accs), axis=1) / scale
    worst = int(np.argmax(np.where(np.isfinite(errors), errors, np.inf)))
    if not errors[worst] <= rtol:
        raise AmfcPinError(
            f"the compiled plant disagrees with pinocchio.aba: relative error {errors[worst]:.3g} > {rtol:g} at"
            f" state {worst} of {states} (seed {seed}); it does not describe this model, so it is not used"
        )
    return PlantCheck(states, seed, rtol, float(errors[worst]), float(np.max(exact)))


_CHECKED: dict[str, PlantCheck] = {}
_NAMED: dict[str, tuple[np.ndarray, PlantCheck]] = {}
_NAMED_LIMIT = 4096  # [pairs] kept under a caller's name; all are forgotten when full


def checked_chain(model: pinocchio.Model, packed: np.ndarray | None = None,
                  name: str | None = None) -> tuple[np.ndarray, PlantCheck]:  # fmt: skip
    """``pack(extract(model))`` (or ``packed``), checked against ``model`` once per process and chain.

    ``name``, if given, is the caller's name for this (model, packed) pair in this process: a later call
    with the same name returns the first one's result without reading ``model`` again (a sweep's runs
    rebuild the same plants).

    Raises:
        AmfcPinError: if the chain is not a serial revolute chain, or the check fails.
    """
    if name is not None and name in _NAMED:
        return _NAMED[name]
    own = pack(extract(model))
    packed = own if packed is None else np.ascontiguousarray(packed, dtype=np.float64)
    key = hashlib.sha1(own.tobytes() + packed.tobytes()).hexdigest()
    if key not in _CHECKED:
        _CHECKED[key] = check_against_pinocchio(model, packed)
    if name is not None:
        if len(_NAMED) >= _NAMED_LIMIT:
            _NAMED.clear()
        _NAMED[name] = (packed, _CHECKED[key])
    return packed, _CHECKED[key]
