"""The mapping layer's shortcuts give what the long way gives (issue 16).

The obstacle layer asks, for every return, whether a static square explains it; the shortcut
answers on the return's own square and calls hypot only when it decides.  The replanner hands
the φ and ∇φ its update computed at q on to :meth:`Replanner.evaluate` at the same q.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import ndimage

from qpshare.planning._costmap_kernels import _explained
from qpshare.sim.scenarios import load_scenario


def _brute_explained(static: np.ndarray, x: float, y: float, explain: float) -> bool:
    """Whether any static square lies within ``explain`` of (x, y): every square, measured."""
    for r, c in np.argwhere(static):
        dx = max(c - x, 0.0, x - c - 1.0)
        dy = max(r - y, 0.0, y - r - 1.0)
        if math.hypot(dx, dy) <= explain:
            return True
    return False


@pytest.mark.parametrize("seed", range(4))
def test_explained_matches_measuring_every_square(seed: int) -> None:
    rng = np.random.default_rng(seed)
    static = rng.random((14, 17)) < 0.12
    for explain in (0.5, 0.6, 1.0, 1.7, 2.5):
        reach = math.ceil(explain) + 1
        near = ndimage.binary_dilation(static, np.ones((2 * reach + 1,) * 2, dtype=bool))
        # random points, points on cell edges and corners, and points at exactly ``explain``
        # beside a square (where the shortcut without hypot decides)
        points = [tuple(p) for p in rng.uniform(-2.0, 19.0, (150, 2))]
        points += [(float(c), float(r)) for r, c in rng.integers(-1, 18, (40, 2))]
        for r, c in np.argwhere(static)[:10]:
            points += [(c + 1.0 + explain, r + 0.5), (c - explain, r + 0.25)]
            points += [(c + 0.5, r + 1.0 + explain), (c + 1.0 + explain, r + 1.0 + explain)]
        for x, y in points:
            got = _explained(static, near, reach, x, y, explain)
            assert got == _brute_explained(static, x, y, explain), (x, y, explain)


@pytest.mark.parametrize("scenario", ["paper_room", "willow_corridor"])
def test_evaluate_after_update_is_the_plans_own_value(scenario: str) -> None:
    sim = load_scenario(scenario).simulator()
    planner = sim.planner
    assert planner is not None
    update = planner.update
    replanned: list[bool] = []

    def checked_update(scans, q, time):  # type: ignore[no-untyped-def]
        out = update(scans, q, time)
        replanned.append(out)
        nav = planner.nav
        phi, grad = planner.evaluate(q)  # what the update computed at q, handed on
        if nav is None:
            assert math.isnan(phi) and grad is None
        else:
            expected_phi, expected_grad = nav.evaluate_point(float(q[0]), float(q[1]))
            assert phi == expected_phi
            assert grad is not None and np.array_equal(grad, expected_grad)
            again_phi, again_grad = planner.evaluate(q)  # asked twice: computed afresh
            assert again_phi == phi and again_grad is not grad
            assert again_grad is not None and np.array_equal(again_grad, grad)
        return out

    planner.update = checked_update  # type: ignore[method-assign]
    sim.reset(3)
    while not sim.done and sim.time < 12.0:
        sim.step()
    assert any(replanned)  # across replans too
