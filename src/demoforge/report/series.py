"""The series a run report plots, computed from the journal and ``stats.json``; pure.

Attempts are counted from 1 in journal order (``attempt`` index + 1 once sorted), so a
marker at ``x = 5`` is the fifth rollout of the run. Posteriors are the bandit's
(paper §III-D): arm ``i`` is ``Beta(s_i + 1, f_i + 1)``.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from scipy.stats import beta as beta_distribution

from demoforge.annotate.registry import JobKind
from demoforge.generate.store import AttemptRecord

CREDIBLE_MASS = 0.9  # the central posterior interval drawn around each mean
TIME_PARTS = (("simulation", "simulation"), ("planning", "planning"), ("llm", "LLM"))


@dataclass(frozen=True)
class CumulativeSeries:
    """Successes after each attempt: ``successes[i]`` after ``attempts[i]`` rollouts."""

    attempts: tuple[int, ...]
    successes: tuple[int, ...]

    @property
    def success_rate(self) -> float | None:
        """Successes over attempts at the end of the run; ``None`` for an empty run."""
        return self.successes[-1] / self.attempts[-1] if self.attempts else None


@dataclass(frozen=True)
class AnnotationMarker:
    """The first try of a new annotation: at which attempt, which one, and whether it was kept."""

    attempt: int
    annotation_id: str
    kept: bool


@dataclass(frozen=True)
class ArmPosterior:
    """One annotation's record and its Beta posterior ``Beta(alpha, beta)``.

    ``is_arm`` says whether the bandit kept it (a new annotation becomes an arm only if its
    first rollout succeeds; in a run without a bandit every annotation counts as kept).
    """

    annotation_id: str
    attempts: int
    successes: int
    failures: int
    alpha: float
    beta: float
    is_arm: bool

    @property
    def mean(self) -> float:
        """Posterior mean ``alpha / (alpha + beta)``."""
        return self.alpha / (self.alpha + self.beta)

    @property
    def success_rate(self) -> float | None:
        """Observed successes over attempts; ``None`` when never tried."""
        return self.successes / self.attempts if self.attempts else None

    @property
    def interval(self) -> tuple[float, float]:
        """The central ``CREDIBLE_MASS`` posterior interval."""
        tail = (1.0 - CREDIBLE_MASS) / 2.0
        low, high = beta_distribution.ppf([tail, 1.0 - tail], self.alpha, self.beta)
        return float(low), float(high)


@dataclass(frozen=True)
class AttemptTimes:
    """Per-attempt seconds in each part (same order as ``parts`` of :class:`TimeSplit`)."""

    attempts: tuple[int, ...]
    seconds: tuple[tuple[float, ...], ...]  # (parts, attempts)


@dataclass(frozen=True)
class TimeSplit:
    """Where the wall time went: ``(label, seconds)`` per part, and the run's wall time.

    Worker parts (simulation, planning, LLM) are summed over workers, so with several
    workers they can add up to more than ``wall_s``.
    """

    parts: tuple[tuple[str, float], ...]
    wall_s: float | None
    per_attempt: AttemptTimes


def ordered(records: Sequence[AttemptRecord]) -> list[AttemptRecord]:
    """The records in attempt order."""
    return sorted(records, key=lambda r: r.attempt)


def cumulative_successes(records: Sequence[AttemptRecord]) -> CumulativeSeries:
    """Cumulative successes against the number of attempts so far."""
    attempts, successes, total = [], [], 0
    for count, record in enumerate(ordered(records), start=1):
        total += int(record.success)
        attempts.append(count)
        successes.append(total)
    return CumulativeSeries(tuple(attempts), tuple(successes))


def new_annotation_markers(records: Sequence[AttemptRecord]) -> tuple[AnnotationMarker, ...]:
    """Where the run tried a new annotation (``kind == "new"``), in attempt order."""
    return tuple(
        AnnotationMarker(count, record.annotation_id, bool(record.success))
        for count, record in enumerate(ordered(records), start=1)
        if record.kind == JobKind.NEW
    )


def _journal_counts(records: Sequence[AttemptRecord]) -> dict[str, tuple[int, int]]:
    """``{annotation_id: (attempts, successes)}`` in order of first appearance."""
    counts: dict[str, tuple[int, int]] = {}
    for record in ordered(records):
        if not record.annotation_id:
            continue  # an annotation that was never made (e.g. the LLM gave no usable answer)
        attempts, successes = counts.get(record.annotation_id, (0, 0))
        counts[record.annotation_id] = (attempts + 1, successes + int(record.success))
    return counts


def arm_posteriors(
    records: Sequence[AttemptRecord], stats: Mapping[str, Any] | None = None
) -> tuple[ArmPosterior, ...]:
    """Every annotation tried, with its Beta posterior, in order of first use.

    Arms take their counts from ``stats["bandit_state"]`` (aligned with ``stats["arms"]``)
    when the stats hold them; annotations the bandit did not keep, and runs without a
    bandit (the baselines), are counted from the journal.
    """
    counts = _journal_counts(records)
    bandit: dict[str, tuple[int, int]] = {}
    state = (stats or {}).get("bandit_state") or {}
    arms = (stats or {}).get("arms") or []
    if state and len(arms) == len(state.get("successes", ())) == len(state.get("failures", ())):
        bandit = {
            str(a): (int(s), int(f))
            for a, s, f in zip(arms, state["successes"], state["failures"], strict=True)
        }
    rows = []
    for annotation_id in dict.fromkeys([*counts, *bandit]):
        attempts, successes = counts.get(annotation_id, (0, 0))
        s, f = bandit.get(annotation_id, (successes, attempts - successes))
        rows.append(
            ArmPosterior(
                annotation_id=annotation_id,
                attempts=attempts,
                successes=successes,
                failures=attempts - successes,
                alpha=s + 1.0,
                beta=f + 1.0,
                is_arm=annotation_id in bandit if bandit else True,
            )
        )
    return tuple(rows)


def time_split(
    records: Sequence[AttemptRecord], stats: Mapping[str, Any] | None = None
) -> TimeSplit:
    """Seconds in simulation, planning, LLM calls and the coordinator, and the wall time.

    Totals come from ``stats["time_s"]`` when present, else from the journal's per-attempt
    times (which have no coordinator or wall time).
    """
    runs = ordered(records)
    per_attempt = AttemptTimes(
        attempts=tuple(range(1, len(runs) + 1)),
        seconds=(
            tuple(r.sim_s for r in runs),
            tuple(r.plan_s for r in runs),
            tuple(r.llm_s for r in runs),
        ),
    )
    journal = dict(zip((key for key, _ in TIME_PARTS), map(sum, per_attempt.seconds), strict=True))
    times = (stats or {}).get("time_s") or {}
    parts = [(label, float(times.get(key, journal[key]))) for key, label in TIME_PARTS]
    if "coordinator" in times:
        parts.append(("coordinator", float(times["coordinator"])))
    wall = times.get("wall")
    return TimeSplit(tuple(parts), float(wall) if wall is not None else None, per_attempt)
