"""Generation with the plan validator: refused plans move nothing and count as failures."""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

from demoforge.generate.config import GenerateConfig
from demoforge.generate.loop import generate
from demoforge.retarget.validate import ValidateMode


def _generate(
    source: Path, out: Path, mode: ValidateMode
) -> tuple[dict[str, Any], list[dict[str, Any]]]:
    """Stack from MimicGen's plans (some of which drag a block into the other): stats, journal."""
    config = GenerateConfig(task="stack", source=source, out=out, num_demos=4,
                            annotator="mimicgen", seed=1, validate_plans=mode)  # fmt: skip
    stats = generate(config).stats
    return stats, [json.loads(line) for line in (out / "journal.jsonl").open()]


def test_refused_plans_are_failed_attempts_that_never_roll_out(
    source_file: Callable[[str, int], Path], tmp_path: Path
) -> None:
    stats, journal = _generate(source_file("stack", 0), tmp_path / "run", ValidateMode.REJECT)
    refused = [r for r in journal if str(r["failure"]).startswith("invalid_plan")]
    assert stats["successes"] == 4 and stats["invalid_plans"] == len(refused) > 0
    assert stats["failures"]["invalid_plan"] == len(refused)
    for record in refused:
        assert record["shard"] is None and record["extra"]["validation"]


def test_warn_rolls_a_faulty_plan_out_and_journals_why(
    source_file: Callable[[str, int], Path], tmp_path: Path
) -> None:
    stats, journal = _generate(source_file("stack", 0), tmp_path / "run", ValidateMode.WARN)
    assert stats["invalid_plans"] == 0
    assert any(r["extra"].get("validation") for r in journal)
