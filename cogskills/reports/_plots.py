"""PNG heatmaps of confusion reports (matplotlib, Agg canvas, no pyplot state)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .._atomic import save_figure
from ._confusion import ConfusionReport, VariableReport

__all__ = ["save_heatmaps", "heatmap_figure"]


def heatmap_figure(panels: list[tuple[str, VariableReport]]):  # type: ignore[no-untyped-def]
    """A figure with one row-normalised confusion heatmap per panel."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    n = len(panels)
    cols = min(3, n)
    rows = int(np.ceil(n / cols))
    fig = Figure(figsize=(4.2 * cols, 3.8 * rows), layout="constrained")
    FigureCanvasAgg(fig)
    for k, (title, r) in enumerate(panels):
        ax = fig.add_subplot(rows, cols, k + 1)
        m = r.normalised
        im = ax.imshow(m, vmin=0.0, vmax=1.0, cmap="Blues")
        ax.set_xticks(range(len(r.states)), r.states, rotation=30, ha="right")
        ax.set_yticks(range(len(r.states)), r.states)
        ax.set_xlabel("estimated")
        ax.set_ylabel("true")
        ax.set_title(f"{title} — {100 * r.precision:.1f} %")
        for i in range(m.shape[0]):
            for j in range(m.shape[1]):
                ax.text(
                    j,
                    i,
                    f"{m[i, j]:.2f}",
                    ha="center",
                    va="center",
                    color="white" if m[i, j] > 0.6 else "black",
                    fontsize=9,
                )
        fig.colorbar(im, ax=ax, shrink=0.8)
    return fig


def save_heatmaps(report: ConfusionReport, out_dir: str | Path) -> list[Path]:
    """Write ``confusion.png`` (every variable per frame, phase filtered too) to ``out_dir``.

    Returns
    -------
    list of Path
        The files written.
    """
    panels = report._tables()
    fig = heatmap_figure(panels)
    return [save_figure(fig, Path(out_dir) / "confusion.png", dpi=110)]
