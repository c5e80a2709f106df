"""What makes a policy learn from generated data: an ablation of the IL recipe.

    python benchmarks/il_ablation.py                    # screen: one seed per variant
    python benchmarks/il_ablation.py --seeds 0,1,2 --variants default,act-baseline

On ``stack`` at 100 demos (the first 100 of the IL study's stack run, remade from its
command by ``il_benchmark.ensure_run`` when missing), each variant changes one factor of
``demoforge train``'s default recipe, is trained with a training seed, and is evaluated as
the IL agent alone for 50 episodes. Evaluation trials use seeds ``100 + training seed``,
apart from the study's reported seeds (0-2), so the recipe is not chosen on the scenes the
study reports. ``act-baseline`` is the recipe before this ablation (ACT, absolute goals,
8000 steps of 64, idle steps kept).

Each (variant, seed) writes one JSON record to ``--results`` and is skipped when it is
there, so an interrupted ablation continues where it stopped; cells are locked while a
process makes them, so one process per free core shares the work. The table goes to
``benchmarks/results/il-ablation.md`` from whatever records exist.
"""

from __future__ import annotations

import argparse
import os
import shlex
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from il_benchmark import Study, _cached, _claim, _log, _names, _numbers, _save, ensure_run

from demoforge.policy.evaluate import AgentKind, EvaluateConfig, evaluate
from demoforge.policy.families import policy_family
from demoforge.policy.temporal import TemporalConfig
from demoforge.policy.training import TrainConfig, train_policy

TASK, SIZE, EPISODES, EVAL_SEED_OFFSET = "stack", 100, 50, 100


@dataclass(frozen=True)
class Variant:
    """One change to the default recipe: a factor, and what it sets."""

    factor: str
    what: str
    family: str = "mlp"
    policy: dict[str, Any] = field(default_factory=dict)  # the family's config fields
    train: dict[str, Any] = field(default_factory=dict)  # TrainConfig fields
    temporal: dict[str, Any] = field(default_factory=dict)  # TemporalConfig fields


VARIANTS: dict[str, Variant] = {
    "default": Variant("recipe", "the default: mlp, relative goals, object offsets, no idle"),
    "act-baseline": Variant(
        "family",
        "the recipe before: ACT, absolute goals, 8000 steps of 64, idle steps kept",
        "act",
        {},
        {"steps": 8000, "batch_size": 64, "keep_idle": True},
    ),
    "act-recipe": Variant(
        "family",
        "ACT with the default's data: relative goals, offsets, no idle, 8000 steps of 64",
        "act",
        {"action_frame": "relative", "object_offsets": True},
        {"steps": 8000, "batch_size": 64},
    ),
    "act-kl1": Variant(
        "KL",
        "as act-recipe, KL weight 1 (ACT: 10)",
        "act",
        {"action_frame": "relative", "object_offsets": True, "kl_weight": 1.0},
        {"steps": 8000, "batch_size": 64},
    ),
    "keep-idle": Variant("idle steps", "idle steps kept", train={"keep_idle": True}),
    "absolute": Variant("action frame", "absolute goals", policy={"action_frame": "absolute"}),
    "no-offsets": Variant(
        "observation", "no object offsets in the state", policy={"object_offsets": False}
    ),
    "offsets-only": Variant(
        "observation",
        "object offsets but no object world positions",
        policy={"object_world_positions": False},
    ),  # fmt: skip
    "epochs-100": Variant("training length", "100 epochs (default 300)", train={"epochs": 100}),
    "epochs-1000": Variant("training length", "1000 epochs", train={"epochs": 1000}),
    "eef-shift-5mm": Variant(
        "corrective augmentation",
        "observed EE shifted by N(0, 5 mm), goals kept",
        train={"eef_shift": 0.005},
    ),  # fmt: skip
    "eef-shift-10mm": Variant(
        "corrective augmentation",
        "observed EE shifted by N(0, 10 mm), goals kept",
        train={"eef_shift": 0.01},
    ),  # fmt: skip
    "chunk-1": Variant("chunk", "chunk of 1 (no chunking)", policy={"chunk_size": 1}),
    "chunk-20": Variant("chunk", "chunk of 20 (default 10)", policy={"chunk_size": 20}),
    "temporal-none": Variant(
        "temporal ensembling", "none: the newest chunk's first action", temporal={"kind": "none"}
    ),
    "temporal-exp": Variant(
        "temporal ensembling",
        "ACT's exponential (default: adaptive)",
        temporal={"kind": "exponential"},
    ),  # fmt: skip
    "obs-noise": Variant(
        "observation noise",
        "Gaussian noise of std 0.1 on the normalised states",
        train={"obs_noise": 0.1},
    ),  # fmt: skip
    "width-512": Variant("width", "hidden width 512 (default 256)", policy={"hidden": 512}),
    "depth-6": Variant("width", "6 residual blocks (default 3)", policy={"n_blocks": 6}),
    "batch-64": Variant("batch", "batch 64 (default 256)", train={"batch_size": 64}),
    "lr-constant": Variant(
        "lr schedule",
        "constant learning rate (default: cosine)",
        train={"lr_schedule": "constant"},
    ),  # fmt: skip
    "dropout": Variant("regularisation", "dropout 0.1 (default 0)", policy={"dropout": 0.1}),
}


def _train_config(variant: Variant, data: Path, out: Path, seed: int) -> TrainConfig:
    policy = policy_family(variant.family).config(**variant.policy)
    return TrainConfig(
        data=data, out=out, num_demos=SIZE, seed=seed, policy=policy, force=True, **variant.train
    )


def ensure_cell(name: str, seed: int, data: Path, results: Path, work: Path) -> dict[str, Any]:
    """Train and evaluate one variant with one training seed (or read its record)."""
    path = results / f"{name}-seed{seed}.json"
    if (record := _cached(path)) is not None:
        return record
    variant = VARIANTS[name]
    # a variant of evaluation only reuses the default's policy of the same seed
    trained_as = name if (variant.policy or variant.train or variant.family != "mlp") else None
    out = work / f"{trained_as or 'default'}-seed{seed}"
    config = _train_config(VARIANTS[trained_as or "default"], data, out, seed)
    if trained_as is None and (out / "policy.pt").exists():
        training = _cached(results / f"default-seed{seed}.json") or {}
        train_record = training.get("train", {})
    else:
        _log(f"training {name}, seed {seed}")
        result = train_policy(config)
        train_record = {
            "seconds": result.seconds,
            "samples_per_s": result.samples_per_s,
            "epochs": result.epochs,
            "frames": result.n_frames,
            "final_loss": result.curve[-1].loss,
        }
    _log(f"evaluating {name}, seed {seed}")
    start = time.perf_counter()
    report = evaluate(
        EvaluateConfig(
            task=TASK, agent=AgentKind.IL, episodes=EPISODES,
            seeds=(EVAL_SEED_OFFSET + seed,), policy=out,
            temporal=TemporalConfig(**variant.temporal),
        )
    )  # fmt: skip
    return _save(
        path,
        {
            "variant": name,
            "seed": seed,
            "train": train_record,
            "success_rate": report.success_rates[0],
            "eval_seconds": time.perf_counter() - start,
        },
    )


def markdown(results: Path, command: str) -> str:
    """The ablation table from every record in ``results``."""
    lines = [
        "# IL ablation: stack, 100 demos",
        "",
        f"Command: `{command}` (the table is written from every record in "
        f"`{results.as_posix()}`).  ",
        f"Per trial: a policy trained with one seed, evaluated as the IL agent alone for "
        f"{EPISODES} episodes on evaluation seed 100 + training seed (the study reports seeds "
        "0-2). Each variant changes one factor of the default recipe. Success [%]: the "
        "trials' mean ± std, and each trial's in brackets. Training time as measured, one "
        "CPU thread, often beside another job on the second core.",
        "",
        "| variant | factor | what changes | trials | IL success | train min | samples/s |",
        "|---|---|---|---:|---:|---:|---:|",
    ]
    for name, variant in VARIANTS.items():
        records = [r for r in map(_cached, sorted(results.glob(f"{name}-seed*.json"))) if r]
        if not records:
            continue
        rates = [100 * r["success_rate"] for r in records]
        trials = ", ".join(f"{x:.0f}" for x in rates)
        trained = [r["train"] for r in records if r["train"]]
        minutes = f"{np.mean([t['seconds'] for t in trained]) / 60:.1f}" if trained else "-"
        speed = f"{np.mean([t['samples_per_s'] for t in trained]):.0f}" if trained else "-"
        lines.append(
            f"| {name} | {variant.factor} | {variant.what} | {len(records)} | "
            f"{np.mean(rates):.1f} ± {np.std(rates):.1f} ({trials}) | {minutes} | {speed} |"
        )
    return "\n".join(lines) + "\n"


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--variants", type=_names, help="comma-separated (default: all)")
    parser.add_argument("--seeds", type=_numbers, default=(0,), help="training seeds")
    parser.add_argument("--results", type=Path, default=Path("benchmarks/results/il-ablation"))
    parser.add_argument("--study", type=Path, default=Path("benchmarks/results/il-study"))
    parser.add_argument("--work", type=Path, default=Path("runs/il-benchmark"))
    parser.add_argument("--out", type=Path, default=Path("benchmarks/results/il-ablation.md"))
    parser.add_argument("--nice", action="store_true", help="run at the lowest CPU priority")
    args = parser.parse_args()
    if args.nice:
        os.nice(19)
    names = args.variants or tuple(VARIANTS)
    if unknown := sorted(set(names) - set(VARIANTS)):
        raise SystemExit(f"unknown --variants {unknown}; known: {', '.join(VARIANTS)}")
    study = Study((TASK,), (SIZE,), (0,), EPISODES, None, None, args.study, args.work, False)
    run = ensure_run(TASK, study)
    work = args.work / "ablation"
    # the default first: the evaluation-only variants reuse its policies
    for name in sorted(names, key=lambda n: n != "default"):
        for seed in args.seeds:
            with _claim(f"ablation-{name}-seed{seed}", study) as held:
                if held:
                    ensure_cell(name, seed, run / "demos.hdf5", args.results, work)
                else:
                    _log(f"skipping {name} seed {seed}: another process is making it")
    command = shlex.join(["python", "benchmarks/il_ablation.py", *sys.argv[1:]])
    text = markdown(args.results, command)
    args.out.write_text(text)
    print(text)


if __name__ == "__main__":
    main()
