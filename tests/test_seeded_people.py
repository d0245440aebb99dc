"""Seeded episodes with moving circles and social-force people stay bit for bit the same.

``tests/data/seeded_people_logs.npz`` was recorded at commit 5280e0c, before the simulator's
bookkeeping (snapshots, people, clearance) was made lean for issue 16: every untimed log column
and where the people end up.  It was recorded again on the branch ``safety`` for the
tracker of moving returns, which the scenario's ``map: true`` coordinator now has: the walkers'
predicted points add rows and slow the chair a little near them (seed 0 reaches the goal at
15.80 s instead of 15.75 s).  The first such recording was made before that branch took in the
performance work and the merged code reproduced it bit for bit; this one, after the tracker's
last change (a walker may turn toward the chair), was made on the merged code.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from qpshare.sim.episode import TIMING_COLUMNS
from qpshare.sim.scenarios import load_scenario

DATA = Path(__file__).parent / "data"


@pytest.mark.parametrize("seed", [0, 1])
def test_people_room_is_bit_identical(seed: int) -> None:
    with np.load(DATA / "seeded_people_logs.npz") as data:
        recorded = {k: data[k] for k in data.files}
    sim = load_scenario(DATA / "seeded_people_room.yaml").simulator()
    assert sim.people is not None
    log = sim.run(seed).log
    for column, values in log.items():
        if column in TIMING_COLUMNS:
            continue
        expected = recorded[f"{seed}/{column}"]
        assert values.shape == expected.shape, column
        assert np.array_equal(values, expected, equal_nan=True), column
    assert np.array_equal(sim.people.position, recorded[f"{seed}/people"])
    assert np.array_equal(sim.people.velocity, recorded[f"{seed}/pvel"])
