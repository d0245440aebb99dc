"""Seeded runs stay bit for bit what they were before the performance work (issue 16).

The reference logs in ``tests/data/seeded_logs.npz`` were recorded by ``tests/seeded_cases.py``
at commit 5280e0c, before any of the hot paths were rewritten, and once more for the ray caster
that times each hit from the cell boundary instead of a running sum of crossing times: positions
moved by at most 1e-13 m, and no episode's outcome, time or collision count changed.  The
episodes with the mapping layer and the tracker (``willow_qp``) are recorded again when a change
is meant to move them, the last time for the memory of returns, which beside a known wall keeps
only the returns the layer bears out (``room_qp``'s path moves from tick 187 on and reaches the
goal at 14.95 s instead of 15.0 s with the same least clearance; ``willow_qp`` keeps its path);
the others have stayed bit for bit the same.
"""

from __future__ import annotations

import numpy as np
import pytest
from seeded_cases import EPISODES, RECORDING, UNTIMED, episode_log, study_rows


@pytest.fixture(scope="module")
def recorded() -> dict[str, np.ndarray]:
    with np.load(RECORDING) as data:
        return {k: data[k] for k in data.files}


@pytest.mark.parametrize(("name", "file", "coordinator", "seed", "cap"), EPISODES)
def test_episode_log_is_bit_identical(
    recorded: dict[str, np.ndarray],
    name: str,
    file: str,
    coordinator: str | None,
    seed: int,
    cap: float,
) -> None:
    log = episode_log(file, coordinator, seed, cap)
    assert len(log["time"]) == len(recorded[f"{name}/time"])
    for column in UNTIMED:
        expected = recorded[f"{name}/{column}"]
        differs = ~((log[column] == expected) | (np.isnan(log[column]) & np.isnan(expected)))
        assert not differs.any(), (
            f"{name}: column {column!r} first differs at tick {int(np.argmax(differs))}"
        )


def test_study_rows_are_bit_identical(recorded: dict[str, np.ndarray]) -> None:
    rows = study_rows()
    expected = recorded["study"]
    assert rows.shape == expected.shape
    assert np.array_equal(rows, expected, equal_nan=True)
