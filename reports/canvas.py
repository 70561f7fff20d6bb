"""Figure primitives shared by the report's figures: the palette, a panel grid, saving.

Figures are :class:`matplotlib.figure.Figure` objects (no pyplot, no global backend change),
saved as PNG and PDF through a temporary file and a rename.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

from reports.atomic import save_figure


@dataclass(frozen=True)
class FigureFile:
    """A saved figure: a caption and its PNG and PDF paths."""

    title: str
    png: Path
    pdf: Path


def palette(labels: list[str]) -> dict[str, tuple[float, float, float]]:
    """One colour-blind-safe colour per label, in the order given."""
    import seaborn as sns

    colors = sns.color_palette("colorblind", max(len(labels), 1))
    return {label: tuple(colors[i % len(colors)]) for i, label in enumerate(labels)}


def panel_grid(n: int, width: float = 4.2, height: float = 3.2):
    """A figure of ``n`` panels, three per row (the unused cells hidden), and its axes."""
    import seaborn as sns
    from matplotlib.figure import Figure

    cols = min(n, 3)
    rows = math.ceil(n / cols)
    with sns.axes_style("whitegrid"), sns.plotting_context("paper"):
        fig = Figure(figsize=(width * cols, height * rows + 0.6), layout="constrained")
        axes = fig.subplots(rows, cols, squeeze=False)
    for ax in axes.ravel()[n:]:
        ax.set_visible(False)
    return fig, axes.ravel()[:n]


def save(fig, out_dir: Path, stem: str, title: str) -> FigureFile:
    """Save ``fig`` as ``<stem>.png`` and ``<stem>.pdf`` in ``out_dir``."""
    png, pdf = out_dir / f"{stem}.png", out_dir / f"{stem}.pdf"
    save_figure(fig, png, dpi=150, bbox_inches="tight")
    save_figure(fig, pdf, bbox_inches="tight")
    return FigureFile(title, png, pdf)
