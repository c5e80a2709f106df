"""The loss curve's plot: the lines a family's loss has, and no others."""

from __future__ import annotations

from pathlib import Path

import pytest

from demoforge.policy.curves import EpochStats, plot_curve


def legend_of_plot(
    curve: list[EpochStats], path: Path, monkeypatch: pytest.MonkeyPatch
) -> set[str]:
    """The legend entries of ``plot_curve(curve, path)``'s figure (kept open to read it)."""
    plt = pytest.importorskip("matplotlib.pyplot")
    figures: list[object] = []
    monkeypatch.setattr(plt, "close", figures.append)
    plot_curve(curve, path)
    (figure,) = figures
    (axis,) = figure.axes  # type: ignore[attr-defined]
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    return {text.get_text() for text in axis.get_legend().get_texts()}


def test_a_curve_without_a_latent_has_no_kl_line(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The MLP's loss is L1 alone: its KL is 0 every epoch, and a KL line would be noise."""
    mlp = [EpochStats(e, 1.0 / e, 1.0 / e, 0.0, 0.1) for e in (1, 2, 3)]
    assert legend_of_plot(mlp, tmp_path / "mlp.png", monkeypatch) == {
        "L1 (normalised actions)", "total",
    }  # fmt: skip


def test_a_cvae_curve_shows_its_kl(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    act = [EpochStats(e, 2.0 / e, 1.0 / e, 0.1 / e, 0.1) for e in (1, 2, 3)]
    assert "KL" in legend_of_plot(act, tmp_path / "act.png", monkeypatch)
