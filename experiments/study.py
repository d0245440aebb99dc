"""The comparison study: run (or resume) it, then write its summary table and figures.

Full mode runs 200 episodes per map family (``--episodes``), each driven by six user models and
the seven coordinators of the study (the old four, ``qp-nomap``, ``paper+map`` and the default
``qp``), into ``experiments/results/study.csv`` (resumable: run again to continue); the
summary goes to ``experiments/results/study_summary.md`` and the figures to
``experiments/figures/``.  Every table is given over all episodes and over the solvable ones
(the goal reachable by the chair's disc in the true world, static obstacles included:
:func:`qpshare.apps.analysis.with_solvable`).  Quick mode runs a tiny batch into a temporary
folder and writes its figures there too, unless ``--out-dir`` says otherwise.

Full mode runs on a local Dask cluster (``--workers``), or on a running scheduler
(``--scheduler ADDRESS``); quick mode runs in this process.

Usage: ``python experiments/study.py [--quick] [--out-dir DIR] [--workers N] [--episodes N]
[--scheduler local|ADDRESS]``
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import pandas as pd
from _common import FIGURES, ROOT, parser, report

from qpshare.apps.analysis import (
    coordinator_table,
    load_results,
    summarise,
    to_markdown,
    with_solvable,
)
from qpshare.apps.plotting import study_figures
from qpshare.apps.study import run_study

RESULTS = ROOT / "experiments" / "results"


def main(argv: list[str] | None = None) -> list[Path]:
    p = parser(__doc__ or "")
    p.add_argument("--workers", type=int, default=None, help="worker processes (all cores)")
    p.add_argument("--scheduler", default="local", help="local or a Dask scheduler's address")
    p.add_argument("--episodes", type=int, default=200, help="episodes per map family (200)")
    args = p.parse_args(argv)
    out_dir = args.out_dir
    if args.quick:
        folder = Path(tempfile.mkdtemp(prefix="qpshare-study-"))
        if out_dir == FIGURES:  # a quick run's figures never overwrite the study's committed ones
            out_dir = folder
        csv_path = run_study(
            folder / "study.csv",
            families=["room"],
            episodes=2,
            users=["autonomous", "consistent"],
            coordinators=["paper", "qp-barrier"],
            scheduler="serial",
            progress=False,
        )
        summary_path = folder / "study_summary.md"
    else:
        csv_path = run_study(
            RESULTS / "study.csv",
            episodes=args.episodes,
            workers=args.workers,
            scheduler=args.scheduler,
        )
        summary_path = RESULTS / "study_summary.md"
    df = with_solvable(load_results(csv_path), base_seed=0, in_time=True)
    episodes = df.drop_duplicates(["family", "episode"])
    solvable, known = episodes["solvable"], episodes["solvable_known"]
    in_time = episodes["solvable_in_time"]
    text = (
        f"{int(solvable.sum())} of {len(solvable)} episodes are solvable by the chair's disc; "
        f"{int((solvable & ~known).sum())} of them only through cells the map marks unknown; "
        f"{int(in_time.sum())} of them can be driven within their duration (the disc's shortest "
        "way in the true world at v_max).\n\n"
        "## Headline\n\n" + coordinator_table(df)
    )
    text += "\n## On episodes solvable within their duration\n\n" + _in_time_table(df)
    text += "\n## By coordinator\n\n" + to_markdown(summarise(df))
    text += "\n## By user model and coordinator\n\n" + to_markdown(
        summarise(df, by=("user", "coordinator"))
    )
    text += "\n## By map family and coordinator\n\n" + to_markdown(
        summarise(df, by=("family", "coordinator"))
    )
    summary_path.write_text(text)
    written = [summary_path, *study_figures(df, out_dir)]
    return report(written)


def _in_time_table(df: pd.DataFrame) -> str:
    """Success, stalls and at-fault collisions of each coordinator on the solvable-in-time runs."""
    lines = [
        "| coordinator | runs | success | at fault | stalled |",
        "|---|---:|---:|---:|---:|",
    ]
    for name, g in df[df["solvable_in_time"] & ~df["failed"]].groupby("coordinator"):
        lines.append(
            f"| {name} | {len(g)} | {100 * g['reached'].mean():.1f}% "
            f"| {100 * (g['collisions_at_fault'] > 0).mean():.1f}% "
            f"| {100 * g['stalled'].mean():.1f}% |"
        )
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    main()
