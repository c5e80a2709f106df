"""The report's figures as drawn: what stands where on the canvas."""

from __future__ import annotations

from typing import Any

import pytest

from demoforge.report import plots
from demoforge.report.series import time_split

from .test_series import JOURNAL, STATS


def drawn(monkeypatch: pytest.MonkeyPatch, make_png: Any, *args: Any) -> Any:
    """The figure ``make_png(*args)`` builds, laid out and drawn, instead of its PNG."""
    pytest.importorskip("matplotlib")
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    figures: list[Any] = []
    monkeypatch.setattr(plots, "to_png", lambda figure: figures.append(figure) or b"")
    make_png(*args)
    (figure,) = figures
    FigureCanvasAgg(figure).draw()
    return figure


def test_the_per_attempt_time_legend_stands_clear_of_the_bars(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    figure = drawn(monkeypatch, plots.time_split_png, time_split(JOURNAL, STATS))
    per_attempt = figure.axes[1]
    renderer = figure.canvas.get_renderer()
    legend = per_attempt.get_legend().get_window_extent(renderer)
    assert not legend.overlaps(per_attempt.get_window_extent(renderer))  # the plotting area
    assert figure.bbox.contains(legend.x1 - 1, legend.y1 - 1)  # and on the page
