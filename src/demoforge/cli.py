"""The ``demoforge`` command line: parse arguments, call one library function, print.

Errors the library raises on purpose (:class:`~demoforge.errors.DemoforgeError`) and usage
errors become one line on stderr and exit code 2 (Ctrl-C: 130); nothing else is caught here.
"""

from __future__ import annotations

import _thread
import contextlib
import functools
import json
import signal
import sys
import threading
from collections.abc import Callable, Iterator, Mapping
from pathlib import Path
from typing import Annotated, Any

import typer
from rich import box
from rich.console import Console
from rich.markup import escape
from rich.table import Table
from rich.text import Text
from typer.core import TyperCommand, TyperGroup

from demoforge import __version__
from demoforge.annotate.registry import annotators_help
from demoforge.errors import DemoforgeError, Interrupted, invalid_settings
from demoforge.text import counted, usd


class _ClickStyleHelp:
    """Help as click prints it: ``PATH`` (not ``{path}``) in usage lines, no type on flags."""

    def get_params(self, ctx: Any) -> list[Any]:
        params: list[Any] = super().get_params(ctx)  # type: ignore[misc]
        for param in params:
            if getattr(param, "is_flag", False):
                param.metavar = ""  # shown in place of the type: "<bool>" says nothing
        return params

    def collect_usage_pieces(self, ctx: Any) -> list[str]:
        pieces: list[str] = super().collect_usage_pieces(ctx)  # type: ignore[misc]
        for param in self.get_params(ctx):
            if param.param_type_name == "argument":
                name = param.name.upper()
                shown = param.get_usage_pieces(ctx)[0]
                pieces[pieces.index(shown)] = name if param.required else f"[{name}]"
        return pieces


class _Command(_ClickStyleHelp, TyperCommand):
    pass


class _Group(_ClickStyleHelp, TyperGroup):
    pass


app = typer.Typer(
    cls=_Group,
    name="demoforge",
    help="Turn one robot demonstration into a thousand (LLM Trainer): record source demos, "
    "annotate key poses, generate warped demos, check them by replay.",
    add_completion=False,
    pretty_exceptions_enable=False,
)
command = functools.partial(app.command, cls=_Command)
out = Console()
err = Console(stderr=True)


@app.callback(invoke_without_command=True)
def _root(
    ctx: typer.Context,
    version: Annotated[
        bool, typer.Option("--version", is_eager=True, help="Print the version and exit.")
    ] = False,
) -> None:
    if version:
        out.print(f"demoforge {__version__}", highlight=False, markup=False)
        raise typer.Exit()
    if ctx.invoked_subcommand is None:  # bare `demoforge`: the command list
        typer.echo(ctx.get_help())
        raise typer.Exit()


JsonFlag = Annotated[
    bool, typer.Option("--json", help="Print machine-readable JSON instead of a table.")
]
ForceFlag = Annotated[bool, typer.Option("--force", help="Replace an existing output file.")]


def _progress(*, quiet: bool = False) -> Any:
    """A progress bar on the terminal (none with ``quiet``: e.g. while an operator is asked).

    It shows the time spent and, once the total and a rate are known, the time left.
    """
    from rich.progress import (
        BarColumn,
        MofNCompleteColumn,
        Progress,
        TextColumn,
        TimeElapsedColumn,
        TimeRemainingColumn,
    )

    return Progress(
        TextColumn("{task.description}"),
        BarColumn(),
        MofNCompleteColumn(),
        TimeElapsedColumn(),
        TextColumn("elapsed,"),
        TimeRemainingColumn(),
        TextColumn("left"),
        console=err,
        transient=True,
        disable=quiet or not err.is_terminal,  # a log file gets the summary, not bar redraws
    )


@command()
def tasks(as_json: JsonFlag = False) -> None:
    """List the tasks: name, description, objects, step budget and simulator."""
    from demoforge.envs.registry import (
        SIMULATOR_INSTALL,
        simulator_installed,
        task_names,
        task_spec,
    )

    specs = [task_spec(name) for name in task_names()]
    installed = {s.simulator: simulator_installed(s) for s in specs}
    if as_json:
        rows = [
            {
                "name": s.name,
                "description": s.description,
                "objects": list(s.object_names),
                "step_budget": s.step_budget,
                "simulator": s.simulator,
                "simulator_installed": installed[s.simulator],
                "arms": list(s.arms),
                "notes": s.notes,
            }
            for s in specs
        ]
        out.print_json(json.dumps(rows))
        return
    # a name is never cut, and the rest wraps in one wide column: a few lines a task at 80
    table = Table("task", "description", box=box.SIMPLE_HEAD, pad_edge=False)
    table.columns[0].no_wrap = True
    for s in specs:
        simulator = s.simulator if installed[s.simulator] else f"{s.simulator} (not installed)"
        facts = f"{simulator}, {s.step_budget} steps; arms: {', '.join(s.arms)}"
        details = f"{s.description}\nobjects: {', '.join(s.object_names)}\n{facts}"
        table.add_row(s.name, Text(details), end_section=True)
    out.print(table)
    for simulator in sorted(name for name, ok in installed.items() if not ok):
        how = SIMULATOR_INSTALL.get(simulator, f"pip install {simulator}")
        out.print(f"The {simulator} tasks need {simulator}: {how}", highlight=False, markup=False)


@command("check-task")
def check_task_command(
    task: Annotated[
        str,
        typer.Argument(help="A task name, or package.module:Name of a task of yours."),
    ],
) -> None:
    """Check a task the way demoforge uses it: say it is ready, or list everything it lacks."""
    from demoforge.envs.checker import CHECKED, check_task

    spec = check_task(task)
    out.print(f"task {spec.name!r} is ready: it passes every check ({CHECKED})", markup=False)


def _task_name(name: str) -> str:
    """A task's registered name, also when given as ``package.module:Name`` (a plugin's)."""
    from demoforge.envs.registry import task_spec

    return task_spec(name).name


TaskName = Annotated[
    str,
    typer.Option(
        "--task",
        "-t",
        help="Task name (see `demoforge tasks`), or package.module:Name of a task of yours.",
        callback=_task_name,
    ),
]


RobotArm = Annotated[
    str | None,
    typer.Option(
        "--robot-arm",
        help="The arm, for tasks that run on several (see `demoforge tasks`): e.g. Sawyer, "
        "UR5e; default the task's own (Panda).",
    ),
]


def _config(make: Callable[..., Any], /, *args: Any, **fields: Any) -> Any:
    """``make(*args, **fields)``, a bad setting one line: pydantic and dataclass configs alike.

    A pydantic model lists each field's problem; anything else that refuses its settings
    with a ``ValueError`` (a dataclass's checks, a parser) gives its message.
    """
    try:
        return make(*args, **fields)
    except DemoforgeError:
        raise
    except ValueError as exc:  # pydantic's ValidationError is one
        raise invalid_settings(exc) from None


_POLICY_FLAGS = {"use_images": "--images", "object_position_loss": "--position-loss"}
"""The train flags not named after their config field."""


def _require_family_settings(family: str, settings: Mapping[str, Any]) -> None:
    """A setting the family's config lacks is one line naming the families that have it."""
    import dataclasses

    from demoforge.policy.families import FAMILIES

    def has(name: str, setting: str) -> bool:
        return setting in {f.name for f in dataclasses.fields(FAMILIES[name].config)}

    for setting in settings:
        if not has(family, setting):
            owners = " and ".join(f"--policy {n}" for n in FAMILIES if has(n, setting))
            flag = _POLICY_FLAGS.get(setting, "--" + setting.replace("_", "-"))
            raise DemoforgeError(f"{flag} is a setting of {owners}, not {family}")


LLMModel = Annotated[
    str, typer.Option("--llm", help="Model name, e.g. gpt-4o, or what a local server serves.")
]
LLMBaseURL = Annotated[
    str | None,
    typer.Option(
        "--llm-base-url",
        help="OpenAI-compatible server, e.g. http://127.0.0.1:8000/v1 (vLLM, Ollama, llama.cpp); "
        "default OpenAI. The key comes from DEMOFORGE_LLM_API_KEY or OPENAI_API_KEY.",
    ),
]
LLMKeyOverHTTP = Annotated[
    bool,
    typer.Option(
        "--llm-key-over-http",
        help="Send the API key to a plain-http server on another machine (refused otherwise: "
        "anyone on the way could read it).",
    ),
]
LLMImages = Annotated[
    int,
    typer.Option(
        "--llm-images",
        min=1,
        help="F's query 2 shows at most this many of the timesteps query 1 chose, as images: "
        "more let the LLM see more of the demo, at more tokens per annotation.",
    ),
]
NoCache = Annotated[
    bool, typer.Option("--no-cache", help="Ask the LLM again instead of reusing cached replies.")
]
LLMTimeout = Annotated[
    float, typer.Option("--llm-timeout", min=0.1, help="Seconds per LLM request.")
]
PromptDir = Annotated[
    Path | None,
    typer.Option(
        "--prompt-dir", help="Folder with your own keyframes/annotation/retarget .md templates."
    ),
]
Description = Annotated[
    str | None,
    typer.Option("--description", help="Task description for the LLM (default: the task's own)."),
]


def _llm_config(
    model: str, base_url: str | None, no_cache: bool, timeout: float, key_over_http: bool
) -> Any:
    from demoforge.llm.config import LLMConfig

    return _config(
        LLMConfig,
        model=model,
        base_url=base_url,
        use_cache=not no_cache,
        timeout_s=timeout,
        credentials_over_http=key_over_http,
    )


RGBDObjects = Annotated[
    str | None,
    typer.Option(
        "--objects",
        help='perceive: detector prompts, e.g. "green block, blue block". record --from-rgbd: '
        'NAME=PROMPT pairs for the task\'s objects, e.g. "green_block=green cube" (default: '
        "each name in words).",
    ),
]
MasksFrom = Annotated[
    str,
    typer.Option(
        "--masks",
        help="models (Grounding DINO + SAM) or recorded (the folder's masks/: a stand-in for "
        "the models, e.g. a simulator's segmentation).",
    ),
]
DetectorModel = Annotated[
    str | None,
    typer.Option(
        "--detector",
        help="Grounding DINO: Hugging Face name or local folder "
        "(default IDEA-Research/grounding-dino-tiny).",
    ),
]
SegmenterModel = Annotated[
    str | None,
    typer.Option(
        "--segmenter",
        help="SAM: Hugging Face name or local folder (default facebook/sam-vit-base).",
    ),
]


@contextlib.contextmanager
def _counting(description: str) -> Iterator[Callable[[int, int], None]]:
    """A progress bar, and the ``(done, total)`` callback that moves it."""
    with _progress() as progress:
        bar = progress.add_task(description, total=None)
        yield lambda done, total: progress.update(bar, completed=done, total=total)


@command()
def record(
    task: TaskName,
    output: Annotated[Path, typer.Option("--out", "-o", help="HDF5 file to write.")],
    num: Annotated[int, typer.Option("--num", "-n", min=1, help="Scripted demos to record.")] = 1,
    seed: Annotated[int, typer.Option("--seed", min=0, help="Scene seed of the first demo.")] = 0,
    from_trajectory: Annotated[
        Path | None,
        typer.Option(
            "--from-trajectory",
            help="CSV of t,x,y,z,gripper[,qx,qy,qz,qw] (metres) to import "
            "instead of running the scripted expert.",
        ),
    ] = None,
    scene: Annotated[
        Path | None,
        typer.Option(
            "--scene",
            help='JSON {"objects": {NAME: \\[x,y,z] or \\[x,y,z,qx,qy,qz,qw]}} placing the '
            "task's objects; required with --from-trajectory. With --from-rgbd: fixed poses of "
            "the objects perception does not look for (e.g. a goal marker).",
        ),
    ] = None,
    gripper_width: Annotated[
        bool,
        typer.Option(
            "--gripper-width",
            help="Read the CSV's gripper column as finger width (m), not a command in [-1, 1].",
        ),
    ] = False,
    from_rgbd: Annotated[
        Path | None,
        typer.Option(
            "--from-rgbd",
            help="Recorded RGB-D episode folder (docs/rgbd-format.md): object poses from "
            "perception, the robot from its frames.csv.",
        ),
    ] = None,
    objects: RGBDObjects = None,
    masks: MasksFrom = "models",
    detector: DetectorModel = None,
    segmenter: SegmenterModel = None,
    force: ForceFlag = False,
    robot_arm: RobotArm = None,
) -> None:
    """Record source demos: scripted expert demos, an imported trajectory, or an RGB-D episode."""
    from demoforge.generate.sources import RGBDOrigin, SourceRequest, record_source

    chosen = {"masks": masks, "detector": detector, "segmenter": segmenter}
    rgbd = None
    if from_rgbd is not None:
        rgbd = RGBDOrigin(from_rgbd, objects, {k: v for k, v in chosen.items() if v is not None})
    request = SourceRequest(
        task, output, num, seed, from_trajectory, scene, gripper_width, rgbd, robot_arm
    )
    if rgbd is not None:
        with _progress() as progress:
            bar = progress.add_task(f"perceiving {rgbd.folder.name}", total=None)
            made = record_source(request, force=force, on_frame=lambda _: progress.advance(bar))
        out.print(
            f"built 1 demo of {made.steps} steps from {rgbd.folder} ({made.perceived} objects, "
            f"{made.unposed} object-frames without a pose held from a neighbour) -> {output}",
            markup=False,
        )
        return
    if from_trajectory is not None:
        made = record_source(request, force=force)
        verdict = "[green]succeeded[/]" if made.successes else "[yellow]did NOT succeed[/]"
        out.print(
            f"imported {escape(str(from_trajectory))} as 1 demo of {made.steps} steps "
            f"({verdict}) -> {escape(str(output))}"
        )
        return
    with _progress() as progress:
        bar = progress.add_task(f"recording {task}", total=num)
        with _ctrl_c_says(  # the file is written whole or not at all
            lambda: (
                f"interrupted after {int(progress.tasks[0].completed)} of "
                f"{counted(num, 'demo')}; nothing written to {output}"
            )
        ):
            made = record_source(request, force=force, on_demo=lambda _: progress.advance(bar))
    out.print(
        f"recorded {counted(made.demos, f'{task} demo')} ({made.successes} successful) -> {output}",
        markup=False,
    )


def _perceive_config(rgbd: Path, prompts: tuple[str, ...], **fields: Any) -> Any:
    from demoforge.perception.perceive import PerceiveConfig

    chosen = {k: v for k, v in fields.items() if v is not None}
    return _config(PerceiveConfig, rgbd=rgbd, objects=prompts, **chosen)


@command()
def perceive(
    rgbd: Annotated[
        Path, typer.Option("--rgbd", help="RGB-D episode folder (docs/rgbd-format.md).")
    ],
    objects: RGBDObjects = None,
    llm: Annotated[
        str | None,
        typer.Option("--llm", help="Without --objects: the model that names the objects."),
    ] = None,
    description: Annotated[
        str | None,
        typer.Option("--description", help="With --llm: the task, e.g. 'stack green on blue'."),
    ] = None,
    llm_base_url: LLMBaseURL = None,
    llm_key_over_http: LLMKeyOverHTTP = False,
    no_cache: NoCache = False,
    llm_timeout: LLMTimeout = 60.0,
    prompt_dir: PromptDir = None,
    masks: MasksFrom = "models",
    detector: DetectorModel = None,
    segmenter: SegmenterModel = None,
    box_threshold: Annotated[
        float, typer.Option("--box-threshold", help="Smallest detection score kept, in [0, 1].")
    ] = 0.35,
    device: Annotated[str, typer.Option("--device", help="torch device of the models.")] = "cpu",
    seed: Annotated[int, typer.Option("--seed", min=0, help="Seed of registration.")] = 0,
    as_json: JsonFlag = False,
) -> None:
    """Object poses in every frame of an RGB-D episode (paper §III-F).

    Exits 1 when an object was never posed; the others are reported all the same.
    """
    from demoforge.perception.perceive import parse_objects, perceive_folder, poses_json

    config = _perceive_config(
        rgbd,
        parse_objects(objects or ""),
        masks=masks,
        detector=detector,
        segmenter=segmenter,
        box_threshold=box_threshold,
        device=device,
        seed=seed,
        llm=_llm_config(llm, llm_base_url, no_cache, llm_timeout, llm_key_over_http)
        if llm
        else None,
        description=description,
        prompt_dir=prompt_dir,
    )
    with _progress() as progress:
        bar = progress.add_task(f"perceiving {rgbd.name}", total=None)
        run = perceive_folder(config, on_frame=lambda _: progress.advance(bar))
    never = run.poses.never_posed()
    if as_json:
        out.print_json(json.dumps({"rgbd": str(rgbd), **poses_json(run)}))
    else:
        _print_poses(run)
    if never:
        raise typer.Exit(1)


def _print_poses(run: Any) -> None:
    from collections import Counter

    import numpy as np

    from demoforge.perception.track import PoseEstimate, PoseFailure

    source = " (named by the LLM)" if run.objects_from_llm else ""
    out.print(
        f"{len(run.poses.frames)} frames, objects{source}: {', '.join(run.objects)}", markup=False
    )
    table = Table("object", "posed", "no pose", "first pose [m]", "last pose [m]")
    for name in run.objects:
        rows = run.poses.results[name]
        posed = [r for r in rows if isinstance(r, PoseEstimate)]
        reasons = Counter(r.reason.value for r in rows if isinstance(r, PoseFailure))
        gaps = ", ".join(f"{n} {reason}" for reason, n in reasons.most_common()) or "-"
        ends = [np.array2string(p.pose.position, precision=3) for p in (posed[:1] + posed[-1:])]
        table.add_row(name, f"{len(posed)}/{len(rows)}", gaps, *(ends or ["-", "-"]))
    out.print(table)
    for message in run.poses.never_posed().values():
        out.print(f"[yellow]{escape(message)}[/]")


@command()
def inspect(
    path: Annotated[Path, typer.Argument(help="HDF5 dataset.")], as_json: JsonFlag = False
) -> None:
    """Show a dataset's demos, steps, keys, objects and success flags."""
    from demoforge.data.hdf5_layout import dataset_summary

    s = dataset_summary(path)
    if as_json:
        out.print_json(json.dumps(s.to_dict()))
        return
    out.print(
        f"[bold]{s.path}[/]: task {s.env_name}, {s.n_demos} demos, {s.total_steps} steps, "
        f"{s.n_successful} successful"
    )
    out.print(
        f"objects: {', '.join(s.object_names)}   cameras: {', '.join(s.cameras) or '-'}",
        markup=False,
    )
    out.print(f"obs keys: {', '.join(s.obs_keys)}", markup=False)
    table = Table("demo", "steps", "success", "source")
    for d in s.demos:
        table.add_row(d.name, str(d.num_samples), str(d.success), d.source)
    out.print(table)


@command()
def replay(
    path: Annotated[Path, typer.Argument(help="HDF5 dataset.")],
    task: TaskName,
    robot_arm: RobotArm = None,
    as_json: JsonFlag = False,
) -> None:
    """Re-execute each demo's stored actions from its stored scene; report success per demo.

    Exits 1 if any demo fails on replay: the stored demo is not faithful.
    """
    from demoforge.data.sources import replay_dataset

    with _progress() as progress:
        bar = progress.add_task(f"replaying {path.name}", total=None)
        results = replay_dataset(
            path,
            task,
            on_result=lambda _, total: progress.update(bar, advance=1, total=total),
            arm=robot_arm,
        )
    ok = sum(r.replay_success for r in results)
    if as_json:
        out.print_json(
            json.dumps(
                {
                    "path": str(path),
                    "task": task,
                    "demos": len(results),
                    "replay_successes": ok,
                    "per_demo": [r.to_dict() for r in results],
                }
            )
        )
    else:
        table = Table("demo", "steps", "stored success", "replay success")
        for r in results:
            table.add_row(
                r.name,
                str(r.num_samples),
                str(r.stored_success),
                "[green]yes[/]" if r.replay_success else "[red]no[/]",
            )
        out.print(table)
        out.print(f"{ok} of {counted(len(results), 'demo')} replay to success", markup=False)
    if ok < len(results):
        raise typer.Exit(1)


@command()
def annotate(
    source: Annotated[Path, typer.Option("--source", "-s", help="HDF5 file of source demos.")],
    output: Annotated[
        Path, typer.Option("--out", "-o", help="Folder for the annotation JSON files.")
    ],
    annotator: Annotated[
        str,
        typer.Option(
            "--annotator",
            help=f"Which annotator. {annotators_help()}.",
        ),
    ] = "heuristic",
    num: Annotated[int, typer.Option("--num", "-n", min=1, help="Annotations to make.")] = 1,
    seed: Annotated[
        int, typer.Option("--seed", min=0, help="Seed of the annotators' choices.")
    ] = 0,
    description: Description = None,
    llm: LLMModel = "gpt-4o",
    llm_base_url: LLMBaseURL = None,
    llm_key_over_http: LLMKeyOverHTTP = False,
    no_cache: NoCache = False,
    llm_timeout: LLMTimeout = 60.0,
    prompt_dir: PromptDir = None,
    max_attempts: Annotated[
        int,
        typer.Option("--max-attempts", min=1, help="Tries per LLM annotation (reject and retry)."),
    ] = 3,
    llm_images: LLMImages = 8,
) -> None:
    """Annotate source demos: key poses, their objects and how each adapts to a new scene."""
    from demoforge.annotate.batch import annotate_source

    llm_config = (
        _llm_config(llm, llm_base_url, no_cache, llm_timeout, llm_key_over_http)
        if annotator == "llm"
        else None
    )
    paths = annotate_source(
        source,
        output,
        annotator=annotator,
        num=num,
        seed=seed,
        llm=llm_config,
        description=description,
        prompt_dir=prompt_dir,
        max_attempts=max_attempts,
        max_images=llm_images,
    )
    for path in paths:
        out.print(f"wrote {path}", markup=False)


@command()
def generate(
    task: TaskName,
    source: Annotated[Path, typer.Option("--source", "-s", help="HDF5 file of source demos.")],
    num_demos: Annotated[
        int, typer.Option("--num-demos", "-n", min=1, help="Successful demos to make.")
    ],
    output: Annotated[
        Path, typer.Option("--out", "-o", help="Run folder: demos.hdf5, annotations/, stats.json.")
    ],
    annotator: Annotated[
        str,
        typer.Option(
            "--annotator",
            help=f"How new scenes get their plans. {annotators_help()}.",
        ),
    ] = "heuristic",
    workers: Annotated[
        int, typer.Option("--workers", "-w", min=1, help="Rollouts in parallel.")
    ] = 1,
    backend: Annotated[str, typer.Option("--backend", help="local (processes) or ray.")] = "local",
    ray_address: Annotated[
        str | None,
        typer.Option("--ray-address", help="Ray cluster to join (default: a local one)."),
    ] = None,
    seed: Annotated[
        int, typer.Option("--seed", min=0, help="Seed of every choice the run makes.")
    ] = 0,
    images: Annotated[
        bool, typer.Option("--images/--no-images", help="Store overview images.")
    ] = False,
    max_attempts: Annotated[
        int | None,
        typer.Option(
            "--max-attempts",
            min=1,
            help="Stop after this many rollouts (default 20 per demo, >= 100).",
        ),
    ] = None,
    resume: Annotated[bool, typer.Option("--resume", help="Continue the run in --out.")] = False,
    retarget: Annotated[
        str,
        typer.Option(
            "--retarget",
            help="With --annotator llm: llm (one call per scene, the paper's G; it reads the "
            "image) or compiled (the annotation's object rules applied geometrically, no call "
            "per scene).",
        ),
    ] = "llm",
    description: Description = None,
    llm: LLMModel = "gpt-4o",
    llm_base_url: LLMBaseURL = None,
    llm_key_over_http: LLMKeyOverHTTP = False,
    no_cache: NoCache = False,
    llm_timeout: LLMTimeout = 60.0,
    prompt_dir: PromptDir = None,
    annotation_attempts: Annotated[
        int,
        typer.Option(
            "--annotation-attempts", min=1, help="Tries per LLM annotation (reject and retry)."
        ),
    ] = 3,
    llm_images: LLMImages = 8,
    robot: Annotated[
        Path | None,
        typer.Option(
            "--robot",
            help="Hardware set-up YAML (see demoforge.robot.setup): roll out on the robot, one "
            "attempt at a time; the terminal asks you to set up each scene and to judge it.",
        ),
    ] = None,
    robot_arm: RobotArm = None,
    bandit: Annotated[
        str,
        typer.Option(
            "--bandit",
            help="The add-an-annotation rule: paper (E_add > E_T: most successes per rollout; "
            "annotations count as free) or cost-aware (most successes per unit cost, an "
            "annotation priced by its LLM tokens and latency against --rollout-cost).",
        ),
    ] = "paper",
    rollout_cost: Annotated[
        float | None,
        typer.Option(
            "--rollout-cost",
            help="Seconds one rollout costs (default: measured from the run; on --robot, set "
            "the operator's time per attempt).",
        ),
    ] = None,
    hour_price: Annotated[
        float | None,
        typer.Option(
            "--hour-price",
            help="USD an hour of rollouts costs, which prices LLM dollars against rollout "
            "time (default 0.05 in simulation, 50 on --robot).",
        ),
    ] = None,
    validate: Annotated[
        str,
        typer.Option(
            "--validate",
            help="Check each plan before it runs (reach by the arm's IK, the table, "
            "collisions of the fingers and of a carried object): off, warn (journal the "
            "faults, roll out anyway) or reject (a faulty plan is a failed attempt that "
            "moves nothing). A task without the shapes for it (a robot set-up, so far) says "
            "so and goes unchecked; the robot's own limits still refuse an unsafe plan.",
        ),
    ] = "off",
) -> None:
    """Generate demos: retarget and warp the source demo to new scenes, keep the successes."""
    from demoforge.generate.config import GenerateConfig
    from demoforge.generate.loop import generate as run_generation

    llm_config = (
        _llm_config(llm, llm_base_url, no_cache, llm_timeout, llm_key_over_http)
        if annotator == "llm"
        else None
    )
    config = _config(
        GenerateConfig,
        task=task,
        source=source,
        num_demos=num_demos,
        out=output,
        annotator=annotator,
        workers=workers,
        backend=backend,
        ray_address=ray_address,
        seed=seed,
        images=images,
        max_attempts=max_attempts,
        llm=llm_config,
        retarget=retarget,
        description=description,
        prompt_dir=prompt_dir,
        llm_annotation_attempts=annotation_attempts,
        llm_max_images=llm_images,
        robot=robot,
        robot_arm=robot_arm,
        bandit=bandit,
        rollout_cost=rollout_cost,
        hour_price=hour_price,
        validate_plans=validate,
    )
    with _progress(quiet=robot is not None) as progress:  # a bar would redraw over the prompts
        bar = progress.add_task(f"generating {task}", total=num_demos)
        saved = [0]

        def show(stats: dict[str, Any]) -> None:
            rate = stats["success_rate"] or 0.0
            saved[0] = stats["successes"]
            progress.update(
                bar,
                completed=stats["successes"],
                description=f"generating {task}: {stats['attempts']} attempts, {rate:.0%} success",
            )

        with _ctrl_c_says(
            lambda: (
                f"interrupted after {_kept_demos(output, saved[0])} of "
                f"{counted(num_demos, 'demo')}; rerun with --resume to continue"
            )
        ):
            result = run_generation(config, resume=resume, on_progress=show)
    if result.aborted:
        raise DemoforgeError(result.message)
    _report_generation(result)
    if not result.complete:
        raise typer.Exit(1)


def _kept_demos(output: Path, shown: int) -> int:
    """The demos a run has kept: its ``stats.json`` count, which the progress bar may trail."""
    from demoforge.generate.store import RunFolder

    try:
        return max(shown, int(RunFolder(output).stats().get("successes", 0)))
    except (DemoforgeError, OSError, TypeError, ValueError):
        return shown


def _report_generation(result: Any) -> None:
    stats = result.stats
    out.print(
        f"{result.message}; {stats['attempts']} attempts, success rate "
        f"{(stats['success_rate'] or 0):.1%}; stats in {result.store.stats_path}",
        markup=False,
    )
    unmet = stats.get("unmet_criteria") or {}
    if unmet:
        named = ", ".join(f"{name} {count}" for name, count in unmet.items())
        out.print(f"failed rollouts left unmet: {named}", markup=False)
    _report_llm_usage(stats.get("llm") or {})
    per_success = (stats.get("cost") or {}).get("per_success_usd")
    if per_success:
        out.print(
            f"cost per success: {usd(per_success['total'])} (rollouts "
            f"{usd(per_success['rollouts'])}, LLM {usd(per_success['llm'])}) at "
            f"{usd(stats['cost']['hour_price_usd'])} an hour of rollouts",
            markup=False,
        )


def _report_llm_usage(usage: dict[str, Any]) -> None:
    """One line of LLM calls, tokens and cost; nothing when no LLM was asked."""
    if usage:
        cost = usage.get("cost_usd")
        out.print(
            f"LLM: {usage.get('calls', 0):.0f} calls ({usage.get('cached_calls', 0):.0f} cached), "
            f"{usage.get('prompt_tokens', 0):.0f} + {usage.get('completion_tokens', 0):.0f} tokens"
            + (f", about ${cost:.2f}" if cost is not None else ""),
            markup=False,
        )


@command("llm-check")
def llm_check(
    llm: LLMModel = "gpt-4o",
    llm_base_url: LLMBaseURL = None,
    llm_key_over_http: LLMKeyOverHTTP = False,
    llm_timeout: LLMTimeout = 20.0,
    as_json: JsonFlag = False,
) -> None:
    """Send one small request: report the model, latency, and whether images and JSON work."""
    from demoforge.llm.check import check_llm

    report = check_llm(_llm_config(llm, llm_base_url, True, llm_timeout, llm_key_over_http))
    if as_json:
        out.print_json(json.dumps(report.to_dict()))
    else:
        yes = {True: "[green]yes[/]", False: "[red]no[/]", None: "?"}
        out.print(
            f"model {escape(report.model)} at {escape(report.base_url)}: "
            f"{report.latency_s:.2f} s; text {yes[report.text_ok]}, images "
            f"{yes[report.images_ok]}, structured output {yes[report.structured_ok]} "
            f"(json_schema {yes[report.json_schema_supported]})"
        )
        if report.error:  # the server's words: text, never markup
            out.print(f"[yellow]{escape(report.error)}[/]")
    if not report.ok:
        raise typer.Exit(1)


@command()
def export(
    path: Annotated[Path, typer.Argument(help="HDF5 dataset, e.g. a run's demos.hdf5.")],
    fmt: Annotated[
        str,
        typer.Option(
            "--format", "-f", help="robomimic (HDF5 + next_obs) or lerobot (LeRobot v3.0)."
        ),
    ],
    output: Annotated[
        Path, typer.Option("--out", "-o", help="Folder to create (must not exist yet).")
    ],
    fps: Annotated[
        int | None,
        typer.Option(
            "--fps",
            min=1,
            help="LeRobot frame rate [Hz] (default: the task's control rate, 25 for the block "
            "tasks, 20 for the robosuite tasks).",
        ),
    ] = None,
    video: Annotated[
        bool,
        typer.Option("--video", help="LeRobot: store each camera as mp4 instead of PNG frames."),
    ] = False,
    repo_id: Annotated[
        str | None,
        typer.Option("--repo-id", help="LeRobot dataset name (default demoforge/<task>)."),
    ] = None,
    no_next_obs: Annotated[
        bool, typer.Option("--no-next-obs", help="robomimic: leave out the next_obs groups.")
    ] = False,
    seed: Annotated[
        int, typer.Option("--seed", min=0, help="robomimic: seed of the train/valid split.")
    ] = 0,
) -> None:
    """Export a dataset for training elsewhere: robomimic HDF5 or a LeRobot dataset."""
    from demoforge.data.export_common import export_dataset

    with _counting(f"exporting {path.name} as {fmt}") as on_progress:
        result = export_dataset(
            path,
            output,
            fmt,
            fps=fps,
            video=video,
            repo_id=repo_id,
            seed=seed,
            next_obs=not no_next_obs,
            on_progress=on_progress,
        )
    kind = " (camera video)" if result.video else ""
    out.print(
        f"exported {counted(result.n_episodes, 'episode')}, {counted(result.n_frames, 'frame')} as "
        f"{result.format.value}{kind} -> {result.out}",
        markup=False,
    )


@command()
def render(
    dataset: Annotated[Path, typer.Argument(help="HDF5 dataset, e.g. a run's demos.hdf5.")],
    output: Annotated[
        Path, typer.Option("--out", "-o", help="HDF5 file to write (DATASET is only read).")
    ],
    camera: Annotated[
        str,
        typer.Option(
            "--camera",
            "-c",
            help="A camera of the task (see `demoforge tasks`), or with --camera-pose the name "
            "of the new one. Its images are added, or replaced where the dataset has them.",
        ),
    ] = "overview",
    camera_pose: Annotated[
        str | None,
        typer.Option(
            "--camera-pose",
            metavar="EX,EY,EZ,TX,TY,TZ",
            help="A new viewpoint: the camera's eye and the point it looks at, world frame (m).",
        ),
    ] = None,
    fov: Annotated[
        float,
        typer.Option(
            "--fov", min=1, max=170, help="Vertical field of view of --camera-pose (degrees)."
        ),
    ] = 60.0,
    size: Annotated[
        int, typer.Option("--size", min=1, help="Image width and height (px), at most 1024.")
    ] = 128,
    workers: Annotated[
        int, typer.Option("--workers", "-w", min=1, help="Processes drawing demos in parallel.")
    ] = 1,
    force: ForceFlag = False,
) -> None:
    """Draw a camera's images into a copy of a dataset, by replaying each demo.

    Each demo's stored actions are replayed from its stored scene; a demo whose replay strays
    from its stored states is an error, and nothing is written. Train on a new viewpoint
    without generating again.
    """
    from demoforge.core.camera import CameraView, check_image_size
    from demoforge.data.render import render_dataset

    view: str | CameraView = camera
    _config(check_image_size, size, size)
    if camera_pose is not None:
        view = _config(CameraView.parse, camera, camera_pose, fov=fov, width=size, height=size)
    with _counting(f"drawing {camera} for {dataset.name}") as on_demo:
        n_demos = render_dataset(
            dataset,
            output,
            view,
            size=(size, size),
            workers=workers,
            force=force,
            on_demo=on_demo,
        )
    out.print(
        f"drew {camera} ({size}x{size}) for {counted(n_demos, 'demo')} -> {output}", markup=False
    )


@command()
def report(
    run_dir: Annotated[Path, typer.Argument(help="Run folder (the --out of `generate`).")],
) -> None:
    """Write RUN_DIR/report.html (self-contained) and its figures as RUN_DIR/report/*.png.

    Both are derived from the run and rewritten on every call.
    """
    from demoforge.report.build import write_report

    result = write_report(run_dir)
    out.print(
        f"wrote {result.html} ({len(result.figures)} figures in {result.html.parent}/report)",
        markup=False,
    )


@command()
def video(
    path: Annotated[Path, typer.Argument(help="Run folder or HDF5 dataset.")],
    demo: Annotated[int, typer.Option("--demo", "-d", min=0, help="Demo index (demo_<i>).")],
    output: Annotated[
        Path | None,
        typer.Option(
            "--out", "-o", help="Video file: .mp4, or .gif (default RUN/videos/demo_<i>.mp4)."
        ),
    ] = None,
    fps: Annotated[
        float | None,
        typer.Option(
            "--fps",
            min=0.1,
            help="Frames per second (default: the task's control rate, real time).",
        ),
    ] = None,
    camera: Annotated[
        str | None, typer.Option("--camera", help="Camera to show (default: the first).")
    ] = None,
    force: ForceFlag = False,
) -> None:
    """Write a demo's stored camera images as a video (mp4; GIF without imageio-ffmpeg)."""
    from demoforge.report.video import write_demo_video

    result = write_demo_video(path, demo, output, fps=fps, camera=camera, force=force)
    out.print(
        f"wrote {result.n_frames} frames of {result.camera} at {result.fps:g} fps -> {result.path}",
        markup=False,
    )


@command()
def train(
    data: Annotated[Path, typer.Option("--data", "-d", help="HDF5 dataset, e.g. RUN/demos.hdf5.")],
    output: Annotated[
        Path,
        typer.Option("--out", "-o", help="Policy folder: policy.pt, loss.json/.csv/.png."),
    ],
    policy_name: Annotated[
        str,
        typer.Option(
            "--policy",
            help="Policy family, and what it sees at every step: mlp (chunked residual MLP, "
            "the default) and act (ACT, a transformer CVAE) see the robot's own state and the "
            "ground-truth pose of every object, as the simulator knows it (no camera unless "
            "--images); vision (the chunked MLP) sees the camera's images and the robot's own "
            "state (end-effector pose, gripper), no object poses: what a real robot's policy "
            "has, and the paper's.",
        ),
    ] = "mlp",
    num_demos: Annotated[
        int | None,
        typer.Option("--num-demos", "-n", min=1, help="Train on the first K demos (default all)."),
    ] = None,
    epochs: Annotated[
        int | None,
        typer.Option(
            "--epochs",
            min=1,
            help="Passes over the data (default: the family's, and at least its fewest "
            "optimiser steps: mlp and act 100 epochs and 6000 steps, vision 30 and 6000).",
        ),
    ] = None,
    steps: Annotated[
        int | None,
        typer.Option("--steps", min=1, help="Optimiser steps instead of --epochs."),
    ] = None,
    seed: Annotated[
        int, typer.Option("--seed", min=0, help="Seed of initial weights, batches, dropout.")
    ] = 0,
    batch_size: Annotated[int, typer.Option("--batch-size", min=1, help="Minibatch size.")] = 256,
    lr: Annotated[float, typer.Option("--lr", min=0.0, help="Peak learning rate (AdamW).")] = 1e-3,
    chunk_size: Annotated[
        int | None,
        typer.Option("--chunk-size", min=1, help="Actions predicted per query, K (default 20)."),
    ] = None,
    kl_weight: Annotated[
        float | None,
        typer.Option("--kl-weight", min=0.0, help="Weight of ACT's KL term (act only; 10)."),
    ] = None,
    obs_noise: Annotated[
        float,
        typer.Option("--obs-noise", min=0.0, help="Std of noise on the normalised states."),
    ] = 0.0,
    eef_shift: Annotated[
        float | None,
        typer.Option(
            "--eef-shift",
            min=0.0,
            help="Std (m) of the corrective shift of the observed end effector, goals kept "
            "(default 0.01; 0 turns it off).",
        ),
    ] = None,
    keep_idle: Annotated[
        bool,
        typer.Option("--keep-idle", help="Also train on idle steps (waits in one state)."),
    ] = False,
    images: Annotated[
        bool | None,
        typer.Option(
            "--images/--no-images",
            help="mlp, act: also read the camera (conv encoder); vision always does.",
        ),
    ] = None,
    camera: Annotated[
        str | None,
        typer.Option("--camera", help="The camera the policy reads (default overview)."),
    ] = None,
    image_size: Annotated[
        int | None,
        typer.Option(
            "--image-size",
            min=1,
            help="Images are resized to this many px a side (default 64; vision 84).",
        ),
    ] = None,
    image_shift: Annotated[
        int | None,
        typer.Option(
            "--image-shift",
            min=0,
            help="Largest random shift (px) of a training image (default 4; 0 turns it off).",
        ),
    ] = None,
    position_loss: Annotated[
        float | None,
        typer.Option(
            "--position-loss",
            min=0.0,
            help="Weight of the training-only loss that makes the image features give every "
            "object's position (images only; the policy never reads the poses; 0 turns it off).",
        ),
    ] = None,
    image_features: Annotated[
        str | None,
        typer.Option(
            "--image-features",
            help="How an image becomes features: flat (the conv map, flattened) or keypoints "
            "(spatial-softmax keypoints).",
        ),
    ] = None,
    keypoint_presence: Annotated[
        bool | None,
        typer.Option(
            "--keypoint-presence/--no-keypoint-presence",
            help="Keypoints only: each keypoint's map also gives how strongly it finds what it "
            "looks for, beside where (default: vision on, mlp off).",
        ),
    ] = None,
    position_head: Annotated[
        str | None,
        typer.Option(
            "--position-head",
            help="The position loss's head: linear, or mlp (one hidden layer; it can tell which "
            "block is which by what else the image shows; default: vision mlp, mlp linear).",
        ),
    ] = None,
    position_inputs: Annotated[
        bool | None,
        typer.Option(
            "--position-inputs/--no-position-inputs",
            help="Images only: the policy also reads the object positions its position head "
            "estimates from the image (needs --position-loss or --pretrain-scenes).",
        ),
    ] = None,
    pretrain_scenes: Annotated[
        int | None,
        typer.Option(
            "--pretrain-scenes",
            min=0,
            help="Images only: first teach the image encoder where every object is in this "
            "many scenes the task's simulator samples and draws (no demos; default: vision "
            "10000, 0 for images read by mlp or act; 0: none).",
        ),
    ] = None,
    threads: Annotated[
        int, typer.Option("--threads", min=1, help="torch CPU threads (1 is best on a busy CPU).")
    ] = 1,
    force: Annotated[bool, typer.Option("--force", help="Replace an existing policy.")] = False,
) -> None:
    """Train a policy (default: a chunked MLP; --policy act for ACT) on generated demos.

    What the policy sees is stored in its checkpoint and printed by `demoforge evaluate`.
    """
    from demoforge.policy.deps import require_torch
    from demoforge.policy.families import policy_family

    family = policy_family(policy_name)  # an unknown name is one line listing the families
    require_torch()  # a missing IL extra is one line naming it, not an ImportError
    from demoforge.policy.training import TrainConfig, train_policy

    given_settings = (("use_images", images), ("camera", camera), ("image_size", image_size),
                      ("chunk_size", chunk_size), ("object_position_loss", position_loss),
                      ("position_inputs", position_inputs),
                      ("image_features", image_features),
                      ("keypoint_presence", keypoint_presence),
                      ("position_head", position_head))  # fmt: skip
    settings: dict[str, Any] = {
        k: v for k, v in (*given_settings, ("kl_weight", kl_weight)) if v is not None
    }
    _require_family_settings(family.name, settings)
    policy = _config(family.config, **settings)
    given = (("epochs", epochs), ("steps", steps), ("eef_shift", eef_shift),
             ("image_shift", image_shift))  # fmt: skip
    optional = {k: v for k, v in given if v is not None}
    config = _config(
        TrainConfig,
        data=data,
        out=output,
        num_demos=num_demos,
        seed=seed,
        batch_size=batch_size,
        lr=lr,
        obs_noise=obs_noise,
        keep_idle=keep_idle,
        pretrain_scenes=pretrain_scenes,
        threads=threads,
        policy=policy,
        force=force,
        **optional,
    )
    with _progress() as progress:
        bar = progress.add_task("training", total=config.epochs)  # None: unknown until loaded

        def show(row: Any, epochs: int) -> None:
            kl = f", KL {row.kl:.3g}" if family.name == "act" else ""
            progress.update(
                bar,
                total=epochs,
                completed=row.epoch,
                description=f"training: epoch {row.epoch}/{epochs}, loss {row.loss:.4g}"
                f" (L1 {row.l1:.3g}{kl})",
            )

        result = train_policy(config, on_epoch=show)
    out.print(
        f"trained on {counted(result.n_demos, 'demo')} ({result.n_frames} steps) for "
        f"{counted(result.epochs, 'epoch')} in {result.seconds:.0f} s ({result.samples_per_s:.0f} "
        f"samples/s); policy {family.name}, final loss {result.curve[-1].loss:.4g}; checkpoint "
        f"{result.checkpoint}, loss curve {result.out / 'loss.png'}",
        markup=False,
    )
    out.print(f"the policy sees {result.sees}", markup=False)


def _parse_step_range(value: str) -> tuple[int, int]:
    parts = value.replace(",", " ").split()
    if len(parts) != 2 or not all(p.isdigit() for p in parts):
        raise DemoforgeError(f"--disturb-steps takes two steps FIRST,LAST like 5,20; got {value!r}")
    return int(parts[0]), int(parts[1])


def _parse_seeds(values: list[str] | None) -> tuple[int, ...]:
    if not values:
        return (0,)
    seeds = []
    for value in values:
        for part in value.replace(",", " ").split():
            if not part.isdigit():
                raise DemoforgeError(
                    f"--seeds takes non-negative integers like 0,1,2; got {part!r}"
                )
            seeds.append(int(part))
    return tuple(seeds)


@command()
def evaluate(
    task: TaskName,
    agent: Annotated[
        str,
        typer.Option(
            "--agent",
            help="il (the trained policy), ff (the run's best annotation, open loop) or "
            "ensemble (ff corrected by il, paper §III-E).",
        ),
    ],
    episodes: Annotated[int, typer.Option("--episodes", "-n", min=1, help="Episodes per seed.")],
    policy: Annotated[
        Path | None,
        typer.Option("--policy", "-p", help="Policy folder or policy.pt (il, ensemble)."),
    ] = None,
    annotations: Annotated[
        Path | None,
        typer.Option("--annotations", "-a", help="Generation run folder (ff, ensemble)."),
    ] = None,
    seeds: Annotated[
        list[str] | None,
        typer.Option("--seeds", help="Evaluation seeds, e.g. 0,1,2 (default 0); each is a trial."),
    ] = None,
    temporal: Annotated[
        str,
        typer.Option("--temporal", help="IL temporal ensembling: adaptive, exponential or none."),
    ] = "adaptive",
    grasp_distance: Annotated[
        float | None,
        typer.Option(
            "--grasp-distance",
            help="Ensemble: the policy's next grasp agrees with one of the plan's this close "
            "(m) (default: EnsembleConfig's, chosen in benchmarks/results/ensemble-tuning.md).",
        ),
    ] = None,
    heading_distance: Annotated[
        float | None,
        typer.Option(
            "--heading-distance",
            help="Ensemble: the end of the policy's chunk agrees with one of the plan's next "
            "goals this close (m), while the plan's fingers are open (default: EnsembleConfig's;"
            " none there: chunk ends are not judged).",
        ),
    ] = None,
    approach: Annotated[
        int | None,
        typer.Option(
            "--approach",
            min=0,
            help="Ensemble: the policy's grasps are judged only this many steps or fewer "
            "before a plan grasp.",
        ),
    ] = None,
    steadiness: Annotated[
        float | None,
        typer.Option(
            "--steadiness",
            help="Ensemble: a handover needs the window's disagreeing headings within this "
            "of their mean (m).",
        ),
    ] = None,
    window: Annotated[
        int | None,
        typer.Option("--window", min=1, help="Ensemble: disagreeing steps before IL takes over."),
    ] = None,
    lookahead: Annotated[
        int | None,
        typer.Option(
            "--lookahead",
            min=0,
            help="Ensemble: plan goals ahead the policy's heading is compared with.",
        ),
    ] = None,
    moved_distance: Annotated[
        float | None,
        typer.Option(
            "--moved-distance",
            min=0.0,
            help="Ensemble, beside a policy given object poses: an object the hand has not "
            "come near that has moved this far (m) from where the plan put it hands control to "
            "the policy at once (0: no such test).",
        ),
    ] = None,
    rejoin: Annotated[
        bool | None,
        typer.Option(
            "--rejoin/--no-rejoin",
            help="Ensemble: go back to the plan from IL where it fits again (the paper's "
            "re-attachment; default off: the policy keeps control once it has it).",
        ),
    ] = None,
    rejoin_distance: Annotated[
        float | None,
        typer.Option(
            "--rejoin-distance",
            help="Ensemble, --rejoin: a plan goal this close to the policy's goal (m) may be "
            "rejoined.",
        ),
    ] = None,
    disturb: Annotated[
        float | None,
        typer.Option(
            "--disturb",
            help="Move one loose object of each scene by this many metres in a random "
            "horizontal direction, before the robot touches it (block tasks); the same "
            "disturbance for every agent on a scene.",
        ),
    ] = None,
    disturb_steps: Annotated[
        str | None,
        typer.Option(
            "--disturb-steps", help="--disturb: the step is drawn from FIRST,LAST (5,20)."
        ),
    ] = None,
    max_steps: Annotated[
        int | None, typer.Option("--max-steps", min=1, help="Steps per episode (default: budget).")
    ] = None,
    retarget: Annotated[
        str,
        typer.Option(
            "--retarget",
            help="How the ff plan (ff, ensemble) reaches each scene: compiled (the "
            "annotation's object rules applied geometrically, no LLM call) or llm (the "
            "paper's feed-forward agent: G, one LLM call per episode, reading the scene's "
            "image; needs a source demo with images).",
        ),
    ] = "compiled",
    description: Description = None,
    llm: LLMModel = "gpt-4o",
    llm_base_url: LLMBaseURL = None,
    llm_key_over_http: LLMKeyOverHTTP = False,
    no_cache: NoCache = False,
    llm_timeout: LLMTimeout = 60.0,
    prompt_dir: PromptDir = None,
    robot_arm: RobotArm = None,
    as_json: JsonFlag = False,
) -> None:
    """Evaluate an agent: success rate, mean ± std over seeds, on scenes unseen in generation."""
    from demoforge.policy.disturb import DisturbConfig
    from demoforge.policy.ensemble import EnsembleConfig
    from demoforge.policy.evaluate import EvaluateConfig
    from demoforge.policy.evaluate import evaluate as run_evaluation
    from demoforge.policy.temporal import TemporalConfig

    temporal_config = _config(TemporalConfig, kind=temporal)
    given = {"grasp_distance": grasp_distance, "heading_distance": heading_distance,
             "window": window, "lookahead": lookahead, "approach": approach,
             "steadiness": steadiness, "rejoin": rejoin,
             "rejoin_distance": rejoin_distance}  # fmt: skip
    given = {k: v for k, v in given.items() if v is not None}
    if moved_distance is not None:
        given["moved_distance"] = moved_distance or None  # 0: off
    ensemble_config = _config(EnsembleConfig, **given)
    steps = {} if disturb_steps is None else {"steps": _parse_step_range(disturb_steps)}
    disturb_config = None if disturb is None else _config(DisturbConfig, disturb, **steps)
    config = _config(
        EvaluateConfig,
        task=task,
        agent=agent,
        episodes=episodes,
        seeds=_parse_seeds(seeds),
        policy=policy,
        annotations=annotations,
        temporal=temporal_config,
        ensemble=ensemble_config,
        disturb=disturb_config,
        max_steps=max_steps,
        robot_arm=robot_arm,
        retarget=retarget,
        llm=(
            _llm_config(llm, llm_base_url, no_cache, llm_timeout, llm_key_over_http)
            if retarget == "llm"
            else None
        ),
        description=description,
        prompt_dir=prompt_dir,
    )
    with _progress() as progress:
        total = config.episodes * len(config.seeds)
        bar = progress.add_task(f"evaluating {agent} on {task}", total=total)
        done: list[bool] = []

        def show(result: Any) -> None:
            done.append(result.success)
            progress.update(
                bar,
                advance=1,
                description=f"evaluating {agent} on {task}: {sum(done)}/{len(done)} succeeded",
            )

        report = run_evaluation(config, on_episode=show)
    if as_json:
        out.print_json(json.dumps(report.to_dict()))
        return
    table = Table("seed", "episodes", "successes", "success rate")
    for seed, rate in zip(report.seeds, report.success_rates, strict=True):
        n = report.episodes_per_seed
        table.add_row(str(seed), str(n), str(round(rate * n)), f"{rate:.1%}")
    out.print(table)
    spread = f" ± {100 * report.std:.1f}" if len(report.seeds) > 1 else ""  # one seed: none
    out.print(
        f"{agent} on {task}: success {100 * report.mean:.1f}{spread} % "
        f"over {counted(len(report.seeds), 'seed')} x "
        f"{counted(report.episodes_per_seed, 'episode')}",
        markup=False,
    )
    out.print(f"{agent} sees {report.sees}", markup=False)
    _report_llm_usage(report.llm_usage)


def _fail(message: str, code: int = 2) -> None:
    err.print(f"[red]error:[/] {escape(message)}", highlight=False, soft_wrap=True)
    sys.exit(code)


@contextlib.contextmanager
def _ctrl_c_says(message: Callable[[], str]) -> Iterator[None]:
    """Turn Ctrl-C (or SIGTERM) into :class:`Interrupted` with ``message()``.

    Also when a C extension wrapped it: a KeyboardInterrupt raised while numba loads its cached
    kernel comes out as a SystemError caused by it.
    """
    try:
        yield
    except BaseException as exc:
        chain: list[BaseException] = []
        link: BaseException | None = exc
        while link is not None and link not in chain:
            chain.append(link)
            link = link.__cause__ or link.__context__
        if not any(isinstance(link, KeyboardInterrupt) for link in chain):
            raise
        raise Interrupted(message()) from None


def _terminate(signum: int, frame: Any) -> None:
    raise KeyboardInterrupt  # SIGTERM (a scheduler, docker stop) ends a command as Ctrl-C does


def _deliver_swallowed_interrupt(unraisable: Any) -> None:
    """A ``sys.unraisablehook`` that hands a swallowed Ctrl-C back to the main thread.

    A KeyboardInterrupt that lands while a finaliser or a weakref callback runs cannot
    propagate: Python reports it as unraisable and goes on, so the command would ignore the
    Ctrl-C. It is raised again in the main thread a moment later, from a timer thread: raised
    at once, it would land in this hook and be swallowed again.
    """
    if isinstance(unraisable.exc_value, KeyboardInterrupt):
        timer = threading.Timer(0.01, _thread.interrupt_main)
        timer.daemon = True
        timer.start()
        return
    sys.__unraisablehook__(unraisable)


def main(args: list[str] | None = None) -> None:
    """Console-script entry point: every error is one line on stderr."""
    signal.signal(signal.SIGTERM, _terminate)
    sys.unraisablehook = _deliver_swallowed_interrupt
    try:
        code = app(args=args, prog_name="demoforge", standalone_mode=False)
    except Interrupted as exc:
        err.print(f"[yellow]{escape(str(exc))}[/]", highlight=False, soft_wrap=True)
        sys.exit(exc.exit_code)
    except DemoforgeError as exc:
        _fail(str(exc))
    except typer.TyperException as exc:  # usage errors: a bad or missing option or argument
        ctx = getattr(exc, "ctx", None)
        hint = f"; see '{ctx.command_path} --help'" if ctx is not None else ""
        _fail(f"{exc.format_message().rstrip('.')}{hint}")
    except typer.Abort:  # input ended at a prompt
        _fail("aborted: input ended")
    if code == Interrupted.exit_code:  # Ctrl-C anywhere else (typer turns it into exit 130)
        err.print("[yellow]interrupted[/]")
    if isinstance(code, int) and code:
        sys.exit(code)
