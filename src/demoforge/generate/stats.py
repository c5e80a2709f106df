"""Run statistics, computed from the journal alone (so a resumed run reports them right)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from demoforge.annotate.registry import JobKind
from demoforge.generate.bandit import BanditState
from demoforge.generate.store import AttemptRecord


def _rate(successes: int, attempts: int) -> float | None:
    return successes / attempts if attempts else None


def per_annotation(records: Sequence[AttemptRecord]) -> dict[str, dict[str, Any]]:
    """Attempts and successes of every annotation (first try included)."""
    table: dict[str, dict[str, Any]] = {}
    for r in records:
        row = table.setdefault(
            r.annotation_id, {"attempts": 0, "successes": 0, "first_try_success": None}
        )
        row["attempts"] += 1
        row["successes"] += int(r.success)
        if r.kind == JobKind.NEW:
            row["first_try_success"] = r.success
    for row in table.values():
        row["success_rate"] = _rate(row["successes"], row["attempts"])
    return table


def llm_totals(records: Sequence[AttemptRecord]) -> dict[str, float]:
    """LLM calls, tokens, cost and time summed over every attempt (F and G)."""
    totals: dict[str, float] = {}
    for r in records:
        for key, value in r.extra.get("llm", {}).items():
            totals[key] = totals.get(key, 0) + value
    return totals


def failure_counts(records: Sequence[AttemptRecord]) -> dict[str, int]:
    """Failed attempts by cause: annotation, planning (e.g. an invalid LLM answer), rollout."""
    counts: dict[str, int] = {}
    for r in records:
        if not r.success and r.failure:
            cause = r.failure.split(":", 1)[0] if ":" in r.failure else "rollout"
            counts[cause] = counts.get(cause, 0) + 1
    return counts


def run_stats(
    records: Sequence[AttemptRecord],
    arms: Sequence[str],
    state: BanditState,
    wall_s: float,
    coordinator_s: float,
    workers: int,
    startup_s: float = 0.0,
) -> dict[str, Any]:
    """``stats.json``: totals, the paper's three success rates, per-annotation counts, times.

    ``attempts`` and the rates count rollouts: a new annotation the annotator could not make
    ran none, so it is counted in ``annotation_failures`` (and ``failures``) alone.
    ``first_try`` is the paper's "No RL" column (first tries of new annotations);
    ``best_annotation`` is the arm with the highest posterior mean. Times are seconds:
    ``simulation``, ``planning`` and ``llm`` summed over workers; ``coordinator`` is the
    loop's own work outside waiting for workers (deciding, saving). The engine's overhead
    is the share of the workers' time (``workers * wall``) spent on anything but env
    stepping and LLM calls: planning, waiting for the coordinator, passing results, idling
    at the end of the run. ``startup`` (checking the sources, starting the workers) is not
    part of ``wall``.
    """
    rollouts = [r for r in records if r.rolled_out]  # the rates count rollouts only
    successes = sum(r.success for r in rollouts)
    firsts = [r for r in rollouts if r.kind == JobKind.NEW]
    table = per_annotation(rollouts)
    best: dict[str, Any] | None = None
    if arms:
        means = state.posterior_means()
        best_id = arms[int(means.argmax())]
        best = {"annotation_id": best_id, "posterior_mean": float(means.max()), **table[best_id]}
    # times over every attempt: an annotation that could not be made still spent LLM seconds
    sim = sum(r.sim_s for r in records)
    plan = sum(r.plan_s for r in records)
    llm = sum(r.llm_s for r in records)
    return {
        "attempts": len(rollouts),
        "annotation_failures": len(records) - len(rollouts),
        "successes": successes,
        "success_rate": _rate(successes, len(rollouts)),
        "first_try": {
            "attempts": len(firsts),
            "successes": sum(r.success for r in firsts),
            "success_rate": _rate(sum(r.success for r in firsts), len(firsts)),
        },
        "best_annotation": best,
        "arms": list(arms),
        "per_annotation": table,
        "bandit_state": state.to_dict(),
        "time_s": {
            "wall": wall_s,
            "simulation": sim,
            "planning": plan,
            "llm": llm,
            "coordinator": coordinator_s,
            "startup": startup_s,
        },
        "engine_overhead_fraction": 1.0 - (sim + llm) / (workers * wall_s) if wall_s else None,
        "successes_per_minute": successes / wall_s * 60.0 if wall_s else None,
        "failures": failure_counts(records),
        "llm": llm_totals(records),
    }
