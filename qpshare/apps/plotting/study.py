"""Figures of the comparison study."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import matplotlib.pyplot as plt
import numpy as np

from qpshare.apps.plotting.maps import save_figure

__all__ = ["study_figures"]


def study_figures(df: Any, out_dir: str | Path) -> list[Path]:
    """Figures of the comparison study from its rows (see :mod:`qpshare.apps.analysis`).

    Args:
        df: Rows from :func:`qpshare.apps.analysis.load_results` (a pandas DataFrame).
        out_dir: Folder for ``study_outcomes.png`` and ``study_clearance.png``.

    Returns:
        The files written.
    """
    from qpshare.apps.analysis import summarise

    out = Path(out_dir)
    summary = summarise(df, by=("user", "coordinator"))
    users = list(dict.fromkeys(summary["user"]))
    coords = list(dict.fromkeys(summary["coordinator"]))
    fig, axes = plt.subplots(1, 3, figsize=(14.0, 4.2), sharey=True)
    width = 0.8 / len(coords)
    for ax, (metric, title) in zip(
        axes,
        (
            ("success", "reached the goal"),
            ("stalled", "stalled (deadlock)"),
            ("collision", "collided"),
        ),
        strict=True,
    ):
        for k, c in enumerate(coords):
            s = summary[summary["coordinator"] == c].set_index("user").reindex(users)
            x = np.arange(len(users)) + (k - (len(coords) - 1) / 2) * width
            ax.bar(x, 100 * s[metric], width, label=c)
            if metric == "success":
                err = 100 * np.vstack(
                    [s["success"] - s["success_lo"], s["success_hi"] - s["success"]]
                )
                ax.errorbar(x, 100 * s[metric], yerr=err, fmt="none", ecolor="k", lw=0.8)
        ax.set_xticks(np.arange(len(users)), users, rotation=30)
        ax.set_title(title)
        ax.set_ylabel("% of runs")
    axes[0].legend(fontsize=8)
    fig.tight_layout()
    paths = [save_figure(fig, out / "study_outcomes.png")]
    fig, ax = plt.subplots(figsize=(7.0, 4.2))
    data = [df.loc[df["coordinator"] == c, "min_clearance"].clip(-0.1, 1.0) for c in coords]
    ax.boxplot(data, tick_labels=coords)
    ax.axhline(0.0, color="tab:red", lw=0.8)
    ax.set_ylabel("minimum clearance of the run [m]")
    ax.set_title("How close the chair came to anything")
    fig.tight_layout()
    paths.append(save_figure(fig, out / "study_clearance.png"))
    return paths
