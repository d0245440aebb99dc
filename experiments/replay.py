"""Real laser data through the safety layer: the intel and csail CARMEN logs replayed.

Each log's scans go through the default ``qp`` coordinator and the paper's heuristic on a
Pioneer-class geometry (the ``pioneer`` preset: a 0.25 m disc, q 0.1 m ahead of the axle, the
laser at the logged pose), and through ``qp`` on the default chair (0.35 m disc) for contrast.
A sweep of radius and d shows how the figures depend on the geometry.  Every stop of ``qp`` is
listed with the return that caused it.  The replay speed is measured on the 361-beam log.

Written: ``results/replay_summary.md`` and one figure per log (``figures/replay_<log>_qp.png``).
``--quick`` replays the first 150 scans (or a synthetic log when the shared logs are missing)
and writes the figures only.

Usage: ``python experiments/replay.py [--quick] [--out-dir DIR]``
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np
from _common import ROOT, parser, report

from qpshare.apps.plotting import replay_figure, save_figure
from qpshare.apps.replay.bench import bench_replay, find_shared_log, synthetic_log
from qpshare.apps.replay.carmen import read_carmen
from qpshare.apps.replay.recording import Recording
from qpshare.apps.replay.run import ReplayResult, replay

LOGS = ("intel", "csail")
COORDINATORS = ("qp", "paper")
SWEEP_RADIUS = (0.22, 0.25, 0.28)
SWEEP_D = (0.05, 0.1, 0.15)


def _row(name: str, chair: str, r: ReplayResult) -> str:
    s = r.summary
    reasons = ", ".join(f"{k} {v}" for k, v in sorted(s["stop_reasons"].items())) or "–"
    return (
        f"| {name} | {r.coordinator} | {chair} | {s['scans']} | {100 * s['modified']:.1f}% | "
        f"{100 * s['material']:.1f}% | {100 * s['stopped']:.2f}% ({s['stops']}) | {reasons} | "
        f"{s['stops_with_return_inside']}/{s['stops']} | {s['decide_p50_us']:.0f} / "
        f"{s['decide_p99_us']:.0f} |"
    )


def _stops(name: str, r: ReplayResult) -> list[str]:
    """One row per stop: the scan, the user's command, and the returns inside the disc."""
    t = r.table
    chair = r.geometry.chair
    out = []
    for i in np.flatnonzero(t["mode"] == "stopped"):
        scan = r.recording.frames[i].scan
        q = np.array([t["qx"][i], t["qy"][i]])
        ok = np.isfinite(scan.ranges)
        inside = np.hypot(*(scan.points() - q).T) < chair.radius
        beams = np.degrees(scan.angles[ok][inside])
        ranges = scan.ranges[ok][inside]
        out.append(
            f"| {name} | {i} | {t['line'][i]} | {t['user_v'][i]:.2f}, {t['user_omega'][i]:.2f} | "
            f"{t['nearest'][i]:.3f} | {t['nearest_bearing_deg'][i]:.0f}° | {len(beams)}: "
            f"{beams.min():.0f}° to {beams.max():.0f}°, {ranges.min():.2f}–{ranges.max():.2f} m | "
            f"{t['stop_reason'][i]} |"
        )
    return out


def main(argv: list[str] | None = None) -> list[Path]:
    p = parser(__doc__ or "")
    p.add_argument(
        "--summary", type=Path, default=ROOT / "experiments" / "results" / "replay_summary.md"
    )
    args = p.parse_args(argv)
    limit = 150 if args.quick else None
    tmp = tempfile.TemporaryDirectory()
    logs: dict[str, Recording] = {}
    for name in LOGS:
        path = find_shared_log(name)
        if path is not None:
            logs[name] = read_carmen(path, max_frames=limit)
    if not logs:
        if not args.quick:
            raise SystemExit("the shared CARMEN logs are not in ../shared/logs (QPSHARE_LOGS)")
        logs["synthetic"] = read_carmen(synthetic_log(Path(tmp.name) / "s.log.gz", 150))
    written: list[Path] = []
    header = (
        "| log | coordinator | robot | scans | modified | materially | stopped | reasons | "
        "stops with a return inside the disc | decision p50 / p99 [µs] |\n"
        "|---|---|---|---|---|---|---|---|---|---|"
    )
    main_rows, chair_rows, stop_rows, sweep_rows, logs_rows = [], [], [], [], []
    for name, rec in logs.items():
        st = rec.stamps
        logs_rows.append(
            f"| {name} | {len(rec)} | {sorted(rec.laser['beams'])} | "
            f"{rec.laser['resolution_deg']:.2f}° from {rec.laser['first_angle_deg']:.1f}° | "
            f"{rec.laser['range_max']:g} m ({rec.laser['source']['range_max']}) | {st['regime']}, "
            f"{st['backwards']} backwards, {st['repaired']} replaced, period "
            f"{st['period']:.2f} s |"
        )
        for coordinator in COORDINATORS:
            r = replay(rec, coordinator=coordinator, chair="pioneer")
            main_rows.append(_row(name, "pioneer", r))
            if coordinator == "qp":
                stop_rows += _stops(name, r)
                fig = replay_figure(r)
                written.append(save_figure(fig, args.out_dir / f"replay_{name}_qp.png"))
        for coordinator in COORDINATORS:
            chair_rows.append(_row(name, "chair", replay(rec, coordinator=coordinator)))
        if not args.quick:
            for radius in SWEEP_RADIUS:
                cells = []
                for d in SWEEP_D:
                    s = replay(rec, chair=f"pioneer,radius={radius},d={d}").summary
                    cells.append(f"{100 * s['material']:.1f}% / {100 * s['stopped']:.2f}%")
                sweep_rows.append(f"| {name} | {radius} | " + " | ".join(cells) + " |")
    lines = [
        "# Real laser data through the safety layer",
        "",
        "`python experiments/replay.py`: the shared CARMEN logs (`../shared/logs`, never copied "
        "here), every scan replayed open loop: each scan's tick holds the recorded scan "
        "(REP 117), q from the logged pose, and the user's command recovered from the poses "
        "(the arc from each scan to the next; the corrected logs record no velocities).",
        "",
        "## The logs as read",
        "",
        "| log | scans | beams | beam angles | max range | stamps |",
        "|---|---|---|---|---|---|",
        *logs_rows,
        "",
        "## Both coordinators on a Pioneer-class robot",
        "",
        "Robot `pioneer`: a 0.25 m disc around q, q 0.1 m ahead of the axle, the laser at the "
        "logged pose (`robot_frontlaser_offset 0` in both logs), 0.8 m/s, 1.5 rad/s, 0.5 m/s², "
        "2 rad/s².  *Modified*: fraction of the moving scans whose command changed; "
        "*materially*: changed by more than max(0.05 m/s, 10%), measured as "
        "|Δv| + ρ|Δω| (the largest change of speed of a point on the rim of the disc) against "
        "|v| + ρ|ω|; *stopped*: fraction of the moving scans on which the coordinator stopped. "
        "Decision times are CPU time of the decision alone.",
        "",
        header,
        *main_rows,
        "",
        "## The same on the default chair (0.35 m disc, q 0.25 m ahead of the axle)",
        "",
        header,
        *chair_rows,
        "",
        "## Every stop of `qp` on the Pioneer geometry",
        "",
        "Each stop's returns inside the disc: how many beams, at which angles from the laser's "
        "heading, at which ranges from the laser.",
        "",
        "| log | scan | line | user (v, ω) | nearest return from q [m] | its bearing from q | "
        "beams inside the disc | reason |",
        "|---|---|---|---|---|---|---|---|",
        *stop_rows,
        "",
    ]
    if sweep_rows:
        lines += [
            "## How the figures of `qp` depend on the geometry",
            "",
            "Materially modified / stopped, the rest of the `pioneer` preset unchanged.",
            "",
            "| log | radius [m] | " + " | ".join(f"d = {d} m" for d in SWEEP_D) + " |",
            "|---|---|" + "---|" * len(SWEEP_D),
            *sweep_rows,
            "",
        ]
        speed = bench_replay(find_shared_log("csail"), repeats=5)
        lines += [
            "## Replay speed",
            "",
            f"`qpshare.apps.replay.bench.bench_replay` on csail ({speed['scans']} scans of 361 "
            "beams), `qp` on `pioneer`, median of 5 runs, CPU time of the process:",
            "",
            "| what | scans/s |",
            "|---|---|",
            f"| parse + tick + decision | {speed['replay']:.0f} |",
            f"| of which parse and REP 117 alone | {speed['read']:.0f} |",
            f"| of which tick and decision alone | {speed['decide']:.0f} |",
            f"| the same, wall clock (a shared machine) | {speed['replay_wall']:.0f} |",
            f"| baseline, same run: decompress and turn readings into floats | "
            f"{speed['baseline']:.0f} |",
            "",
        ]
    text = "\n".join(lines)
    if not args.quick:
        args.summary.parent.mkdir(parents=True, exist_ok=True)
        args.summary.write_text(text)
        written.append(args.summary)
    print(text)
    tmp.cleanup()
    return report(written)


if __name__ == "__main__":
    main()
