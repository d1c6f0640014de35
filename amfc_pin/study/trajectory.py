"""A user's trajectory: sampled x(t) [rad] (with ẋ, ẍ, or derived from x), its CSV form, and its checks.

:class:`Trajectory` holds the samples; ``RunSpec(reference=...)`` checks them against the run (its Ts,
the arm's joints and limits) and runs it: every controller tracks x_k as it tracks the reference
model's output. docs/api.md and docs/csv.md describe the rules.
"""

from __future__ import annotations

import csv
import hashlib
import math
import os
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import AmfcPinError
from ..plant.simulator import MAX_SAMPLES
from ..validate import short

TIME_TOLERANCE = 1e-6
"""|t_k - k·Ts| above this share of Ts is refused [-]: 1 ns at 1 ms. Times k·Ts written to full precision
(``repr``, ``%.17g``) or as exact decimals pass; a jittered or dropped sample, or another period, does not."""
MIN_SAMPLES = 4
"""The fewest samples accepted: the second-order one-sided second difference at each end needs four."""
MAX_TRAJECTORY_SAMPLES = MAX_SAMPLES + 1
"""The most samples accepted: a run of at most :data:`~amfc_pin.plant.simulator.MAX_SAMPLES` periods."""
GROUPS = (("q", "x", "position [rad]"), ("qd", "xd", "velocity [rad/s]"), ("qdd", "xdd", "acceleration [rad/s²]"))
"""The CSV's column groups: prefix, the :class:`Trajectory` attribute, and what it holds."""
_COLUMN = re.compile(r"(qdd|qd|q)([1-9][0-9]*)")


def derivative(values: np.ndarray, ts: float) -> np.ndarray:
    """d/dt of samples at spacing ``ts`` [s], along the first axis: numpy's ``gradient(values, ts, edge_order=2)``.

    Central differences (v_{k+1} - v_{k-1}) / (2 Ts) inside, the second-order one-sided
    (-3 v_0 + 4 v_1 - v_2) / (2 Ts) and its mirror at the ends: exact for a quadratic, an error of at
    most Ts²/3 · max|v‴| for a smooth motion (Ts²/6 inside).
    """
    return np.gradient(values, ts, axis=0, edge_order=2)


def second_derivative(values: np.ndarray, ts: float) -> np.ndarray:
    """d²/dt² of samples at spacing ``ts`` [s], along the first axis, by second-order differences.

    (v_{k+1} - 2 v_k + v_{k-1}) / Ts² inside, the one-sided (2 v_0 - 5 v_1 + 4 v_2 - v_3) / Ts² and its
    mirror at the ends: exact for a cubic, an error of at most 11/12 Ts² · max|v⁗| (Ts²/12 inside).
    (:func:`derivative` applied twice would lose an order at the ends.)
    """
    v = np.asarray(values, dtype=float)
    out = np.empty_like(v)
    out[1:-1] = (v[2:] - 2.0 * v[1:-1] + v[:-2]) / ts**2
    out[0] = (2.0 * v[0] - 5.0 * v[1] + 4.0 * v[2] - v[3]) / ts**2
    out[-1] = (2.0 * v[-1] - 5.0 * v[-2] + 4.0 * v[-3] - v[-4]) / ts**2
    return out


@dataclass(frozen=True, eq=False)
class Trajectory:
    """A desired joint trajectory, sampled at t_k = k·Ts from t_0 = 0.

    ``RunSpec(reference=Trajectory(...))`` runs it: its length is the run's, the plant starts at
    (x_0, ẋ_0), and every controller tracks x_k. A velocity or acceleration not given is derived
    from the samples (:meth:`derivatives`).

    Attributes:
        t: Sample times [s], shape (N+1,), N + 1 from 4 to 200,001.
        x: Positions [rad], shape (N+1, n).
        xd: Velocities [rad/s], shape (N+1, n); None to derive them from ``x``.
        xdd: Accelerations [rad/s²], shape (N+1, n); None to derive them from the velocities.
        name: What to call it in titles and tables (``--trajectory`` gives the file's name).

    Raises:
        AmfcPinError: naming the argument, for a shape, a count of samples or a value (NaN, inf) that
            is not accepted, or times that do not start at 0 and increase.
    """

    t: np.ndarray
    x: np.ndarray
    xd: np.ndarray | None = None
    xdd: np.ndarray | None = None
    name: str = ""

    def __post_init__(self) -> None:
        if not isinstance(self.name, str):
            raise AmfcPinError(f"reference: name must be a str, got {type(self.name).__name__}")
        t = _array(self.t, "t")
        x = _array(self.x, "x")
        if t.ndim != 1:
            raise AmfcPinError(f"reference: t must be 1-D (one time [s] per sample), got shape {t.shape}")
        if x.ndim != 2 or x.shape[1] == 0:
            raise AmfcPinError(f"reference: x must have shape (samples, joints) [rad], got {x.shape}")
        if x.shape[0] != t.shape[0]:
            raise AmfcPinError(f"reference: x has {x.shape[0]} samples and t {t.shape[0]}; one time per sample")
        samples = t.shape[0]
        if not MIN_SAMPLES <= samples <= MAX_TRAJECTORY_SAMPLES:
            raise AmfcPinError(f"reference: {samples:,} samples; from {MIN_SAMPLES} to {MAX_TRAJECTORY_SAMPLES:,}"
                               f" (a run of at most {MAX_SAMPLES:,} periods) are accepted")  # fmt: skip
        arrays = {"t": t, "x": x}
        for name in ("xd", "xdd"):
            value = getattr(self, name)
            if value is None:
                continue
            arr = _array(value, name)
            if arr.shape != x.shape:
                raise AmfcPinError(f"reference: {name} must have x's shape {x.shape}, got {arr.shape}")
            arrays[name] = arr
        for name, arr in arrays.items():
            if not np.all(np.isfinite(arr)):
                k = int(np.argwhere(~np.isfinite(arr))[0][0])
                raise AmfcPinError(f"reference: {name} at sample {k} is not finite ({arr[k].tolist()});"
                                   " finite values are accepted")  # fmt: skip
        if t[0] != 0.0 and abs(t[0]) > TIME_TOLERANCE * abs(t[1] - t[0]):
            raise AmfcPinError(f"reference: t starts at {t[0]:.10g} s; it must start at 0")
        steps = np.diff(t)
        if np.any(steps <= 0):
            k = int(np.argmax(steps <= 0)) + 1
            raise AmfcPinError(
                f"reference: t must increase; t[{k}] = {t[k]:.10g} s follows t[{k - 1}] = {t[k - 1]:.10g} s"
            )
        digest = hashlib.sha1()
        for name, arr in arrays.items():
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)
            digest.update(name.encode() + arr.tobytes())
        object.__setattr__(self, "_digest", digest.hexdigest()[:12])

    def __repr__(self) -> str:
        given = "+".join(name for name in ("x", "xd", "xdd") if getattr(self, name) is not None)
        label = f"{self.name!r}, " if self.name else ""
        return f"Trajectory({label}{self.samples} samples × {self.n} joints, {given}, sha1 {self._digest})"

    @property
    def n(self) -> int:
        """Number of joints."""
        return self.x.shape[1]

    @property
    def samples(self) -> int:
        """N + 1, the number of samples."""
        return self.x.shape[0]

    @property
    def derived(self) -> tuple[str, ...]:
        """Which of ``xd``, ``xdd`` are derived (not given)."""
        return tuple(name for name in ("xd", "xdd") if getattr(self, name) is None)

    @property
    def label(self) -> str:
        """``trajectory`` and its name, as tables and titles name the motion (``trajectory:walk.csv``)."""
        return f"trajectory:{self.name}" if self.name else "trajectory"

    def derivatives(self, ts: float) -> tuple[np.ndarray, np.ndarray]:
        """ẋ [rad/s] and ẍ [rad/s²] at the samples, each (N+1, n): as given, or derived at spacing ``ts`` [s].

        The rule, second-order differences throughout: ẋ not given is :func:`derivative` of x; ẍ not
        given is :func:`derivative` of ẋ when ẋ is given, else :func:`second_derivative` of x.
        """
        xd = derivative(self.x, ts) if self.xd is None else self.xd
        if self.xdd is not None:
            return xd, self.xdd
        return xd, derivative(self.xd, ts) if self.xd is not None else second_derivative(self.x, ts)

    def check_sampling(self, ts: float) -> None:
        """Refuse times that are not t_k = k·``ts`` [s] to :data:`TIME_TOLERANCE` of ``ts``, saying which and why."""
        k = np.arange(self.samples)
        worst = int(np.argmax(np.abs(self.t - k * ts)))
        if abs(self.t[worst] - worst * ts) <= TIME_TOLERANCE * ts:
            return
        period = (self.t[-1] - self.t[0]) / (self.samples - 1)
        own = np.abs(self.t - k * period)
        if float(np.max(own)) <= TIME_TOLERANCE * period:
            raise AmfcPinError(f"reference: sampled every {_ms(period)}; this run's Ts is {_ms(ts)}: set the run's Ts"
                               f" to {period:.10g} s or resample the trajectory at Ts")  # fmt: skip
        bad = int(np.argmax(np.abs(self.t - k * ts) > TIME_TOLERANCE * ts))
        raise AmfcPinError(f"reference: timestamps must be uniform at Ts = {_ms(ts)}: t[{bad}] = {self.t[bad]:.10g} s,"
                           f" expected {bad * ts:.10g} s (k·Ts, to {TIME_TOLERANCE:g} Ts)")  # fmt: skip

    def check_limits(self, low: np.ndarray, high: np.ndarray, robot: str) -> None:
        """Refuse a position outside [``low``, ``high``] [rad] (the arm's joint limits), naming the first."""
        outside = (self.x < low) | (self.x > high)
        if not np.any(outside):
            return
        k, j = (int(v) for v in np.argwhere(outside)[0])
        bounds = f"[{math.degrees(low[j]):.6g}, {math.degrees(high[j]):.6g}]°"
        raise AmfcPinError(f"reference: joint {j + 1} at t = {self.t[k]:.10g} s is {math.degrees(self.x[k, j]):.6g}°,"
                           f" outside {robot}'s limits {bounds}; positions inside them are accepted")  # fmt: skip

    @classmethod
    def from_csv(cls, path: str | os.PathLike) -> Trajectory:
        """Read a trajectory CSV (docs/csv.md); its ``name`` is the file's name.

        Columns: ``t`` [s], ``q1`` … ``qn`` [rad], optionally ``qd1`` … ``qdn`` [rad/s] and ``qdd1`` …
        ``qddn`` [rad/s²], in any order; blank lines are skipped.

        Raises:
            AmfcPinError: one line naming what is wrong (the column, the line) and what is accepted.
        """
        path = Path(path)
        try:
            with open(path, encoding="utf-8-sig", newline="") as handle:
                return _parse(csv.reader(handle), path.name)
        except UnicodeDecodeError:
            raise AmfcPinError("reference: the file is not UTF-8 text; a CSV of numbers is accepted") from None
        except csv.Error as exc:
            raise AmfcPinError(f"reference: not a CSV file ({exc})") from None
        except OSError as exc:
            raise AmfcPinError(f"reference: cannot read the file: {exc.strerror or exc}") from None


def _ms(seconds: float) -> str:
    return f"{seconds * 1e3:.6g} ms"


def _array(value: object, name: str) -> np.ndarray:
    """``value`` as a new float64 array, or refused naming ``name``."""
    if value is None:
        raise AmfcPinError(f"reference: {name} is required (an array of numbers)")
    try:
        return np.array(value, dtype=np.float64)
    except (TypeError, ValueError, OverflowError):
        raise AmfcPinError(f"reference: {name} must be an array of numbers, got {short(value)}") from None


ACCEPTED_HEADER = "t,q1,…,qn (and optionally qd1,…,qdn and qdd1,…,qddn)"


def _header(row: list[str]) -> tuple[dict[str, list[int]], int]:
    """The columns of each group (``q``, ``qd``, ``qdd``) by joint, and the column of ``t``; refusals in one line."""
    names = [name.strip() for name in row]
    seen: set[str] = set()
    for name in names:
        if name in seen:
            raise AmfcPinError(f"reference: column {name!r} appears twice; accepted: {ACCEPTED_HEADER}")
        seen.add(name)
    if "t" not in names:
        raise AmfcPinError(f"reference: no column 't' (the sample times [s]); accepted: {ACCEPTED_HEADER}")
    found: dict[str, dict[int, int]] = {prefix: {} for prefix, _, _ in GROUPS}
    for column, name in enumerate(names):
        if name == "t":
            continue
        match = _COLUMN.fullmatch(name)
        if match is None:
            raise AmfcPinError(f"reference: unknown column {short(name)}; accepted: {ACCEPTED_HEADER}")
        found[match.group(1)][int(match.group(2))] = column
    joints = sorted(found["q"])
    if not joints:
        raise AmfcPinError(f"reference: no position columns q1 … qn [rad]; accepted: {ACCEPTED_HEADER}")
    n = len(joints)
    if joints != list(range(1, n + 1)):
        missing = min(set(range(1, max(joints) + 1)) - set(joints))
        raise AmfcPinError(f"reference: column q{missing} is missing (positions q1 … q{max(joints)});"
                           f" accepted: {ACCEPTED_HEADER}")  # fmt: skip
    for prefix, _, what in GROUPS[1:]:
        given = sorted(found[prefix])
        if given and given != joints:
            missing = sorted(set(joints) - set(given))
            extra = sorted(set(given) - set(joints))
            what_is = f"{prefix}{missing[0]} is missing" if missing else f"{prefix}{extra[0]} has no q{extra[0]}"
            raise AmfcPinError(f"reference: {what_is}: the {what} columns {prefix}1 … {prefix}{n}, all or none, are"
                               " accepted")  # fmt: skip
    order = {prefix: [found[prefix][j] for j in joints] if found[prefix] else [] for prefix, _, _ in GROUPS}
    return order, names.index("t")


def _parse(reader: object, name: str) -> Trajectory:
    rows = iter(reader)  # type: ignore[call-overload]
    header = next((row for row in rows if row), None)
    if header is None:
        raise AmfcPinError(f"reference: the file is empty; a header {ACCEPTED_HEADER} and at least {MIN_SAMPLES}"
                           " rows of numbers are accepted")  # fmt: skip
    order, t_column = _header(header)
    names = [cell.strip() for cell in header]
    values: list[list[float]] = []
    for row in rows:
        if not row or all(not cell.strip() for cell in row):
            continue
        line = reader.line_num  # type: ignore[attr-defined]
        if len(row) != len(names):
            raise AmfcPinError(f"reference: line {line} has {len(row)} fields; the header has {len(names)}, and one"
                               " number per column is accepted")  # fmt: skip
        if len(values) == MAX_TRAJECTORY_SAMPLES:
            raise AmfcPinError(f"reference: more than {MAX_TRAJECTORY_SAMPLES:,} samples; at most that many (a run of"
                               f" {MAX_SAMPLES:,} periods) are accepted")  # fmt: skip
        parsed = []
        for column, cell in enumerate(row):
            try:
                value = float(cell)
            except ValueError:
                raise AmfcPinError(f"reference: line {line}, column {names[column]}: {short(cell.strip())} is not a"
                                   " number") from None  # fmt: skip
            if not math.isfinite(value):
                raise AmfcPinError(f"reference: line {line}, column {names[column]}: {cell.strip()} is not finite;"
                                   " finite numbers are accepted")  # fmt: skip
            parsed.append(value)
        values.append(parsed)
    if len(values) < MIN_SAMPLES:
        raise AmfcPinError(f"reference: {len(values)} samples; at least {MIN_SAMPLES} rows of numbers are accepted")
    table = np.array(values)
    groups = {attr: table[:, order[prefix]] if order[prefix] else None for prefix, attr, _ in GROUPS}
    return Trajectory(table[:, t_column], groups["x"], groups["xd"], groups["xdd"], name=name)


__all__ = ["MAX_TRAJECTORY_SAMPLES", "MIN_SAMPLES", "TIME_TOLERANCE", "Trajectory", "derivative", "second_derivative"]
