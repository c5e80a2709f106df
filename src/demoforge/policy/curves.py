"""The training loss curve as data (JSON and CSV) and as a plot (PNG, matplotlib's Agg)."""

from __future__ import annotations

import csv
import io
import json
from dataclasses import asdict, dataclass, fields
from pathlib import Path

from demoforge.data.atomic import AtomicOutput, write_text_atomic
from demoforge.policy.deps import require_pyplot


@dataclass(frozen=True)
class EpochStats:
    """One epoch: mean total loss, L1 and KL over its samples, and its wall time [s]."""

    epoch: int
    loss: float
    l1: float
    kl: float
    seconds: float


def curve_csv(curve: list[EpochStats]) -> str:
    """The curve as CSV text with a header row."""
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow([f.name for f in fields(EpochStats)])
    for row in curve:
        writer.writerow([row.epoch, f"{row.loss:.6g}", f"{row.l1:.6g}", f"{row.kl:.6g}",
                         f"{row.seconds:.3f}"])  # fmt: skip
    return buffer.getvalue()


def plot_curve(curve: list[EpochStats], path: Path) -> None:
    """Plot L1, KL and the total per epoch (log scale) into the PNG ``path``, atomically.

    A family without a latent (KL 0 every epoch, the MLP) gets no KL line.
    """
    plt = require_pyplot()
    epochs = [r.epoch for r in curve]
    figure, axis = plt.subplots(figsize=(6, 3.5))
    axis.plot(epochs, [r.l1 for r in curve], marker=".", label="L1 (normalised actions)")
    if any(r.kl != 0 for r in curve):
        axis.plot(epochs, [r.kl for r in curve], marker=".", label="KL")
    axis.plot(epochs, [r.loss for r in curve], marker=".", label="total")
    axis.set_xlabel("epoch")
    axis.set_ylabel("loss")
    axis.set_yscale("log")
    axis.grid(alpha=0.3)
    axis.legend()
    figure.tight_layout()
    output = AtomicOutput(path)
    try:
        with open(output.temp_path, "xb") as handle:
            figure.savefig(handle, format="png", dpi=100)
        output.commit()
    except BaseException:
        output.discard()
        raise
    finally:
        plt.close(figure)


def write_curve(out: Path, curve: list[EpochStats]) -> None:
    """``out/loss.json``, ``out/loss.csv`` and ``out/loss.png``."""
    write_text_atomic(out / "loss.json", json.dumps([asdict(r) for r in curve], indent=2) + "\n")
    write_text_atomic(out / "loss.csv", curve_csv(curve))
    plot_curve(curve, out / "loss.png")
