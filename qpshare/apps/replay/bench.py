"""How fast a replay runs: scans per second of parse + tick + decision, beside a bare parse.

The figure that matters is a 361-beam log (the paper's laser, and csail's) read and replayed
through ``qp``: parsing the lines, REP 117, the axle and q, the tick builder and the decision,
without writing the outputs.  The baseline, timed in the same run on the same file, is the
least any reader does: decompressing the file and turning each laser line's readings into an
array of floats.  Times are CPU time of the process (so other processes on a shared machine do
not count) and wall-clock time beside it; each is the median over repeats.
"""

from __future__ import annotations

import gzip
import math
import os
import statistics
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["bench_replay", "bench_report", "find_shared_log", "synthetic_log"]

SHARED_LOGS = {"intel": "intel/intel-corrected.log.gz", "csail": "csail/csail-corrected.log.gz"}
"""The CARMEN logs of the shared data folder, by name."""


def find_shared_log(name: str) -> Path | None:
    """A shared CARMEN log (``intel``, ``csail``), or None when it is not there.

    Looks in ``$QPSHARE_LOGS``, then ``../shared/logs`` and ``shared/logs`` from the current
    folder, then ``../shared/logs`` beside a source checkout of qpshare.
    """
    rel = SHARED_LOGS.get(name, name)
    roots = [Path(os.environ["QPSHARE_LOGS"])] if os.environ.get("QPSHARE_LOGS") else []
    here = Path(__file__).resolve().parents[3]
    roots += [Path.cwd().parent / "shared" / "logs", Path.cwd() / "shared" / "logs"]
    roots.append(here.parent / "shared" / "logs")
    return next((r / rel for r in roots if (r / rel).is_file()), None)


def synthetic_log(path: str | Path, scans: int = 400, seed: int = 0) -> Path:
    """A gzip CARMEN log of 361-beam scans in the built-in room, from the simulated laser.

    The robot drives a loop round the room at 0.3 m/s, ten scans a second; no return is the
    SICK's 81.91 marker.

    Args:
        path: File to write.
        scans: Number of FLASER lines.
        seed: Seed of the range noise.

    Returns:
        The path.
    """
    from qpshare.planning.builtin_maps import builtin_map
    from qpshare.sim.sensors import Laser
    from qpshare.sim.world import World

    world = World(builtin_map("paper_room"))
    laser = Laser(offset=0.0, range_max=50.0)
    rng = np.random.default_rng(seed)
    p = Path(path)
    lines = [
        "# synthetic CARMEN log: qpshare.apps.replay.bench.synthetic_log",
        "PARAM laser_front_laser_fov 3.14159 1000.000000 synth 1000.000000",
        "PARAM laser_front_laser_resolution 0.5 1000.000000 synth 1000.000000",
        "PARAM robot_front_laser_max 50 1000.000000 synth 1000.000000",
        "PARAM robot_frontlaser_offset 0.0 1000.000000 synth 1000.000000",
    ]
    for k in range(scans):
        a = 2.0 * math.pi * k / max(scans, 1)
        x, y = 4.5 + 2.5 * math.cos(a), 4.0 + 1.8 * math.sin(a)
        th = a + 0.5 * math.pi
        r = laser.scan(world, (x, y, th), 0.0, rng).ranges
        r = np.where(np.isfinite(r), r, 81.91)
        t = 1000.0 + 0.1 * (k + 1)
        readings = " ".join(f"{v:.2f}" for v in r)
        pose = f"{x:.6f} {y:.6f} {th:.6f}"
        lines.append(f"FLASER {len(r)} {readings} {pose} {pose} {t:.6f} synth {t:.6f}")
        lines.append(f"ODOM {pose} 0 0 0 {t:.6f} synth {t:.6f}")
    with gzip.open(p, "wt") as f:
        f.write("\n".join(lines) + "\n")
    return p


def _bare_parse(path: Path) -> int:
    """Decompress the log and turn each laser line's readings into floats; the scan count."""
    n = 0
    with gzip.open(path, "rt") if path.read_bytes()[:2] == b"\x1f\x8b" else path.open() as f:
        for line in f:
            if line.startswith(("FLASER", "RLASER")):
                tokens = line.split()
                k = int(tokens[1])
                np.array(tokens[2 : 2 + k], dtype=float)
                n += 1
    return n


def bench_replay(
    path: str | Path | None = None,
    *,
    repeats: int = 5,
    coordinator: str = "qp",
    chair: str = "pioneer",
) -> dict[str, Any]:
    """Scans per second of a whole replay (parse + tick + decision) and of a bare parse.

    Args:
        path: A CARMEN log; by default the shared csail log (361 beams), else a synthetic one.
        repeats: Timed repeats (the median is reported).
        coordinator: The coordinator.
        chair: The robot.

    Returns:
        ``source``, ``scans``, ``beams``; CPU-time scans per second of the ``replay`` (read and
        decide), its ``read`` and ``decide`` parts and the ``baseline`` (bare parse);
        ``replay_wall`` (wall clock); ``ratio`` = baseline / replay time per scan.
    """
    from qpshare.apps.replay.carmen import read_carmen
    from qpshare.apps.replay.run import replay

    tmp = None
    if path is None:
        path = find_shared_log("csail")
        if path is None:
            tmp = tempfile.TemporaryDirectory()
            path = synthetic_log(Path(tmp.name) / "synthetic.log.gz")
    p = Path(path)
    try:
        rec = read_carmen(p)
        replay(rec, coordinator=coordinator, chair=chair)  # compile and warm up
        n = len(rec)
        runs: dict[str, list[float]] = {k: [] for k in ("read", "decide", "baseline", "wall")}
        for _ in range(repeats):
            w0, c0 = time.perf_counter(), time.process_time()
            rec = read_carmen(p)
            c1 = time.process_time()
            replay(rec, coordinator=coordinator, chair=chair)
            c2, w2 = time.process_time(), time.perf_counter()
            _bare_parse(p)
            c3 = time.process_time()
            runs["read"].append(c1 - c0)
            runs["decide"].append(c2 - c1)
            runs["baseline"].append(c3 - c2)
            runs["wall"].append(w2 - w0)
        med = {k: statistics.median(v) for k, v in runs.items()}
        whole = med["read"] + med["decide"]
        return {
            "source": str(p) if tmp is None else "synthetic 361-beam log (no shared csail log)",
            "scans": n,
            "beams": sorted(rec.laser.get("beams", {})),
            "replay": n / whole,
            "read": n / med["read"],
            "decide": n / med["decide"],
            "replay_wall": n / med["wall"],
            "baseline": n / med["baseline"],
            "ratio": med["baseline"] / whole,
        }
    finally:
        if tmp is not None:
            tmp.cleanup()


def bench_report(result: dict[str, Any]) -> str:
    """The lines ``qpshare bench replay`` prints."""
    r = result
    return "\n".join(
        [
            f"replay of {r['source']} ({r['scans']} scans of {r['beams']} beams), scans/s "
            "(CPU time, median):",
            f"  parse + tick + decision   {r['replay']:9.0f}  (target >= 2000)",
            f"    parse and REP 117       {r['read']:9.0f}",
            f"    tick and decision       {r['decide']:9.0f}",
            f"  the same, wall clock      {r['replay_wall']:9.0f}",
            f"  bare parse (baseline)     {r['baseline']:9.0f}",
            f"  ratio baseline / replay   {r['ratio']:9.2f}",
        ]
    )
