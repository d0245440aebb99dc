"""Reading and summarising the comparison study's CSV (see :mod:`qpshare.apps.study`).

Every rate comes with a Wilson 95% interval, and coordinators are compared *paired*: on the
same episodes and user models, so the differences are not blurred by how hard the episodes were.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd

__all__ = ["load_results", "paired_difference", "summarise", "to_markdown", "wilson"]


def load_results(path: str | Path) -> pd.DataFrame:
    """The study's rows with typed columns (``.csv`` or ``.csv.gz``).

    Args:
        path: The CSV written by :func:`qpshare.apps.study.run_study`.

    Returns:
        One row per (family, episode, user, coordinator).
    """
    df = pd.read_csv(path)
    df["reached"] = df["reached"].astype(str) == "True"
    df["collided"] = df["collisions"] > 0
    df["stalled"] = df["reason"] == "stalled"
    return df


def wilson(successes: int, n: int, z: float = 1.96) -> tuple[float, float]:
    """Wilson score interval of a rate (the 95% one by default)."""
    if n == 0:
        return (math.nan, math.nan)
    p = successes / n
    denom = 1 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denom
    return (centre - half, centre + half)


def summarise(df: pd.DataFrame, by: tuple[str, ...] = ("coordinator",)) -> pd.DataFrame:
    """The study's figures per group.

    Episodes, success (with its Wilson interval), collision and stall rates, median time to goal
    of the runs that reached it, median minimum clearance, mean fidelity to the user, the share
    of ticks whose executed velocity violates a row of the paper, and the median solve time.

    Args:
        df: Rows from :func:`load_results`.
        by: Grouping columns.

    Returns:
        One row per group.
    """
    out = []
    for key, g in df.groupby(list(by), sort=True):
        n = len(g)
        lo, hi = wilson(int(g["reached"].sum()), n)
        row = dict(zip(by, key if isinstance(key, tuple) else (key,), strict=True))
        row.update(
            {
                "episodes": n,
                "success": g["reached"].mean(),
                "success_lo": lo,
                "success_hi": hi,
                "collision": g["collided"].mean(),
                "stalled": g["stalled"].mean(),
                "time_to_goal": g.loc[g["reached"], "time"].median(),
                "min_clearance": g["min_clearance"].median(),
                "deviation": g["mean_deviation"].mean(),
                "violated_ticks": g["violated_ticks"].sum() / max(int(g["ticks"].sum()), 1),
                "solve_us": 1e6 * g["solve_time_median"].median(),
            }
        )
        out.append(row)
    return pd.DataFrame(out)


def paired_difference(
    df: pd.DataFrame, a: str, b: str, metric: str, seed: int = 0, n_boot: int = 2000
) -> dict[str, float]:
    """Paired difference of a metric between two coordinators.

    The mean of ``metric(a) − metric(b)`` over the runs both made (same family, episode and user
    model), with a bootstrap 95% interval over the pairs.

    Args:
        df: Rows from :func:`load_results`.
        a: First coordinator.
        b: Second coordinator.
        metric: Column (booleans count as 0/1).
        seed: Seed of the bootstrap.
        n_boot: Bootstrap resamples.

    Returns:
        ``mean``, ``lo``, ``hi`` and the number of ``pairs``.
    """
    keys = ["family", "episode", "user"]
    left = df[df["coordinator"] == a].set_index(keys)[metric].astype(float)
    right = df[df["coordinator"] == b].set_index(keys)[metric].astype(float)
    d = (left - right).dropna().to_numpy()
    if len(d) == 0:
        return {"mean": math.nan, "lo": math.nan, "hi": math.nan, "pairs": 0}
    rng = np.random.default_rng(seed)
    boots = rng.choice(d, size=(n_boot, len(d)), replace=True).mean(axis=1)
    return {
        "mean": float(d.mean()),
        "lo": float(np.percentile(boots, 2.5)),
        "hi": float(np.percentile(boots, 97.5)),
        "pairs": len(d),
    }


def to_markdown(summary: pd.DataFrame) -> str:
    """A markdown table of :func:`summarise` (rates in percent)."""
    cols = [c for c in summary.columns if c not in ("success_lo", "success_hi")]
    head = "| " + " | ".join(cols) + " |\n|" + "---|" * len(cols) + "\n"
    lines = []
    for _, r in summary.iterrows():
        cells = []
        for c in cols:
            v = r[c]
            if c == "success":
                cells.append(
                    f"{100 * v:.1f}% ({100 * r['success_lo']:.0f}–{100 * r['success_hi']:.0f})"
                )
            elif c in ("collision", "stalled", "violated_ticks"):
                cells.append(f"{100 * v:.1f}%")
            elif isinstance(v, float):
                cells.append("–" if math.isnan(v) else f"{v:.3g}")
            else:
                cells.append(str(v))
        lines.append("| " + " | ".join(cells) + " |")
    return head + "\n".join(lines) + "\n"
