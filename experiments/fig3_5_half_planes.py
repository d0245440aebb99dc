"""Figs. 3–5 of the paper, drawn from real decisions of both coordinators.

Fig. 3: the goal half-plane U_φ, and the feasible set F = U_φ ∩ U_g with an obstacle; Fig. 4:
user input that the obstacle leaves alone, and input projected onto the obstacle's boundary,
with the stop cone; Fig. 5: input consistent with the goal, and input projected onto the goal's
boundary, with the persistence cone.  In every panel the arrows u are what the paper's heuristic
and the QP answered for that very tick.

Usage: ``python experiments/fig3_5_half_planes.py [--quick] [--out-dir DIR]``
"""

from __future__ import annotations

import math
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
from _common import parser, report

from qpshare import PaperCoordinator, QPCoordinator, Tick
from qpshare.apps.plotting import draw_velocity_space, save_figure

CHAIR_RADIUS = 0.35


def _obstacle(bearing_deg: float, clearance: float = 0.2) -> np.ndarray:
    a = math.radians(bearing_deg)
    return (CHAIR_RADIUS + clearance) * np.array([[math.cos(a), math.sin(a)]])


def _vel(speed: float, deg: float) -> np.ndarray:
    return speed * np.array([math.cos(math.radians(deg)), math.sin(math.radians(deg))])


PANELS = {
    "fig3": [
        ("U_φ: the plan alone", Tick(np.zeros(2), 0.0, None, -_vel(0.8, 30.0))),
        (
            "F = U_φ ∩ U_g: the plan meets an obstacle",
            Tick(np.zeros(2), 0.0, None, -_vel(0.8, 30.0), _obstacle(60.0)),
        ),
    ],
    "fig4": [
        ("u_h in U_g: kept", Tick(np.zeros(2), 0.0, _vel(0.7, 150.0), None, _obstacle(20.0))),
        (
            "u_h in the constrained region: projected",
            Tick(np.zeros(2), 0.0, _vel(0.7, 60.0), None, _obstacle(20.0)),
        ),
    ],
    "fig5": [
        ("u_h in U_φ: kept", Tick(np.zeros(2), 0.0, _vel(0.7, 75.0), -_vel(0.8, 0.0))),
        (
            "u_h against the goal: projected",
            Tick(np.zeros(2), 0.0, _vel(0.7, 105.0), -_vel(0.8, 0.0)),
        ),
    ],
}


def main(argv: list[str] | None = None) -> list[Path]:
    args = parser(__doc__ or "").parse_args(argv)
    paper, qp = PaperCoordinator(), QPCoordinator()
    written = []
    for stem, panels in PANELS.items():
        fig, axes = plt.subplots(1, 2, figsize=(10.5, 5.2))
        for ax, (title, tick) in zip(axes, panels, strict=True):
            decisions = {"paper": paper.decide(tick), "QP": qp.decide(tick)}
            draw_velocity_space(
                ax,
                tick,
                decisions,
                phi_limit=paper.phi_limit if stem == "fig5" else None,
                gamma_limit=paper.gamma_limit if stem == "fig4" else None,
            )
            ax.set_title(title, fontsize=10)
        fig.tight_layout()
        written.append(save_figure(fig, args.out_dir / f"{stem}_half_planes.png"))
    return report(written)


if __name__ == "__main__":
    main()
