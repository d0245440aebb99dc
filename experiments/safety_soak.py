"""Static soak of the safety layer (issue 11): one long episode, memory and tick time over time.

The paper's room with six unmodelled circles, the default ``qp`` coordinator (qp+map: the
mapping layer, replanning and the tracker of moving returns) and a user who pushes the stick in a
new random direction every 0.3–2 s, for ``--ticks`` ticks of one episode without a restart: no
goal is ever counted as reached and a collision does not end it.  Every ``--every`` ticks the
script samples the resident set size of the process (``VmRSS`` of ``/proc/self/status``), then
the RSS after glibc's ``malloc_trim(0)`` has given the allocator's free pages back (what the
process still holds: a leak shows there, fragmentation does not) and Python's allocated blocks,
and
empties the simulator's episode log, which by design keeps every tick (a record, not part of the
layer: kept, 10⁶ ticks of it would be about a gigabyte).  Each tick's wall time is kept in a
float32 array allocated and written in full up front (so that it is in the first sample).
Results go to ``experiments/results/safety_soak.{json,md}``.

    python experiments/safety_soak.py --ticks 1000000
"""

from __future__ import annotations

import ctypes
import ctypes.util
import json
import math
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from _common import ROOT, parser, report
from numpy.typing import NDArray

from qpshare.apps.plotting import save_figure
from qpshare.sim.scenarios import load_scenario
from qpshare.sim.simulator import Simulator
from qpshare.sim.users import Wandering
from qpshare.sim.world import Circle


def _libc_trim() -> Callable[[], None] | None:
    """The C library's ``malloc_trim(0)`` (glibc), giving free pages back; None elsewhere."""
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6")
        trim = libc.malloc_trim
    except (OSError, AttributeError):
        return None
    trim.argtypes = [ctypes.c_size_t]

    def give_back() -> None:
        trim(0)

    return give_back


_TRIM = _libc_trim()


def held_mb() -> float:
    """RSS after the allocator gave its free pages back [MB] (NaN without glibc).

    Freed memory that the allocator keeps for reuse counts in the RSS; what it still holds
    after ``malloc_trim`` is what the process uses, so a leak shows here and fragmentation
    does not.
    """
    if _TRIM is None:
        return math.nan
    _TRIM()
    return rss_mb()


def rss_mb() -> float:
    """Resident set size of this process now [MB]."""
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024.0
    raise RuntimeError("no VmRSS in /proc/self/status")


def soak_simulator(seed: int) -> Simulator:
    """The soak's simulator: the paper's room, six circles, ``qp`` with the map, a wanderer."""
    scenario = load_scenario("paper_room")
    rng = np.random.default_rng(seed)
    circles: list[Circle] = []
    while len(circles) < 6:
        c = (float(rng.uniform(1, 8)), float(rng.uniform(1, 6)))
        if math.hypot(c[0] - scenario.start[0], c[1] - scenario.start[1]) > 1.0:
            circles.append(Circle(c, float(rng.uniform(0.1, 0.4))))
    scenario.obstacles = [*scenario.obstacles, *circles]
    scenario.duration = math.inf
    scenario.stall_time = None
    sim = scenario.simulator()
    sim.user = Wandering()
    sim.stop_on_collision = False
    sim.goal_tolerance = -1.0  # never arrives: one episode for the whole soak
    return sim


def soak(
    ticks: int,
    every: int,
    seed: int = 0,
    budget: float = math.inf,
    checkpoint: Callable[[dict[str, Any]], None] | None = None,
) -> dict[str, Any]:
    """Run the soak and give back its samples.

    Args:
        ticks: Ticks of the episode.
        every: Ticks between RSS samples.
        seed: Seed of the episode.
        budget: Stop at the first sample after this much wall time [s] (the results say how
            many ticks ran).
        checkpoint: Called with the results so far at every 5th sample.
    """
    sim = soak_simulator(seed)
    sim.reset(seed)
    # written in full now: pages of an np.empty array join the RSS only as the ticks reach them,
    # 4 MB per 10⁶ ticks of growth that would be the soak's own record, not the layer's
    times = np.full(ticks, np.nan, dtype=np.float32)
    samples: list[tuple[int, float]] = [(0, rss_mb())]
    held: list[tuple[int, float, int]] = [(0, held_mb(), sys.getallocatedblocks())]
    collisions = 0
    t_start = time.perf_counter()
    done = 0
    for k in range(ticks):
        t0 = time.perf_counter()
        sim.step()
        times[k] = time.perf_counter() - t0
        done = k + 1
        if done % every == 0:
            collisions = sim.episode().metrics["collisions"]
            sim._rows.clear()  # the episode's record, not the layer's state (see above)
            samples.append((done, rss_mb()))
            held.append((done, held_mb(), sys.getallocatedblocks()))
            if checkpoint is not None and len(samples) % 5 == 0:
                checkpoint(_results(times[:done], samples, held, sim.time, t_start, collisions))
            if time.perf_counter() - t_start > budget:
                break
    return _results(times[:done], samples, held, sim.time, t_start, collisions)


def _results(
    times: NDArray[np.float32],
    samples: list[tuple[int, float]],
    held: list[tuple[int, float, int]],
    sim_time: float,
    t_start: float,
    collisions: int,
) -> dict[str, Any]:
    rss = np.array([s[1] for s in samples])
    ms = times.astype(np.float64) * 1e3
    half = len(samples) // 2
    slope = (
        float(np.polyfit([s[0] for s in samples[half:]], rss[half:], 1)[0]) * 1e6
        if len(samples) - half >= 2
        else math.nan
    )
    parts = np.array_split(ms, min(10, len(ms)))
    return {
        "ticks": len(ms),
        "sim_time_s": float(sim_time),
        "wall_s": time.perf_counter() - t_start,
        "collisions": int(collisions),
        "rss_mb": [[int(n), float(r)] for n, r in samples],
        "rss_start_mb": float(rss[0]),
        "rss_after_first_sample_mb": float(rss[1]) if len(rss) > 1 else float(rss[0]),
        "rss_end_mb": float(rss[-1]),
        "rss_max_mb": float(rss.max()),
        "rss_slope_second_half_mb_per_million_ticks": slope,
        "held_mb": [[int(n), float(h)] for n, h, _ in held],
        "python_blocks": [[int(n), int(b)] for n, _, b in held],
        "tick_ms_p50": float(np.percentile(ms, 50)),
        "tick_ms_p99": float(np.percentile(ms, 99)),
        "tick_ms_max": float(ms.max()),
        "tick_ms_p50_by_tenth": [float(np.percentile(part, 50)) for part in parts],
        "tick_ms_p99_by_tenth": [float(np.percentile(part, 99)) for part in parts],
    }


def markdown(res: dict[str, Any]) -> str:
    """The results as a Markdown page."""
    lines = [
        "# Safety soak (issue 11): one static episode, memory and tick time",
        "",
        f"{res['ticks']:,} ticks ({res['sim_time_s']:.0f} s simulated) of one episode in the "
        f"paper's room with six circles, `qp` (qp+map), a wandering user; "
        f"{res['wall_s']:.0f} s of wall time on a shared two-core machine.",
        "",
        f"- RSS: {res['rss_start_mb']:.1f} MB before the first tick, "
        f"{res['rss_after_first_sample_mb']:.1f} MB at the first sample, "
        f"{res['rss_end_mb']:.1f} MB at the end, {res['rss_max_mb']:.1f} MB at most; "
        f"slope over the second half "
        f"{res['rss_slope_second_half_mb_per_million_ticks']:+.2f} MB per 10⁶ ticks.",
        f"- Held after `malloc_trim(0)` [MB] (a leak shows here, the allocator's free pages "
        f"do not): {_span(res['held_mb'], '.1f')}; Python's allocated blocks "
        f"(`sys.getallocatedblocks`): {_span(res['python_blocks'], ',')}.",
        f"- Tick (sense, decide, move, check): p50 {res['tick_ms_p50']:.2f} ms, "
        f"p99 {res['tick_ms_p99']:.2f} ms, max {res['tick_ms_max']:.1f} ms.",
        f"- Collisions in the whole episode: {res['collisions']}.",
        "",
        "| tenth of the run | tick p50 [ms] | tick p99 [ms] |",
        "|---:|---:|---:|",
    ]
    for i, (a, b) in enumerate(
        zip(res["tick_ms_p50_by_tenth"], res["tick_ms_p99_by_tenth"], strict=True)
    ):
        lines.append(f"| {i + 1} | {a:.2f} | {b:.2f} |")
    step = max(1, len(res["rss_mb"]) // 20)
    lines += ["", "Samples (tick: RSS MB, held MB, Python blocks), every tenth or so:", ""]
    lines.append(
        ", ".join(
            f"{n}: {r:.1f}, {h:.1f}, {b:,}"
            for (n, r), (_, h), (_, b) in list(
                zip(res["rss_mb"], res["held_mb"], res["python_blocks"], strict=True)
            )[::step]
        )
    )
    return "\n".join(lines) + "\n"


def _span(pairs: list[list[Any]], fmt: str) -> str:
    """'first sample after the start -> last, at most M' of (tick, value) pairs."""
    values = [v for _, v in pairs[1:]] or [pairs[0][1]]
    return (
        f"{format(values[0], fmt)} at the first sample, {format(values[-1], fmt)} at the end, "
        f"{format(max(values), fmt)} at most"
    )


def _figure(res: dict[str, Any], path: Path) -> Path:
    fig, ax = plt.subplots(figsize=(7, 3.2), dpi=120)
    n, r = zip(*res["rss_mb"], strict=True)
    ax.plot(np.asarray(n) / 1e6, r, color="tab:blue", label="RSS")
    hn, h = zip(*res["held_mb"], strict=True)
    ax.plot(np.asarray(hn) / 1e6, h, color="tab:orange", label="held after malloc_trim")
    ax.legend(loc="lower right")
    ax.set_xlabel("ticks [10⁶]")
    ax.set_ylabel("RSS [MB]")
    ax.set_ylim(0, max(r) * 1.2)
    ax.set_title(f"soak: tick p50 {res['tick_ms_p50']:.2f} ms, p99 {res['tick_ms_p99']:.2f} ms")
    ax.grid(alpha=0.3)
    fig.tight_layout()
    return save_figure(fig, path, dpi=120)


def main() -> list[Path]:
    """Run and write the results and the figure."""
    p = parser(__doc__ or "")
    p.add_argument("--ticks", type=int, default=1_000_000, help="ticks of the episode")
    p.add_argument("--every", type=int, default=10_000, help="ticks between RSS samples")
    p.add_argument("--budget", type=float, default=math.inf, help="wall time to spend [s]")
    args = p.parse_args()
    ticks, every = (400, 100) if args.quick else (args.ticks, args.every)
    out_dir = args.out_dir
    results = out_dir if args.quick else ROOT / "experiments" / "results"
    out_dir.mkdir(parents=True, exist_ok=True)
    results.mkdir(parents=True, exist_ok=True)
    written = [results / "safety_soak.json", results / "safety_soak.md"]

    def write(res: dict[str, Any]) -> None:
        written[0].write_text(json.dumps(res, indent=2))
        written[1].write_text(markdown(res))

    res = soak(ticks, every, budget=args.budget, checkpoint=write)
    write(res)
    written.append(_figure(res, out_dir / "safety_soak.png"))
    print(markdown(res))
    return report(written)


if __name__ == "__main__":
    main()
