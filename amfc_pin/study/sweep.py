"""Sweeps: a TOML description of many runs, each a pure function of (spec, run id), and their summary.

The spec format, axes and run ids: docs/sweeps.md and docs/architecture.md.
"""

from __future__ import annotations

import dataclasses
import hashlib
import importlib.resources
import json
import math
import sys
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..control import registry
from ..errors import AmfcPinError
from ..plant.arms import cached_robot
from ..plant.simulator import MAX_SAMPLES
from .batch import run_one
from .engine import ENGINES, build_key, compiled_problem
from .feasibility import FAILURE_ERROR_DEG
from .result import RunResult
from .spec import DEFAULT_ROBOT, RunSpec, build_controller

MODES = ("grid", "monte-carlo")
DESIGN_SETS = ("default", "tuned")
FIGURES = ("marginals", "stability")
DISTRIBUTIONS = ("uniform", "loguniform", "normal", "integers")
TOP_KEYS = ("name", "mode", "seed", "samples", "designs", "engine", "fixed", "axes", "figure")
FIGURE_KEYS = ("kind", "x", "y")
MAX_RUNS = 1_000_000
MAX_WHOLE = {"delay": MAX_SAMPLES, "encoder_counts": 2**31}  # largest value of each whole-number axis
DRAW_STREAM = 0xA5  # SeedSequence spawn key of a monte-carlo run's draws
SEED_STREAM = 0x5E  # ... and of its own seed

# axis name -> (TOML type check, what it is, RunSpec field)
_NUMBER = "a number"
_TEXT = "a text"
_WHOLE = "a whole number"
AXES: dict[str, str] = {
    "controller": _TEXT,
    "robot": _TEXT,
    "command": _TEXT,
    "payload": _NUMBER,
    "ts": _NUMBER,
    "duration": _NUMBER,
    "belief": _TEXT,
    "omega": _NUMBER,
    "zeta": _NUMBER,
    "drive": _TEXT,
    "torque_limit": "none, rated or one number per joint [N·m]",
    "noise_q": _NUMBER,
    "noise_qd": _NUMBER,
    "encoder_counts": _WHOLE,
    "delay": _WHOLE,
    "model_error": _NUMBER,
}
METRIC_COLUMNS = (
    "joint",
    "status",
    "max_error_deg",
    "rms_error_deg",
    "max_abs_torque_nm",
    "saturated_fraction",
    "diverged_time_s",
    "diverged_joint",
    "engine",
    "plant_check",
    "design",
    "robot",
)
SUMMARY_COLUMNS = (
    "controller",
    "axis",
    "value",
    "runs",
    "diverged",
    "failed",
    "median_max_error_deg",
    "p95_max_error_deg",
    "worst_max_error_deg",
    "peak_torque_nm",
)


def _fail(key: str, message: str) -> AmfcPinError:
    return AmfcPinError(f"sweep spec: {key}: {message}")


@dataclass(frozen=True)
class SweepSpec:
    """A parsed, checked sweep spec.

    Attributes:
        name: Label of the sweep.
        mode: ``grid`` or ``monte-carlo``.
        seed: The sweep's seed.
        samples: Monte-carlo draws (None for a grid).
        designs: ``default``, ``tuned``, or ``file`` (then :attr:`design_values` holds them).
        engine: ``auto`` (compiled where possible), ``compiled`` or ``pinocchio``.
        fixed: Settings shared by every run, axis name → value.
        axes: Axis name → list of values (grid) or distribution (monte-carlo), in the spec's order.
        figure: ``kind``, and for a stability map ``x`` and ``y`` axis names.
        text: The spec's TOML text (what was read).
        limit: Run only this many of the run ids, spread evenly (a small-size run); None for all.
        design_values: With ``designs = "file"``: controller → {field: value} (``--designs FILE.json``).
        overridden: Whether ``designs`` was given by ``--designs`` rather than the spec.
    """

    name: str
    mode: str
    seed: int
    samples: int | None
    designs: str
    engine: str
    fixed: dict[str, Any]
    axes: dict[str, Any]
    figure: dict[str, str]
    text: str
    limit: int | None = None
    design_values: dict[str, dict[str, Any]] | None = None
    overridden: bool = False

    @property
    def total(self) -> int:
        """Run ids of the whole sweep."""
        if self.mode == "monte-carlo":
            return int(self.samples or 0)
        return math.prod(len(v) for v in self.axes.values())

    def run_ids(self) -> list[int]:
        """The run ids to run: all, or ``limit`` of them spread evenly over 0 … total-1."""
        total = self.total
        if self.limit is None or self.limit >= total:
            return list(range(total))
        return sorted({i * total // self.limit for i in range(self.limit)})

    def digest(self) -> str:
        """A fingerprint of what the sweep computes (its text and its size), for ``--resume``."""
        key = f"{self.text}\0{self.limit}\0{self.samples}"
        if self.overridden:  # --designs: another computation than the spec's own
            key += f"\0{self.designs}\0{json.dumps(self.design_values, sort_keys=True)}"
        return hashlib.sha256(key.encode()).hexdigest()

    def columns(self) -> tuple[str, ...]:
        """Runs.csv's columns: run id, seed, every axis, then the metrics (``robot`` among the axes when it is one)."""
        return ("run_id", "seed", *(column_name(a) for a in self.axes), *self.metric_columns())

    def metric_columns(self) -> tuple[str, ...]:
        """The metric columns of runs.csv: :data:`METRIC_COLUMNS`, less ``robot`` when it is an axis."""
        return tuple(c for c in METRIC_COLUMNS if c not in self.axes)

    def controllers(self) -> list[str]:
        """The controllers the sweep runs."""
        return list(self.axes.get("controller", [self.fixed.get("controller", "amfc")]))

    def axis_values(self, run_id: int) -> dict[str, Any]:
        """Axis name → value of run ``run_id``."""
        if not 0 <= run_id < self.total:
            raise AmfcPinError(f"run id {run_id} is outside 0 … {self.total - 1}")
        if self.mode == "grid":
            out = {}
            rest = run_id
            sizes = [len(v) for v in self.axes.values()]
            for (name, values), later in zip(self.axes.items(), _suffix_products(sizes), strict=True):
                out[name] = values[rest // later]
                rest %= later
            return out
        rng = np.random.default_rng(np.random.SeedSequence(self.seed, spawn_key=(DRAW_STREAM, run_id)))
        return {name: _draw(rng, dist) for name, dist in self.axes.items()}

    def run_seed(self, run_id: int) -> int:
        """The seed of run ``run_id`` (its noise and model error), from the sweep's seed and the id."""
        return int(np.random.SeedSequence(self.seed, spawn_key=(SEED_STREAM, run_id)).generate_state(1)[0])

    def run_spec(self, run_id: int) -> RunSpec:
        """The :class:`RunSpec` of run ``run_id``."""
        return _run_spec({**self.fixed, **self.axis_values(run_id)}, self.run_seed(run_id), self.designs,
                         self.design_values)  # fmt: skip


def _suffix_products(sizes: Sequence[int]) -> list[int]:
    out, acc = [], 1
    for size in reversed(sizes):
        out.append(acc)
        acc *= size
    return out[::-1]


def _draw(rng: np.random.Generator, dist: Any) -> Any:
    if isinstance(dist, list):
        return dist[int(rng.integers(len(dist)))]
    (kind, (a, b)), = dist.items()  # fmt: skip
    if kind == "uniform":
        return float(rng.uniform(a, b))
    if kind == "loguniform":
        return float(math.exp(rng.uniform(math.log(a), math.log(b))))
    if kind == "normal":
        return float(rng.normal(a, b))
    return int(rng.integers(a, b + 1))


def column_name(axis: str) -> str:
    """The runs.csv column of an axis (``design.f_prime`` → ``design_f_prime``)."""
    return axis.replace(".", "_")


def _torque_limit(value: Any, robot: str) -> tuple[float, ...] | None:
    if value == "none":
        return None
    if value == "rated":
        rated = cached_robot(robot).rated_torque
        if rated is None:
            raise AmfcPinError(f"torque_limit \"rated\": robot {robot!r} gives no rated torques; give one number per"
                               " joint [N·m] or \"none\"")  # fmt: skip
        return rated
    return tuple(float(v) for v in value)


_designs_cache: dict[tuple[str, str], dict[str, Any]] = {}


def _design_set(which: str, robot: str) -> dict[str, Any]:
    """The designs of ``designs = which`` on ``robot``: none (``default``), or the arm's shipped tuned ones."""
    key = which, robot
    if key not in _designs_cache:
        if which == "tuned":
            from .evaluate import tuned_designs

            _designs_cache[key] = tuned_designs(robot)[0]
        else:
            _designs_cache[key] = {}
    return _designs_cache[key]


def _run_spec(values: dict[str, Any], seed: int, designs: str,
              design_values: dict[str, dict[str, Any]] | None = None) -> RunSpec:  # fmt: skip
    controller = values.get("controller", "amfc")
    robot = values.get("robot", DEFAULT_ROBOT)
    entry = registry.get(controller)
    if designs == "file":
        from .evaluate import designs_from

        given = design_values or {}
        chosen = designs_from({controller: given[controller]}) if controller in given else {}
    else:
        chosen = _design_set(designs, robot)
    base = chosen.get(controller) or entry.default_design()
    design_changes = {k.split(".", 1)[1]: v for k, v in values.items() if k.startswith("design.")}
    design = dataclasses.replace(base, **design_changes) if design_changes else chosen.get(controller)
    fields = {k: v for k, v in values.items() if not k.startswith("design.") and k != "controller"}
    if "torque_limit" in fields:
        fields["torque_limit"] = _torque_limit(fields["torque_limit"], robot)
    return RunSpec(controller, design=design, seed=seed, **fields)


# --------------------------------------------------------------------------------------------------
# Reading and checking a spec
# --------------------------------------------------------------------------------------------------


def shipped_specs() -> list[str]:
    """Names of the sweep specs shipped as package data (``amfc_pin/study/sweeps/*.toml``)."""
    folder = importlib.resources.files("amfc_pin.study").joinpath("sweeps")
    return sorted(p.name.removesuffix(".toml") for p in folder.iterdir() if p.name.endswith(".toml"))


def read_spec(spec: str) -> str:
    """The TOML text of ``spec``: a file, or a shipped spec by name (with or without ``.toml``).

    Raises:
        AmfcPinError: for a file that cannot be read or is not UTF-8, or a name that is neither.
    """
    path = Path(spec)
    if path.is_file():  # read as bytes: the copy in --out keeps them, CRLF line ends included
        try:
            return path.read_bytes().decode("utf-8")
        except OSError as exc:
            raise AmfcPinError(f"cannot read sweep spec {spec!r}: {exc.strerror or exc}") from None
        except UnicodeDecodeError as exc:
            raise AmfcPinError(f"sweep spec {spec!r} is not UTF-8 text (byte {exc.start}); give a TOML file") from None
    name = path.name.removesuffix(".toml")
    if path.parent == Path(".") and name in shipped_specs():
        shipped = importlib.resources.files("amfc_pin.study").joinpath("sweeps", f"{name}.toml")
        return shipped.read_bytes().decode("utf-8")
    raise AmfcPinError(f"no sweep spec file {spec!r}; give a TOML file or a shipped spec: {', '.join(shipped_specs())}")


def _check_value(key: str, axis: str, value: Any, design_kinds: dict[str, str] | None = None) -> Any:
    """One axis value's TOML type and bounds; returns it normalized (ints as floats for number axes)."""
    if axis.startswith("design."):  # the design dataclass checks the value itself, once its type is right
        kind = (design_kinds or {}).get(axis.split(".", 1)[1], _NUMBER)
        if kind == _BOOLEAN:
            if isinstance(value, bool):
                return value
        elif kind == _TEXT:
            if isinstance(value, str):
                return value
        elif _is_number(value):
            return _finite(key, value)
        elif isinstance(value, list) and value and all(_is_number(v) for v in value):
            return [_finite(key, v) for v in value]
        wanted = {_BOOLEAN: "true or false", _TEXT: "a text"}.get(kind, "a number or a list of numbers")
        raise _fail(key, f"takes {wanted}, got {value!r}")
    kind = AXES[axis]
    if axis == "torque_limit":
        if value in ("none", "rated"):
            return value
        if isinstance(value, list) and value and all(_is_number(v) for v in value):
            return [_finite(key, v) for v in value]
        raise _fail(key, f"takes {kind}, got {value!r}")
    if kind == _TEXT:
        if not isinstance(value, str):
            raise _fail(key, f"takes {kind}, got {value!r}")
        return value
    if kind == _WHOLE:
        if isinstance(value, bool) or not isinstance(value, int):
            raise _fail(key, f"takes {kind}, got {value!r}")
        if not 0 <= value <= MAX_WHOLE[axis]:
            raise _fail(key, f"takes a whole number from 0 to {MAX_WHOLE[axis]:,}, got {value!r}")
        return value
    if not _is_number(value):
        raise _fail(key, f"takes {kind}, got {value!r}")
    return _finite(key, value)


def _is_number(value: Any) -> bool:
    return not isinstance(value, bool) and isinstance(value, (int, float))


def _finite(key: str, value: int | float) -> float:
    """``value`` as a finite float, or refused naming ``key`` (inf, nan, an integer beyond every float)."""
    try:
        x = float(value)
    except OverflowError:
        x = math.inf
    if not math.isfinite(x):
        raise _fail(key, f"takes a finite number, got {value!r}")
    return x


_BOOLEAN = "true or false"


def _design_kinds(controllers: Sequence[str]) -> dict[str, str]:
    """Design field → what a sweep value of it is: a text, true/false, or numbers (the first controller's)."""
    kinds: dict[str, str] = {}
    for controller in controllers:
        for field in dataclasses.fields(registry.get(controller).design_type):
            declared = str(field.type)
            kind = _BOOLEAN if declared == "bool" else _TEXT if declared == "str" else _NUMBER
            kinds.setdefault(field.name, kind)
    return kinds


def _axis_name(key: str, name: str, design_fields: dict[str, set[str]]) -> None:
    if name.startswith("design."):
        field = name.split(".", 1)[1]
        lacking = [c for c, fields in design_fields.items() if field not in fields]
        if lacking:
            raise _fail(key, f"the design of {', '.join(lacking)} has no field {field!r}")
        return
    if name not in AXES:
        raise _fail(key, f"unknown axis {name!r}; accepted: {', '.join(AXES)}, design.FIELD")


def parse(
    text: str,
    limit: int | None = None,
    samples: int | None = None,
    designs: str | dict[str, dict[str, Any]] | None = None,
) -> SweepSpec:
    """Read and check a sweep spec's TOML ``text``; ``limit`` and ``samples`` shrink it (``--limit``, ``--samples``).

    ``designs`` (``--designs``) overrides the spec's ``designs`` key: ``default``, ``tuned``, or
    controller → {field: value} (a FILE.json read by :func:`amfc_pin.study.evaluate.read_design_values`).

    Every run's :class:`RunSpec` is built (and each distinct controller once), so nothing bad is
    found after the sweep started.

    Raises:
        AmfcPinError: one line naming the key, for any bad key, type, value or empty axis.
    """
    override = designs
    if sys.version_info >= (3, 11):  # here, not at import: only a command that reads a spec needs it
        import tomllib
    else:  # pragma: no cover - Python 3.10
        import tomli as tomllib
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise AmfcPinError(f"sweep spec is not valid TOML: {exc}") from None
    for key in data:
        if key not in TOP_KEYS:
            raise _fail(key, f"unknown key; accepted: {', '.join(TOP_KEYS)}")
    name = data.get("name", "sweep")
    if not isinstance(name, str) or not name:
        raise _fail("name", f"takes a text, got {name!r}")
    mode = data.get("mode", "grid")
    if mode not in MODES:
        raise _fail("mode", f"takes one of {', '.join(MODES)}, got {mode!r}")
    seed = data.get("seed", 0)
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise _fail("seed", f"takes a whole number ≥ 0, got {seed!r}")
    designs = data.get("designs", "default")
    if designs not in DESIGN_SETS:
        raise _fail("designs", f"takes one of {', '.join(DESIGN_SETS)}, got {designs!r}")
    engine = data.get("engine", "auto")
    if engine not in ENGINES:
        raise _fail("engine", f"takes one of {', '.join(ENGINES)}, got {engine!r}")
    if mode == "monte-carlo":
        drawn = data.get("samples") if samples is None else samples
        if isinstance(drawn, bool) or not isinstance(drawn, int) or not 1 <= drawn <= MAX_RUNS:
            raise _fail("samples", f"monte-carlo takes a whole number of samples 1 … {MAX_RUNS:,}, got {drawn!r}")
    elif "samples" in data or samples is not None:
        raise _fail("samples", "only a monte-carlo sweep takes samples (this one is a grid)")
    else:
        drawn = None
    for table in ("fixed", "axes", "figure"):
        if table in data and not isinstance(data[table], dict):
            raise _fail(table, f"must be a table ([{table}]), got {data[table]!r}")
    axes_raw = data.get("axes", {})
    if not axes_raw:
        raise _fail("axes", "a sweep needs at least one axis")
    fixed_raw = data.get("fixed", {})
    controllers = _controllers(axes_raw, fixed_raw, mode)
    design_fields = {c: {f.name for f in dataclasses.fields(registry.get(c).design_type)} for c in controllers}
    kinds = _design_kinds(controllers)
    fixed = {}
    for axis, value in fixed_raw.items():
        key = f"fixed.{axis}"
        _axis_name(key, axis, design_fields)
        if axis in axes_raw:
            raise _fail(key, "is an axis too; give it in [axes] or [fixed], not both")
        fixed[axis] = _check_value(key, axis, value, kinds)
    axes: dict[str, Any] = {}
    for axis, values in axes_raw.items():
        key = f"axes.{axis}"
        _axis_name(key, axis, design_fields)
        if axis == "controller":  # a list (a grid's values, a monte-carlo choice)
            axes[axis] = controllers
            continue
        axes[axis] = _axis(key, axis, values, mode, kinds)
    figure = _figure(data.get("figure", {}), axes, kinds)
    values = None
    if isinstance(override, dict):
        designs, values = "file", override
    elif override is not None:
        designs = override
    spec = SweepSpec(name, mode, seed, drawn, designs, engine, fixed, axes, figure, text, limit, values,
                     override is not None)  # fmt: skip
    if spec.total > MAX_RUNS:
        raise _fail("axes", f"the grid has {spec.total:,} runs; at most {MAX_RUNS:,} are accepted")
    if limit is not None and limit < 1:
        raise AmfcPinError(f"--limit takes a whole number ≥ 1, got {limit}")
    _check_runs(spec)
    return spec


def _controllers(axes: dict[str, Any], fixed: dict[str, Any], mode: str) -> list[str]:
    value = axes.get("controller", fixed.get("controller", "amfc"))
    key = "axes.controller" if "controller" in axes else "fixed.controller"
    if value == "all":
        return list(registry.names())
    values = [value] if isinstance(value, str) else value
    if not isinstance(values, list) or not values or not all(isinstance(v, str) for v in values):
        raise _fail(key, f'takes a controller name, a list of them or "all", got {value!r}')
    if len(set(values)) != len(values):
        raise _fail(key, f"lists a controller twice: {values!r}")
    for v in values:
        if v not in registry.names():
            raise _fail(key, f"unknown controller {v!r}; accepted: {', '.join(registry.names())}")
    return values


def _axis(key: str, axis: str, values: Any, mode: str, kinds: dict[str, str]) -> Any:
    if mode == "grid" or isinstance(values, list):
        if not isinstance(values, list):
            raise _fail(key, f"takes a list of values, got {values!r}")
        if not values:
            raise _fail(key, "is empty; give at least one value")
        if len(values) > MAX_RUNS:
            raise _fail(key, f"has {len(values):,} values; at most {MAX_RUNS:,} are accepted")
        checked = [_check_value(key, axis, v, kinds) for v in values]
        if len({repr(v) for v in checked}) != len(checked):
            raise _fail(key, f"lists a value twice: {values!r}")
        return checked
    if not isinstance(values, dict) or len(values) != 1:
        raise _fail(key, f"takes a list (a choice) or one distribution of {', '.join(DISTRIBUTIONS)}, got {values!r}")
    (kind, bounds), = values.items()  # fmt: skip
    if kind not in DISTRIBUTIONS:
        raise _fail(key, f"unknown distribution {kind!r}; accepted: {', '.join(DISTRIBUTIONS)}")
    if not isinstance(bounds, list) or len(bounds) != 2 or not all(_is_number(b) for b in bounds):
        raise _fail(f"{key}.{kind}", f"takes two numbers, got {bounds!r}")
    a, b = bounds
    for bound in bounds:
        _finite(f"{key}.{kind}", bound)
    if AXES.get(axis) in (_TEXT,) or axis == "torque_limit" or kinds.get(axis.partition(".")[2]) in (_TEXT, _BOOLEAN):
        raise _fail(key, f"takes a list of choices, not a {kind} distribution")
    if kind == "integers" and not all(isinstance(v, int) for v in bounds):
        raise _fail(f"{key}.{kind}", f"takes two whole numbers, got {bounds!r}")
    if AXES.get(axis) == _WHOLE and kind != "integers":
        raise _fail(key, f"is a whole number: use {{integers = [lo, hi]}}, not {kind}")
    if kind == "normal" and not b > 0:
        raise _fail(f"{key}.{kind}", f"takes [mean, sd] with sd > 0, got {bounds!r}")
    if kind != "normal" and not a <= b:
        raise _fail(f"{key}.{kind}", f"takes [lo, hi] with lo ≤ hi, got {bounds!r}")
    if kind == "loguniform" and not a > 0:
        raise _fail(f"{key}.{kind}", f"takes [lo, hi] with lo > 0, got {bounds!r}")
    spread = float(b) - float(a) if kind == "uniform" else abs(float(a)) + 10.0 * float(b)
    if kind in ("uniform", "normal") and not math.isfinite(spread):
        raise _fail(f"{key}.{kind}", f"takes bounds whose spread is a finite number, got {bounds!r}")
    if kind == "integers" and not -(2**62) <= a <= b < 2**62:
        raise _fail(f"{key}.{kind}", f"takes whole numbers of magnitude below 2**62, got {bounds!r}")
    if axis in MAX_WHOLE and not 0 <= a <= b <= MAX_WHOLE[axis]:
        raise _fail(f"{key}.{kind}", f"takes whole numbers from 0 to {MAX_WHOLE[axis]:,}, got {bounds!r}")
    return {kind: [a, b]}


def _figure(figure: dict[str, Any], axes: dict[str, Any], kinds: dict[str, str]) -> dict[str, str]:
    for key in figure:
        if key not in FIGURE_KEYS:
            raise _fail(f"figure.{key}", f"unknown key; accepted: {', '.join(FIGURE_KEYS)}")
    kind = figure.get("kind", "marginals")
    if kind not in FIGURES:
        raise _fail("figure.kind", f"takes one of {', '.join(FIGURES)}, got {kind!r}")
    out = {"kind": kind}
    if kind == "stability":
        for key in ("x", "y"):
            name = figure.get(key)
            if name not in axes:
                raise _fail(f"figure.{key}", f"a stability map needs an axis name of [axes], got {name!r}")
            kind = kinds.get(name.partition(".")[2], _NUMBER) if name.startswith("design.") else AXES[name]
            if kind not in (_NUMBER, _WHOLE):
                raise _fail(f"figure.{key}", f"a stability map needs an axis of numbers; {name!r} takes {kind}")
            out[key] = name
    return out


# Axes whose values are checked together (a run's length in samples, its delay, its controller's
# build, the arm's drives and joint count); every other axis is checked on its own, one value at a time.
COUPLED = ("controller", "robot", "command", "ts", "duration", "omega", "zeta", "belief", "delay", "drive",
           "torque_limit")  # fmt: skip
MAX_DRAWS_CHECKED = 1_000  # monte-carlo: the draws checked when the spec is read (besides each axis' bounds)


def checked_run_ids(spec: SweepSpec) -> list[int]:
    """The runs whose RunSpecs are built when the spec is read: they hold every value of every axis.

    A grid: every combination of the coupled axes (:data:`COUPLED` and ``design.*``, whose checks
    involve each other: whole periods, the delay against the run's length, the controller's build),
    and each value of every other axis with the rest at their first value. A monte-carlo sweep: its
    first :data:`MAX_DRAWS_CHECKED` draws. Computed from the axes' sizes, never by listing the runs.
    """
    if spec.mode != "grid":
        return spec.run_ids()[:MAX_DRAWS_CHECKED]
    sizes = [len(v) for v in spec.axes.values()]
    strides = _suffix_products(sizes)
    coupled = [i for i, name in enumerate(spec.axes) if name in COUPLED or name.startswith("design.")]
    ids = {0}
    combos = [0]
    for i in coupled:
        combos = [base + k * strides[i] for base in combos for k in range(sizes[i])]
    ids.update(combos)
    for i in range(len(sizes)):
        if i not in coupled:
            ids.update(k * strides[i] for k in range(sizes[i]))
    return sorted(ids)


def _check_runs(spec: SweepSpec) -> None:
    """Build the RunSpecs of :func:`checked_run_ids` (and each distinct controller once), naming the first bad one."""
    built: set[str] = set()
    for run_id in checked_run_ids(spec):
        values = spec.axis_values(run_id)
        try:
            run = spec.run_spec(run_id)
            key = build_key(run)
            if key not in built:
                build_controller(run)
                if spec.engine == "compiled" and compiled_problem(run) is None:
                    raise AmfcPinError(f"controller {run.controller!r} (this design) has no compiled step;"
                                       " give engine = \"auto\" or \"pinocchio\"")  # fmt: skip
                built.add(key)
        except AmfcPinError as exc:
            shown = ", ".join(f"{k} = {v!r}" for k, v in values.items())
            raise AmfcPinError(f"sweep spec: run {run_id} ({shown}): {exc}") from None


# --------------------------------------------------------------------------------------------------
# Runs and their rows
# --------------------------------------------------------------------------------------------------


def run_spec_of(spec: SweepSpec, run_id: int) -> RunSpec:
    """The :class:`RunSpec` of run ``run_id``, made where it runs; a draw that cannot run is named.

    Raises:
        AmfcPinError: for a monte-carlo draw beyond those checked when the spec was read that no
            RunSpec accepts, naming the run and its values.
    """
    try:
        return spec.run_spec(run_id)
    except AmfcPinError as exc:
        shown = ", ".join(f"{k} = {v!r}" for k, v in spec.axis_values(run_id).items())
        raise AmfcPinError(f"sweep: run {run_id} ({shown}) cannot run: {exc}") from None


def result_rows(spec: SweepSpec, run_id: int, result: RunResult) -> list[tuple[object, ...]]:
    """The runs.csv rows of run ``run_id`` (one per joint), from its result's tracking rows."""
    values = spec.axis_values(run_id)
    head = (run_id, spec.run_seed(run_id), *(_shown(values[a]) for a in spec.axes))
    columns, out = spec.metric_columns(), []
    for row in result.metrics():
        metrics = dict(zip(METRIC_COLUMNS, (row.joint, result.status, row.max_error_deg, row.rms_error_deg,
                                            row.max_abs_torque_nm, row.saturated_fraction, result.diverged_time,
                                            result.diverged_joint, result.engine, result.plant_check, row.design,
                                            row.robot), strict=True))  # fmt: skip
        out.append((*head, *(metrics[c] for c in columns)))
    return out


ESTIMATE_RUNS = 16  # runs whose lengths estimate a batch's work (where it runs: study.executor.SMALL_WORK_SAMPLES)


def estimated_samples(spec: SweepSpec, run_ids: Sequence[int]) -> int | None:
    """The sampling periods of ``run_ids`` in all, from the lengths of up to :data:`ESTIMATE_RUNS` of them.

    A picked run that its checks refuse is left out here (it is refused, by its run id, where it runs);
    None if every picked run is.
    """
    if not run_ids:
        return 0
    picked = [run_ids[i * len(run_ids) // ESTIMATE_RUNS] for i in range(min(ESTIMATE_RUNS, len(run_ids)))]
    lengths = []
    for run_id in picked:
        try:
            lengths.append(spec.run_spec(run_id).steps)
        except AmfcPinError:
            continue
    return round(len(run_ids) * sum(lengths) / len(lengths)) if lengths else None


def run_rows(spec: SweepSpec, run_id: int) -> list[tuple[object, ...]]:
    """The runs.csv rows of run ``run_id`` run here: a pure function of (spec, run id)."""
    return result_rows(spec, run_id, run_one(run_spec_of(spec, run_id), spec.engine))


def _shown(value: Any) -> object:
    if isinstance(value, list):
        return " ".join(f"{v:g}" for v in value)
    return value


@dataclass(frozen=True)
class SummaryRow:
    """A row of summary.csv: one controller under one condition (an axis at one value, or ``all``).

    Attributes:
        controller: Controller name.
        axis: The axis held at ``value`` (its runs.csv column), or ``all``.
        value: The axis value (as in runs.csv), or empty for ``all``.
        runs: Runs of the controller under the condition.
        diverged: How many of them diverged.
        failed: How many failed: diverged, or a max error past the failure bound
            (:data:`~amfc_pin.study.feasibility.FAILURE_ERROR_DEG`, 90°) though the run finished.
        median_max_error_deg: Median over the runs that finished of the max error (worst joint) [deg].
        p95_max_error_deg: Its 95th percentile [deg].
        worst_max_error_deg: Its maximum [deg].
        peak_torque_nm: Largest commanded |u| over those runs and joints [N·m].
    """

    controller: str
    axis: str
    value: str
    runs: int
    diverged: int
    failed: int
    median_max_error_deg: float | None
    p95_max_error_deg: float | None
    worst_max_error_deg: float | None
    peak_torque_nm: float | None

    def fields(self) -> tuple[object, ...]:
        """The CSV fields in :data:`SUMMARY_COLUMNS` order."""
        return tuple(getattr(self, name) for name in SUMMARY_COLUMNS)


@dataclass(frozen=True)
class RunRecord:
    """One run, read back from runs.csv rows: its axis values (as text) and per-run figures.

    Attributes:
        run_id: The run id.
        values: runs.csv column → text, for every axis.
        diverged: Whether it diverged.
        max_error_deg: Max over joints of the max error [deg]; None if diverged.
        peak_torque_nm: Max over joints of max |u| [N·m]; None if diverged.
    """

    run_id: int
    values: dict[str, str]
    diverged: bool
    max_error_deg: float | None
    peak_torque_nm: float | None


def records(spec: SweepSpec, rows: Iterable[dict[str, str]]) -> list[RunRecord]:
    """Runs.csv rows (as read by ``csv.DictReader``) grouped into one record per run."""
    by_run: dict[int, list[dict[str, str]]] = {}
    for row in rows:
        by_run.setdefault(int(row["run_id"]), []).append(row)
    out = []
    for run_id in sorted(by_run):
        joints = by_run[run_id]
        diverged = joints[0]["status"] != "ok"
        values = {column_name(a): joints[0][column_name(a)] for a in spec.axes}
        values.setdefault("controller", spec.controllers()[0])  # a fixed controller: the figures group by it too
        error = None if diverged else max(float(j["max_error_deg"]) for j in joints)
        torque = None if diverged else max(float(j["max_abs_torque_nm"]) for j in joints)
        out.append(RunRecord(run_id, values, diverged, error, torque))
    return out


def _controller_of(spec: SweepSpec, record: RunRecord) -> str:
    return record.values.get("controller") or spec.controllers()[0]


def discrete_axes(spec: SweepSpec) -> list[str]:
    """The axes (other than the controller) whose values are a list: the conditions of summary.csv."""
    return [a for a, v in spec.axes.items() if a != "controller" and isinstance(v, list)]


def summarize(spec: SweepSpec, recs: Sequence[RunRecord]) -> list[SummaryRow]:
    """Summary.csv: per controller, all runs, then each discrete axis at each of its values."""
    out = []
    for controller in spec.controllers():
        mine = [r for r in recs if _controller_of(spec, r) == controller]
        out.append(_summary_row(controller, "all", "", mine))
        for axis in discrete_axes(spec):
            column = column_name(axis)
            for value in dict.fromkeys(_text(v) for v in spec.axes[axis]):
                group = [r for r in mine if r.values[column] == value]
                out.append(_summary_row(controller, column, value, group))
    return out


def _text(value: object) -> str:
    """A value as runs.csv writes it (report.files.fmt: floats as %.6g)."""
    shown = _shown(value)
    return format(shown, ".6g") if isinstance(shown, float) else str(shown)


def _summary_row(controller: str, axis: str, value: str, group: Sequence[RunRecord]) -> SummaryRow:
    errors = np.array([r.max_error_deg for r in group if r.max_error_deg is not None])
    torques = [r.peak_torque_nm for r in group if r.peak_torque_nm is not None]
    diverged = sum(r.diverged for r in group)
    failed = diverged + int(np.count_nonzero(errors > FAILURE_ERROR_DEG))
    if errors.size == 0:
        return SummaryRow(controller, axis, value, len(group), diverged, failed, None, None, None, None)
    return SummaryRow(controller, axis, value, len(group), diverged, failed, float(np.median(errors)),
                      float(np.percentile(errors, 95)), float(errors.max()), float(max(torques)))  # fmt: skip


__all__ = [
    "AXES",
    "SUMMARY_COLUMNS",
    "SummaryRow",
    "SweepSpec",
    "estimated_samples",
    "parse",
    "read_spec",
    "records",
    "result_rows",
    "run_rows",
    "run_spec_of",
    "shipped_specs",
    "summarize",
]
