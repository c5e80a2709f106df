"""Does a change keep generation's behaviour? A fixed-seed run's fingerprint, and a comparison.

    python benchmarks/same_seed.py --out before.json       # on the old code
    python benchmarks/same_seed.py --out after.json        # on the new code
    python benchmarks/same_seed.py --compare before.json after.json

A fingerprint holds, for ``generate --task T --num-demos N --seed 0`` with each annotator
asked for, every attempt (kind, arm, source demo, scene seed, outcome, failure) and a
SHA-256 of each saved demo's actions and states. Timings are left out. Annotation ids hash
their creation time, so arms are numbered by first appearance instead.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import sys
import tempfile
from pathlib import Path
from typing import Any

import numpy as np
from provenance import commit_and_date

from demoforge.data.hdf5_layout import iter_demos
from demoforge.data.sources import record_expert_demos, write_source_dataset
from demoforge.generate.config import GenerateConfig
from demoforge.generate.loop import generate

RUNS = (("stack", "heuristic", 20), ("stack", "mimicgen", 20), ("stack", "oneactplay", 20))


def _digest(*arrays: np.ndarray) -> str:
    hasher = hashlib.sha256()
    for array in arrays:
        hasher.update(np.ascontiguousarray(array, dtype=np.float64).tobytes())
    return hasher.hexdigest()[:16]


def fingerprint(task: str, annotator: str, num_demos: int, work: Path) -> dict[str, Any]:
    """The attempts and saved demos of one fixed-seed run."""
    source = work / f"{task}-source.hdf5"
    if not source.exists():
        write_source_dataset(source, task, record_expert_demos(task, 1, 0), 0)
    out = work / f"{task}-{annotator}"
    generate(GenerateConfig(task=task, source=source, out=out, num_demos=num_demos,
                            annotator=annotator, seed=0))  # fmt: skip
    arms: dict[str, int] = {}
    attempts = []
    for line in (out / "journal.jsonl").read_text().splitlines():
        row = json.loads(line)
        arm = row["annotation_id"]
        attempts.append(
            {
                "attempt": row["attempt"],
                "kind": row["kind"],
                "arm": arms.setdefault(arm, len(arms)) if arm else None,
                "source_demo": row.get("extra", {}).get("source_demo"),
                "scene_seed": row["scene_seed"],
                "success": row["success"],
                "failure": row["failure"],
            }
        )
    demos = [
        _digest(d.actions, d.eef_poses, *[d.object_poses[k] for k in sorted(d.object_poses)])
        for d in iter_demos(out / "demos.hdf5")
    ]
    return {"attempts": attempts, "demos": demos}


def compare(before: dict[str, Any], after: dict[str, Any]) -> list[str]:
    """Every difference between two fingerprints, one line each."""
    problems = []
    for run in sorted(set(before["runs"]) | set(after["runs"])):
        a, b = before["runs"].get(run), after["runs"].get(run)
        if a is None or b is None:
            problems.append(f"{run}: only in {'after' if a is None else 'before'}")
            continue
        for key in ("attempts", "demos"):
            if len(a[key]) != len(b[key]):
                problems.append(f"{run}: {len(a[key])} {key} before, {len(b[key])} after")
            for i, (x, y) in enumerate(zip(a[key], b[key], strict=False)):
                if x != y:
                    problems.append(f"{run}: {key}[{i}] before {x}, after {y}")
    return problems


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--out", type=Path, help="write this code's fingerprint here")
    parser.add_argument("--compare", type=Path, nargs=2, metavar=("BEFORE", "AFTER"))
    parser.add_argument(
        "--runs",
        nargs="+",
        metavar="TASK:ANNOTATOR:N",
        help="the runs to fingerprint (default: stack with each annotator, 20 demos)",
    )
    args = parser.parse_args()
    if args.compare:
        before, after = (json.loads(p.read_text()) for p in args.compare)
        problems = compare(before, after)
        print(f"before: {before['made_by']}\nafter:  {after['made_by']}")
        print("\n".join(problems) or "same attempts, outcomes and saved demos in every run")
        sys.exit(1 if problems else 0)
    if args.out is None:
        parser.error("give --out FILE or --compare BEFORE AFTER")
    asked = [(t, a, int(n)) for t, a, n in (r.split(":") for r in args.runs)] if args.runs else RUNS
    with tempfile.TemporaryDirectory() as work:
        runs = {
            f"{task} {annotator} {n}": fingerprint(task, annotator, n, Path(work))
            for task, annotator, n in asked
        }
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps({"made_by": commit_and_date(), "runs": runs}, indent=1))
    counts = (f"{name}: {len(run['attempts'])} attempts" for name, run in runs.items())
    print(f"{args.out}: {', '.join(counts)}")


if __name__ == "__main__":
    main()
