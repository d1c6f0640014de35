"""One tuning procedure for every controller: the same scenarios, objective, search, budget and choice.

Training and validation scenarios are drawn by the held-out set's own rule from other seeds
(:data:`amfc_pin.study.evaluate.SPLITS`); the objective is the mean of the per-scenario max errors over
the feasible training scenarios, with graded penalties for saturation beyond the reference's own need,
for failed runs and for divergence; each search box is cut where the sampled loop leaves
:data:`SAMPLING_BOUND`; and each controller ships whichever of its default and its tuned design scores
better on the validation set. The test split is never run here. docs/architecture.md, docs/methods.md.
"""

from __future__ import annotations

import dataclasses
import json
import math
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio

from .. import signals
from ..control import registry
from ..control.kernels import ANTI_WINDUP
from ..errors import AmfcPinError
from ..outputs import atomic_write
from ..validate import choice
from .batch import run_many
from .evaluate import DELAYS, SPLIT_SEEDS, Motion, check_split, held_out_payloads, motions
from .executor import Executor
from .feasibility import (
    FAILURE_ERROR_DEG,
    nominal_need,
    run_failed,
    scenario_class,
)
from .result import RunResult
from .spec import DEFAULT_ROBOT, RunSpec, gain_ratios  # DEFAULT_ROBOT: the arm tune runs on without --robot

# The objective [deg] (docs/methods.md, "The tuning objective"). Its error term is the mean, over the feasible
# training scenarios, of each scenario's max error over joints and samples, a failed run counted at the failure
# bound FAILURE_ERROR_DEG: every scenario weighs 1/N, and none can add more than the bound / N.
SATURATION_WEIGHT = 20.0  # [deg] per unit share of samples saturated beyond the reference's own need, averaged
# over the training runs (a choice): 5 % more saturated samples than the reference needs costs 1°, about what a
# good design's mean error is, so a design must track 1° better to buy them.
FAILED_WEIGHT = FAILURE_ERROR_DEG  # [deg] per unit share of failed training runs: a failed run, on any scenario,
# costs its 1/N share of the failure bound (90°), what the bound says a failed run is worth (on a feasible
# scenario its error also counts at the bound); one failed run of 15 adds 6°, so fewer failures rank first.
DIVERGED_WEIGHT = 1.0e6  # [deg] per unit share of diverged training runs (a choice): large and finite, so the
# optimizer still ranks designs by how many of their runs diverge.
POPULATION = 10  # designs per generation, for every controller (ceil(10 / d) × d with d gains)
DEFAULT_BUDGET = 120  # designs per controller
DEFAULT_SEED = 1983  # the optimizer's seed (a choice; any fixed seed would do)
# The sampled loop's bound (docs/methods.md, "Search boxes"). A velocity gain K, held over a sample, moves a
# velocity mode of the arm by the factor 1 - b per sample, b = Ts·λ(M(q)⁻¹K) (the zero-order-hold equivalent of
# 1/(m s²) under PD feedback; Jury's test puts its stability limit at b < 2, the position gain's own condition
# being Λ Ts < 2 for the sliding loops). A choice, half that limit: b ≤ 1 keeps the pole 1 - b in [0, 1) (no
# sign-alternating ringing) and leaves a factor 2 for the poses between the sampled ones and the terms the
# linearization drops (Coriolis, friction, the payload lowers b).
SAMPLING_BOUND = 1.0  # [-]
PATH_POINTS = 9  # poses per training and validation motion at which M(q) is taken (a choice: every 1/8 of the way)
EDGE_SHARE = 0.01  # [-] a tuned gain within 1 % of its box's log width of a bound is at the box's edge
SCORE_COLUMNS = (
    "objective",
    "mean_max_error_deg",
    "worst_max_error_deg",
    "peak_torque_nm",
    "excess_saturation",
    "failed_runs",
    "diverged_runs",
    "runs",
    "status",
)  # what tune.csv and validation.csv both give of a design's score (Score.fields)
TUNE_COLUMNS = ("controller", "trial", "design", *SCORE_COLUMNS, "at_box_edge", "torque_limit_nm", "drive", "engine")
VALIDATION_COLUMNS = ("controller", "candidate", "design", *SCORE_COLUMNS, "chosen")
CANDIDATES = ("default", "tuned")


@dataclass(frozen=True)
class Case:
    """A training or validation scenario under ``tune``'s conditions (its torque limit, drive and Ts).

    Attributes:
        motion: The point-to-point motion (drawn as the held-out ones, from the split's seed).
        payload: True payload [kg].
        scenario_class: ``feasible``, ``marginal`` or ``infeasible``: the true model's need along the
            reference against the run's torque limit (:func:`~amfc_pin.study.feasibility.scenario_class`).
        nominal_saturated_fraction: Share of samples in which that need exceeds the limit [-].
        delay: Computation delay [samples], one of ``evaluate``'s :data:`~amfc_pin.study.evaluate.DELAYS`.
    """

    motion: Motion
    payload: float
    scenario_class: str
    nominal_saturated_fraction: float
    delay: int = 0

    @property
    def name(self) -> str:
        """e.g. ``t03-4kg``, or ``t03-4kg-delay1``."""
        return f"{self.motion.name}-{self.payload:g}kg" + (f"-delay{self.delay}" if self.delay else "")

    def spec(self, base: RunSpec, controller: str, design: Any = None) -> RunSpec:
        """The run of ``controller`` (``design``) on this scenario under ``base``'s plant conditions and settings."""
        return base.replace(controller=controller, command="step", payload=self.payload, omega=self.motion.omega,
                            start=self.motion.start, goal=self.motion.goal, design=design,
                            delay=self.delay)  # fmt: skip


def cases(base: RunSpec, split: str) -> list[Case]:
    """The scenarios of ``split`` (``train`` or ``validation``) on ``base``'s arm: motions × held-out payloads.

    Each takes the next of evaluate's delays in turn (0, 1, 0, …). Labelled under ``base``'s torque limit and
    drive. The test split is refused: only ``evaluate`` runs it.

    Raises:
        AmfcPinError: for the test split or an unknown one.
    """
    if check_split(split) == "test":
        raise AmfcPinError("tune draws its scenarios from the train and validation splits; the test split is held out")
    out: list[Case] = []
    for motion in motions(base.robot, split):
        for payload in held_out_payloads(base.robot):
            # evaluate runs every scenario at each of its delays; here they take turns, so the split has
            # evaluate's mix of delays at no extra cost per design
            delay = DELAYS[len(out) % len(DELAYS)]
            case = Case(motion, payload, "feasible", 0.0, delay)
            spec = case.spec(base, base.controller)
            peak, saturated = nominal_need(spec)
            out.append(Case(motion, payload, scenario_class(peak, spec.torque_limit), saturated, delay))
    return out


@dataclass(frozen=True)
class Score:
    """What the objective makes of one design's runs on a scenario set.

    Attributes:
        objective: mean error + :data:`SATURATION_WEIGHT` × excess saturation + :data:`FAILED_WEIGHT` × failed
            share + :data:`DIVERGED_WEIGHT` × diverged share [deg].
        mean_max_error_deg: Mean over the feasible scenarios of the max error over joints [deg]; a failed run
            counts at the failure bound (:data:`~amfc_pin.study.feasibility.FAILURE_ERROR_DEG`).
        worst_max_error_deg: The largest of those [deg].
        peak_torque_nm: Largest commanded |u| over the runs that completed [N·m]; None if none did.
        excess_saturation: Mean over the completed runs of max(0, saturated share - the reference's own) [-].
        failed_runs: Runs that failed (diverged, or error or commanded torque past the failure bounds).
        diverged_runs: Runs that diverged.
        runs: Runs scored.
    """

    objective: float
    mean_max_error_deg: float
    worst_max_error_deg: float
    peak_torque_nm: float | None
    excess_saturation: float
    failed_runs: int
    diverged_runs: int
    runs: int

    @property
    def status(self) -> str:
        """``ok``, ``failed`` (some run failed, none diverged) or ``diverged`` (some run diverged)."""
        return "diverged" if self.diverged_runs else "failed" if self.failed_runs else "ok"

    def fields(self) -> tuple[object, ...]:
        """The fields both CSVs share, from ``objective`` to ``status``."""
        return (self.objective, self.mean_max_error_deg, self.worst_max_error_deg, self.peak_torque_nm,
                self.excess_saturation, self.failed_runs, self.diverged_runs, self.runs, self.status)  # fmt: skip


def score(results: Sequence[RunResult], scenarios: Sequence[Case], limit: tuple[float, ...] | None) -> Score:
    """The objective and its parts for one design's ``results``, run on ``scenarios`` (same order).

    Args:
        results: The design's runs.
        scenarios: What each run was.
        limit: The runs' torque limit [N·m] (the failure bound on the commanded torque), or None.

    Raises:
        AmfcPinError: when no scenario is feasible (the error term would be empty).
    """
    errors, excess, peaks = [], [], []
    failed = diverged = 0
    for result, case in zip(results, scenarios, strict=True):
        metrics = result.per_joint_metrics()
        done = metrics is not None
        error = max(m.max_error_deg for m in metrics) if done else None
        command = np.array([m.max_abs_torque_nm for m in metrics]) if done else None
        bad = run_failed(not done, error, command, limit)
        failed += bad
        diverged += not done
        if done:
            peaks.append(float(np.max(command)))
            excess.append(max(0.0, (result.saturated_fraction or 0.0) - case.nominal_saturated_fraction))
        if case.scenario_class == "feasible":
            errors.append(FAILURE_ERROR_DEG if bad else float(error))
    if not errors:
        raise AmfcPinError("no scenario is feasible under this torque limit; the objective needs at least one")
    runs = len(scenarios)
    mean = float(np.mean(errors))
    saturation = float(np.mean(excess)) if excess else 0.0
    penalty = SATURATION_WEIGHT * saturation + (FAILED_WEIGHT * failed + DIVERGED_WEIGHT * diverged) / runs
    objective = mean + penalty
    return Score(objective, mean, max(errors), max(peaks) if peaks else None, saturation, failed, diverged, runs)


def sampling_tops(base: RunSpec, paths: Iterable[Motion]) -> dict[str, float]:
    """The largest velocity gain of each :data:`~amfc_pin.control.registry.SAMPLED_KINDS` within :data:`SAMPLING_BOUND`.

    ``damping`` [N·m·s/rad, as the gain rule reads it]: SAMPLING_BOUND / (Ts · max_q λ_max(R^½ M(q)⁻¹ R^½)),
    R = diag(the gain rule's ratios on the arm), M(q) the unloaded true plant's (its drive's rotor inertia
    included; a payload only adds inertia) at :data:`PATH_POINTS` poses along each motion of ``paths``
    (the reference runs along the straight joint-space segment from start to goal). ``rate`` [1/s]:
    SAMPLING_BOUND / Ts, the controller multiplying the gain by its own inertia estimate.
    """
    plant, _ = base.replace(payload=0.0).plant()
    data = plant.createData()
    root = np.sqrt(gain_ratios(base))
    worst = 0.0
    for motion in paths:
        start, goal = np.asarray(motion.start), np.asarray(motion.goal)
        for share in np.linspace(0.0, 1.0, PATH_POINTS):
            m = pinocchio.crba(plant, data, start + share * (goal - start))
            m = np.triu(m) + np.triu(m, 1).T
            worst = max(worst, float(np.max(np.linalg.eigvalsh(root[:, None] * np.linalg.inv(m) * root[None, :]))))
    return {"damping": SAMPLING_BOUND / (base.ts * worst), "rate": SAMPLING_BOUND / base.ts}


def box_edges(values: dict[str, float], box: dict[str, tuple[float, float]]) -> tuple[str, ...]:
    """The gains within :data:`EDGE_SHARE` of the log width of a bound of ``box``: ``NAME:low`` or ``NAME:high``."""
    out = []
    for name, value in values.items():
        low, high = (math.log10(v) for v in box[name])
        width, at = EDGE_SHARE * (high - low), math.log10(value)
        if at - low <= width:
            out.append(f"{name}:low")
        elif high - at <= width:
            out.append(f"{name}:high")
    return tuple(out)


def design_text(values: dict[str, Any], design: Any = None) -> str:
    """``values`` as text, e.g. ``f=5000 f_prime=10 m=5000 m_prime=10`` (a form's default resolved where it has one)."""
    resolve = getattr(design, "resolved", None)
    shown = {k: resolve(k) if v is None and resolve is not None else v for k, v in values.items()}
    return " ".join(f"{k}={v:.6g}" if isinstance(v, float) else f"{k}={v}" for k, v in shown.items())


def _limit_text(base: RunSpec) -> str:
    return "none" if base.torque_limit is None else " ".join(f"{v:g}" for v in base.torque_limit)


@dataclass(frozen=True)
class Trial:
    """One evaluated design: a row of ``tune.csv``.

    Attributes:
        controller: Registered controller name.
        trial: 0-based index in the order the optimizer asked for it.
        values: The tuned fields' values (every joint).
        design: The design dataclass.
        score: Its training score.
        engine: The closed loop its training runs ran on: ``compiled`` or ``pinocchio``.
        edges: The gains at the search box's edge (:func:`box_edges`).
    """

    controller: str
    trial: int
    values: dict[str, float]
    design: Any
    score: Score
    engine: str = "pinocchio"
    edges: tuple[str, ...] = ()

    @property
    def objective(self) -> float:
        """What the optimizer minimized [deg]."""
        return self.score.objective

    @property
    def feasible(self) -> bool:
        """No training run failed."""
        return self.score.status == "ok"

    def design_text(self) -> str:
        """The tuned values, e.g. ``f=5000 f_prime=10 m=5000 m_prime=10``."""
        return design_text(self.values)

    def fields(self, base: RunSpec) -> tuple[object, ...]:
        """The CSV fields (:data:`TUNE_COLUMNS`)."""
        return (self.controller, self.trial, self.design_text(), *self.score.fields(), " ".join(self.edges),
                _limit_text(base), base.drive, self.engine)  # fmt: skip


class _BudgetSpent(Exception):
    """Raised inside the objective once the budget is spent, to stop the optimizer."""


def search_box(controller: str, base: RunSpec, paths: Iterable[Motion]) -> dict[str, tuple[float, float]]:
    """``controller``'s tunable fields → (low, high): the declared boxes, velocity gains cut at the sampled bound.

    The boxes are read as the gain rule reads the design (inertia gains for the PUMA, scaled per joint on
    another arm), and the tops come from :func:`sampling_tops` on ``base``'s arm, Ts and drive along ``paths``.

    Raises:
        AmfcPinError: for a controller without tunable fields, or a cut that leaves a field no box.
    """
    entry = registry.get(controller)
    if not entry.tunables():
        raise AmfcPinError(f"controller {controller!r} declares no tunable gains (design field metadata 'tune')")
    return entry.tunables(sampling_tops(base, paths))


def tune(
    controller: str,
    base: RunSpec,
    budget: int = DEFAULT_BUDGET,
    seed: int = DEFAULT_SEED,
    workers: int | Executor = 1,
    progress: Callable[[int, int, str], None] | None = None,
    training: Sequence[Case] | None = None,
    box: dict[str, tuple[float, float]] | None = None,
    start: Any = None,
) -> list[Trial]:
    """Search ``controller``'s tunable gains on the training scenarios; every evaluated design, in order.

    Each generation of designs is one batch: its runs (one per training scenario and design) go to
    ``workers`` together, and the optimizer updates its population once per generation
    (``updating="deferred"``), so the trials are the same for any worker count.

    Args:
        controller: A registered controller with at least one tunable field.
        base: Plant conditions and settings every run shares (torque limit, drive, Ts, duration, robot).
        budget: Designs to evaluate, ≥ :data:`POPULATION`.
        seed: The optimizer's seed.
        workers: An :class:`~amfc_pin.study.executor.Executor` for the runs, or a worker count for a new one.
        progress: ``progress(done, budget, text)`` after each design.
        training: The training scenarios (:func:`cases` of ``train`` on ``base`` when None).
        box: The search box (:func:`search_box` along the training and validation motions when None).
        start: The design whose tunable fields are searched, the rest kept (the registry's default when
            None; e.g. the default with ``anti_windup="conditional"``, :func:`variant_default`).

    Raises:
        AmfcPinError: for a controller without tunable fields, a budget below the population, or no
            feasible training scenario.
    """
    entry = registry.get(controller)
    if not entry.tunables():
        raise AmfcPinError(f"controller {controller!r} declares no tunable gains (design field metadata 'tune')")
    if isinstance(budget, bool) or not isinstance(budget, int) or budget < POPULATION:
        raise AmfcPinError(f"the tuning budget must be an integer ≥ {POPULATION} designs, got {budget!r}")
    if not isinstance(workers, Executor):
        with Executor(workers) as executor:
            return tune(controller, base, budget, seed, executor, progress, training, box, start)
    training = list(cases(base, "train") if training is None else training)
    if not any(c.scenario_class == "feasible" for c in training):
        raise AmfcPinError(f"none of the {len(training)} training scenarios is feasible under torque limit"
                           f" {_limit_text(base)} N·m; give a wider --torque-limit")  # fmt: skip
    if box is None:
        box = search_box(controller, base, paths(base))
    names = list(box)
    log_bounds = [(math.log10(low), math.log10(high)) for low, high in box.values()]
    default = entry.default_design() if start is None else start
    trials: list[Trial] = []

    def generation(_objective: Callable[[np.ndarray], float], population: Iterable[np.ndarray]) -> list[float]:
        """The objective of each design of a generation, its runs as one batch (scipy's ``workers`` map)."""
        asked = list(population)
        chosen = asked[: budget - len(trials)]
        designs = []
        for x in chosen:
            values = {name: float(10.0**v) for name, v in zip(names, x, strict=True)}
            designs.append((values, dataclasses.replace(default, **values)))
        specs = [case.spec(base, controller, design) for _, design in designs for case in training]
        results = run_many(specs, workers, "auto")
        per = len(training)
        out = []
        for k, (values, design) in enumerate(designs):
            mine = results[k * per : (k + 1) * per]
            engine = "compiled" if all(r.engine == "compiled" for r in mine) else "pinocchio"
            result = score(mine, training, base.torque_limit)
            trials.append(Trial(controller, len(trials), values, design, result, engine, box_edges(values, box)))
            out.append(result.objective)
            if progress is not None:
                best_so_far = min(t.objective for t in trials)
                progress(len(trials), budget, f"{controller}: best {best_so_far:.4g}")
        if len(chosen) < len(asked) or len(trials) >= budget:
            raise _BudgetSpent
        return out

    popsize = math.ceil(POPULATION / len(names))
    generations = math.ceil(budget / (popsize * len(names)))
    optimize = signals.load("scipy.optimize")
    try:
        optimize.differential_evolution(_unused_objective, log_bounds, seed=seed, popsize=popsize,
                                        maxiter=generations, init="latinhypercube", polish=False, tol=0.0,
                                        updating="deferred", workers=generation)  # fmt: skip
    except _BudgetSpent:
        pass
    return trials


def _unused_objective(x: np.ndarray) -> float:  # pragma: no cover - the generation map computes every objective
    raise AssertionError("tune's objective is computed a generation at a time")


def paths(base: RunSpec) -> list[Motion]:
    """The motions whose poses bound the sampled loop: the training and the validation ones (never the test's)."""
    return [*motions(base.robot, "train"), *motions(base.robot, "validation")]


def best(trials: list[Trial]) -> Trial:
    """The trial with the smallest objective, earliest on ties."""
    return min(trials, key=lambda t: (t.objective, t.trial))


def pareto_front(trials: list[Trial]) -> list[Trial]:
    """The trials without a failed run that no other such trial beats in both mean error and peak torque."""
    points = sorted((t for t in trials if t.feasible),
                    key=lambda t: (t.score.peak_torque_nm, t.score.mean_max_error_deg))  # fmt: skip
    front: list[Trial] = []
    for t in points:
        if not front or t.score.mean_max_error_deg < front[-1].score.mean_max_error_deg:
            front.append(t)
    return front


@dataclass(frozen=True)
class Candidate:
    """A design scored on the validation set: a row of ``validation.csv``.

    Attributes:
        controller: Registered controller name.
        candidate: ``default`` (the registry's design) or ``tuned`` (the best training trial).
        values: Its tunable fields' values (a default left at None stays None: the form's own).
        design: The design dataclass.
        score: Its validation score.
        chosen: Whether it ships: the lower validation objective, the default on a tie.
    """

    controller: str
    candidate: str
    values: dict[str, Any]
    design: Any
    score: Score
    chosen: bool = False

    def fields(self) -> tuple[object, ...]:
        """The CSV fields (:data:`VALIDATION_COLUMNS`)."""
        return (self.controller, self.candidate, design_text(self.values, self.design), *self.score.fields(),
                str(self.chosen).lower())  # fmt: skip


def validate(
    tuned: dict[str, Trial],
    base: RunSpec,
    validation: Sequence[Case],
    workers: int | Executor = 1,
    progress: Callable[[int, int, RunSpec], None] | None = None,
    anti_windup: str = "off",
) -> list[Candidate]:
    """Score each controller's default and tuned design on ``validation`` with the training objective; mark the better.

    One batch of runs on ``workers``. The candidates come controller by controller, ``default`` first; a
    controller's default is :func:`variant_default` of ``anti_windup``.
    """
    pairs = []
    for name, trial in tuned.items():
        default = variant_default(name, anti_windup)
        pairs.append((name, "default", {k: getattr(default, k) for k in trial.values}, default))
        pairs.append((name, "tuned", dict(trial.values), trial.design))
    specs = [case.spec(base, name, design) for name, _, _, design in pairs for case in validation]
    results = run_many(specs, workers, "auto", progress=progress)
    per = len(validation)
    scored = [score(results[k * per : (k + 1) * per], validation, base.torque_limit) for k in range(len(pairs))]
    out = []
    for k in range(0, len(pairs), 2):
        ships_tuned = scored[k + 1].objective < scored[k].objective
        for j, flag in ((k, not ships_tuned), (k + 1, ships_tuned)):
            name, candidate, values, design = pairs[j]
            out.append(Candidate(name, candidate, values, design, scored[j], flag))
    return out


@dataclass(frozen=True)
class TunePlan:
    """A checked tuning study: what :meth:`run` will do, every input refused or accepted before any run.

    Attributes:
        controllers: The controllers to tune, each with tunable fields.
        base: Plant conditions and settings every run shares.
        budget: Designs per controller.
        seed: The optimizer's seed.
        training: The training scenarios.
        validation: The validation scenarios.
        boxes: Each controller's search box.
    """

    controllers: tuple[str, ...]
    base: RunSpec
    budget: int
    seed: int
    training: tuple[Case, ...]
    validation: tuple[Case, ...]
    boxes: dict[str, dict[str, tuple[float, float]]]
    anti_windup: str = "off"

    def command(self, limit_flag: str) -> str:
        """The command line that runs this study, ``--torque-limit`` given as ``limit_flag`` (e.g. ``rated``)."""
        robot = "" if self.base.robot == DEFAULT_ROBOT else f" --robot {self.base.robot}"
        variant = "" if self.anti_windup == "off" else f" --anti-windup {self.anti_windup}"
        return (f"amfc-pin tune{robot} --controller {','.join(self.controllers)} --torque-limit {limit_flag}"
                f" --drive {self.base.drive} --budget {self.budget} --seed {self.seed}{variant}")  # fmt: skip

    def describe(self) -> str:
        """One line: the training and validation sets and the conditions."""
        kg = ", ".join(f"{p:g}" for p in held_out_payloads(self.base.robot))

        def split(name: str, found: tuple[Case, ...]) -> str:
            count = len({c.motion.name for c in found})
            feasible = sum(c.scenario_class == "feasible" for c in found)
            return f"{name} {len(found)} scenarios ({count} motions, seed {SPLIT_SEEDS[name]}; {feasible} feasible)"

        limit = _limit_text(self.base).replace(" ", ",")
        takers = [n for n in self.controllers if _takes_anti_windup(n)]
        variant = "" if self.anti_windup == "off" else f"; anti-windup {self.anti_windup} ({', '.join(takers)})"
        return (f"{split('train', self.training)}, {split('validation', self.validation)}; payloads {kg} kg,"
                f" drive {self.base.drive}, torque limit {limit} N·m{variant}")  # fmt: skip

    def title(self) -> str:
        """The Pareto figure's title."""
        on = f"{self.base.robot}, " if self.base.arm.in_titles else ""
        motions_count = len({c.motion.name for c in self.training})
        kg = ", ".join(f"{p:g}" for p in held_out_payloads(self.base.robot))
        return (f"tune: {on}torque limit {_limit_text(self.base).replace(' ', ',')} N·m, drive {self.base.drive},"
                f" {self.budget} designs × {len(self.training)} training scenarios ({motions_count} seeded motions"
                f" × {kg} kg), optimizer seed {self.seed}")  # fmt: skip

    def run(
        self, workers: int | Executor = 1, progress: Callable[[str, int, int, object], None] | None = None
    ) -> TuneStudy:
        """Tune every controller, then score default and tuned designs on the validation set.

        Args:
            workers: An :class:`~amfc_pin.study.executor.Executor`, or a worker count for a new one.
            progress: ``progress(label, i, total, what)`` as item ``i`` (0-based) of ``total`` starts: ``label`` is
                a controller (its designs, ``what`` the best objective so far), then ``validation`` (its runs).
        """
        if not isinstance(workers, Executor):
            with Executor(workers) as executor:
                return self.run(executor, progress)
        results = {}
        for name in self.controllers:
            shown = None if progress is None else (lambda i, total, text, n=name: progress(n, i - 1, total, text))
            results[name] = tune(name, self.base, self.budget, self.seed, workers, shown, self.training,
                                 self.boxes[name], variant_default(name, self.anti_windup))  # fmt: skip
        shown_runs = None if progress is None else (lambda i, total, spec: progress("validation", i, total, spec))
        tuned = {name: best(trials) for name, trials in results.items()}
        candidates = validate(tuned, self.base, self.validation, workers, shown_runs, self.anti_windup)
        return TuneStudy(self, results, candidates)


def _takes_anti_windup(controller: str) -> bool:
    return controller in registry.takers("--anti-windup")


def variant_default(controller: str, anti_windup: str = "off") -> Any:
    """``controller``'s default design, with ``anti_windup`` where its design has that field (AMFC, Slotine-Li)."""
    default = registry.get(controller).default_design()
    if anti_windup == "off" or not _takes_anti_windup(controller):
        return default
    return dataclasses.replace(default, anti_windup=anti_windup)


def plan(controllers: Sequence[str], base: RunSpec, budget: int = DEFAULT_BUDGET,
         seed: int = DEFAULT_SEED, anti_windup: str = "off") -> TunePlan:  # fmt: skip
    """Check a tuning study and draw its scenarios and boxes; nothing runs in closed loop yet.

    ``anti_windup`` (``off`` or ``conditional``) is the variant the AMFC and Slotine-Li are tuned and
    validated in; the other controllers have none.

    Raises:
        AmfcPinError: one line for an unknown or untunable controller, a budget below the population, no
            feasible training scenario, a search box the sampled bound leaves empty, or an anti-windup
            variant that no listed controller takes or that has no torque limit to act on.
    """
    names = tuple(controllers)
    if not names:
        raise AmfcPinError("tune needs at least one controller")
    choice(anti_windup, "anti-windup (--anti-windup)", ANTI_WINDUP)
    if anti_windup != "off":
        if not any(_takes_anti_windup(n) for n in names):
            takers = ", ".join(registry.takers("--anti-windup"))
            raise AmfcPinError(f"--anti-windup {anti_windup} is a variant of {takers} only; none of"
                               f" {', '.join(names)} takes it")  # fmt: skip
        if base.torque_limit is None:
            raise AmfcPinError(f"--anti-windup {anti_windup} acts on the torque limit; give --torque-limit rated"
                               " or N1,…,Nn")  # fmt: skip
    for name in names:
        if not registry.get(name).tunables():
            takers = ", ".join(n for n in registry.names() if registry.get(n).tunables())
            raise AmfcPinError(f"controller {name!r} declares no tunable gains; tune takes {takers}")
    if isinstance(budget, bool) or not isinstance(budget, int) or budget < POPULATION:
        raise AmfcPinError(f"the tuning budget must be an integer ≥ {POPULATION} designs, got {budget!r}")
    training, validation = tuple(cases(base, "train")), tuple(cases(base, "validation"))
    for split, found in (("training", training), ("validation", validation)):
        if not any(c.scenario_class == "feasible" for c in found):
            raise AmfcPinError(f"none of the {len(found)} {split} scenarios is feasible under torque limit"
                               f" {_limit_text(base)} N·m; give a wider --torque-limit")  # fmt: skip
    motion_paths = paths(base)
    boxes = {}
    for name in names:
        try:
            boxes[name] = search_box(name, base, motion_paths)
        except AmfcPinError as exc:
            raise AmfcPinError(f"{exc} (Ts = {base.ts:g} s on {base.robot}); give a smaller Ts") from None
    return TunePlan(names, base, budget, seed, training, validation, boxes, anti_windup)


@dataclass(frozen=True)
class TuneStudy:
    """What a tuning study found: every trial, and each controller's default and tuned design on validation.

    Attributes:
        plan: The study that ran.
        trials: Per controller, every evaluated design in the optimizer's order.
        candidates: :func:`validate`'s rows.
    """

    plan: TunePlan
    trials: dict[str, list[Trial]]
    candidates: list[Candidate]

    @property
    def chosen(self) -> dict[str, Candidate]:
        """The design each controller ships."""
        return {c.controller: c for c in self.candidates if c.chosen}

    def best(self) -> dict[str, Trial]:
        """Each controller's best training trial (its ``tuned`` candidate)."""
        return {name: best(trials) for name, trials in self.trials.items()}

    def tune_rows(self) -> list[tuple[object, ...]]:
        """``tune.csv``'s rows (:data:`TUNE_COLUMNS`)."""
        return [t.fields(self.plan.base) for trials in self.trials.values() for t in trials]

    def validation_rows(self) -> list[tuple[object, ...]]:
        """``validation.csv``'s rows (:data:`VALIDATION_COLUMNS`)."""
        return [c.fields() for c in self.candidates]

    def all_diverged(self) -> list[str]:
        """The controllers every tried design of which diverged on some training run."""
        return [name for name, trials in self.trials.items() if all(t.score.diverged_runs for t in trials)]

    def write_tuned_json(self, path: str | Path, command: str) -> Path:
        """Write :meth:`tuned_json` to ``path`` atomically (checked first: :func:`amfc_pin.outputs.prepare_outputs`).

        ``command`` is the ``amfc-pin tune`` line that made it, recorded in the file. Returns the path.
        """
        text = self.tuned_json(command)
        return atomic_write(path, lambda handle: handle.write(text))

    def tuned_json(self, command: str) -> bytes:
        """``tuned.json``: the shipped designs (each controller's chosen candidate), the choice and its numbers.

        :func:`amfc_pin.study.evaluate.tuned_designs` reads it (``designs = "tuned"``, ``--designs FILE``).
        """
        chosen, tuned = self.chosen, self.best()
        by = {(c.controller, c.candidate): c for c in self.candidates}
        payload = {
            "command": command,
            "designs": {name: self._shipped_values(name, c) for name, c in chosen.items()},
            "chosen": {name: c.candidate for name, c in chosen.items()},
            "status": {name: c.score.status for name, c in chosen.items()},
            "training_objective": {name: t.objective for name, t in tuned.items()},
            "tuned_design": {name: t.values for name, t in tuned.items()},
            "at_box_edge": {name: list(t.edges) for name, t in tuned.items()},
            "validation_objective": {n: {k: by[(n, k)].score.objective for k in CANDIDATES} for n in chosen},
            "validation_mean_max_error_deg": {
                n: {k: by[(n, k)].score.mean_max_error_deg for k in CANDIDATES} for n in chosen
            },
            "training": self.plan.describe(),
        }
        return (json.dumps(payload, indent=2, sort_keys=True) + "\n").encode("utf-8")

    def _shipped_values(self, name: str, candidate: Candidate) -> dict[str, Any]:
        """The chosen design's tuned fields, and its anti-windup variant when it is not the paper's law."""
        values = dict(candidate.values)
        if self.plan.anti_windup != "off" and _takes_anti_windup(name):
            values["anti_windup"] = self.plan.anti_windup
        return values

    def pareto(self) -> tuple[dict, dict, dict]:
        """The Pareto figure's data: fronts, clouds (designs without a failed run) and failing designs.

        Each a dict controller → [(peak commanded torque [N·m], mean max error [deg])].
        """

        def point(t: Trial) -> tuple[float, float]:
            return t.score.peak_torque_nm, t.score.mean_max_error_deg

        fronts = {n: [point(t) for t in pareto_front(ts)] for n, ts in self.trials.items()}
        clouds = {n: [point(t) for t in ts if t.feasible] for n, ts in self.trials.items()}
        failing = {n: [point(t) for t in ts if t.score.status == "failed"] for n, ts in self.trials.items()}
        return fronts, clouds, failing

    def report(self) -> str:
        """The stdout text: the sets, each controller's best design, and the validation choice."""

        def num(v: float | None, digits: int) -> str:
            return "—" if v is None else f"{v:.{digits}f}"

        lines = [self.plan.describe(), ""]
        head = (f"{'controller':<16}{'best design':<52}{'objective':>11}{'mean [deg]':>12}{'worst [deg]':>13}"
                f"{'peak |u| [N·m]':>16}{'failed':>8}  {'status':<9}at box edge")  # fmt: skip
        lines += [head]
        for name, t in self.best().items():
            s = t.score
            lines.append(f"{name:<16}{t.design_text():<52}{s.objective:>11.3f}{s.mean_max_error_deg:>12.3f}"
                         f"{s.worst_max_error_deg:>13.3f}{num(s.peak_torque_nm, 0):>16}"
                         f"{f'{s.failed_runs}/{s.runs}':>8}  {s.status:<9}{' '.join(t.edges) or '—'}")  # fmt: skip
        lines += ["", "validation: the same objective on the validation scenarios; the lower ships (a tie: default)"]
        lines.append(f"{'controller':<16}{'default':>11}{'tuned':>11}  ships")
        by = {(c.controller, c.candidate): c for c in self.candidates}
        for name, c in self.chosen.items():
            lines.append(f"{name:<16}{by[(name, 'default')].score.objective:>11.3f}"
                         f"{by[(name, 'tuned')].score.objective:>11.3f}  {c.candidate}")  # fmt: skip
        return "\n".join(lines)
