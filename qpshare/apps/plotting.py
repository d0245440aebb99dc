"""Figures.  The only module of qpshare that imports matplotlib."""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.axes import Axes
from matplotlib.collections import LineCollection
from matplotlib.figure import Figure
from matplotlib.patches import Circle as MplCircle
from matplotlib.patches import Polygon as MplPolygon
from matplotlib.transforms import Affine2D, Transform
from numpy.typing import NDArray

from qpshare.control.chair import ChairParams
from qpshare.control.constraints import ObstacleConstraint
from qpshare.control.scan import Scan
from qpshare.control.tick import Decision, Tick
from qpshare.planning.grid import OccupancyGrid
from qpshare.planning.navigation import NavigationFunction
from qpshare.sim.fleet import Fleet, FleetEpisode
from qpshare.sim.groups import GroupScenario
from qpshare.sim.simulator import Episode, Simulator
from qpshare.sim.world import Static, World

__all__ = [
    "MODE_COLOURS",
    "animate_run",
    "behaviour_figure",
    "draw_map",
    "draw_navigation_function",
    "draw_obstacles",
    "draw_path_by_mode",
    "draw_velocity_space",
    "group_scenario_figure",
    "navigation_figure",
    "save_figure",
    "study_figures",
    "trajectory_figure",
]


def _grid_transform(ax: Axes, grid: OccupancyGrid) -> Transform:
    x, y, yaw = grid.origin
    return Affine2D().rotate(yaw).translate(x, y) + ax.transData


def world_extent(grid: OccupancyGrid) -> tuple[float, float, float, float]:
    """Axis-aligned world bounding box (x_min, x_max, y_min, y_max) of the grid [m]."""
    w, h = grid.size
    corners = grid.grid_to_world(np.array([[0, 0], [w, 0], [0, h], [w, h]]) / grid.resolution)
    return (
        float(corners[:, 0].min()),
        float(corners[:, 0].max()),
        float(corners[:, 1].min()),
        float(corners[:, 1].max()),
    )


def draw_map(ax: Axes, grid: OccupancyGrid) -> None:
    """Draw a grid: occupied black, unknown grey, free white, in world coordinates.

    Args:
        ax: Target axes.
        grid: The map.
    """
    img = np.ones((*grid.shape, 3))
    img[grid.unknown] = 0.8
    img[grid.occupied] = 0.0
    w, h = grid.size
    im = ax.imshow(img, origin="lower", extent=(0, w, 0, h), interpolation="nearest", zorder=0)
    im.set_transform(_grid_transform(ax, grid))
    x0, x1, y0, y1 = world_extent(grid)
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")


def draw_navigation_function(
    ax: Axes, nav: NavigationFunction, *, levels: int = 25, seeds_per_side: int = 28
) -> None:
    """Draw contour lines of φ and short streamlines of −∇φ over the reachable part of the map.

    Each streamline is the path :meth:`NavigationFunction.descend` takes from a seed on a
    lattice, cut to the lattice spacing, with an arrow at its end.

    Args:
        ax: Target axes (draw the map first).
        nav: The navigation function.
        levels: Number of contour levels.
        seeds_per_side: Streamline seeds along the longer side of the map.
    """
    grid = nav.grid
    w, h = grid.size
    res = grid.resolution
    margin = np.where(nav.blocked & ~grid.occupied, 1.0, np.nan)
    im = ax.imshow(
        margin,
        origin="lower",
        extent=(0, w, 0, h),
        cmap="Greys",
        vmin=0,
        vmax=6,
        alpha=0.5,
        interpolation="nearest",
        zorder=0.5,
    )
    im.set_transform(_grid_transform(ax, grid))
    phi = np.where(nav.reachable, nav.values, np.nan)
    cs = ax.contour(
        (np.arange(grid.shape[1]) + 0.5) * res,
        (np.arange(grid.shape[0]) + 0.5) * res,
        phi,
        levels=np.linspace(0.0, nav.max_reachable_value, levels),
        cmap="viridis",
        linewidths=0.8,
        zorder=1,
    )
    cs.set_transform(_grid_transform(ax, grid))
    spacing = max(w, h) / seeds_per_side
    gx, gy = np.meshgrid(np.arange(spacing / 2, w, spacing), np.arange(spacing / 2, h, spacing))
    seeds = grid.grid_to_world(np.stack([gx.ravel(), gy.ravel()], axis=-1) / res)
    seeds = seeds[nav.is_reachable(seeds)]
    steps = max(2, int(0.9 * spacing / (0.5 * res)))
    for seed in seeds:
        path = nav.descend(seed, max_steps=steps)
        if len(path) < 3:
            continue
        ax.plot(path[:, 0], path[:, 1], color="tab:blue", linewidth=0.7, zorder=2)
        ax.annotate(
            "",
            xy=path[-1],
            xytext=path[-2],
            zorder=2,
            arrowprops={"arrowstyle": "-|>", "color": "tab:blue", "lw": 0.7, "mutation_scale": 8},
        )
    ax.plot(
        *nav.goal,
        marker="*",
        color="tab:red",
        markersize=14,
        zorder=3,
        linestyle="none",
        label="goal",
    )


def navigation_figure(nav: NavigationFunction, title: str | None = None) -> Figure:
    """Fig. 7 of the paper: the map, contours of φ, streamlines of −∇φ and the goal.

    Args:
        nav: The navigation function.
        title: Figure title.

    Returns:
        The figure.
    """
    grid = nav.grid
    w, h = grid.size
    scale = 7.0 / max(w, h)
    fig, ax = plt.subplots(figsize=(max(4.0, w * scale) + 1.0, max(3.0, h * scale) + 0.6))
    draw_map(ax, grid)
    draw_navigation_function(ax, nav)
    ax.legend(loc="upper right")
    ax.set_title(title or f"Navigation function to goal ({nav.goal[0]:.2f}, {nav.goal[1]:.2f})")
    fig.tight_layout()
    return fig


def save_figure(fig: Figure, path: str | Path, dpi: int = 130) -> Path:
    """Save a figure, creating the folder, and close it.

    Args:
        fig: The figure.
        path: Output path; the format follows the suffix.
        dpi: Resolution [dots per inch].

    Returns:
        The path written.
    """
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=dpi)
    plt.close(fig)
    return out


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
}


def draw_obstacles(ax: Axes, world: World, times: Sequence[float] = (0.0,)) -> None:
    """Draw the unmodelled obstacles at some instants (later ones darker).

    Args:
        ax: Target axes.
        world: The true world.
        times: Instants to draw [s].
    """
    for k, t in enumerate(times):
        shade = 0.35 + 0.5 * (k + 1) / len(times)
        snap = world.snapshot(t)
        for x, y, r in snap.circles:
            ax.add_patch(MplCircle((x, y), r, color=(0.85, 0.2, 0.1, shade), zorder=4, lw=0))
        for poly in snap.polygons:
            ax.add_patch(MplPolygon(poly, closed=True, color=(0.85, 0.2, 0.1, shade), zorder=4))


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
    plan: Episode | None = None,
    title: str = "",
    zoom: float | None = 1.5,
) -> Figure:
    """Fig. 8 of the paper: the run over the map, coloured by the coordinator's mode.

    Drawn: the map, the path the plan alone would take (dashed), the actual path coloured by
    mode, the unmodelled obstacles, the start and the goal.

    Args:
        world: The true world.
        episode: The run.
        goal: Goal (x, y), or None.
        plan: A run of the plan alone (no unmodelled obstacle, no user), dashed.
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
    if plan is not None and len(plan.log["qx"]):
        ax.plot(
            plan.log["qx"],
            plan.log["qy"],
            "--",
            color="tab:blue",
            lw=1.5,
            zorder=4.5,
            label="plan alone (no obstacle)",
        )
    draw_path_by_mode(ax, q, episode.modes())
    if len(q):
        ax.plot(*q[0], "o", color="tab:blue", ms=8, zorder=6, label="start")
    if goal is not None:
        ax.plot(*goal, "*", color="tab:red", ms=15, zorder=6, linestyle="none", label="goal")
    if zoom is not None and len(q):
        pts = q if plan is None else np.vstack([q, np.stack([plan.log["qx"], plan.log["qy"]], 1)])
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


def _cone(
    ax: Axes,
    away: NDArray[np.float64],
    limit: float,
    r: float,
    colour: str,
    alpha: float,
    label: str,
) -> None:
    """The wedge of directions at least ``limit`` from ``-away`` (centred on ``away``)."""
    from matplotlib.patches import Wedge

    centre = math.degrees(math.atan2(away[1], away[0]))
    half = 180.0 - math.degrees(limit)
    ax.add_patch(
        Wedge((0, 0), r, centre - half, centre + half, color=colour, alpha=alpha, label=label)
    )


def draw_velocity_space(
    ax: Axes,
    tick: Tick,
    decisions: dict[str, Decision],
    *,
    delta: float = 0.5,
    phi_limit: float | None = None,
    gamma_limit: float | None = None,
    chair: ChairParams | None = None,
    span: float = 1.1,
    resolution: int = 401,
) -> None:
    """Draw one tick in the plane of velocities u of q (Figs. 3–5 of the paper).

    The goal half-plane U_φ and the obstacle half-planes U_g of the tick's active rows are
    shaded where they exclude velocities, so the feasible set F is what stays white.  The
    persistence cone (inputs at least ϕ_limit from u_φ, which drop the goal) and the stop cone
    (inputs at least γ_limit from u_g, pointing at the obstacle) are wedges; the user's and the
    planner's velocities and every coordinator's answer are arrows.

    Args:
        ax: Target axes.
        tick: The tick.
        decisions: Coordinator name to its decision on this tick.
        delta: Activation distance of the obstacle rows [m].
        phi_limit: Persistence cone [rad] to draw, or None.
        gamma_limit: Stop cone [rad] to draw, or None.
        chair: The chair.
        span: Half-width of the plotted square [m/s].
        resolution: Samples per side of the shading.
    """
    p = chair or ChairParams()
    grid = np.linspace(-span, span, resolution)
    ux, uy = np.meshgrid(grid, grid)
    grad, _ = ObstacleConstraint(p, delta).active(tick)
    groups = []
    if tick.grad_phi is not None:
        groups.append(("U_φ", tick.grad_phi.reshape(1, 2), "tab:blue"))
    if len(grad):
        groups.append(("U_g", grad, "tab:red"))
    for label, gs, colour in groups:
        # shade, once, the velocities that some row of the group excludes
        outside = np.zeros(ux.shape, dtype=bool)
        for g in gs:
            outside |= g[0] * ux + g[1] * uy > 0
        ax.contourf(ux, uy, outside.astype(float), levels=[0.5, 1.5], colors=[colour], alpha=0.15)
        for g in gs[:: max(1, len(gs) // 8)]:
            t = np.array([-g[1], g[0]]) / np.hypot(*g)
            ax.plot(
                [-2 * span * t[0], 2 * span * t[0]],
                [-2 * span * t[1], 2 * span * t[1]],
                color=colour,
                lw=0.8,
                alpha=0.8,
            )
        mean = gs.mean(axis=0)
        if np.hypot(*mean) > 0:
            xy = -0.8 * span * mean / np.hypot(*mean)
            ax.annotate(
                label, xy=(float(xy[0]), float(xy[1])), color=colour, fontsize=9, ha="center"
            )
    r = 0.9 * span
    if phi_limit is not None and tick.grad_phi is not None:
        _cone(
            ax,
            tick.grad_phi,
            phi_limit,
            r,
            "tab:blue",
            0.18,
            f"persistence cone (ϕ ≥ {math.degrees(phi_limit):.0f}°)",
        )
    if gamma_limit is not None and len(grad):
        _cone(
            ax,
            grad[0],
            gamma_limit,
            r,
            "tab:red",
            0.25,
            f"stop cone (γ ≥ {math.degrees(gamma_limit):.0f}°)",
        )
    arrows = []
    if tick.u_phi is not None:
        arrows.append(("u_φ", tick.u_phi, "tab:blue", "-"))
    if tick.u_h is not None:
        arrows.append(("u_h", tick.u_h, "black", "-"))
    styles = ["tab:green", "tab:purple", "tab:orange"]
    for k, (name, d) in enumerate(decisions.items()):
        arrows.append((f"u ({name}: {d.mode.value.replace('_', ' ')})", d.u, styles[k % 3], "--"))
    for label, v, colour, ls in arrows:
        ax.annotate(
            "",
            xy=(float(v[0]), float(v[1])),
            xytext=(0, 0),
            arrowprops={
                "arrowstyle": "-|>",
                "color": colour,
                "lw": 1.8,
                "linestyle": ls,
                "mutation_scale": 14,
            },
        )
        ax.plot([], [], color=colour, lw=1.8, linestyle=ls, label=label)
    ax.plot(0, 0, "k.", ms=4)
    ax.set_xlim(-span, span)
    ax.set_ylim(-span, span)
    ax.set_aspect("equal")
    ax.set_xlabel("$u_x$ [m/s]")
    ax.set_ylabel("$u_y$ [m/s]")
    ax.legend(loc="lower left", fontsize=7, framealpha=0.9)


def animate_run(
    sim: Simulator,
    path: str | Path,
    *,
    seed: int | None = None,
    every: int = 4,
    fps: int = 10,
    goal: tuple[float, float] | None = None,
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

    Returns:
        The path written.
    """
    from matplotlib.animation import FFMpegWriter, PillowWriter

    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    sim.reset(seed)
    frames: list[tuple[float, NDArray[np.float64], Scan, Tick, Decision]] = []
    k = 0
    while not sim.done:
        sim.step()
        if k % every == 0 and sim.last_scan is not None:
            assert sim.last_tick is not None
            assert sim.last_decision is not None
            frames.append(
                (sim.time, sim.state.pose, sim.last_scan, sim.last_tick, sim.last_decision)
            )
        k += 1
    log = sim.log()
    q_all = np.stack([log["qx"], log["qy"]], axis=1)
    fig = plt.figure(figsize=(9.0, 6.0))
    ax = fig.add_axes((0.06, 0.08, 0.62, 0.86))
    inset = fig.add_axes((0.72, 0.30, 0.26, 0.40))
    draw_map(ax, sim.world.grid)
    lo, hi = q_all.min(axis=0) - 2.0, q_all.max(axis=0) + 2.0
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.plot(q_all[:, 0], q_all[:, 1], color="0.7", lw=1.0)
    if goal is not None:
        ax.plot(*goal, "*", color="tab:red", ms=14)
    dyn: list[Any] = []
    radius = sim.chair.radius
    delta = float(getattr(sim.coordinator, "delta", 0.5))

    def draw(i: int) -> list[Any]:
        for artist in dyn:
            artist.remove()
        dyn.clear()
        t, pose, scan, tick, decision = frames[i]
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
        return dyn

    from matplotlib.animation import FuncAnimation

    anim = FuncAnimation(fig, draw, frames=len(frames), blit=False)
    writer = FFMpegWriter(fps=fps) if out.suffix == ".mp4" else PillowWriter(fps=fps)
    anim.save(out, writer=writer)
    plt.close(fig)
    return out


def study_figures(df: Any, out_dir: str | Path) -> list[Path]:
    """Figures of the comparison study from its rows (see :mod:`qpshare.apps.analysis`).

    Args:
        df: Rows from :func:`qpshare.apps.analysis.load_results` (a pandas DataFrame).
        out_dir: Folder for ``study_outcomes.png`` and ``study_clearance.png``.

    Returns:
        The files written.
    """
    from qpshare.apps.analysis import summarise

    out = Path(out_dir)
    summary = summarise(df, by=("user", "coordinator"))
    users = list(dict.fromkeys(summary["user"]))
    coords = list(dict.fromkeys(summary["coordinator"]))
    fig, axes = plt.subplots(1, 3, figsize=(14.0, 4.2), sharey=True)
    width = 0.8 / len(coords)
    for ax, (metric, title) in zip(
        axes,
        (
            ("success", "reached the goal"),
            ("stalled", "stalled (deadlock)"),
            ("collision", "collided"),
        ),
        strict=True,
    ):
        for k, c in enumerate(coords):
            s = summary[summary["coordinator"] == c].set_index("user").reindex(users)
            x = np.arange(len(users)) + (k - (len(coords) - 1) / 2) * width
            ax.bar(x, 100 * s[metric], width, label=c)
            if metric == "success":
                err = 100 * np.vstack(
                    [s["success"] - s["success_lo"], s["success_hi"] - s["success"]]
                )
                ax.errorbar(x, 100 * s[metric], yerr=err, fmt="none", ecolor="k", lw=0.8)
        ax.set_xticks(np.arange(len(users)), users, rotation=30)
        ax.set_title(title)
        ax.set_ylabel("% of runs")
    axes[0].legend(fontsize=8)
    fig.tight_layout()
    paths = [save_figure(fig, out / "study_outcomes.png")]
    fig, ax = plt.subplots(figsize=(7.0, 4.2))
    data = [df.loc[df["coordinator"] == c, "min_clearance"].clip(-0.1, 1.0) for c in coords]
    ax.boxplot(data, tick_labels=coords)
    ax.axhline(0.0, color="tab:red", lw=0.8)
    ax.set_ylabel("minimum clearance of the run [m]")
    ax.set_title("How close the chair came to anything")
    fig.tight_layout()
    paths.append(save_figure(fig, out / "study_clearance.png"))
    return paths
