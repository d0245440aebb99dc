"""The figure of a replay: the path over the accumulated scans, and the commands over time.

Left, every scan's returns in the world frame (grey) with the axle's path coloured by the
coordinator's mode and the stops marked; right, the user's and the filtered v and ω over time.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.collections import LineCollection
from matplotlib.figure import Figure

from qpshare.apps.plotting.runs import MODE_COLOURS

if TYPE_CHECKING:
    from qpshare.apps.replay.run import ReplayResult

__all__ = ["replay_figure"]

_MAX_POINTS = 250_000


def replay_figure(result: ReplayResult, title: str | None = None) -> Figure:
    """Draw a replay.

    Args:
        result: The replay.
        title: Title; the recording, coordinator and figures by default.

    Returns:
        The figure.
    """
    t = result.table
    s = result.summary
    frames = result.recording.frames
    fig = plt.figure(figsize=(13.0, 6.5))
    grid = fig.add_gridspec(2, 2, width_ratios=(1.25, 1.0), hspace=0.28, wspace=0.18)
    ax = fig.add_subplot(grid[:, 0])
    pts = [f.scan.points() for f in frames]
    cloud = np.concatenate(pts) if pts else np.zeros((0, 2))
    if len(cloud) > _MAX_POINTS:
        cloud = cloud[:: len(cloud) // _MAX_POINTS + 1]
    ax.scatter(cloud[:, 0], cloud[:, 1], s=0.15, c="0.55", lw=0, rasterized=True, zorder=1)
    xy = np.stack([t["x"].astype(float), t["y"].astype(float)], axis=1) if len(frames) else None
    modes = [str(m) for m in t["mode"]]
    if xy is not None and len(xy) > 1:
        segs = np.stack([xy[:-1], xy[1:]], axis=1)
        colours = [MODE_COLOURS.get(m, "black") for m in modes[:-1]]
        ax.add_collection(LineCollection(list(segs), colors=colours, linewidths=1.6, zorder=3))
        for mode in sorted(set(modes)):
            count = modes.count(mode)
            ax.plot([], [], color=MODE_COLOURS.get(mode, "black"), lw=2, label=f"{mode} ({count})")
        stops = t["mode"] == "stopped"
        if np.any(stops):
            ax.scatter(xy[stops, 0], xy[stops, 1], marker="x", s=40, c="tab:red", zorder=4)
        ax.plot(*xy[0], "o", color="black", ms=5, zorder=4)
    ax.set_aspect("equal")
    ax.autoscale()
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.legend(loc="best", fontsize=8, title="mode (scans)", title_fontsize=8)
    time = t["stamp"].astype(float) - (float(t["stamp"][0]) if len(frames) else 0.0)
    for row, (user, out, unit) in enumerate(
        (("user_v", "v", "v [m/s]"), ("user_omega", "omega", "ω [rad/s]"))
    ):
        a = fig.add_subplot(grid[row, 1])
        a.plot(time, t[user].astype(float), color="0.5", lw=1.0, label="user")
        a.plot(time, t[out].astype(float), color="tab:green", lw=1.0, label="filtered")
        material = t["material"].astype(bool)
        if np.any(material):
            a.plot(
                time[material],
                t[out].astype(float)[material],
                ".",
                color="tab:red",
                ms=3,
                label="materially changed",
            )
        a.set_ylabel(unit)
        a.grid(alpha=0.3)
        if row == 0:
            a.legend(loc="best", fontsize=8)
        else:
            a.set_xlabel("time [s]")
    name = Path(result.recording.path).name
    fig.suptitle(
        title
        or (
            f"{name}, {result.coordinator} on {result.geometry.name}: {s['scans']} scans, "
            f"{100 * s['modified']:.1f}% modified, {100 * s['material']:.1f}% materially, "
            f"{100 * s['stopped']:.1f}% stopped"
        ),
        fontsize=11,
    )
    return fig
