"""The tracker's nearest returns are the k-d tree's, bit for bit, ties and duplicates included."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.typing import NDArray
from scipy.spatial import cKDTree

from qpshare.control._neighbours import nearest


def _cases(rng: np.random.Generator) -> list[tuple[str, NDArray[np.float64], NDArray[np.float64]]]:
    wall = np.sort(rng.uniform(0.0, 3.0, 200))
    noisy = np.stack([wall, 1.0 + rng.normal(0.0, 0.01, 200)], axis=1)
    grid = np.arange(-1.0, 1.01, 0.05)
    lattice = np.stack(np.meshgrid(grid, grid[::3]), axis=-1).reshape(-1, 2)
    spread = rng.uniform(-1.0, 1.0, (80, 2))
    twice = np.concatenate([spread, spread[:30]])
    return [
        ("wall seen again", noisy, noisy + np.array([0.02, 0.0])),
        ("scattered", rng.uniform(-3, 3, (150, 2)), rng.uniform(-4, 4, (120, 2))),
        ("lattice, own points", lattice, lattice),
        ("lattice, half a step off", lattice, lattice + 0.025),
        ("duplicates", twice, twice),
        ("no points", np.zeros((0, 2)), rng.uniform(-1, 1, (5, 2))),
        ("no queries", noisy, np.zeros((0, 2))),
    ]


@pytest.mark.parametrize("k", [1, 3, 5])
@pytest.mark.parametrize("bound", [0.05, 0.15, 0.3, 1.0])
def test_nearest_is_what_the_tree_finds(k: int, bound: float) -> None:
    rng = np.random.default_rng(17)
    for name, points, queries in _cases(rng):
        tree = cKDTree(points)
        asked: list[int] = []

        def build(tree: cKDTree = tree, asked: list[int] = asked) -> cKDTree:
            asked.append(1)
            return tree

        want_d, want_j = tree.query(queries, k=list(range(1, k + 1)), distance_upper_bound=bound)
        got_d, got_j = nearest(points, queries, k, bound, build)
        np.testing.assert_array_equal(got_d, want_d, err_msg=name)
        np.testing.assert_array_equal(got_j, want_j, err_msg=name)
        if name == "wall seen again":
            assert not asked, "noisy returns have no ties: the tree is not needed"


def test_ties_go_to_the_tree() -> None:
    """Two returns at the same distance: the tree's choice, whichever it is, is the answer."""
    points = np.array([[1.0, 0.0], [-1.0, 0.0], [0.0, 1.0], [0.0, 3.0]])
    queries = np.zeros((1, 2))
    tree = cKDTree(points)
    asked: list[int] = []

    def build() -> cKDTree:
        asked.append(1)
        return tree

    got_d, got_j = nearest(points, queries, 1, 2.0, build)
    want_d, want_j = tree.query(queries, k=[1], distance_upper_bound=2.0)
    assert asked
    np.testing.assert_array_equal(got_j, want_j)
    np.testing.assert_array_equal(got_d, want_d)
