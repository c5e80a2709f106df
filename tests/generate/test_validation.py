"""Generation with the plan validator: refused plans move nothing and count as failures."""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path

from demoforge.generate.config import GenerateConfig
from demoforge.generate.loop import generate
from demoforge.retarget.validate import ValidateMode


def _journal(run: Path) -> list[dict[str, object]]:
    return [json.loads(line) for line in (run / "journal.jsonl").open()]


def test_refused_plans_are_failed_attempts_that_never_roll_out(
    source_file: Callable[[str, int], Path], tmp_path: Path
) -> None:
    config = GenerateConfig(task="stack", source=source_file("stack", 0), out=tmp_path / "run",
                            num_demos=4, annotator="mimicgen", seed=1,
                            validate_plans=ValidateMode.REJECT)  # fmt: skip
    stats = generate(config).stats
    refused = [
        r for r in _journal(tmp_path / "run") if str(r["failure"]).startswith("invalid_plan")
    ]
    assert stats["successes"] == 4 and stats["invalid_plans"] == len(refused) > 0
    assert stats["failures"]["invalid_plan"] == len(refused)
    for record in refused:
        assert record["shard"] is None and record["extra"]["validation"]  # type: ignore[index]


def test_warn_rolls_a_faulty_plan_out_and_journals_why(
    source_file: Callable[[str, int], Path], tmp_path: Path
) -> None:
    config = GenerateConfig(task="stack", source=source_file("stack", 0), out=tmp_path / "run",
                            num_demos=4, annotator="mimicgen", seed=1,
                            validate_plans=ValidateMode.WARN)  # fmt: skip
    stats = generate(config).stats
    journal = _journal(tmp_path / "run")
    assert stats["invalid_plans"] == 0
    assert any(r["extra"].get("validation") for r in journal)  # type: ignore[attr-defined]
