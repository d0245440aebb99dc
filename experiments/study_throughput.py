"""Study throughput: local Dask against the former process pool, on the same episodes, same run.

Each round runs the same study tasks (every map family, a few episodes, two user models, three
coordinators) five ways, one after the other: the former ``multiprocessing`` pool with 2
processes, a Dask ``LocalCluster`` with 2 workers, each of them with 1, and the 2-worker cluster
once more with Dask's own settings instead of the study's (``engine.QUIET_WORKERS``), to measure
what they change.  Both engines run the same task function, so the comparison is the engine's.
Timed from the start of the engine (the pool's spawn or the cluster's start) to the last row, as
a study is; the steady rate (between the first and the last result) is reported beside it.
The machine is shared, so every figure is the median of the rounds (3 by default), run
interleaved so that the load falls on all.
The in-run rate divides the ticks by the runs' own wall time (summed over the workers): the
speed of the work inside a worker, without the engine's scheduling.

Written: ``results/study_throughput.json`` and ``.md`` and the figure
``study_throughput.png``.  Quick mode runs one small round into a temporary folder.

Usage: ``python experiments/study_throughput.py [--quick] [--rounds N] [--episodes N]``
"""

from __future__ import annotations

import json
import os
import platform
import statistics
import tempfile
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import matplotlib.pyplot as plt
from _common import ROOT, maps_dir, parser, report

from qpshare.apps.plotting import save_figure
from qpshare.apps.study import StudyConfig, run_tasks, tasks_of
from qpshare.apps.study import engine as engine_module

RESULTS = ROOT / "experiments" / "results"
ENGINES = (("pool", 2), ("local", 2), ("pool", 1), ("local", 1), ("local-defaults", 2))
NAMES = {
    "pool": "process pool",
    "local": "Dask local",
    "local-defaults": "Dask local, Dask defaults",
}


def _label(engine: str, workers: int) -> str:
    return f"{NAMES[engine]}, {workers} worker(s)"


@contextmanager
def _dask_defaults(on: bool) -> Iterator[None]:
    """Run the local cluster with Dask's own settings instead of the study's (to measure them)."""
    saved = engine_module.QUIET_WORKERS
    if on:
        engine_module.QUIET_WORKERS = {}
    try:
        yield
    finally:
        engine_module.QUIET_WORKERS = saved


def measure(config: StudyConfig, engine: str, workers: int) -> dict[str, float]:
    """Run every task of a study on one engine.

    Args:
        config: The study.
        engine: ``pool``, ``local`` or ``local-defaults`` (``local`` with Dask's own settings).
        workers: Processes.

    Returns:
        ``wall`` [s] (engine start to the last row), ``steady`` [s] (first result to last),
        ``in_runs`` [s] (the runs' own wall time, summed over the workers), ``tasks``, ``runs``,
        ``ticks`` (simulated control ticks) and the machine's load average before the run.
    """
    tasks = tasks_of(config)
    load = os.getloadavg()[0]
    t0 = time.perf_counter()
    stamps, runs, ticks, in_runs = [], 0, 0, 0.0
    with _dask_defaults(engine == "local-defaults"):
        for _, rows in run_tasks(tasks, engine.removesuffix("-defaults"), workers):
            stamps.append(time.perf_counter())
            runs += len(rows)
            ticks += sum(int(r["ticks"]) for r in rows if r.get("ticks") != "")
            in_runs += sum(float(r["wall_time"]) for r in rows)
    wall = stamps[-1] - t0
    return {
        "wall": wall,
        "steady": stamps[-1] - stamps[0],
        "in_runs": in_runs,
        "tasks": len(tasks),
        "runs": runs,
        "ticks": ticks,
        "loadavg_1min_before": load,
    }


def _figure(summary: dict[str, dict[str, float]], title: str) -> Any:
    fig, ax = plt.subplots(figsize=(8, 3.6))
    names = list(summary)
    rates = [summary[n]["ticks_per_s"] for n in names]
    bars = ax.barh(names, rates, color=["#4c72b0" if "Dask" in n else "#999999" for n in names])
    for bar, rate in zip(bars, rates, strict=True):
        ax.text(bar.get_width(), bar.get_y() + bar.get_height() / 2, f" {rate:,.0f}", va="center")
    ax.set_xlim(0, 1.15 * max(rates))
    ax.set_xlabel("simulated control ticks per second of wall time (median of the rounds)")
    ax.set_title(title)
    ax.invert_yaxis()
    fig.tight_layout()
    return fig


def main(argv: list[str] | None = None) -> list[Path]:
    p = parser(__doc__ or "")
    p.add_argument("--rounds", type=int, default=3, help="rounds of the four engines (3)")
    p.add_argument("--episodes", type=int, default=4, help="episodes per map family (4)")
    args = p.parse_args(argv)
    families = ["room", "corridor"]
    if (maps_dir() / "willow_full_navtut").is_dir() and (maps_dir() / "mit_building_31").is_dir():
        families += ["willow", "mit31"]
    config = StudyConfig(
        families=tuple(families[:1] if args.quick else families),
        episodes=1 if args.quick else args.episodes,
        users=("autonomous", "consistent"),
        coordinators=("paper", "qp-paper", "qp-barrier"),
        time_limit=5.0 if args.quick else None,
    )
    engines = ENGINES[2:] if args.quick else ENGINES
    rounds = 1 if args.quick else args.rounds
    raw: dict[str, list[dict[str, float]]] = {_label(*e): [] for e in engines}
    for _ in range(rounds):
        for engine, workers in engines:
            raw[_label(engine, workers)].append(measure(config, engine, workers))
    summary: dict[str, dict[str, float]] = {}
    for name, runs in raw.items():
        summary[name] = {
            "wall_s": statistics.median(r["wall"] for r in runs),
            "ticks_per_s": statistics.median(r["ticks"] / r["wall"] for r in runs),
            "steady_ticks_per_s": statistics.median(
                r["ticks"] * (r["tasks"] - 1) / r["tasks"] / max(r["steady"], 1e-9) for r in runs
            ),
            "in_run_ticks_per_s_per_worker": statistics.median(
                r["ticks"] / r["in_runs"] for r in runs
            ),
            "loadavg_1min_before": statistics.median(r["loadavg_1min_before"] for r in runs),
        }
    ratios: dict[str, float] = {}
    if not args.quick:
        dask2, pool2 = summary[_label("local", 2)], summary[_label("pool", 2)]
        dask1, pool1 = summary[_label("local", 1)], summary[_label("pool", 1)]
        ratios = {
            "dask_over_pool_2_workers": dask2["ticks_per_s"] / pool2["ticks_per_s"],
            "dask_2_over_1_worker": dask2["ticks_per_s"] / dask1["ticks_per_s"],
            "pool_2_over_1_worker": pool2["ticks_per_s"] / pool1["ticks_per_s"],
            "dask_over_pool_2_workers_steady": dask2["steady_ticks_per_s"]
            / pool2["steady_ticks_per_s"],
            "dask_2_over_1_worker_steady": dask2["steady_ticks_per_s"]
            / dask1["steady_ticks_per_s"],
            "minutes_for_1_2_million_ticks_dask_2": 1.2e6 / dask2["ticks_per_s"] / 60,
            "dask_settings_over_dask_defaults_2_workers": dask2["ticks_per_s"]
            / summary[_label("local-defaults", 2)]["ticks_per_s"],
        }
    first = raw[_label(*engines[0])][0]
    body = {
        "machine": f"{os.cpu_count()} cores, {platform.machine()}, shared with other work",
        "loadavg_at_end": list(os.getloadavg()),
        "rounds": rounds,
        "study": config.to_json(),
        "tasks": first["tasks"],
        "runs": first["runs"],
        "ticks": first["ticks"],
        "summary": summary,
        "ratios": ratios,
        "raw": raw,
    }
    folder = Path(tempfile.mkdtemp(prefix="qpshare-throughput-")) if args.quick else RESULTS
    out_json = folder / "study_throughput.json"
    out_json.write_text(json.dumps(body, indent=2) + "\n")
    lines = [
        f"Study throughput on {body['machine']}: {first['tasks']} episode tasks, "
        f"{first['runs']} runs, {first['ticks']:,} control ticks per engine and round; "
        f"medians of {rounds} interleaved rounds.",
        "",
        "| engine | wall time [s] | ticks/s | steady ticks/s | in-run ticks/s per worker "
        "| load before |",
        "|---|---|---|---|---|---|",
    ]
    lines += [
        f"| {n} | {s['wall_s']:.1f} | {s['ticks_per_s']:,.0f} | {s['steady_ticks_per_s']:,.0f} "
        f"| {s['in_run_ticks_per_s_per_worker']:,.0f} | {s['loadavg_1min_before']:.1f} |"
        for n, s in summary.items()
    ]
    if ratios:
        lines += ["", *(f"- {k}: {v:.2f}" for k, v in ratios.items())]
    out_md = folder / "study_throughput.md"
    out_md.write_text("\n".join(lines) + "\n")
    fig = _figure(summary, f"study throughput, {first['runs']} runs per engine, {rounds} rounds")
    return report([out_json, out_md, save_figure(fig, args.out_dir / "study_throughput.png")])


if __name__ == "__main__":
    main()
