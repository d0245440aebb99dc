"""Reading and summarising the comparison study's CSV (see :mod:`qpshare.apps.study`).

Every rate comes with a Wilson 95% interval, and coordinators are compared *paired*: on the
same episodes and user models, so the differences are not blurred by how hard the episodes were.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd

__all__ = [
    "coordinator_table",
    "load_results",
    "paired_difference",
    "summarise",
    "to_markdown",
    "wilson",
    "with_solvable",
]

_GRID = ("delta", "phi_limit_deg", "gamma_limit_deg", "barrier_gain", "c_min")


def load_results(path: str | Path) -> pd.DataFrame:
    """The study's rows with typed columns (``.csv``, ``.csv.gz`` or ``.parquet``).

    Besides the file's columns: ``collided`` (any collision; at fault when the file has
    ``collisions_at_fault``), ``stalled`` and ``failed`` (the run raised: see ``error``).

    Args:
        path: The CSV written by :func:`qpshare.apps.study.run_study`.

    Returns:
        One row per (family, episode, user, coordinator[, grid parameters]).
    """
    p = Path(path)
    df = pd.read_parquet(p) if p.suffix == ".parquet" else pd.read_csv(p)
    df["reached"] = df["reached"].astype(str) == "True"
    errors = df["error"] if "error" in df else pd.Series(math.nan, index=df.index)
    df["failed"] = errors.notna() & (errors.astype(str) != "")
    at_fault = "collisions_at_fault" in df and bool(df["collisions_at_fault"].notna().any())
    df["collided"] = (df["collisions_at_fault"] if at_fault else df["collisions"]) > 0
    df.attrs["collisions_at_fault"] = at_fault
    df["stalled"] = df["reason"] == "stalled"
    return df


def with_solvable(df: pd.DataFrame, base_seed: int = 0, in_time: bool = False) -> pd.DataFrame:
    """The rows with a ``solvable`` column: can the chair's disc reach the episode's goal at all.

    Decided per episode on the true world, the static obstacles included
    (:func:`qpshare.apps.study.episodes.episode_solvable`); every run of an episode shares it.
    Beside it, ``solvable_known``: the same with the map's unknown cells counted as walls, as the
    planner counts them (the simulated world has them open).  With ``in_time``, also
    ``in_time``: the disc's shortest way in the true world
    (:func:`~qpshare.apps.study.episodes.episode_route_length`) can be driven at ``v_max`` within
    the episode's duration, and ``solvable_in_time``, both.

    Args:
        df: Rows from :func:`load_results`.
        base_seed: The study's seed (its sidecar's ``seed``).
        in_time: Add the ``in_time`` and ``solvable_in_time`` columns.

    Returns:
        The same frame, with the column added.
    """
    from qpshare.apps.study.episodes import episode_route_length, episode_solvable, plan_episode
    from qpshare.control.chair import ChairParams

    pairs = df[["family", "episode"]].drop_duplicates().itertuples(index=False)
    keys = [(str(f), int(e)) for f, e in pairs]
    keyed = list(zip(df["family"].astype(str), df["episode"].astype(int), strict=True))
    for column, unknown_open in (("solvable", True), ("solvable_known", False)):
        known = {k: episode_solvable(*k, base_seed, unknown_open) for k in keys}
        df[column] = [known[k] for k in keyed]
    if in_time:
        v_max = ChairParams().v_max
        fits = {}
        for f, e in keys:
            duration = float(plan_episode(f, e, base_seed).spec["duration"])
            fits[(f, e)] = episode_route_length(f, e, base_seed) / v_max <= duration
        df["in_time"] = [fits[k] for k in keyed]
        df["solvable_in_time"] = df["solvable"] & df["in_time"]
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

    Runs, success (with its Wilson interval), collision and stall rates, median time to goal
    of the runs that reached it, median minimum clearance, mean fidelity to the user, the share
    of ticks whose executed velocity violates a row of the paper, and the median solve time.
    Runs that raised are left out of every figure (with a column ``errors`` counting them when
    the file has an ``error`` column).  With a ``solvable`` column (:func:`with_solvable`) the
    runs on solvable episodes are counted again on their own: ``solvable_runs``, ``success_solv``,
    ``collision_solv`` and ``stalled_solv``.

    Args:
        df: Rows from :func:`load_results`.
        by: Grouping columns.

    Returns:
        One row per group.
    """
    out = []
    for key, every in df.groupby(list(by), sort=True, dropna=False):
        g = every[~every["failed"]]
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
        if "solvable" in df:
            s = g[g["solvable"]]
            row.update(
                {
                    "solvable_runs": len(s),
                    "success_solv": s["reached"].mean() if len(s) else math.nan,
                    "collision_solv": s["collided"].mean() if len(s) else math.nan,
                    "stalled_solv": s["stalled"].mean() if len(s) else math.nan,
                }
            )
        if "error" in df:
            row["errors"] = len(every) - n
        out.append(row)
    return pd.DataFrame(out)


def coordinator_table(df: pd.DataFrame) -> str:
    """The study's headline table by coordinator (and grid parameters), as markdown.

    Success with its Wilson interval, collisions (at fault when the file reports it), stalls,
    the median minimum clearance, and the runs that raised.

    Args:
        df: Rows from :func:`load_results`.

    Returns:
        A markdown table, one row per coordinator and combination of swept parameters.
    """
    by = ("coordinator", *(c for c in _GRID if c in df))
    collided = "collisions at fault" if df.attrs.get("collisions_at_fault") else "collisions"
    head = ["coordinator", *by[1:], "runs", "success", collided, "stalled", "clearance"]
    solv = "solvable" in df
    if solv:
        head += ["solvable runs", "success (solvable)", "stalled (solvable)"]
    head.append("errors")
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for key, g in df.groupby(list(by), sort=True, dropna=False):
        keys = key if isinstance(key, tuple) else (key,)
        r = g[~g["failed"]]
        n = len(r)
        lo, hi = wilson(int(r["reached"].sum()), n)
        cells = [str(keys[0]), *("–" if pd.isna(v) else f"{v:g}" for v in keys[1:])]
        cells.append(str(n))
        if n:
            cells.append(f"{100 * r['reached'].mean():.1f}% ({100 * lo:.0f}–{100 * hi:.0f})")
            cells.append(f"{100 * r['collided'].mean():.1f}%")
            cells.append(f"{100 * r['stalled'].mean():.1f}%")
            cells.append(f"{r['min_clearance'].median():.3f} m")
        else:
            cells += ["–"] * 4
        if solv:
            s = r[r["solvable"]]
            cells.append(str(len(s)))
            if len(s):
                slo, shi = wilson(int(s["reached"].sum()), len(s))
                cells.append(f"{100 * s['reached'].mean():.1f}% ({100 * slo:.0f}–{100 * shi:.0f})")
                cells.append(f"{100 * s['stalled'].mean():.1f}%")
            else:
                cells += ["–"] * 2
        cells.append(str(len(g) - n))
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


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
            elif c in ("collision", "stalled", "violated_ticks") or c.endswith("_solv"):
                cells.append("–" if math.isnan(v) else f"{100 * v:.1f}%")
            elif isinstance(v, float):
                cells.append("–" if math.isnan(v) else f"{v:.3g}")
            else:
                cells.append(str(v))
        lines.append("| " + " | ".join(cells) + " |")
    return head + "\n".join(lines) + "\n"
