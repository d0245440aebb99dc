"""The plane of velocities of one tick: half-planes, cones and answers (Figs. 3-5)."""

from __future__ import annotations

import math

import numpy as np
from matplotlib.axes import Axes
from numpy.typing import NDArray

from qpshare.control.chair import ChairParams
from qpshare.control.constraints import ObstacleConstraint
from qpshare.control.tick import Decision, Tick

__all__ = ["draw_velocity_space"]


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
