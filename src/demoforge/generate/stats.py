"""Run statistics, computed from the journal alone (so a resumed run reports them right)."""

from __future__ import annotations

from collections import Counter
from collections.abc import Sequence
from typing import Any

from demoforge.annotate.registry import JobKind
from demoforge.generate.bandit import BanditState, CostModel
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


def _spent(record: AttemptRecord, key: str, field: str) -> float:
    return float(record.extra.get(key, {}).get(field, 0.0) or 0.0)


def cost_model(
    records: Sequence[AttemptRecord], hour_price_usd: float, rollout_s: float | None = None
) -> CostModel | None:
    """The run's prices, measured from its journal (``None`` before its first rollout).

    A rollout's own time is ``rollout_s`` when given (e.g. an operator's minutes on a
    robot), else the mean env and planning time of the rollouts so far (a plan the validator
    refused moved nothing: it is not one); G's LLM latency and
    tokens per rollout come on top. An annotation costs F's latency and tokens over every
    new-annotation attempt (the ones the annotator could not make included) per annotation
    that reached a rollout; an annotator without an LLM costs nothing.
    """
    rolled = [r for r in records if r.ran]
    if not rolled:
        return None
    news = [r for r in records if r.kind == JobKind.NEW]
    made = max(1, sum(r.rolled_out for r in news))
    g_s = sum(r.llm_s - _spent(r, "annotation_llm", "seconds") for r in rolled)
    g_usd = sum(
        _spent(r, "llm", "cost_usd") - _spent(r, "annotation_llm", "cost_usd") for r in rolled
    )
    own = sum(r.sim_s + r.plan_s for r in rolled) / len(rolled)
    return CostModel(
        rollout_s=rollout_s if rollout_s is not None else max(own, 1e-6),
        annotation_s=sum(_spent(r, "annotation_llm", "seconds") for r in news) / made,
        annotation_usd=sum(_spent(r, "annotation_llm", "cost_usd") for r in news) / made,
        rollout_llm_s=max(0.0, g_s / len(rolled)),
        rollout_usd=max(0.0, g_usd / len(rolled)),
        hour_price_usd=hour_price_usd,
    )


def cost_summary(
    records: Sequence[AttemptRecord], model: CostModel | None, rule: str
) -> dict[str, Any]:
    """``stats.json``'s ``cost``: the run's cost per success in USD, rollouts against LLM.

    Rollouts: their own time at the hour price. LLM: every call's tokens at the model's
    list price, plus its latency at the hour price (the rollouts wait for it).
    """
    successes = sum(r.success for r in records)
    summary: dict[str, Any] = {"rule": rule, "hour_price_usd": None, "per_success_usd": None}
    if model is None:
        return summary
    rollout_usd = model.usd(model.rollout_s * sum(r.ran for r in records))
    llm_usd = llm_totals(records).get("cost_usd", 0.0) + model.usd(sum(r.llm_s for r in records))
    summary.update(
        hour_price_usd=model.hour_price_usd,
        rollout_s=model.rollout_s,
        annotation_cost_rollouts=model.annotation_cost,
        total_usd={"rollouts": rollout_usd, "llm": llm_usd, "total": rollout_usd + llm_usd},
        per_success_usd={
            "rollouts": rollout_usd / successes,
            "llm": llm_usd / successes,
            "total": (rollout_usd + llm_usd) / successes,
        }
        if successes
        else None,
    )
    return summary


def failure_counts(records: Sequence[AttemptRecord]) -> dict[str, int]:
    """Failed attempts by cause: annotation, planning (e.g. an invalid LLM answer), rollout."""
    counts: dict[str, int] = {}
    for r in records:
        if not r.success and r.failure:
            cause = r.failure.split(":", 1)[0] if ":" in r.failure else "rollout"
            counts[cause] = counts.get(cause, 0) + 1
    return counts


def unmet_counts(records: Sequence[AttemptRecord]) -> dict[str, int]:
    """Failed rollouts by each success criterion they left unmet (one may leave several)."""
    counts: Counter[str] = Counter()
    for r in records:
        counts.update(r.extra.get("unmet", ()))
    return dict(counts.most_common())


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

    ``attempts`` and the rates count tries: a new annotation the annotator could not make
    ran none, so it is counted in ``annotation_failures`` (and ``failures``) alone; a plan
    the validator refused (``invalid_plans``) is a failed try that moved nothing.
    ``first_try`` is the paper's "No RL" column (first tries of new annotations);
    ``best_annotation`` is the arm with the highest posterior mean; ``unmet_criteria``
    counts the failed rollouts by each success criterion left unmet. Times are seconds:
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
        "invalid_plans": sum(r.refused for r in rollouts),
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
        "unmet_criteria": unmet_counts(records),
        "llm": llm_totals(records),
    }
