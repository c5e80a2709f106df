"""Training throughput of each policy family's default, measured in one run.

    python benchmarks/train_speed.py        # -> benchmarks/results/train-speed.md

Each family's default (``demoforge train --policy NAME``, and for ``act`` the recipe before
the IL ablation: ACT, batches of 64, idle steps kept) trains on the first 100 demos of the
IL study's stack run for ``--steps`` optimiser steps, on one thread and then on every core,
one after the other in this process. The vision policy trains on the same demos with their
overview images, drawn once into ``WORK/stack/run-overview-<size>/`` at the size it reads
(``demoforge render``). With lerobot and robomimic installed, lerobot's ACT and Diffusion Policy
and robomimic's image BC are timed on one thread too (:func:`lerobot_rows`,
:func:`robomimic_rows`): the field's own image policies on this CPU. Samples per
second are the ratio that matters: run it on an idle machine (the table records the load
average before each measurement).

    python benchmarks/train_speed.py --whole-vision-policy   # -> results/train-speed-vision.md

times one whole vision policy as a user trains it: ``demoforge train --policy vision``'s
default (its encoder's pretraining, drawing its scenes included, then every step of its
budget) on the first 200 demos of the same run, on every core. Its images are drawn before
the clock starts (data, not training). Run it on an idle machine: a study at nice 19 beside
it can be paused for it (``kill -STOP``, then ``kill -CONT``).
"""

from __future__ import annotations

import argparse
import contextlib
import io
import os
import platform
import shlex
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from study_cells import add_run_arguments, study_run, training_data

from demoforge.policy.families import FAMILIES
from demoforge.policy.training import TrainConfig, train_policy

RECIPES: dict[str, dict[str, Any]] = {
    "mlp (default)": {"policy": FAMILIES["mlp"].config()},
    "act (before)": {
        "policy": FAMILIES["act"].config(),
        "batch_size": 64,
        "keep_idle": True,
        "eef_shift": 0.0,
    },
    # its encoder's pretraining on drawn scenes is a fixed cost a policy, not a rate: il.md's
    # training-cost table has it in each vision policy's minutes
    "vision (default)": {"policy": FAMILIES["vision"].config(), "pretrain_scenes": 0},
}
IMAGE_SIZE = FAMILIES["vision"].config().image_size  # [px]


def measure(run: Path, steps: int, threads: int) -> list[dict[str, Any]]:
    """Samples per second of every recipe with ``threads`` torch threads, on ``run``.

    A recipe whose policy reads images trains on the run drawn with its camera.
    """
    rows = []
    for name, fields in RECIPES.items():
        source = training_data(run, fields["policy"])
        with tempfile.TemporaryDirectory() as scratch:
            load = os.getloadavg()[0]
            start = time.perf_counter()
            result = train_policy(
                TrainConfig(data=source, out=Path(scratch), num_demos=100, steps=steps,
                            threads=threads, **fields)
            )  # fmt: skip
            rows.append(
                {
                    "recipe": name,
                    "threads": threads,
                    "samples_per_s": result.samples_per_s,
                    "load": load,
                    "wall_s": time.perf_counter() - start,
                }
            )
    return rows


LEROBOT_BATCH = 8  # lerobot's own training default (TrainPipelineConfig.batch_size)


def lerobot_rows(steps: int, threads: int) -> list[dict[str, Any]]:
    """Samples per second of lerobot's ACT and Diffusion Policy, as lerobot configures them.

    Their defaults but for what this machine cannot have: no pretrained resnet18 (from
    scratch) and no 84 px crop of an 84 px image; ACT with chunks of 20, as ours. Fed batches
    of the export's shapes (``observation.state`` 9, the camera 3 x 84 x 84, ``action`` 8):
    the cost of a step does not depend on the numbers in it. None without lerobot.
    """
    try:
        import torch

        import demoforge

        demoforge.make_torchvision_importable()  # their backbones are torchvision's resnet18
        from lerobot.configs.types import FeatureType, PolicyFeature
        from lerobot.policies.act.configuration_act import ACTConfig
        from lerobot.policies.act.modeling_act import ACTPolicy
        from lerobot.policies.diffusion.configuration_diffusion import DiffusionConfig
        from lerobot.policies.diffusion.modeling_diffusion import DiffusionPolicy
    except ImportError:
        return []
    torch.set_num_threads(threads)
    size = IMAGE_SIZE
    camera = "observation.images.agentview"
    inputs = {
        "observation.state": PolicyFeature(FeatureType.STATE, (9,)),
        camera: PolicyFeature(FeatureType.VISUAL, (3, size, size)),
    }
    outputs = {"action": PolicyFeature(FeatureType.ACTION, (8,))}
    common = {"input_features": inputs, "output_features": outputs, "device": "cpu",
              "pretrained_backbone_weights": None}  # fmt: skip
    act = ACTConfig(chunk_size=20, n_action_steps=20, **common)
    diffusion = DiffusionConfig(crop_shape=None, **common)
    b = LEROBOT_BATCH
    rows = []
    for name, policy, frames, horizon in (
        ("lerobot ACT (resnet18, from scratch)", ACTPolicy(act), (b,), act.chunk_size),
        ("lerobot Diffusion Policy", DiffusionPolicy(diffusion), (b, diffusion.n_obs_steps),
         diffusion.horizon),
    ):  # fmt: skip
        batch = {
            "observation.state": torch.randn(*frames, 9),
            camera: torch.rand(*frames, 3, size, size),
            "action": torch.randn(b, horizon, 8),
            "action_is_pad": torch.zeros(b, horizon, dtype=torch.bool),
        }
        optimizer = torch.optim.AdamW(policy.parameters(), lr=1e-4)
        policy.train()

        def step(policy: Any = policy, batch: dict[str, Any] = batch, opt: Any = optimizer) -> None:
            opt.zero_grad()
            loss, _ = policy.forward(batch)
            loss.backward()
            opt.step()

        step()  # the first (allocation) untimed
        load = os.getloadavg()[0]
        start = time.perf_counter()
        for _ in range(steps):
            step()
        seconds = time.perf_counter() - start
        rows.append({"recipe": name, "threads": threads, "samples_per_s": steps * b / seconds,
                     "load": load, "wall_s": seconds})  # fmt: skip
    return rows + robomimic_rows(steps, threads)


def robomimic_rows(steps: int, threads: int) -> list[dict[str, Any]]:
    """Samples per second of robomimic's image BC at its defaults, as :func:`lerobot_rows`.

    robomimic's ``bc`` config with our export's keys (the EE pose and fingers as low-dim, the
    camera as rgb): its VisualCore (ResNet18Conv, not pretrained, spatial softmax) and its
    batch of 100, on inputs of the export's shapes. None without robomimic.
    """
    try:
        from collections import OrderedDict

        import torch

        import demoforge

        demoforge.make_torchvision_importable()
        import robomimic.utils.obs_utils as obs_utils
        from robomimic.algo import algo_factory
        from robomimic.config import config_factory
    except ImportError:
        return []
    torch.set_num_threads(threads)
    config = config_factory("bc")
    low_dim = {"robot0_eef_pos": [3], "robot0_eef_quat": [4], "robot0_gripper_qpos": [2]}
    with config.values_unlocked():
        config.observation.modalities.obs.low_dim = list(low_dim)
        config.observation.modalities.obs.rgb = ["overview_image"]
    with contextlib.redirect_stdout(io.StringIO()):  # it prints its observation spec
        obs_utils.initialize_obs_utils_with_config(config)
    shapes = OrderedDict(low_dim, overview_image=[3, IMAGE_SIZE, IMAGE_SIZE])
    model = algo_factory(
        config.algo_name, config, obs_key_shapes=shapes, ac_dim=8, device=torch.device("cpu")
    )
    b = int(config.train.batch_size)
    batch = {
        "obs": {k: torch.rand(b, *shape) for k, shape in shapes.items()},
        "actions": torch.rand(b, 8) * 2 - 1,
        "goal_obs": None,
    }
    model.set_train()
    model.train_on_batch(batch, 0, validate=False)  # the first (allocation) untimed
    load = os.getloadavg()[0]
    start = time.perf_counter()
    for _ in range(steps):
        model.train_on_batch(batch, 0, validate=False)
    seconds = time.perf_counter() - start
    return [{"recipe": f"robomimic BC, image (batch {b})", "threads": threads,
             "samples_per_s": steps * b / seconds, "load": load, "wall_s": seconds}]  # fmt: skip


WHOLE_POLICY_DEMOS = 200  # issue 36: a 200-demo stack vision policy in at most 20 minutes


def whole_vision_policy(run: Path, out: Path) -> None:
    """Train the vision policy's default on ``run``'s first 200 demos, on every core, and
    write its minutes (pretraining and training) to ``out``."""
    policy = FAMILIES["vision"].config()
    source = training_data(run, policy)
    cores = os.cpu_count() or 1
    with tempfile.TemporaryDirectory() as scratch:
        load = os.getloadavg()[0]
        start = time.perf_counter()
        result = train_policy(TrainConfig(data=source, out=Path(scratch), policy=policy,
                                          num_demos=WHOLE_POLICY_DEMOS, threads=cores))  # fmt: skip
        wall = time.perf_counter() - start
    lines = [
        "# Training one vision policy, whole",
        "",
        "Command: `python benchmarks/train_speed.py --whole-vision-policy`  ",
        f"Machine: {cores} logical CPUs, {platform.processor() or platform.machine()}; Python "
        f"{platform.python_version()}; {cores} torch threads. `demoforge train --policy vision`'s "
        f"default on the IL study's stack run, its first {WHOLE_POLICY_DEMOS} demos "
        f"({result.n_frames} frames), overview images at {policy.image_size} px drawn "
        "beforehand. Load: the 1-minute load average before it.",
        "",
        "| demos | frames | pretraining [min] | training [min] | epochs | samples/s | whole [min] "
        "| load |",
        "|---:|---:|---:|---:|---:|---:|---:|---:|",
        f"| {result.n_demos} | {result.n_frames} | {result.pretrain_seconds / 60:.1f} | "
        f"{result.seconds / 60:.1f} | {result.epochs} | {result.samples_per_s:.0f} | "
        f"{wall / 60:.1f} | {load:.2f} |",
        "",
        "Pretraining: drawing the encoder's scenes and its steps on them; training: the steps "
        "on the demos; whole: the call's wall time, both and the loading of the data.",
    ]
    text = "\n".join(lines) + "\n"
    out.write_text(text)
    print(text)


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--steps", type=int, default=300, help="optimiser steps per recipe")
    parser.add_argument(
        "--lerobot-steps", type=int, default=5,
        help="optimiser steps per lerobot or robomimic policy, when they are installed",
    )  # fmt: skip
    add_run_arguments(parser)
    parser.add_argument(
        "--whole-vision-policy", action="store_true",
        help="time one whole 200-demo vision policy instead (-> results/train-speed-vision.md)",
    )  # fmt: skip
    parser.add_argument("--out", type=Path, help="the markdown table")
    args = parser.parse_args()
    run = study_run("stack", args.study, args.work)
    if args.whole_vision_policy:
        whole_vision_policy(run, args.out or Path("benchmarks/results/train-speed-vision.md"))
        return
    args.out = args.out or Path("benchmarks/results/train-speed.md")
    cores = os.cpu_count() or 1
    rows = [
        *measure(run, args.steps, 1),
        *lerobot_rows(args.lerobot_steps, 1),
        *measure(run, args.steps, cores),
    ]
    base = next(r["samples_per_s"] for r in rows if r["recipe"] == "act (before)")
    command = shlex.join(["python", "benchmarks/train_speed.py", *sys.argv[1:]])
    lines = [
        "# Training throughput",
        "",
        f"Command: `{command}`  ",
        f"Machine: {os.cpu_count()} logical CPUs, {platform.processor() or platform.machine()}; "
        f"Python {platform.python_version()}. Stack, 100 demos, {args.steps} optimiser steps "
        "per row, in one process, one row after the other; the vision policy on the same "
        f"demos' overview images at {IMAGE_SIZE} x {IMAGE_SIZE} px. The field's image "
        f"policies (when installed; one thread), {args.lerobot_steps} steps each: lerobot "
        f"0.4.4's ACT and Diffusion Policy at their default batch of {LEROBOT_BATCH}, on "
        f"inputs of our LeRobot export's shapes (state 9, camera 3 x {IMAGE_SIZE} x "
        f"{IMAGE_SIZE}, action 8), their defaults but resnet18 from scratch (no weights can "
        "be downloaded), no crop, and ACT's chunks of 20; robomimic 0.3.0's `bc` with our "
        "robomimic export's keys, at its defaults (ResNet18Conv from scratch, spatial "
        "softmax, batch 100). Load: the 1-minute load average before the row (other "
        "processes on the machine).",
        "",
        "| recipe | threads | samples/s | vs act, 1 thread | load |",
        "|---|---:|---:|---:|---:|",
    ]
    for r in rows:
        lines.append(
            f"| {r['recipe']} | {r['threads']} | {r['samples_per_s']:.0f} | "
            f"{r['samples_per_s'] / base:.1f}x | {r['load']:.2f} |"
        )
    text = "\n".join(lines) + "\n"
    args.out.write_text(text)
    print(text)


if __name__ == "__main__":
    main()
