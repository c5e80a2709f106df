"""What makes a policy learn from generated data: an ablation of the IL recipe.

    python benchmarks/il_ablation.py                    # screen: one seed per variant
    python benchmarks/il_ablation.py --seeds 0,1,2 --variants default,act-baseline

On ``stack`` at 100 demos (the first 100 of the IL study's stack run, remade from its
command by ``il_benchmark.study_run`` when missing), each variant changes one or two
factors of ``demoforge train``'s default recipe, is trained with a training seed, and is
evaluated as the IL agent alone for 50 episodes. Evaluation trials use seeds ``100 +
training seed``, apart from the study's reported seeds (0-2), so the recipe is not chosen on
the scenes the study reports. ``act-baseline`` is the recipe before this ablation (ACT,
absolute goals, 8000 steps of 64, idle steps kept). The screen ran in three rounds: the
first from ``no-shift`` (chunks of 10, no shift; variants ``...-no-shift``), which found the
corrective EE shift; the second from ``chunk-10`` (with the shift; variants ``...-k10``),
which found chunks of 20 better; the third from the default, first with 300 epochs
(``epochs-300``), then with 100, which did as well at a third of the cost. The fourth
(``vision-...``) screens the vision policy's recipe, which sees the overview camera's images
(drawn once into ``WORK/stack/run-overview-SIZE/`` by ``demoforge render``) and the robot's
own state, no object poses: its training length, image features, resolution, shift and
chunks. The fifth (``vision-...`` too, on round 4's base, ``ROUND_4_VISION``) screens what
it learns from besides the actions: an auxiliary loss on the objects' positions, an encoder
pretrained on 10,000 scenes the simulator draws, keypoints at full length, another camera,
and the EE shift. ``vision-keypoints-pretrained`` became the default. The sixth
(``vision-presence-mlp-head``) adds what tells the blocks apart on stack-flipped, whose
order only the goal's colours show: each keypoint map's largest logit beside its (x, y), and a
position head with a hidden layer; it became the default (78 % here against 80; on
stack-flipped at 200 demos, il.md's first trial, 72 % where round 4's recipe made 6 % on the
same scenes, ``il-study-vision-round-4/``). A vision policy trains
at 0.6-2k samples/s against the state policy's 19k: a 100-demo
screen at 6000 steps is 13 to 15 minutes of training and one of evaluation, 30 epochs 3 to
12 minutes (keypoints the slowest); six variants about 1.5 hours of one core.

Each (variant, seed) writes one JSON record to ``--results`` and is skipped when it is
there, so an interrupted ablation continues where it stopped; cells are locked while a
process makes them, so one process per free core shares the work. The table goes to
``benchmarks/results/il-ablation.md`` from whatever records exist.
"""

from __future__ import annotations

import argparse
import os
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from study_cells import (
    Study,
    add_run_arguments,
    cached_record,
    claim,
    comma_separated,
    comma_separated_ints,
    log,
    save_record,
    study_run,
    training_config,
)

from demoforge.policy.evaluate import AgentKind, EvaluateConfig, evaluate
from demoforge.policy.families import policy_family
from demoforge.policy.temporal import TemporalConfig
from demoforge.policy.training import TrainConfig, train_policy

TASK, SIZE, EPISODES, EVAL_SEED_OFFSET = "stack", 100, 50, 100


@dataclass(frozen=True)
class Variant:
    """A recipe: a factor, what it changes from ``demoforge train``'s default, and the fields.

    ``evaluates``: a variant of evaluation only, run with that variant's policies.
    """

    factor: str
    what: str
    family: str = "mlp"
    policy: dict[str, Any] = field(default_factory=dict)  # the family's config fields
    train: dict[str, Any] = field(default_factory=dict)  # TrainConfig fields
    temporal: dict[str, Any] = field(default_factory=dict)  # TemporalConfig fields
    evaluates: str | None = None


K10 = {"chunk_size": 10}
"""Rounds 1 and 2 predicted chunks of 10; round 2 found 20 better."""
E300 = {"epochs": 300}
"""Rounds 1 and 2 trained for 300 epochs; round 3 found 100 as good."""
SHIFT_OFF = {"eef_shift": 0.0}
NO_SHIFT = {**E300, **SHIFT_OFF}
"""Round 1's base: chunks of 10, 300 epochs, without the corrective augmentation."""
ACT_STEPS = {"steps": 8000, "batch_size": 64}
E30 = {"epochs": 30}
"""Round 4 (vision) screens at 30 epochs: a vision policy trains 8 to 15x slower."""
KEYPOINTS = {"image_features": "keypoints"}
PRESENCE_MLP_HEAD = {"keypoint_presence": True, "position_head": "mlp"}
ROUND_4_VISION = (
    {"image_features": "flat", "object_position_loss": 0.0, "keypoint_presence": False,
     "position_head": "linear"},
    {"pretrain_scenes": 0},
)  # fmt: skip
"""The vision policy's recipe through round 4 (policy fields, training fields), the base of
every ``vision-...`` variant: round 5 made keypoints, pretraining and the position loss the
default (``vision-keypoints-pretrained``), round 6 keypoint presence and a position head with a
hidden layer (``vision-presence-mlp-head``)."""

VARIANTS: dict[str, Variant] = {
    "default": Variant(
        "recipe", "`demoforge train`'s default: mlp, chunks of 20, relative goals, object "
        "offsets, idle steps dropped, EE shift of 10 mm, 100 epochs",
    ),
    "act-baseline": Variant(
        "family", "the recipe before: ACT, absolute goals, 8000 steps of 64, idle steps kept, "
        "no shift", "act", {}, {**ACT_STEPS, **SHIFT_OFF, "keep_idle": True},
    ),
    "act-recipe": Variant(
        "family", "ACT with relative goals, offsets, no idle steps, 8000 steps of 64, no shift",
        "act", {"action_frame": "relative", "object_offsets": True}, {**ACT_STEPS, **SHIFT_OFF},
    ),
    "act-kl1": Variant(
        "KL", "as act-recipe, KL weight 1 (ACT: 10)", "act",
        {"action_frame": "relative", "object_offsets": True, "kl_weight": 1.0},
        {**ACT_STEPS, **SHIFT_OFF},
    ),
    # round 1: from no-shift
    "no-shift": Variant(
        "corrective augmentation", "round 1's base: chunks of 10, no EE shift", policy=K10,
        train=NO_SHIFT,
    ),
    "keep-idle-no-shift": Variant(
        "idle steps", "no-shift, idle steps kept", policy=K10,
        train={**NO_SHIFT, "keep_idle": True},
    ),
    "absolute-no-shift": Variant(
        "action frame", "no-shift, absolute goals", policy={**K10, "action_frame": "absolute"},
        train=NO_SHIFT,
    ),
    "no-offsets-no-shift": Variant(
        "observation", "no-shift, no object offsets", policy={**K10, "object_offsets": False},
        train=NO_SHIFT,
    ),
    "temporal-none-no-shift": Variant(
        "temporal ensembling", "no-shift; none: the newest chunk's first action",
        temporal={"kind": "none"}, evaluates="no-shift",
    ),
    "temporal-exp-no-shift": Variant(
        "temporal ensembling", "no-shift; ACT's exponential (default: adaptive)",
        temporal={"kind": "exponential"}, evaluates="no-shift",
    ),
    "obs-noise-no-shift": Variant(
        "observation noise", "no-shift; Gaussian noise of std 0.1 on the normalised states",
        policy=K10, train={**NO_SHIFT, "obs_noise": 0.1},
    ),
    # round 2: from chunk-10 (no-shift with the 10 mm shift)
    "chunk-10": Variant(
        "chunk", "round 2's base: chunks of 10 (default 20), 300 epochs", policy=K10, train=E300
    ),
    "eef-shift-5mm-k10": Variant(
        "corrective augmentation", "chunk-10, EE shift of 5 mm", policy=K10,
        train={**E300, "eef_shift": 0.005},
    ),
    "eef-shift-20mm-k10": Variant(
        "corrective augmentation", "chunk-10, EE shift of 20 mm", policy=K10,
        train={**E300, "eef_shift": 0.02},
    ),
    "keep-idle-k10": Variant(
        "idle steps", "chunk-10, idle steps kept", policy=K10,
        train={**E300, "keep_idle": True},
    ),
    "no-offsets-k10": Variant(
        "observation", "chunk-10, no object offsets", policy={**K10, "object_offsets": False},
        train=E300,
    ),
    "offsets-only-k10": Variant(
        "observation", "chunk-10, object offsets but no object world positions",
        policy={**K10, "object_world_positions": False}, train=E300,
    ),
    "absolute-k10": Variant(
        "action frame", "chunk-10, absolute goals", policy={**K10, "action_frame": "absolute"},
        train=E300,
    ),
    "chunk-1-k10": Variant(
        "chunk", "chunk-10 with chunks of 1 (no chunking)", policy={"chunk_size": 1},
        train=E300,
    ),
    "epochs-100-k10": Variant(
        "training length", "chunk-10, 100 epochs", policy=K10, train={"epochs": 100}
    ),
    "width-512-k10": Variant(
        "width", "chunk-10, hidden width 512 (default 256)", policy={**K10, "hidden": 512},
        train=E300,
    ),
    # round 3: from the default (first with 300 epochs, named epochs-300 since)
    "epochs-300": Variant(
        "training length", "300 epochs (default 100; round 3's first base)", train=E300
    ),
    "chunk-40": Variant("chunk", "chunks of 40", policy={"chunk_size": 40}),
    "temporal-exp": Variant(
        "temporal ensembling", "ACT's exponential (default: adaptive)",
        temporal={"kind": "exponential"}, evaluates="default",
    ),
    "absolute": Variant("action frame", "absolute goals", policy={"action_frame": "absolute"}),
    "offsets-only": Variant(
        "observation", "object offsets but no object world positions",
        policy={"object_world_positions": False},
    ),
    "lr-constant": Variant(
        "lr schedule", "constant learning rate (default: cosine)",
        train={"lr_schedule": "constant"},
    ),
    "batch-64": Variant("batch", "batch 64 (default 256)", train={"batch_size": 64}),
    "dropout": Variant("regularisation", "dropout 0.1 (default 0)", policy={"dropout": 0.1}),
    # round 4: the vision policy (camera images and the robot's own state, no object poses)
    "vision-flat-e30": Variant(
        "training length", "vision: 84 px overview, flattened map of 4 stride-2 convs, "
        "4 px shift, 30 epochs", "vision", {"image_features": "flat"}, E30,
    ),
    "vision-default": Variant(
        "recipe", "round 4's recipe (`demoforge train --policy vision`'s default until "
        "round 5): vision-flat-e30 for 6000 steps (112 epochs at 100 demos)", "vision",
    ),
    "vision-keypoints-e30": Variant(
        "image features", "vision-flat-e30 with 32 spatial-softmax keypoints of a 21 x 21 map",
        "vision", KEYPOINTS, E30,
    ),
    "vision-64px": Variant(
        "resolution", "vision-default at 64 px", "vision", {"image_size": 64},
    ),
    "vision-no-shift": Variant(
        "image augmentation", "vision-default without the random shift", "vision",
        train={"image_shift": 0},
    ),
    "vision-chunk-10": Variant(
        "chunk", "vision-default with chunks of 10", "vision", K10,
    ),
    "vision-shift-8": Variant(
        "image augmentation", "vision-default with shifts of up to 8 px", "vision",
        train={"image_shift": 8},
    ),
    "vision-100px": Variant(
        "resolution", "vision-default at 100 px", "vision", {"image_size": 100},
    ),
    # round 5: what the vision policy learns from besides the actions
    "vision-positions": Variant(
        "auxiliary loss", "vision-default, and its image features trained to give every "
        "object's position too (training only: weight 1, L1 in 5 cm units)", "vision",
        {"object_position_loss": 1.0},
    ),
    "vision-workspace": Variant(
        "camera", "vision-default reading the `workspace` camera (from the table's side, "
        "framed on the blocks' square: a block 5-6 px wide, not 3) instead of the overview",
        "vision", {"camera": "workspace"},
    ),
    "vision-no-eef-shift": Variant(
        "corrective augmentation", "vision-default without the EE shift: the shift moves the "
        "state's end effector, and the image's stays where it is", "vision",
        train=SHIFT_OFF,
    ),
    "vision-pretrained": Variant(
        "pretraining", "vision-positions, its encoder first taught where every object is in "
        "10,000 scenes the simulator samples and draws (2000 steps; no demos)", "vision",
        {"object_position_loss": 1.0}, {"pretrain_scenes": 10_000},
    ),
    "vision-keypoints": Variant(
        "image features", "vision-default with 32 spatial-softmax keypoints of a 21 x 21 map",
        "vision", KEYPOINTS,
    ),
    "vision-keypoints-pretrained": Variant(
        "image features", "vision-pretrained with vision-keypoints' features: "
        "`demoforge train --policy vision`'s default in round 5", "vision",
        {**KEYPOINTS, "object_position_loss": 1.0}, {"pretrain_scenes": 10_000},
    ),
    # round 6: what tells the vision policy which block is which (stack-flipped's order)
    "vision-presence-mlp-head": Variant(
        "image features", "vision-keypoints-pretrained, each keypoint's map also giving its "
        "largest logit (what is there, beside where), and a position head with one hidden "
        "layer: `demoforge train --policy vision`'s default since round 6", "vision",
        {**KEYPOINTS, **PRESENCE_MLP_HEAD, "object_position_loss": 1.0},
        {"pretrain_scenes": 10_000},
    ),
}  # fmt: skip


def _train_config(variant: Variant, run: Path, out: Path, seed: int) -> TrainConfig:
    """The variant's training; a policy that reads images trains on the run drawn with them."""
    base_policy, base_train = ROUND_4_VISION if variant.family == "vision" else ({}, {})
    policy = policy_family(variant.family).config(**(base_policy | variant.policy))
    return training_config(run, policy, out, SIZE, seed, **(base_train | variant.train))


def ensure_cell(name: str, seed: int, run: Path, results: Path, work: Path) -> dict[str, Any]:
    """Train and evaluate one variant with one training seed (or read its record) on ``run``."""
    path = results / f"{name}-seed{seed}.json"
    if (record := cached_record(path)) is not None:
        return record
    variant = VARIANTS[name]
    trained_as = variant.evaluates or name
    out = work / f"{trained_as}-seed{seed}"
    if variant.evaluates is not None and (out / "policy.pt").exists():
        train_record: dict[str, Any] = {}  # the evaluated variant's record has its training
    else:
        log(f"training {trained_as}, seed {seed}")
        result = train_policy(_train_config(VARIANTS[trained_as], run, out, seed))
        train_record = {
            "seconds": result.seconds,
            "pretrain_seconds": result.pretrain_seconds,
            "samples_per_s": result.samples_per_s,
            "epochs": result.epochs,
            "frames": result.n_frames,
            "final_loss": result.curve[-1].loss,
        }
    log(f"evaluating {name}, seed {seed}")
    start = time.perf_counter()
    report = evaluate(
        EvaluateConfig(
            task=TASK, agent=AgentKind.IL, episodes=EPISODES,
            seeds=(EVAL_SEED_OFFSET + seed,), policy=out,
            temporal=TemporalConfig(**variant.temporal),
        )
    )  # fmt: skip
    return save_record(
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
        f"Commands: `{command}` (every variant, training seed 0), and `{command} --seeds "
        "1,2 --variants NAME` for the settings kept; the table is written from every record "
        f"in `{results.as_posix()}` (`--table`).  ",
        f"Per trial: a policy trained with one seed, evaluated as the IL agent alone for "
        f"{EPISODES} episodes on evaluation seed 100 + training seed (the study reports seeds "
        "0-2). Each variant changes one factor of its round's base: `no-shift` (round 1, "
        "variants `...-no-shift`), `chunk-10` (round 2, variants `...-k10`) or the default "
        "(round 3); round 4, the vision policy (variants `vision-...`: camera images and the "
        "robot's own state, no object poses; the others see every object's ground-truth "
        "pose), from `vision-default`; round 5, from the same base, what the vision policy "
        "learns from besides the actions (`vision-keypoints-pretrained` became its default); "
        "round 6, what tells stack-flipped's blocks apart (`vision-presence-mlp-head`, its "
        "default since). "
        "Success [%]: the trials' mean ± std, and each trial's in "
        "brackets. Training time as measured, one CPU thread, beside another job on the "
        "second core, an encoder's pretraining included where it was recorded; a variant of "
        "evaluation only has none of its own.",
        "",
        "| variant | factor | what changes | trials | IL success | train min | samples/s |",
        "|---|---|---|---:|---:|---:|---:|",
    ]
    for name, variant in VARIANTS.items():
        records = [r for r in map(cached_record, sorted(results.glob(f"{name}-seed*.json"))) if r]
        if not records:
            continue
        rates = [100 * r["success_rate"] for r in records]
        trials = ", ".join(f"{x:.0f}" for x in rates)
        trained = [r["train"] for r in records if r["train"] and variant.evaluates is None]
        seconds = [t["seconds"] + t.get("pretrain_seconds", 0.0) for t in trained]
        minutes = f"{np.mean(seconds) / 60:.1f}" if trained else "-"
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
    parser.add_argument("--variants", type=comma_separated, help="comma-separated (default: all)")
    parser.add_argument("--seeds", type=comma_separated_ints, default=(0,), help="training seeds")
    parser.add_argument("--results", type=Path, default=Path("benchmarks/results/il-ablation"))
    add_run_arguments(parser)
    parser.add_argument("--out", type=Path, default=Path("benchmarks/results/il-ablation.md"))
    parser.add_argument("--nice", action="store_true", help="run at the lowest CPU priority")
    parser.add_argument(
        "--table", action="store_true", help="only write the table from the records there are"
    )
    args = parser.parse_args()
    if args.nice:
        os.nice(19)
    if args.table:
        args.out.write_text(markdown(args.results, "python benchmarks/il_ablation.py"))
        return
    names = args.variants or tuple(VARIANTS)
    if unknown := sorted(set(names) - set(VARIANTS)):
        raise SystemExit(f"unknown --variants {unknown}; known: {', '.join(VARIANTS)}")
    study = Study((TASK,), (SIZE,), (0,), EPISODES, None, None, args.study, args.work, False)
    run = study_run(TASK, args.study, args.work)
    work = args.work / "ablation"
    # the trained variants first: the evaluation-only ones reuse their policies
    for name in sorted(names, key=lambda n: VARIANTS[n].evaluates is not None):
        for seed in args.seeds:
            with claim(f"ablation-{name}-seed{seed}", study, []) as held:
                if held:
                    ensure_cell(name, seed, run, args.results, work)
    text = markdown(args.results, "python benchmarks/il_ablation.py")
    args.out.write_text(text)
    print(text)


if __name__ == "__main__":
    main()
