"""The replay loop: every scan of a recording through a coordinator, and what it wrote.

Each frame becomes a tick as a real chair would build it: q from the axle's pose and d, the
scan's obstacle points, the user's recorded (v, ω) (or joystick), the robot's velocity at the
scan for the acceleration rows (the measured one where the recording has it, else the command
before), and the time since the previous scan.  The replay is open loop: the recorded robot
went where it went, and each decision says what the coordinator would have commanded there.

What a replay reports, per moving scan (the user asked for ``|v| + ρ|ω| >= 0.01 m/s``), where
a command's change is ``Δ = |Δv| + ρ|Δω|``, the largest change of speed of a point on the rim
of the robot's disc:

- ``modified``: the fraction whose command changed (Δ > 1e-6 m/s);
- ``material``: the fraction changed by more than max(0.05 m/s, 10% of ``|v| + ρ|ω|``);
- ``stopped``: the fraction the coordinator stopped, with the reasons (``return_inside``: a
  return inside the disc; ``stop_cone``: the paper's γ_limit rule; ``infeasible``: the safety
  rows cannot all be met; ``rows``: the optimum of the rows is standing still), and how many of
  the stops had a return inside the robot's disc.
"""

from __future__ import annotations

import csv
import math
import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numba import njit
from numpy.typing import NDArray

from qpshare.apps.replay.geometry import Geometry, parse_geometry
from qpshare.apps.replay.reader import read_recording
from qpshare.apps.replay.recording import Recording
from qpshare.control.builder import build_tick
from qpshare.control.chair import ChairParams, J_inv, axle_from_sensor
from qpshare.control.coordinators import Coordinator
from qpshare.control.tick import Decision, Mode
from qpshare.errors import QPShareError
from qpshare.jsonio import write_json

__all__ = ["COLUMNS", "MOVING", "ReplayResult", "make_replay_coordinator", "replay"]

MOVING = 0.01
"""A scan is moving when the user asked for ``|v| + ρ|ω|`` of at least this [m/s]."""

COLUMNS = (
    "scan",
    "line",
    "stamp",
    "x",
    "y",
    "theta",
    "qx",
    "qy",
    "user_v",
    "user_omega",
    "v",
    "omega",
    "mode",
    "active",
    "n_rows",
    "nearest",
    "nearest_bearing_deg",
    "decide_us",
    "changed",
    "material",
    "stop_reason",
    "flags",
)
"""Columns of the per-scan CSV: scan number and its line (message) in the recording, stamp [s],
axle pose [m, rad], q [m], the user's and the coordinator's (v [m/s], ω [rad/s]), the mode, the
active rows, the number of rows, the nearest return's distance from q [m] and bearing from the
heading [deg], the decision's CPU time [µs] (the thread's, so that other processes on a shared
machine do not count), whether the command changed (materially), why the
coordinator stopped, and the tick builder's flags."""


def make_replay_coordinator(name: str | Coordinator, chair: ChairParams) -> Coordinator:
    """A coordinator by name (``qp``, ``paper``, ``qp-paper``, ``qp-limits``, ``qp-barrier``).

    Args:
        name: A name of :data:`~qpshare.sim.scenarios.COORDINATORS`, or a coordinator.
        chair: The robot.

    Returns:
        The coordinator.

    Raises:
        QPShareError: An unknown name.
    """
    if not isinstance(name, str):
        return name
    from qpshare.sim.scenarios import COORDINATORS, make_coordinator

    if name not in COORDINATORS:
        raise QPShareError(f"unknown coordinator '{name}'; choose one of {sorted(COORDINATORS)}")
    return make_coordinator(dict(COORDINATORS[name]), chair)


def _stop_reason(decision: Decision) -> str:
    if decision.mode != Mode.STOPPED:
        return ""
    if "return_inside" in decision.flags:
        return "return_inside"
    if decision.solver.status == "stop rule" or decision.solver.backend == "heuristic":
        return "stop_cone"
    if decision.solver.fallback == "stop":
        return "infeasible"
    return "rows"


@dataclass
class ReplayResult:
    """What a replay found.

    Attributes:
        recording: The recording replayed.
        geometry: The robot.
        coordinator: The coordinator's name.
        table: Per-scan columns (:data:`COLUMNS`).
        summary: The figures of the replay (see the module docstring and ``summary.json``).
        decisions: Every decision, when kept (``keep_decisions``).
    """

    recording: Recording
    geometry: Geometry
    coordinator: str
    table: dict[str, NDArray[Any]]
    summary: dict[str, Any]
    decisions: list[Decision] = field(default_factory=list)

    def to_csv(self, path: str | Path) -> Path:
        """Write the per-scan CSV."""
        p = Path(path)
        p.parent.mkdir(parents=True, exist_ok=True)
        cols = [self.table[c].tolist() for c in COLUMNS]
        with p.open("w", newline="") as f:
            w = csv.writer(f)
            w.writerow(COLUMNS)
            for row in zip(*cols, strict=True):
                w.writerow(
                    [
                        ("" if not math.isfinite(v) else repr(v)) if isinstance(v, float) else v
                        for v in row
                    ]
                )
        return p

    def to_json(self, path: str | Path) -> Path:
        """Write ``summary.json`` (strict JSON: a value that is not finite is null)."""
        return write_json(path, self.summary)


@njit(cache=True)
def _nearest(pts: NDArray[np.float64], qx: float, qy: float) -> tuple[float, int]:
    """Distance from q of the nearest point and its index (inf, -1 without points)."""
    best, k = np.inf, -1
    for i in range(pts.shape[0]):
        d = math.hypot(pts[i, 0] - qx, pts[i, 1] - qy)
        if d < best:
            best, k = d, i
    return best, k


def _dt(stamps: NDArray[np.float64], k: int) -> float:
    if len(stamps) < 2:
        return 0.1
    return float(stamps[k] - stamps[k - 1]) if k else float(stamps[1] - stamps[0])


def replay(
    recording: Recording | str | Path,
    *,
    coordinator: str | Coordinator = "qp",
    chair: Geometry | ChairParams | str | Mapping[str, Any] | None = None,
    keep_decisions: bool = False,
    **read_options: Any,
) -> ReplayResult:
    """Replay a recording through a coordinator.

    Args:
        recording: A :class:`Recording`, or the path of one (read with
            :func:`~.reader.read_recording` and ``read_options``).
        coordinator: A coordinator's name (``qp`` by default) or a coordinator.
        chair: The robot: a preset name, a YAML file, ``KEY=VALUE,...``, a mapping, a
            ChairParams or a :class:`~.geometry.Geometry`; the default chair without one.
        keep_decisions: Keep every :class:`~qpshare.control.tick.Decision` in the result.
        **read_options: Options of the reader (``skip_bad``, ``period``, topics...).

    Returns:
        The result: per-scan table and summary.
    """
    geometry = parse_geometry(chair)
    if not isinstance(recording, Recording):
        recording = read_recording(recording, mount=geometry.mount, **read_options)
    elif geometry.mount is not None:
        recording = _remount(recording, geometry.mount)
    params = geometry.chair
    mount = recording.laser.get("mount")
    if mount is not None and geometry.mount is None:
        from dataclasses import replace

        params = replace(params, laser_offset=float(mount[0]))
    coord = make_replay_coordinator(coordinator, params)
    name = coordinator if isinstance(coordinator, str) else type(coordinator).__name__
    frames = recording.frames
    n = len(frames)
    stamps = np.array([f.stamp for f in frames])
    d, rho = params.d, params.radius
    cols: dict[str, list[Any]] = {c: [] for c in COLUMNS}
    decisions: list[Decision] = []
    prev: tuple[float, float] | None = None
    t_start = time.perf_counter()
    for k, f in enumerate(frames):
        x, y, th = f.pose
        c, s = math.cos(th), math.sin(th)
        q = (x + d * c, y + d * s)
        pts = f.scan.obstacle_points()
        user = f.user
        nu_prev = f.velocity if f.velocity is not None else (prev if prev is not None else user)
        tick = build_tick(
            q=q,
            theta=th,
            chair=params,
            stick=f.stick,
            user_nu=user,
            returns=pts,
            nu_prev=(0.0, 0.0) if nu_prev is None else nu_prev,
            dt=_dt(stamps, k),
            time=f.stamp,
        )
        if k == 0:
            coord.decide(tick)  # the first call compiles and warms up: not a decision time
        t0 = time.thread_time()
        dec = coord.decide(tick)
        t_decide = time.thread_time() - t0
        if tick.u_h is not None:
            uv, uw = (float(a) for a in J_inv(th, d) @ tick.u_h)
        else:
            uv, uw = 0.0, 0.0
        prev = (uv, uw) if user is None else user
        nearest, i = _nearest(pts, q[0], q[1])
        if i >= 0:
            dx, dy = pts[i, 0] - q[0], pts[i, 1] - q[1]
            bearing = math.degrees(math.atan2(dy * c - dx * s, dx * c + dy * s))
        else:
            bearing = math.nan
        v, w = float(dec.nu[0]), float(dec.nu[1])
        delta = abs(v - uv) + rho * abs(w - uw)
        speed = abs(uv) + rho * abs(uw)
        cols["scan"].append(k)
        cols["line"].append(f.line)
        cols["stamp"].append(f.stamp)
        cols["x"].append(x)
        cols["y"].append(y)
        cols["theta"].append(th)
        cols["qx"].append(q[0])
        cols["qy"].append(q[1])
        cols["user_v"].append(uv)
        cols["user_omega"].append(uw)
        cols["v"].append(v)
        cols["omega"].append(w)
        cols["mode"].append(dec.mode.value)
        cols["active"].append("|".join(dec.active))
        cols["n_rows"].append(dec.n_rows)
        cols["nearest"].append(nearest)
        cols["nearest_bearing_deg"].append(bearing)
        cols["decide_us"].append(t_decide * 1e6)
        cols["changed"].append(delta > 1e-6)
        cols["material"].append(delta > max(0.05, 0.1 * speed))
        cols["stop_reason"].append(_stop_reason(dec))
        cols["flags"].append("|".join(dec.flags))
        if keep_decisions:
            decisions.append(dec)
    elapsed = time.perf_counter() - t_start
    table = {k: np.asarray(v) for k, v in cols.items()}
    if n == 0:
        table = {k: np.zeros(0) for k in COLUMNS}
    summary = _summary(recording, geometry, params, name, table, elapsed)
    return ReplayResult(recording, geometry, name, table, summary, decisions)


def _remount(recording: Recording, mount: tuple[float, float, float]) -> Recording:
    """The recording with every axle pose recomputed from its laser pose and a new mount."""
    from dataclasses import replace

    unit = ChairParams()
    frames = [
        replace(
            f,
            pose=tuple(float(v) for v in axle_from_sensor(f.scan.origin, unit, mount)[0]),  # type: ignore[arg-type]
        )
        for f in recording.frames
    ]
    laser = {**recording.laser, "mount": list(mount)}
    laser["source"] = {**laser.get("source", {}), "mount": "option"}
    out = recording.head(len(recording))
    out.frames, out.laser = frames, laser
    return out


def _summary(
    recording: Recording,
    geometry: Geometry,
    params: ChairParams,
    name: str,
    table: dict[str, NDArray[Any]],
    elapsed: float,
) -> dict[str, Any]:
    n = len(table["scan"])
    rho = params.radius
    speed = (
        np.abs(table["user_v"].astype(float)) + rho * np.abs(table["user_omega"].astype(float))
        if n
        else np.zeros(0)
    )
    moving = speed >= MOVING
    m = int(moving.sum())
    stop = moving & (table["mode"] == Mode.STOPPED.value) if n else np.zeros(0, dtype=bool)
    reasons: dict[str, int] = {}
    for r in table["stop_reason"][stop] if n else []:
        reasons[str(r)] = reasons.get(str(r), 0) + 1
    nearest = table["nearest"].astype(float) if n else np.zeros(0)
    inside = stop & (nearest < rho)
    modes: dict[str, int] = {}
    for mode in table["mode"] if n else []:
        modes[str(mode)] = modes.get(str(mode), 0) + 1
    times = table["decide_us"].astype(float) if n else np.zeros(0)

    def frac(mask: NDArray[np.bool_]) -> float:
        return float(mask.sum() / m) if m else 0.0

    changed = table["changed"].astype(bool) if n else np.zeros(0, dtype=bool)
    material = table["material"].astype(bool) if n else np.zeros(0, dtype=bool)
    rec = recording
    return {
        "recording": rec.path,
        "kind": rec.kind,
        "coordinator": name,
        "robot": geometry.as_dict() | {"laser_offset": params.laser_offset},
        "laser": rec.laser,
        "stamps": rec.stamps,
        "commands": rec.commands,
        "scans": n,
        "moving": m,
        "modified": frac(moving & changed),
        "material": frac(moving & material),
        "stopped": frac(stop),
        "stops": int(stop.sum()),
        "stop_reasons": reasons,
        "stops_with_return_inside": int(inside.sum()),
        "modes": modes,
        "nearest_min": float(nearest.min()) if n else None,
        "decide_p50_us": float(np.percentile(times, 50)) if n else None,
        "decide_p99_us": float(np.percentile(times, 99)) if n else None,
        "decide_max_us": float(times.max()) if n else None,
        "replay_s": elapsed,
        "bad_lines": len(rec.bad),
        "bad_line_examples": rec.bad[:10],
        "ignored": rec.ignored,
    }
