"""Animations of a run: the chair, its laser, the active returns and the velocity plane."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.animation import AbstractMovieWriter
from matplotlib.patches import Circle as MplCircle
from numpy.typing import NDArray

from qpshare.apps.plotting.maps import draw_map
from qpshare.apps.plotting.velocity import draw_velocity_space
from qpshare.control.constraints import ObstacleConstraint
from qpshare.control.scan import Scan
from qpshare.control.tick import Decision, Tick
from qpshare.errors import QPShareError
from qpshare.sim.simulator import Simulator

__all__ = ["WRITERS", "animate_run", "animation_writer"]


WRITERS = {".gif": "pillow", ".mp4": "ffmpeg"}
"""Animation formats by file extension, and the matplotlib writer each needs."""


def animation_writer(path: str | Path, fps: int) -> AbstractMovieWriter:
    """The writer for an animation file, checked before anything is rendered.

    Args:
        path: Output file; ``.gif`` or ``.mp4``.
        fps: Frames per second.

    Returns:
        A matplotlib movie writer.

    Raises:
        QPShareError: The extension is not one of :data:`WRITERS`, or ``.mp4`` without ffmpeg
            on the PATH.
    """
    from matplotlib.animation import FFMpegWriter, PillowWriter

    suffix = Path(path).suffix.lower()
    if suffix not in WRITERS:
        raise QPShareError(
            f"{path}: unknown animation format '{suffix}'; use .gif, or .mp4 with ffmpeg installed"
        )
    if suffix == ".mp4":
        if not FFMpegWriter.isAvailable():
            raise QPShareError(
                f"{path}: writing .mp4 needs ffmpeg on the PATH (apt-get install ffmpeg, or "
                "conda install ffmpeg); or write a .gif, which needs nothing more"
            )
        return FFMpegWriter(fps=fps)
    return PillowWriter(fps=fps)


def animate_run(
    sim: Simulator,
    path: str | Path,
    *,
    seed: int | None = None,
    every: int = 4,
    fps: int = 10,
    goal: tuple[float, float] | None = None,
    progress: bool = False,
) -> Path:
    """Run a simulator and write an animation of the run (GIF, or MP4 when ffmpeg is there).

    Each frame shows the chair's disc and heading, the laser's returns, the returns whose rows
    are active, the user's and the commanded velocities at q, and an inset of the tick in the
    plane of velocities (half-planes, cones and answers, as in Figs. 3–5).

    Args:
        sim: The simulator (it is reset with ``seed``).
        path: Output file; ``.gif`` (Pillow) or ``.mp4`` (ffmpeg).
        seed: Seed of the run.
        every: Ticks per frame.
        fps: Frames per second of the animation.
        goal: Goal to mark.
        progress: Show progress bars (tqdm) while simulating and while rendering frames.

    Returns:
        The path written.

    Raises:
        QPShareError: The format cannot be written (see :func:`animation_writer`).
    """
    from tqdm import tqdm

    out = Path(path)
    writer = animation_writer(out, fps)
    out.parent.mkdir(parents=True, exist_ok=True)
    sim.reset(seed)
    frames: list[tuple[float, NDArray[np.float64], Scan, Tick, Decision]] = []
    k = 0
    bar = tqdm(
        total=round(sim.duration / sim.dt), desc="simulating", unit="tick", disable=not progress
    )
    while not sim.done:
        sim.step()
        bar.update()
        if k % every == 0 and sim.last_scan is not None:
            assert sim.last_tick is not None
            assert sim.last_decision is not None
            frames.append(
                (sim.time, sim.state.pose, sim.last_scan, sim.last_tick, sim.last_decision)
            )
        k += 1
    bar.close()
    log = sim.log()
    q_all = np.stack([log["qx"], log["qy"]], axis=1)
    fig = plt.figure(figsize=(9.0, 6.0))
    ax = fig.add_axes((0.06, 0.08, 0.62, 0.86))
    inset = fig.add_axes((0.72, 0.30, 0.26, 0.40))
    draw_map(ax, sim.world.grid)
    lo, hi = q_all.min(axis=0) - 2.0, q_all.max(axis=0) + 2.0
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    (trail,) = ax.plot([], [], color="0.45", lw=1.2, label="path so far")
    if goal is not None:
        ax.plot(*goal, "*", color="tab:red", ms=14, ls="none", label="goal")
    ax.scatter([], [], s=6, color="tab:orange", label="laser returns")
    ax.scatter([], [], s=12, color="tab:red", label="returns with active rows")
    ax.plot([], [], color="black", label="u_h (user)")
    ax.plot([], [], color="tab:green", label="u (commanded)")
    ax.legend(loc="upper left", fontsize=7, framealpha=0.85)
    times = log["time"]
    dyn: list[Any] = []
    radius = sim.chair.radius
    delta = float(getattr(sim.coordinator, "delta", 0.5))

    def draw(i: int) -> list[Any]:
        for artist in dyn:
            artist.remove()
        dyn.clear()
        t, pose, scan, tick, decision = frames[i]
        trail.set_data(*q_all[: int(np.searchsorted(times, t, side="right"))].T)
        q = tick.q
        pts = scan.points()
        dyn.append(ax.scatter(pts[:, 0], pts[:, 1], s=2, color="tab:orange", zorder=3))
        grad, _ = ObstacleConstraint(sim.chair, delta).active(tick)
        if len(grad):
            near = tick.obstacles[np.hypot(*(tick.obstacles - q).T) - radius < delta]
            dyn.append(ax.scatter(near[:, 0], near[:, 1], s=6, color="tab:red", zorder=4))
        dyn.append(
            ax.add_patch(
                MplCircle(
                    (float(q[0]), float(q[1])),
                    radius,
                    fill=False,
                    color="tab:blue",
                    lw=1.5,
                    zorder=5,
                )
            )
        )
        for snap_c in sim.world.snapshot(t).circles:
            dyn.append(
                ax.add_patch(
                    MplCircle(
                        (snap_c[0], snap_c[1]), snap_c[2], color=(0.85, 0.2, 0.1, 0.8), zorder=4
                    )
                )
            )
        h = np.array([math.cos(pose[2]), math.sin(pose[2])])
        dyn.extend(ax.plot(*np.stack([q, q + radius * h]).T, color="tab:blue", lw=1.5, zorder=5))
        for v, colour in ((tick.u_h, "black"), (decision.u, "tab:green")):
            if v is not None:
                dyn.append(
                    ax.annotate(
                        "",
                        xy=(float(q[0] + 2 * v[0]), float(q[1] + 2 * v[1])),
                        xytext=(float(q[0]), float(q[1])),
                        zorder=6,
                        arrowprops={"arrowstyle": "-|>", "color": colour},
                    )
                )
        ax.set_title(f"t = {t:.1f} s   mode: {decision.mode.value.replace('_', ' ')}")
        inset.clear()
        draw_velocity_space(inset, tick, {"cmd": decision}, delta=delta, resolution=121)
        inset.legend().set_visible(False)
        inset.set_title("velocity of q", fontsize=8)
        inset.tick_params(labelsize=6)
        inset.set_xlabel("u_x [m/s]", fontsize=7, labelpad=1)
        inset.set_ylabel("u_y [m/s]", fontsize=7, labelpad=1)
        render.update()
        return dyn

    from matplotlib.animation import FuncAnimation

    render = tqdm(total=len(frames), desc="rendering", unit="frame", disable=not progress)
    anim = FuncAnimation(fig, draw, frames=len(frames), blit=False)
    anim.save(out, writer=writer)
    render.close()
    plt.close(fig)
    return out
