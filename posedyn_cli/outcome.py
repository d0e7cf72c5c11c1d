"""How a run ended: one outcome from a closed set, decided by :func:`decide_outcome` only.

The outcomes are mutually exclusive:

``completed``
    The task was done: the run ended at the demo's end point (within ``[metrics]
    completion_tolerance``, as :func:`posedyn_cli.metrics.compute_run_metrics` measures
    ``end_reached``), it traversed at least ``completion_coverage`` of the demo path in
    contact (``coverage``) and it lasted at least ``completion_min_duration``. A 0 s run, a
    run that arrives without having followed the path (a press at one spot, a start next to
    the end) or one that skipped most of it (a time-driven planner held by the operator) is
    not completed.
``incomplete``
    The run ended without a safety stop but the task was not done: it ran to its time limit,
    its planner finished, or it reached the end point without the coverage or the duration;
    the reason says which.
``aborted``
    A safety stop (contact force over the sensor range, a stall, a joint limit, a
    non-finite command) ended it; the reason is the stop's.
``refused``
    The run never started: ``reproduce`` refused its inputs (a one-line error, exit 1 or 2).
    Such a run writes no run directory, so no ``metrics.json`` ever holds it; the name is
    here so that the set is closed.

Besides the outcome, a run whose scenario scripts a perturbation (an operator's grab) that
never happened, because the run ended first, is flagged ``perturbation_missed``: its
figures say nothing about the scenario, and ``compare`` leaves it out of its row's means
(``unusable_reason``), as it does a run shorter than ``completion_min_duration``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from posedyn_cli.metrics import MetricSettings

COMPLETED = "completed"
INCOMPLETE = "incomplete"
ABORTED = "aborted"
REFUSED = "refused"
#: The closed set of outcomes.
OUTCOMES = (COMPLETED, INCOMPLETE, ABORTED, REFUSED)


@dataclass(frozen=True)
class Outcome:
    """The outcome of one run.

    Attributes
    ----------
    kind : str
        One of :data:`OUTCOMES`.
    reason : str
        One line: why this outcome (the failing conditions of an incomplete run, the stop of
        an aborted one), with a missed perturbation appended.
    perturbation_missed : bool or None
        Whether a scripted perturbation never happened (None: the scenario scripts none).
    unusable_reason : str or None
        Why the run's figures mean nothing for its planner × scenario row (a run too short
        to measure anything, a missed perturbation); None for a usable run. Aborted runs are
        counted apart by ``compare`` already and get None.
    """

    kind: str
    reason: str
    perturbation_missed: bool | None = None
    unusable_reason: str | None = None

    def __post_init__(self) -> None:
        if self.kind not in OUTCOMES:
            raise ValueError(f"outcome must be one of {', '.join(OUTCOMES)}, got {self.kind!r}")

    @property
    def completed(self) -> bool:
        """Whether the task was done."""
        return self.kind == COMPLETED

    @property
    def aborted(self) -> bool:
        """Whether a safety stop ended the run."""
        return self.kind == ABORTED

    def as_metrics(self) -> dict[str, Any]:
        """The ``metrics.json`` keys: ``outcome``, ``outcome_reason``, ``completed`` and
        ``aborted`` (derived, never both true), ``perturbation_missed``, ``unusable_reason``."""
        return {
            "outcome": self.kind,
            "outcome_reason": self.reason,
            "completed": self.completed,
            "aborted": self.aborted,
            "perturbation_missed": self.perturbation_missed,
            "unusable_reason": self.unusable_reason,
        }


def _number(metrics: Mapping[str, Any], key: str) -> float:
    v = metrics.get(key)
    return float(v) if isinstance(v, int | float) and not isinstance(v, bool) else math.nan


def decide_outcome(
    end_state: str,
    stop_reason: str | None,
    metrics: Mapping[str, Any],
    settings: MetricSettings | None = None,
    grab_times: Sequence[float] = (),
) -> Outcome:
    """Decide a run's outcome (the module docstring says what each means).

    Parameters
    ----------
    end_state : str
        The supervisor's terminal state: ``"done"``, ``"incomplete"`` or ``"aborted"``.
    stop_reason : str or None
        The reason the supervisor gave for that state (the safety stop's, the time limit's,
        "planner finished; …").
    metrics : mapping
        :func:`posedyn_cli.metrics.compute_run_metrics`'s result (``duration_s``,
        ``coverage``, ``end_reached``, ``final_distance_m`` and, when used,
        ``final_tangent_distance_m``).
    settings : MetricSettings, optional
        The thresholds (``completion_coverage``, ``completion_min_duration``,
        ``completion_tolerance``).
    grab_times : sequence of float
        Run times (s) of the scenario's scripted perturbations (operator grabs).

    Returns
    -------
    Outcome
    """
    st = settings or MetricSettings()
    duration = _number(metrics, "duration_s")
    grabs = sorted(float(g) for g in grab_times)
    missed = [g for g in grabs if not g <= duration]
    perturbation_missed = bool(missed) if grabs else None
    missed_text = ""
    if missed:
        missed_text = (
            f"the scenario's perturbation never happened: {len(missed)} of {len(grabs)} "
            f"scripted grab(s) after the run ended at {duration:.2f} s "
            f"(first at {missed[0]:.2f} s)"
        )
    short = not duration >= st.completion_min_duration
    short_text = (
        f"ended after {duration:.2f} s, under completion_min_duration "
        f"{st.completion_min_duration:g} s"
    )
    unusable = "; ".join(t for t, bad in ((short_text, short), (missed_text, bool(missed))) if bad)

    if end_state == ABORTED:
        reason = f"safety stop: {stop_reason or 'no reason recorded'}"
        if missed_text:
            reason += f"; {missed_text}"
        return Outcome(ABORTED, reason, perturbation_missed, None)

    coverage = _number(metrics, "coverage")
    distance = _number(metrics, "final_tangent_distance_m")
    if not math.isfinite(distance):
        distance = _number(metrics, "final_distance_m")
    failing = []
    if not bool(metrics.get("end_reached")):
        failing.append(
            f"end point not reached ({1000 * distance:.1f} mm from it, completion_tolerance "
            f"{1000 * st.completion_tolerance:g} mm)"
        )
    if not coverage >= st.completion_coverage:
        failing.append(
            f"{100 * coverage:.1f} % of the demo path traversed in contact, under "
            f"completion_coverage {100 * st.completion_coverage:g} %"
        )
    if short:
        failing.append(short_text)
    if failing:
        how = {"done": "ended within the supervisor's done distance", "incomplete": "stopped"}.get(
            end_state, f"ended {end_state}"
        )
        if end_state == INCOMPLETE and stop_reason:
            how = f"stopped ({stop_reason})"
        reason = f"{how}: " + "; ".join(failing)
        kind = INCOMPLETE
    else:
        reason = (
            f"end point reached ({1000 * distance:.1f} mm), {100 * coverage:.1f} % of the demo "
            f"path traversed in contact, {duration:.2f} s"
        )
        kind = COMPLETED
    if missed_text:
        reason += f"; {missed_text}"
    return Outcome(kind, reason, perturbation_missed, unusable or None)


def decide_plan_outcome(done: bool, n_steps: int, final_distance: float) -> Outcome:
    """The outcome of a ``plan`` rollout: ``completed`` only when the planner reported its
    goal reached after at least one move (a rollout of one step started at the end and
    traversed nothing), ``incomplete`` otherwise.

    Parameters
    ----------
    done : bool
        Whether the planner reported done (the rollout did not stop at ``--max-time``).
    n_steps : int
        Steps of the rollout.
    final_distance : float
        Distance of the last pose to the model's end point, m.
    """
    where = f"{1000 * final_distance:.2f} mm from the end point"
    if done and n_steps > 1:
        return Outcome(COMPLETED, f"reached the end after {n_steps} steps ({where})")
    if done:
        return Outcome(
            INCOMPLETE,
            f"done at its first step ({where}): the start is already at the end, nothing "
            "was planned",
        )
    return Outcome(INCOMPLETE, f"stopped at --max-time before the end ({where})")
