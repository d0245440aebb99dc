"""The tracker's nearest returns are the k-d tree's, bit for bit, ties and duplicates included."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.typing import NDArray
from scipy.spatial import cKDTree

from qpshare.control._neighbours import nearest
from qpshare.control._tracking import hop_back, hop_chains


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


def test_a_hop_of_the_chains_is_the_hop_with_the_trees_neighbours() -> None:
    """``hop_chains`` moves the chains as ``hop_back`` does with cKDTree's nearest returns, and
    leaves them untouched when the tree must decide one (a tie)."""
    rng = np.random.default_rng(5)
    grid = np.arange(-1.0, 1.01, 0.05)
    lattice = np.stack([grid, np.zeros_like(grid)], axis=1)
    ties = 0
    for trial in range(60):
        if trial % 3 == 0:
            older, newer = lattice, lattice + np.array([0.025, 0.0])  # midway: ties
        else:
            older = rng.uniform(-1.0, 1.0, (int(rng.integers(1, 80)), 2))
            newer = older[: int(rng.integers(1, len(older) + 1))] + rng.normal(0, 0.03, (1, 2))
        tangents = rng.normal(0.0, 1.0, older.shape)
        tangents[rng.random(len(older)) < 0.3] = 0.0
        alive = rng.random(len(newer)) < 0.8
        turn = rng.normal(0.0, 1.0, newer.shape)
        moved = rng.normal(0.0, 0.01, newer.shape)
        since = np.full(len(newer), 1.0)
        got = [alive.copy(), newer.copy(), turn.copy(), moved.copy(), since.copy()]
        n_alive, undecided = hop_chains(
            older, tangents, 0.95, 0.15, got[0], got[1], got[2], got[3], got[4]
        )
        want = [alive.copy(), newer.copy(), turn.copy(), moved.copy(), since.copy()]
        dist, j = cKDTree(older).query(want[1], k=1, distance_upper_bound=0.15)
        want_alive = hop_back(
            dist, j, want[0], want[1], want[2], want[3], want[4], older, tangents, 0.95
        )
        if undecided:
            ties += 1
            for a, b in zip(got, [alive, newer, turn, moved, since], strict=True):
                np.testing.assert_array_equal(a, b)
        else:
            assert n_alive == want_alive
            for a, b in zip(got, want, strict=True):
                np.testing.assert_array_equal(a, b)
    assert ties >= 10
