"""``demoforge report D``: compute the series, draw the figures, write ``D/report.html``.

The side effects live here: reading the run folder and its datasets, writing
``D/report.html`` (self-contained) and each figure as ``D/report/<name>.png``. Both are
derived from the run and rewritten on every call.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from demoforge.core import Demo
from demoforge.data.atomic import AtomicOutput, write_text_atomic
from demoforge.errors import DemoforgeError
from demoforge.generate.store import recorded_source, settings_in_use
from demoforge.report import plots
from demoforge.report.html import Figure, Table, render_page
from demoforge.report.run_data import (
    PosePath,
    RunData,
    annotation_of,
    best_annotation,
    generated_path,
    load_run,
    source_path,
    spread,
)
from demoforge.report.series import (
    ArmPosterior,
    arm_posteriors,
    cumulative_successes,
    new_annotation_markers,
    time_split,
)
from demoforge.text import usd

N_PATHS = 4  # generated demos drawn in 3D
N_STRIP_DEMOS = 3  # rows of the image strip
N_STRIP_FRAMES = 7  # frames per row


@dataclass(frozen=True)
class ReportResult:
    """The page and the figure files a report wrote."""

    html: Path
    figures: tuple[Path, ...]


def _chosen_demos(run: RunData, k: int) -> list[tuple[int, Demo]]:
    """Up to ``k`` of the run's demos, spread over the run, with their indices."""
    from demoforge.data.hdf5_layout import dataset_summary, read_demo

    if run.dataset_path.exists():
        n = dataset_summary(run.dataset_path).n_demos
        return [(i, read_demo(run.dataset_path, i)) for i in spread(n, k)]
    shards = [
        r.shard for r in sorted(run.records, key=lambda r: r.attempt) if r.success and r.shard
    ]
    return [(i, read_demo(run.root / shards[i], 0)) for i in spread(len(shards), k)]


def _source_demo(run: RunData) -> tuple[Demo | None, str]:
    from demoforge.data.hdf5_layout import read_demo

    source = recorded_source(run.root, run.config)
    if source is None:
        return None, "run.json names no source dataset"
    try:
        return read_demo(source, run.source_demo_index), ""
    except DemoforgeError as exc:
        return None, f"source demo not shown: {exc}"


def _posterior_table(posteriors: tuple[ArmPosterior, ...]) -> Table:
    rows = []
    for p in posteriors:
        low, high = p.interval
        rate = f"{p.success_rate:.0%}" if p.success_rate is not None else "—"
        rows.append(
            (
                p.annotation_id,
                "yes" if p.is_arm else "no",
                str(p.attempts),
                str(p.successes),
                rate,
                f"Beta({p.alpha:g}, {p.beta:g})",
                f"{p.mean:.2f}",
                f"{low:.2f}–{high:.2f}",
            )
        )
    columns = ("annotation", "arm", "attempts", "successes", "rate", "posterior", "mean", "90%")
    return Table(columns, tuple(rows), numeric=frozenset({2, 3, 4, 6}))


def _paths(
    run: RunData, demos: list[tuple[int, Demo]]
) -> tuple[PosePath | None, list[PosePath], str]:
    source, note = _source_demo(run)
    best = best_annotation(run)
    drawn = None
    if source is not None:
        label = "source demo" + (f" (key poses of {best.annotation_id})" if best else "")
        drawn = source_path(source, best, label)
    generated = [
        generated_path(demo, annotation_of(demo, run.annotations), f"demo_{i}") for i, demo in demos
    ]
    return drawn, generated, note


def _strip_rows(demos: list[tuple[int, Demo]]) -> list[plots.ImageRow]:
    rows: list[plots.ImageRow] = []
    for i, demo in demos:
        if not demo.images:
            continue
        camera = sorted(demo.images)[0]
        frames = demo.images[camera]
        steps = spread(len(frames), N_STRIP_FRAMES)
        rows.append((f"demo_{i} ({camera})", [(s, frames[s]) for s in steps]))
    return rows


Section = tuple[Figure, Table | None]


def _progress(run: RunData) -> Section:
    markers = new_annotation_markers(run.records)
    png = plots.progress_png(cumulative_successes(run.records), markers)
    caption = (
        f"{len(markers)} new annotations tried ({sum(m.kept for m in markers)} kept as arms, "
        "triangles on the x axis); the dotted line is a run in which every attempt succeeds."
    )
    rows = tuple(
        (str(n), r.kind, r.annotation_id, "yes" if r.success else "no")
        for n, r in enumerate(sorted(run.records, key=lambda r: r.attempt), start=1)
    )
    table = Table(("attempt", "kind", "annotation", "success"), rows, numeric=frozenset({0}))
    return Figure("progress", "Successes vs attempts", png, caption), table


def _annotations(run: RunData) -> Section:
    posteriors = arm_posteriors(run.records, run.stats)
    title = "Success rate per annotation and the bandit's posteriors"
    if not posteriors:
        return Figure("annotations", title, None, note="no annotation was tried"), None
    caption = (
        "Bars: observed success rate; dots: posterior mean of Beta(s+1, f+1) with its central "
        "90% interval; numbers: successes/attempts."
    )
    png = plots.posteriors_png(posteriors)
    return Figure("annotations", title, png, caption), _posterior_table(posteriors)


def _key_poses(run: RunData, demos: list[tuple[int, Demo]]) -> Section:
    source, generated, note = _paths(run, demos)
    title = "Key poses: the source demo and generated demos"
    if source is None and not generated:
        return Figure("key_poses", title, None, note=note or "no demo to show"), None
    caption = (
        "End-effector paths [m]. Dots are key poses: the annotation's on the source demo, and "
        "each generated demo's end-effector pose at its annotation's key timesteps."
    )
    return Figure("key_poses", title, plots.key_poses_png(source, generated), caption, note), None


def _images(demos: list[tuple[int, Demo]]) -> Section:
    strip = _strip_rows(demos[:: max(1, len(demos) // N_STRIP_DEMOS)][:N_STRIP_DEMOS])
    if not strip:
        note = "the dataset has no images (generate with --images)"
        return Figure("images", "Overview images", None, note=note), None
    caption = "Frames spread over each demo, first to last step."
    return Figure("images", "Overview images", plots.image_strip_png(strip), caption), None


def _time(run: RunData) -> Section:
    split = time_split(run.records, run.stats)
    caption = (
        "Simulation, planning and LLM seconds are summed over workers; the coordinator is the "
        "run loop's own work (deciding, annotating, saving)."
    )
    rows = tuple((k, f"{v:.2f}") for k, v in split.parts)
    table = Table(("part", "seconds"), rows, numeric=frozenset({1}))
    return Figure("time", "Where the time went", plots.time_split_png(split), caption), table


def _sections(run: RunData) -> list[Section]:
    demos = _chosen_demos(run, N_PATHS)
    return [_progress(run), _annotations(run), _key_poses(run, demos), _images(demos), _time(run)]


def _cards(run: RunData) -> list[tuple[str, str]]:
    stats = run.stats
    rate = stats.get("success_rate")
    first = (stats.get("first_try") or {}).get("success_rate")
    wall = (stats.get("time_s") or {}).get("wall")
    cards = [
        (
            "successful demos",
            f"{stats.get('successes', sum(r.success for r in run.records))}"
            f" / {run.config.get('num_demos', '?')}",
        ),
        ("attempts", str(stats.get("attempts", len(run.records)))),
        ("success rate", f"{rate:.0%}" if isinstance(rate, float) else "—"),
        ("first-try rate", f"{first:.0%}" if isinstance(first, float) else "—"),
        ("annotations", str(len(run.annotations))),
        ("wall time", f"{wall:.0f} s" if isinstance(wall, int | float) else "—"),
    ]
    cost = stats.get("cost") or {}
    if per_success := cost.get("per_success_usd"):
        price = f"at {usd(cost['hour_price_usd'])}/h of rollouts"
        rule = cost.get("rule", "paper")
        cards += [
            (f"cost per success ({rule} rule)", usd(per_success["total"])),
            (f"rollouts, {price}", usd(per_success["rollouts"])),
            ("LLM: tokens and waiting", usd(per_success["llm"])),
        ]
    return cards


def _write_png(path: Path, png: bytes) -> None:
    output = AtomicOutput(path)
    try:
        output.temp_path.write_bytes(png)
        output.commit()
    except BaseException:
        output.discard()
        raise


def write_report(root: str | Path) -> ReportResult:
    """Write ``root/report.html`` and ``root/report/*.png`` for the run folder ``root``."""
    run = load_run(root)
    figures = _sections(run)
    folder = run.root / "report"
    try:
        folder.mkdir(exist_ok=True)
    except OSError as exc:
        raise DemoforgeError(f"cannot create {folder}: {exc}") from exc
    written = []
    for figure, _ in figures:
        if figure.png is not None:
            path = folder / f"{figure.key}.png"
            _write_png(path, figure.png)
            written.append(path)
    task = run.config.get("task", "?")
    subtitle = f"{run.root} · task {task} · annotator {run.config.get('annotator', '?')}"
    page = render_page(
        f"demoforge run report: {task}", subtitle, _cards(run), figures, settings_in_use(run.config)
    )
    html_path = run.root / "report.html"
    write_text_atomic(html_path, page)
    return ReportResult(html_path, tuple(written))
