"""What the IL studies share: a study's settings, its records kept as they finish, the cells a
process claims, and the generation runs, policies and evaluations they are made from.

``benchmarks/il_benchmark.py`` (the block tasks' Tables II-III), ``il_robosuite.py``,
``il_ablation.py`` and ``ensemble_tuning.py`` build on these. Every result is a JSON record in
the study's ``results`` folder, written atomically when it is made and reused when it is
there, so a stopped study goes on where it stopped; datasets and checkpoints live in its
``work`` folder (scratch, outside the work tree), and a lost dataset is made again from its
seed and checked against its recorded digest.
"""

from __future__ import annotations

import argparse
import fcntl
import json
import os
import shutil
import sys
import time
from collections.abc import Callable, Iterable, Iterator
from contextlib import contextmanager
from dataclasses import asdict, dataclass
from itertools import count as every
from itertools import islice
from pathlib import Path
from typing import Any

import numpy as np
from provenance import code_commit

from demoforge.core import Demo
from demoforge.data.hdf5_layout import dataset_digest, dataset_summary
from demoforge.data.render import render_dataset
from demoforge.data.sources import record_expert_demo, record_expert_demos, write_source_dataset
from demoforge.envs import make_env
from demoforge.generate.config import GenerateConfig
from demoforge.generate.loop import generate
from demoforge.policy.checkpoint import CHECKPOINT_NAME, load_checkpoint
from demoforge.policy.config import PolicyConfig
from demoforge.policy.ensemble import EnsembleConfig
from demoforge.policy.evaluate import (
    AgentKind,
    EvaluateConfig,
    build_agent,
    evaluate,
    run_episode,
)
from demoforge.policy.families import policy_family
from demoforge.policy.training import TrainConfig, train_policy

STATE_FAMILY = "mlp"
"""The family of the studies' first records, named without a family."""


@dataclass(frozen=True)
class Study:
    """What one invocation measures."""

    tasks: tuple[str, ...]
    sizes: tuple[int, ...]
    train_seeds: tuple[int, ...]
    episodes: int
    epochs: int | None
    steps: int | None  # None: demoforge train's default
    results: Path  # kept: datasets and records
    work: Path  # scratch: checkpoints
    quick: bool
    disturbed: tuple[int, ...] = ()  # sizes also evaluated with a disturbance (DISTURBED tasks)
    family: str = STATE_FAMILY  # the policies' family (demoforge train --policy)


def tagged(name: str, study: Study) -> str:
    """A record's name; an ablation's records carry their step count, and a study of another
    family than the state policy's its family (``...-vision``)."""
    if study.family != STATE_FAMILY:
        name = f"{name}-{study.family}"
    return name if study.steps is None else f"{name}-steps{study.steps}"


def log(message: str) -> None:
    print(f"[{time.strftime('%H:%M:%S')}] {message}", flush=True)


def cached_record(path: Path) -> dict[str, Any] | None:
    return json.loads(path.read_text()) if path.exists() else None


def save_record(path: Path, value: dict[str, Any]) -> dict[str, Any]:
    """Write ``value`` to ``path`` atomically; each writer has its own temporary file, so
    processes that start together and record the same run do not take each other's."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(f".{os.getpid()}.tmp")
    tmp.write_text(json.dumps(value, indent=2))
    os.replace(tmp, path)
    return value


RUN_RECORDS = ("run.json", "stats.json", "journal.jsonl", "annotations")
"""What a generation run keeps in ``--results``: everything but its datasets (and their
digest, ``digest.json``, which a run made again must match)."""
STUDY_DEMOS = 400
"""Demos of each study run (the largest cell); the other benchmarks share these runs."""
STUDY_SCRATCH = Path.home() / ".cache" / "demoforge-studies" / "il-benchmark"
"""Where the study's datasets and checkpoints go by default: big, remade from their seeds."""
REPOSITORY = Path(__file__).resolve().parents[1]


def ensure_run(
    task: str,
    study: Study,
    *,
    annotator: str = "heuristic",
    name: str | None = None,
    sources: Callable[[], list[Demo]] | None = None,
) -> Path:
    """A generation run of ``max(sizes)`` demos of ``task`` in ``--work``.

    The run is named ``name`` (default: the task). Its source, ``--results/TASK/source.hdf5``,
    is made by ``sources`` (default: the expert demo of seed 0) when missing; runs of one task
    share it. A run cut short, or made for fewer demos, is resumed. Its records
    (:data:`RUN_RECORDS`) are copied to ``--results/NAME/run`` when it is made or resumed,
    or when none are kept there yet.
    """
    name = name or task
    source = study.results / task / "source.hdf5"
    if not source.exists():
        source.parent.mkdir(parents=True, exist_ok=True)
        demos = sources() if sources else list(record_expert_demos(task, 1, 0))
        write_source_dataset(source, task, demos, 0)
    run = study.work / name / "run"
    wanted = max(study.sizes)
    demos_file = run / "demos.hdf5"
    kept = study.results / name / "run"
    made = not demos_file.exists() or len(dataset_summary(demos_file).demos) < wanted
    if made:
        log(f"generating {wanted} {task} demos ({annotator})")
        config = GenerateConfig(
            task=task, source=source, out=run, num_demos=wanted, annotator=annotator
        )
        result = generate(config, resume=(run / "run.json").exists())
        if not result.complete:
            raise SystemExit(f"generation of {name} did not complete: {result.message}")
    check_digest(demos_file, wanted, kept / "digest.json")
    if not made and (kept / "run.json").exists():
        # the kept records describe this run already; a run made again to the same digest
        # (after its scratch folder was lost) differs only in timings and paths
        return run
    for record in RUN_RECORDS:
        if (run / record).is_dir():
            shutil.copytree(run / record, kept / record, dirs_exist_ok=True)
        elif (run / record).exists():
            kept.mkdir(parents=True, exist_ok=True)
            shutil.copy2(run / record, kept / record)
    settings = json.loads((run / "run.json").read_text())  # kept without this machine's paths
    save_record(kept / "run.json", settings | {"out": _shown(run), "source": _shown(source)})
    return run


def _shown(path: Path) -> str:
    """``path`` as the records show it: from the repository's root, or from ``~``."""
    full = path.resolve()
    for root, shown in ((REPOSITORY, Path()), (Path.home(), Path("~"))):
        if full.is_relative_to(root):
            return str(shown / full.relative_to(root))
    return full.name


def ensure_expert_run(task: str, wanted: int, study: Study) -> Path:
    """``wanted`` successful scripted-expert demos of ``task`` in ``--work/TASK/run``.

    The expert's scenes of seeds 0, 1, ... (its failures left out); the dataset's digest is
    kept in ``--results/TASK/run/digest.json`` and checked when it is made again.
    """
    run = study.work / task / "run"
    demos_file = run / "demos.hdf5"
    if not demos_file.exists() or len(dataset_summary(demos_file).demos) < wanted:
        log(f"recording {wanted} scripted-expert demos of {task}")
        env = make_env(task, render_on_reset=False)
        try:
            successes = (
                demo
                for demo in (record_expert_demo(env, seed, images=False) for seed in every())
                if demo.success
            )
            run.mkdir(parents=True, exist_ok=True)
            write_source_dataset(demos_file, task, islice(successes, wanted), 0)
        finally:
            env.close()
    check_digest(demos_file, wanted, study.results / task / "run" / "digest.json")
    return run


def image_run(run: Path, camera: str, size: int) -> Path:
    """``run``'s demos with ``camera``'s images at ``size`` px, drawn on the first call.

    The images go to ``RUN-CAMERA-SIZE/demos.hdf5`` beside the run (``demoforge render``,
    every core); they are drawn into a partial file and renamed when whole, so a stopped
    drawing is begun again rather than read.
    """
    out = run.parent / f"{run.name}-{camera}-{size}" / "demos.hdf5"
    if not out.exists():
        out.parent.mkdir(parents=True, exist_ok=True)
        partial = out.with_suffix(".partial.hdf5")
        log(f"drawing {camera} images at {size} px into {out.parent.name}")
        render_dataset(run / "demos.hdf5", partial, camera, size=(size, size),
                       workers=os.cpu_count() or 1, force=True)  # fmt: skip
        os.replace(partial, out)
    return out


def training_data(run: Path, policy: PolicyConfig) -> Path:
    """The dataset ``policy`` trains on: ``run``'s, drawn with its camera if it reads images."""
    if policy.use_images:
        return image_run(run, policy.camera, policy.image_size)
    return run / "demos.hdf5"


def training_config(
    run: Path, policy: PolicyConfig, out: Path, size: int, seed: int, **fields: Any
) -> TrainConfig:
    """A study's training of ``policy`` on ``run``'s first ``size`` demos into ``out``
    (replaced), on the data it reads (:func:`training_data`); ``fields``: other settings."""
    return TrainConfig(
        data=training_data(run, policy), out=out, num_demos=size, seed=seed, policy=policy,
        force=True, **fields,
    )  # fmt: skip


def check_digest(demos: Path, count: int, record: Path) -> None:
    """Record the digest of ``demos``' first ``count`` demos, or check it against the record.

    A run is seeded, so one made again (its dataset lost with its scratch folder) holds the
    same demos if the same code makes it; if it does not, the kept records describe other
    data, and the study stops. The record names the commit whose code made the run
    (``made_by``), so a lost run can be made again by that code (il_benchmark.py's doc).
    """
    made = cached_record(record)
    if made is None:
        digest = dataset_digest(demos, count)
        save_record(record, {"demos": count, "sha256": digest, "made_by": code_commit()})
        return
    compared = min(count, int(made["demos"]))  # the first demos of a longer run are the same
    digest = dataset_digest(demos, compared)
    if compared == made["demos"] and digest != made["sha256"]:
        by = made.get("made_by")
        remake = (
            f"they were made by the code of commit {by}: make the run again with it (see "
            "benchmarks/il_benchmark.py's doc, 'A lost run'), or start the study anew in "
            "another --results"
            if by
            else "start the study anew in another --results"
        )
        raise SystemExit(
            f"{demos} holds other demos than the run the records in {record.parent} were made "
            f"from (sha256 of the first {compared}: {digest}, recorded {made['sha256']}): the "
            f"code that generates them, or this machine's arithmetic, differs from theirs; "
            f"{remake}"
        )


def ensure_policy(
    task: str, run: Path, size: int, seed: int, study: Study, *, checkpoint: bool
) -> dict[str, Any]:
    """Train (or reuse) the policy on the first ``size`` demos with training seed ``seed``.

    The policy is the default of the study's family; one that reads images trains on the
    run's demos drawn with its camera (:func:`image_run`).

    With ``checkpoint`` the policy itself is needed, so a record whose checkpoint is gone
    (a fresh clone, a cleaned scratch folder) is trained again.
    """
    out = study.work / task / tagged(f"policy-{size}-seed{seed}", study)
    path = policy_path(task, size, seed, study)
    record = cached_record(path)
    if record is None and (out / CHECKPOINT_NAME).exists():  # trained, its record not written
        record = save_record(path, _policy_record(out, study))
    if record is not None and not (checkpoint and not out.exists()):
        return record
    log(f"training {task}: {size} demos, seed {seed}" + (f", {study.steps} steps"
                                                          if study.steps else ""))  # fmt: skip
    fields: dict[str, Any] = {"epochs": study.epochs} if study.epochs is not None else {}
    if study.steps is not None:
        fields["steps"] = study.steps
    policy = policy_family(study.family).config()
    train_policy(training_config(run, policy, out, size, seed, **fields))
    return save_record(path, _policy_record(out, study))


def policy_path(task: str, size: int, seed: int, study: Study) -> Path:
    """Where the record of a policy trained on ``task`` (``size`` demos, ``seed``) is kept."""
    return study.results / "policies" / f"{tagged(f'{task}-{size}-seed{seed}', study)}.json"


def _policy_record(out: Path, study: Study) -> dict[str, Any]:
    """What a trained policy's record keeps, read from its checkpoint."""
    policy = load_checkpoint(out)
    seconds = float(policy.training["seconds"])
    epochs = int(policy.training["epochs"])
    frames = policy.stats.n_frames
    return {
        "policy": str(out.relative_to(study.work)),  # in --work: scratch
        "seconds": seconds,
        "samples_per_s": frames * epochs / seconds,
        "frames": frames,
        "epochs": epochs,
        "final_loss": float(policy.training["final_loss"]),
        # the image encoder's pretraining on drawn scenes, before the epochs (0: none)
        "pretrain_seconds": float(policy.training.get("pretrain_seconds", 0.0)),
    }


def eval_path(name: str, study: Study) -> Path:
    return study.results / "evals" / f"{name}.json"


def ensure_eval(name: str, config: EvaluateConfig, study: Study) -> dict[str, Any]:
    """Evaluate (or reuse) one agent; the cached record holds the rates and wall time.

    Per episode: outcome, steps, the switches, the steps under each agent and the trust check
    (ensemble), whether the plan alone succeeds on the same scene (ensemble), the disturbance,
    why the episode could not start.
    """
    path = eval_path(name, study)
    record = kept_eval(name, config, study)
    if record is not None:
        return record
    settings = eval_settings(config)
    log(f"evaluating {name}")
    start = time.perf_counter()
    report = evaluate(config)
    seconds = time.perf_counter() - start
    switches = [len(e.log.get("switches", [])) for e in report.episodes]
    plan_alone = (
        plan_outcomes(config, [e.scene_seed for e in report.episodes])
        if config.agent is AgentKind.ENSEMBLE
        else {}
    )
    kept = ("switches", "il_steps", "ff_steps", "trust", "disturbance", "failure", "plan_error")
    return save_record(
        path,
        {
            "settings": settings,
            "success_rates": list(report.success_rates),
            "seconds": seconds,
            "mean_switches": float(np.mean(switches)) if switches else 0.0,
            "episodes": [
                {"scene_seed": e.scene_seed, "success": e.success, "steps": e.steps}
                | {k: e.log[k] for k in kept if k in e.log and e.log[k] is not None}
                | ({"ff_success": plan_alone[e.scene_seed]} if plan_alone else {})
                for e in report.episodes
            ],
        },
    )


def kept_eval(name: str, config: EvaluateConfig, study: Study) -> dict[str, Any] | None:
    """The record of one evaluation if it is kept, None if not; it must match ``config``.

    A record made with other settings than ``config``'s stops the study (it would stand for
    another evaluation); one from before records kept their settings is taken as asked.
    """
    path = eval_path(name, study)
    record = cached_record(path)
    if record is None:
        return None
    settings = eval_settings(config)
    made = record.get("settings", settings)
    if made != settings:
        changed = sorted(k for k in settings if made.get(k) != settings[k])
        raise SystemExit(
            f"{path} was made with other {', '.join(changed)} than this study asks for "
            f"({made} against {settings}): move it away to make it again"
        )
    return record


def eval_settings(config: EvaluateConfig) -> dict[str, Any]:
    """What an evaluation record must have been made with to be reused (as JSON reads back)."""
    settings = {
        "episodes": config.episodes,
        "max_steps": config.max_steps,
        "temporal": asdict(config.temporal),
        "ensemble": asdict(config.ensemble) if config.agent is AgentKind.ENSEMBLE else None,
        "disturb": asdict(config.disturb) if config.disturb is not None else None,
    }
    return dict(json.loads(json.dumps(settings)))


def plan_outcomes(config: EvaluateConfig, scene_seeds: list[int]) -> dict[int, bool]:
    """Whether the feed-forward plan alone succeeds on each scene (as ``config`` disturbs it)."""
    ff = config.model_copy(update={"agent": AgentKind.FF, "policy": None})
    built = build_agent(ff)
    env = make_env(ff.task, render_on_reset=built.render_on_reset)
    try:
        budget = ff.max_steps or env.spec.step_budget
        return {s: run_episode(env, built.agent, s, budget, ff.disturb)[0] for s in scene_seeds}
    finally:
        env.close()


@contextmanager
def claim(name: str, study: Study, skipped: list[str]) -> Iterator[bool]:
    """Hold one cell for this process; False while another process holds it.

    An advisory lock on a file in ``--work``: the kernel drops it when its holder exits,
    however it exits, so a crashed process never leaves a cell claimed. A cell another
    process holds is logged and appended to ``skipped``.
    """
    path = study.work / "claims" / f"{name}.lock"
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("w") as handle:
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            log(f"skipping {name}: another process is making it")
            skipped.append(name)
            yield False
            return
        try:
            yield True
        finally:
            fcntl.flock(handle, fcntl.LOCK_UN)


@dataclass(frozen=True)
class Handovers:
    """What an ensemble did on the scenes where the plan alone fails and where it succeeds.

    ``switches[plan succeeds]``: each such episode's switch count (to IL and back);
    ``rescued``: its successes where the plan alone fails; ``lost``: its failures where the
    plan alone succeeds; ``trusted``: the episodes whose policy passed the trust check.
    """

    switches: dict[bool, list[int]]
    rescued: int
    lost: int
    trusted: int

    @property
    def episodes(self) -> int:
        """Episodes counted."""
        return sum(map(len, self.switches.values()))


def count_handovers(episodes: list[dict[str, Any]], plan_solved: list[bool]) -> Handovers:
    """:class:`Handovers` of an ensemble's episode records; ``plan_solved[i]``: whether the
    plan alone solved episode ``i``'s scene."""
    switches: dict[bool, list[int]] = {False: [], True: []}
    rescued = lost = trusted = 0
    for e, solved in zip(episodes, plan_solved, strict=True):
        switches[solved].append(len(e.get("switches", [])))
        rescued += e["success"] and not solved
        lost += solved and not e["success"]
        trusted += e.get("trust", {}).get("trusted", True)
    return Handovers(switches, rescued, lost, trusted)


def ensemble_rule_text(config: EnsembleConfig | None = None) -> str:
    """The ensemble's switch rule (default: :class:`EnsembleConfig`'s), as the tables name it."""
    c = config or EnsembleConfig()

    def cm(value: float | None) -> str:
        return "off" if value is None else f"{100 * value:g} cm"

    approach = "anywhere" if c.approach is None else f"{c.approach} steps before a plan grasp"
    rejoin = (
        f"rejoin {cm(c.rejoin_distance)}" if c.rejoin else "no rejoin, the policy keeps control"
    )
    moved = (
        "no moved-object test"
        if c.moved_distance is None
        else f"an object moved {cm(c.moved_distance)} before the hand came within "
        f"{cm(c.near_distance)} hands over at once"
        + ("; headings judged only once an object has moved" if c.heading_needs_motion else "")
        + " (beside a policy given object poses)"
    )
    return (
        f"grasp {cm(c.grasp_distance)} judged {approach}; heading {cm(c.heading_distance)}; "
        f"window {c.window}; steadiness {cm(c.steadiness)}; {rejoin}; "
        f"trust {cm(c.trust_distance)}; {moved}"
    )


def training_cost_table(policies: Iterable[tuple[str, list[dict[str, Any]]]]) -> list[str]:
    """The table of what each cell's policies cost: ``(label, their records)`` a row.

    Minutes are the whole training, an image encoder's pretraining included.
    """
    lines = [
        "| policy | trained | frames | epochs | mean minutes | max minutes | mean samples/s |",
        "|---|---:|---:|---:|---:|---:|---:|",
    ]
    for label, records in policies:
        minutes = [(r["seconds"] + r.get("pretrain_seconds", 0.0)) / 60 for r in records]
        lines.append(
            f"| {label} | {len(records)} | {records[0]['frames']} | {records[0]['epochs']} "
            f"| {np.mean(minutes):.1f} | {max(minutes):.1f} | "
            f"{np.mean([r['samples_per_s'] for r in records]):.0f} |"
        )
    return lines


def pct(rates: list[float]) -> str:
    return f"{100 * np.mean(rates):.1f} ± {100 * np.std(rates):.1f}"


PaperTable = dict[str, dict[int, dict[str, tuple[float, float]]]]


def paper_cell(table: PaperTable, task: str, size: int, key: str) -> str:
    """A paper's ``mean ± std`` for one cell of ``table``, or ``-`` where it gives none."""
    value = table.get(task, {}).get(size, {}).get(key)
    return f"{value[0]:.1f} ± {value[1]:.1f}" if value else "-"


def comma_separated(text: str) -> tuple[str, ...]:
    return tuple(t.strip() for t in text.split(",") if t.strip())


def comma_separated_ints(text: str) -> tuple[int, ...]:
    try:
        numbers = tuple(int(t) for t in comma_separated(text))
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"{text!r} is not a comma-separated list of integers"
        ) from None
    if not numbers or min(numbers) < 0:
        raise argparse.ArgumentTypeError(f"{text!r}: give one or more non-negative integers")
    return numbers


def add_cell_arguments(parser: argparse.ArgumentParser) -> None:
    """``--tasks``, ``--sizes`` and ``--seeds``: which of a study's cells to make."""
    parser.add_argument(
        "--tasks", type=comma_separated, help="comma-separated (default: all three)"
    )
    parser.add_argument(
        "--sizes", type=comma_separated_ints, help="demos per policy, comma-separated"
    )
    parser.add_argument(
        "--seeds", type=comma_separated_ints, help="training seeds, comma-separated"
    )


def add_run_arguments(parser: argparse.ArgumentParser) -> None:
    """``--study`` and ``--work``, for the benchmarks that share the study's runs."""
    parser.add_argument(
        "--study",
        type=Path,
        default=Path("benchmarks/results/il-study"),
        help="the IL study's records (its source demos and run records)",
    )
    parser.add_argument("--work", type=Path, default=STUDY_SCRATCH,
                        help="scratch, outside the work tree: the study's runs and checkpoints "
                        "(default ~/.cache/demoforge-studies/il-benchmark)")  # fmt: skip


def study_run(task: str, results: Path, work: Path) -> Path:
    """The IL study's run of ``task`` (made or resumed as :func:`ensure_run` does)."""
    return ensure_run(task, Study((task,), (STUDY_DEMOS,), (0,), 1, None, None, results, work,
                                  False))  # fmt: skip


def study_arguments() -> list[str]:
    """This invocation's arguments, less those that only say how it ran (``--nice``,
    ``--table-only``)."""
    return [a for a in sys.argv[1:] if a not in ("--nice", "--table-only")]
