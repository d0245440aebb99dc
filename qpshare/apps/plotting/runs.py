"""Runs on the map: paths coloured by mode, obstacles, behaviours and group scenarios (Fig. 8)."""

from __future__ import annotations

from collections.abc import Sequence

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.axes import Axes
from matplotlib.collections import LineCollection
from matplotlib.figure import Figure
from matplotlib.patches import Circle as MplCircle
from matplotlib.patches import Polygon as MplPolygon
from numpy.typing import NDArray

from qpshare.apps.plotting.maps import draw_map
from qpshare.sim.fleet import Fleet, FleetEpisode
from qpshare.sim.groups import GroupScenario
from qpshare.sim.simulator import Episode
from qpshare.sim.world import Circle, Polygon, Static, World

__all__ = [
    "MODE_COLOURS",
    "behaviour_figure",
    "draw_obstacles",
    "draw_path_by_mode",
    "group_scenario_figure",
    "trajectory_figure",
]


MODE_COLOURS = {
    "idle": "0.6",
    "autonomous": "black",
    "manual": "tab:orange",
    "goal_projected": "tab:purple",
    "goal_dropped": "tab:red",
    "obstacle_projected": "tab:green",
    "stopped": "tab:brown",
    "behaviour": "tab:cyan",
    "limited": "tab:blue",
    "fault": "magenta",
}


def draw_obstacles(ax: Axes, world: World, times: Sequence[float] = (0.0,)) -> None:
    """Draw the unmodelled obstacles: static ones once, moving ones at a few instants.

    A moving obstacle (a person) is drawn at each instant of ``times``, later ones darker, with
    its track over that span dotted; the legend names both kinds.

    Args:
        ax: Target axes.
        world: The true world.
        times: Instants at which to draw moving obstacles [s].
    """
    static_colour = (0.85, 0.2, 0.1, 0.85)
    labels = {"static": "unmodelled obstacle", "moving": "person (darker: later)"}
    track_t = np.linspace(min(times), max(times), 60) if len(times) > 1 else np.array(times)
    for o in world.obstacles:
        moving = not isinstance(o.motion, Static)
        instants = times if moving else [0.0]
        for k, t in enumerate(instants):
            shade = 0.3 + 0.6 * (k + 1) / len(instants)
            colour = (0.55, 0.1, 0.6, shade) if moving else static_colour
            label = labels.pop("moving" if moving else "static", None) if k == 0 else None
            if isinstance(o, Circle):
                patch: MplCircle | MplPolygon = MplCircle(
                    tuple(o.center_at(t)), o.radius, color=colour, zorder=4, lw=0, label=label
                )
            else:
                patch = MplPolygon(
                    o.vertices_at(t), closed=True, color=colour, zorder=4, label=label
                )
            ax.add_patch(patch)
        if moving and len(track_t) > 1:
            centre = np.array([_centre(o, float(t)) for t in track_t])
            ax.plot(*centre.T, ":", color=(0.55, 0.1, 0.6), lw=1.0, zorder=4)


def _centre(o: Circle | Polygon, t: float) -> NDArray[np.float64]:
    if isinstance(o, Circle):
        return o.center_at(t)
    out: NDArray[np.float64] = o.vertices_at(t).mean(axis=0)
    return out


def draw_path_by_mode(
    ax: Axes, q: NDArray[np.float64], modes: Sequence[str], lw: float = 2.2
) -> None:
    """Draw a path of q with each segment coloured by the coordinator's mode.

    Args:
        ax: Target axes.
        q: Points (n, 2) [m].
        modes: Mode name of each point.
        lw: Line width.
    """
    if len(q) < 2:
        return
    segs = np.stack([q[:-1], q[1:]], axis=1)
    colours = [MODE_COLOURS.get(m, "black") for m in modes[:-1]]
    ax.add_collection(LineCollection(list(segs), colors=colours, linewidths=lw, zorder=5))
    for mode in dict.fromkeys(modes):
        ax.plot([], [], color=MODE_COLOURS.get(mode, "black"), lw=lw, label=mode.replace("_", " "))


def trajectory_figure(
    world: World,
    episode: Episode,
    *,
    goal: tuple[float, float] | None,
    plan: NDArray[np.float64] | None = None,
    title: str = "",
    zoom: float | None = 1.5,
) -> Figure:
    """Fig. 8 of the paper: the run over the map, coloured by the coordinator's mode.

    Drawn: the map, the plan (dashed: the descent of −∇φ from the start, which knows nothing of
    the unmodelled obstacles), the actual path coloured by mode, the unmodelled obstacles and
    people, a cross where the chair collided, the start and the goal.

    Args:
        world: The true world.
        episode: The run.
        goal: Goal (x, y), or None.
        plan: The planned path (k, 2) [m], e.g. ``NavigationFunction.descend(q0)``, or None.
        title: Title.
        zoom: Margin around the paths [m]; None shows the whole map.

    Returns:
        The figure.
    """
    log = episode.log
    q = np.stack([log["qx"], log["qy"]], axis=1)
    fig, ax = plt.subplots(figsize=(8.0, 6.4))
    draw_map(ax, world.grid)
    duration = float(log["time"][-1]) if len(q) else 0.0
    times = np.linspace(0.0, duration, 4).tolist() if _moving(world) else [0.0]
    draw_obstacles(ax, world, times)
    if plan is not None and len(plan):
        ax.plot(*plan.T, "--", color="tab:blue", lw=1.5, zorder=4.5, label="plan (−∇φ)")
    draw_path_by_mode(ax, q, episode.modes())
    if len(q):
        ax.plot(*q[0], "o", color="tab:blue", ms=8, zorder=6, label="start")
    hit = np.flatnonzero(log["clearance"] <= 0.0) if len(q) else np.array([], dtype=int)
    if len(hit):
        ax.plot(
            *q[hit].T, "X", color="red", mec="black", ms=11, zorder=7, ls="none", label="collision"
        )
    if goal is not None:
        ax.plot(*goal, "*", color="tab:red", ms=15, zorder=6, linestyle="none", label="goal")
    if zoom is not None and len(q):
        pts = q if plan is None or not len(plan) else np.vstack([q, plan])
        if goal is not None:
            pts = np.vstack([pts, goal])
        lo, hi = pts.min(axis=0) - zoom, pts.max(axis=0) + zoom
        ax.set_xlim(lo[0], hi[0])
        ax.set_ylim(lo[1], hi[1])
    m = episode.metrics
    ax.set_title(title or f"{m.get('reason', '')} after {m.get('time', 0.0):.1f} s")
    ax.legend(loc="best", fontsize=8, framealpha=0.9)
    fig.tight_layout()
    return fig


_CHAIR_COLOURS = ("tab:blue", "tab:green", "tab:purple", "tab:olive")


def behaviour_figure(
    world: World,
    run: FleetEpisode,
    series: dict[str, tuple[str, NDArray[np.float64]]],
    band: tuple[float, float],
    *,
    ylabel: str,
    goals: dict[str, tuple[float, float]] | None = None,
    title: str = "",
    every: float = 5.0,
    zoom: float = 1.0,
) -> Figure:
    """A group run: the paths over the map, and a banded quantity over time.

    Left: every chair's path of q (its colour; a cross where one of its behaviours gave way),
    every companion's walk (dashed), the unmodelled obstacles at a few instants, and thin grey
    links between everyone's positions every ``every`` seconds.  Right: each series over time,
    the band shaded, the ticks at which the behaviour gave way marked.

    Args:
        world: The shared true world.
        run: The run.
        series: Per label, the chair whose slack marks it and the values at every tick time.
        band: (lo, hi) of the band [same unit as the values].
        ylabel: Label of the values' axis.
        goals: Per chair, its goal.
        title: Title.
        every: Time between the links [s].
        zoom: Margin around the paths [m].

    Returns:
        The figure.
    """
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(13.0, 5.4), gridspec_kw={"width_ratios": [1.25, 1]})
    draw_map(ax, world.grid)
    times = run.times
    duration = float(times[-1]) if len(times) else 0.0
    draw_obstacles(ax, world, np.linspace(0.0, duration, 4).tolist() if _moving(world) else [0.0])
    paths = {name: run.q(name) for name in run.episodes}
    walks = dict(run.companions)
    for (name, q), colour in zip(paths.items(), _CHAIR_COLOURS, strict=False):
        ax.plot(*q.T, "-", color=colour, lw=2.2, zorder=5, label=f"{name} (q)")
        slack = run.episodes[name].log["slack"]
        gave = np.flatnonzero(slack[: len(q)] > 0.0)
        if len(gave):
            ax.plot(*q[gave].T, "x", color="tab:red", ms=4, zorder=6)
        ax.plot(*q[0], "o", color=colour, ms=7, zorder=6)
        if goals and name in goals:
            ax.plot(*goals[name], "*", color=colour, ms=14, zorder=6, markeredgecolor="k")
    for name, walk in walks.items():
        ax.plot(*walk.T, "--", color="tab:red", lw=1.6, zorder=5, label=f"{name} (walks)")
    ax.plot([], [], "x", color="tab:red", label="a behaviour gave way")
    step = max(1, int(round(every / (times[1] - times[0])))) if len(times) > 1 else 1
    everyone = [*paths.values(), *walks.values()]
    for i in range(0, len(times), step):
        pts = np.array([p[i] for p in everyone])
        ax.plot(*pts.T, "-", color="0.4", lw=0.7, zorder=4.8)
        ax.plot(*pts.T, ".", color="0.2", ms=4, zorder=6)
    every_point = np.vstack(everyone)
    lo_xy, hi_xy = every_point.min(axis=0) - zoom, every_point.max(axis=0) + zoom
    ax.set_xlim(lo_xy[0], hi_xy[0])
    ax.set_ylim(lo_xy[1], hi_xy[1])
    ax.legend(loc="best", fontsize=8, framealpha=0.9)
    ax.set_title(title)
    lo, hi = band
    bx.axhspan(lo, hi, color="tab:green", alpha=0.15, label=f"band [{lo:g}, {hi:g}]")
    for (label, (chair, values)), colour in zip(series.items(), _CHAIR_COLOURS, strict=False):
        bx.plot(times[: len(values)], values, "-", color=colour, lw=1.8, label=label)
        slack = run.episodes[chair].log["slack"][: len(values)]
        gave = np.flatnonzero(slack > 0.0)
        if len(gave):
            bx.plot(times[gave], values[gave], "x", color="tab:red", ms=4)
    bx.set_xlabel("time [s]")
    bx.set_ylabel(ylabel)
    bx.grid(True, alpha=0.4)
    bx.legend(loc="best", fontsize=8)
    fig.tight_layout()
    return fig


def group_scenario_figure(
    scene: GroupScenario,
    fleet: Fleet,
    run: FleetEpisode,
    values: NDArray[np.float64],
    title: str,
) -> Figure:
    """:func:`behaviour_figure` of a run of a built-in group scenario and its banded quantity.

    Args:
        scene: The scenario.
        fleet: The fleet the run came from.
        run: The run.
        values: ``scene.measure(run)``.
        title: Title.

    Returns:
        The figure.
    """
    return behaviour_figure(
        fleet.world,
        run,
        {scene.quantity: (scene.chair, values)},
        scene.band,
        ylabel=scene.label,
        goals=fleet.goals,
        title=title,
    )


def _moving(world: World) -> bool:
    return any(not isinstance(o.motion, Static) for o in world.obstacles)
