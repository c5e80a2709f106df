"""The report's figures, drawn with matplotlib's object API on the Agg canvas, as PNG bytes.

matplotlib is imported when a figure is drawn (never by ``import demoforge``); no pyplot
state is touched, so drawing is safe from any thread and leaves no open figures.
"""

from __future__ import annotations

import importlib
import io
from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from demoforge.errors import DependencyNotInstalled
from demoforge.report.run_data import PosePath
from demoforge.report.series import AnnotationMarker, ArmPosterior, CumulativeSeries, TimeSplit

DPI = 100
KEPT, DROPPED, NEUTRAL = "#2a9d8f", "#e76f51", "#264653"
PART_COLOURS = ("#264653", "#e9c46a", "#f4a261", "#8d99ae")
MAX_POSTERIOR_CURVES = 6

ImageRow = tuple[str, Sequence[tuple[int, NDArray[np.uint8]]]]  # label, (step, HxWx3) frames


def _figure(width: float, height: float) -> Any:
    try:
        figure_module = importlib.import_module("matplotlib.figure")
    except ImportError as exc:
        raise DependencyNotInstalled(
            "the run report needs matplotlib; pip install matplotlib (or reinstall demoforge)"
        ) from exc
    return figure_module.Figure(figsize=(width, height), dpi=DPI, layout="constrained")


def to_png(figure: Any) -> bytes:
    """Render ``figure`` on an Agg canvas and return the PNG bytes."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    FigureCanvasAgg(figure)
    buffer = io.BytesIO()
    figure.savefig(buffer, format="png", dpi=DPI)
    return buffer.getvalue()


def _integer_ticks(*axis: Any) -> None:
    from matplotlib.ticker import MaxNLocator

    for item in axis:
        item.set_major_locator(MaxNLocator(integer=True))


def key_labels(points: NDArray[np.float64], within: float = 0.012) -> list[tuple[str, int]]:
    """Labels for key poses numbered in a top view: (label, index of the point it sits at).

    Key poses closer than ``within`` [m] in x-y to an earlier one share its label, written
    as ranges: ``"3-6, 10-13"``.
    """
    clusters: list[list[int]] = []
    for i, point in enumerate(points):
        home = next(
            (c for c in clusters if np.linalg.norm(points[c[0], :2] - point[:2]) <= within), None
        )
        if home is None:
            clusters.append([i])
        else:
            home.append(i)
    return [(_ranges(members), members[0]) for members in clusters]


def _ranges(indices: Sequence[int]) -> str:
    """``[3, 4, 5, 9]`` -> ``"3-5, 9"``."""
    runs: list[list[int]] = []
    for i in indices:
        if runs and i == runs[-1][-1] + 1:
            runs[-1].append(i)
        else:
            runs.append([i])
    return ", ".join(str(r[0]) if len(r) == 1 else f"{r[0]}-{r[-1]}" for r in runs)


def posterior_groups(
    posteriors: Sequence[ArmPosterior], k: int
) -> list[tuple[tuple[float, float], list[str]]]:
    """The ``k`` highest-mean distinct arm posteriors ``(alpha, beta)``, with their arms."""
    shared: dict[tuple[float, float], list[str]] = {}
    for p in posteriors:
        if p.is_arm:
            shared.setdefault((p.alpha, p.beta), []).append(p.annotation_id)
    ranked = sorted(shared.items(), key=lambda item: (-item[0][0] / sum(item[0]), -sum(item[0])))
    return ranked[:k]


def progress_png(series: CumulativeSeries, markers: Sequence[AnnotationMarker]) -> bytes:
    """Cumulative successes against attempts, with a tick where each new annotation was tried."""
    figure = _figure(11, 3.2)
    axes = figure.add_subplot()
    n = series.attempts[-1] if series.attempts else 1
    axes.plot([0, n], [0, n], ls=":", color="#999999", lw=1, label="every attempt succeeds")
    axes.plot(
        [0, *series.attempts],
        [0, *series.successes],
        "o-",
        color=NEUTRAL,
        lw=2,
        ms=3,
        label="successes after each attempt",
    )
    for kept, colour, label in (
        (True, KEPT, "new annotation, kept"),
        (False, DROPPED, "new annotation, dropped"),
    ):
        xs = [m.attempt for m in markers if m.kept is kept]
        if xs:
            axes.vlines(xs, 0, n, colors=colour, alpha=0.18, lw=1)
            axes.plot(xs, [0] * len(xs), "^", color=colour, ms=8, clip_on=False, label=label)
    axes.set(xlabel="attempt", ylabel="successful demos", xlim=(0, n), ylim=(0, max(1, n)))
    _integer_ticks(axes.xaxis, axes.yaxis)
    axes.legend(loc="upper left", frameon=False)
    axes.grid(alpha=0.25)
    return to_png(figure)


def posteriors_png(posteriors: Sequence[ArmPosterior]) -> bytes:
    """Per-annotation success rate with the bandit's posterior, and the leading arms' Betas."""
    from scipy.stats import beta as beta_distribution

    figure = _figure(11, 3.7)
    bars, curves = figure.subplots(1, 2, width_ratios=(3, 2))
    x = np.arange(len(posteriors))
    colours = [KEPT if p.is_arm else DROPPED for p in posteriors]
    rates = [p.success_rate or 0.0 for p in posteriors]
    bars.bar(x, rates, color=colours, alpha=0.35, label="observed success rate")
    means = np.array([p.mean for p in posteriors])
    intervals = np.array([p.interval for p in posteriors]).reshape(-1, 2)
    errors = np.abs(intervals.T - means)
    bars.errorbar(
        x,
        means,
        yerr=errors,
        fmt="o",
        color=NEUTRAL,
        ms=4,
        capsize=2,
        label="posterior mean, 90% interval",
    )
    for i, p in enumerate(posteriors):
        bars.text(i, 1.02, f"{p.successes}/{p.attempts}", ha="center", fontsize=7, color="#555555")
    bars.set_xticks(x, [p.annotation_id[:6] for p in posteriors], rotation=60, fontsize=7)
    for tick, colour in zip(bars.get_xticklabels(), colours, strict=True):
        tick.set_color(colour)
    bars.set(
        ylim=(0, 1.1),
        ylabel="success rate",
        xlabel="annotation (green: kept as an arm, red: dropped)",
    )
    bars.legend(loc="lower left", frameon=False, fontsize=8)
    groups = posterior_groups(posteriors, MAX_POSTERIOR_CURVES)
    grid = np.linspace(0.0, 1.0, 201)
    for (alpha, beta), ids in groups:
        names = ", ".join(i[:6] for i in ids[:3]) + (f" +{len(ids) - 3}" if len(ids) > 3 else "")
        curves.plot(
            grid,
            beta_distribution.pdf(grid, alpha, beta),
            label=f"Beta({alpha:g}, {beta:g}): {names}",
        )
    curves.set(
        xlabel="success probability",
        ylabel="posterior density",
        title="posteriors of the leading arms",
    )
    curves.legend(frameon=False, fontsize=8)
    curves.grid(alpha=0.25)
    return to_png(figure)


def _equal_box(axes: Any, points: NDArray[np.float64]) -> None:
    low, high = points.min(axis=0), points.max(axis=0)
    centre, half = (low + high) / 2.0, max(float((high - low).max()) / 2.0, 0.05)
    axes.set_xlim(centre[0] - half, centre[0] + half)
    axes.set_ylim(centre[1] - half, centre[1] + half)
    axes.set_zlim(max(0.0, centre[2] - half), centre[2] + half)


def key_poses_png(source: PosePath | None, generated: Sequence[PosePath]) -> bytes:
    """EE paths and key poses in 3D (left) and seen from above (right), in metres."""
    figure = _figure(11, 4.6)
    space = figure.add_subplot(1, 2, 1, projection="3d")
    above = figure.add_subplot(1, 2, 2)
    palette = ["#e76f51", "#2a9d8f", "#e9c46a", "#8338ec", "#3a86ff", "#fb5607"]
    paths = ([source] if source is not None else []) + list(generated)
    for i, item in enumerate(paths):
        is_source = source is not None and i == 0
        colour = "#222222" if is_source else palette[(i - (source is not None)) % len(palette)]
        style = {
            "color": colour,
            "lw": 2.2 if is_source else 1.2,
            "alpha": 1.0 if is_source else 0.8,
        }
        p, k = item.path, item.key_points
        space.plot(p[:, 0], p[:, 1], p[:, 2], label=item.label, **style)
        above.plot(p[:, 0], p[:, 1], **style)
        if len(k):
            size = 45 if is_source else 18
            space.scatter(
                k[:, 0],
                k[:, 1],
                k[:, 2],
                color=colour,
                s=size,
                depthshade=False,
                edgecolors="white",
                linewidths=0.5,
            )
            above.scatter(
                k[:, 0], k[:, 1], color=colour, s=size, edgecolors="white", linewidths=0.5
            )
            if is_source:
                for text, n in key_labels(k):
                    above.annotate(
                        text, k[n, :2], xytext=(5, 4), textcoords="offset points", fontsize=8
                    )
    if paths:
        _equal_box(space, np.concatenate([item.path for item in paths]))
    space.set(xlabel="x [m]", ylabel="y [m]", zlabel="z [m]")
    space.view_init(elev=24, azim=-58)
    space.legend(loc="upper left", fontsize=8, frameon=False)
    above.set(xlabel="x [m]", ylabel="y [m]", title="from above (source key poses numbered)")
    above.set_aspect("equal", adjustable="datalim")
    above.grid(alpha=0.25)
    return to_png(figure)


def image_strip_png(rows: Sequence[ImageRow]) -> bytes:
    """One row of overview frames per demo, each frame titled with its step."""
    columns = max(len(frames) for _, frames in rows)
    figure = _figure(1.4 * columns + 0.4, 1.55 * len(rows))
    grid = figure.subplots(len(rows), columns, squeeze=False)
    for r, (label, frames) in enumerate(rows):
        for c in range(columns):
            axes = grid[r][c]
            axes.set_xticks([])
            axes.set_yticks([])
            if c < len(frames):
                step, image = frames[c]
                axes.imshow(image)
                axes.set_title(f"step {step}", fontsize=8)
            else:
                axes.set_axis_off()
        grid[r][0].set_ylabel(label, fontsize=8)
    return to_png(figure)


def time_split_png(split: TimeSplit) -> bytes:
    """Total seconds per part (left) and each attempt's seconds, stacked (right)."""
    figure = _figure(11, 2.9)
    totals, per_attempt = figure.subplots(1, 2, width_ratios=(2, 3))
    labels = [label for label, _ in split.parts]
    seconds = [value for _, value in split.parts]
    totals.barh(labels[::-1], seconds[::-1], color=list(PART_COLOURS[: len(labels)])[::-1])
    for y, value in enumerate(seconds[::-1]):
        totals.text(value, y, f" {value:.1f} s", va="center", fontsize=8)
    title = f"wall time {split.wall_s:.1f} s" if split.wall_s is not None else "worker time"
    totals.set(xlabel="seconds", title=title)
    totals.set_xlim(0, max(seconds + [1e-9]) * 1.25)
    bottom = np.zeros(len(split.per_attempt.attempts))
    for label, values, colour in zip(labels, split.per_attempt.seconds, PART_COLOURS, strict=False):
        values_array = np.asarray(values, dtype=float)
        per_attempt.bar(
            split.per_attempt.attempts,
            values_array,
            bottom=bottom,
            color=colour,
            width=0.85,
            label=label,
        )
        bottom += values_array
    per_attempt.set(xlabel="attempt", ylabel="seconds", title="per attempt")
    # beside the bars, not over them: constrained layout makes room for it
    per_attempt.legend(loc="upper left", bbox_to_anchor=(1.0, 1.0), frameon=False, fontsize=8)
    return to_png(figure)
