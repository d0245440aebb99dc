"""Seeded episodes with moving circles and social-force people stay bit for bit the same.

``tests/data/seeded_people_logs.npz`` (written by ``tests/seeded_cases.py``) holds every untimed
log column of two seeds of a room with a moving circle and two walkers, and where the people end
up. It was first recorded at commit 5280e0c, before the simulator's bookkeeping was made lean
for issue 16, and recorded again since, each time for a change meant to move behaviour: the
tracker of moving returns (the walkers' predicted points add rows and slow the chair a little
near them: seed 0 reaches the goal at 15.80 s instead of 15.75 s), then the ray caster that
times every hit from the cell boundary instead of a running sum (the ``violation`` column of
seed 0 moved by 3e-16, nothing else), then the tracker's coasting tracks of bodies that leave
the field of view, which goes on while the body is in view (more predicted points near the
walkers: seed 0's path moves from tick 243 on and still reaches the goal at 15.75 s with the
same least clearance; seed 1 moved only in ``n_rows`` and the violation columns), then people
who stand still once they have arrived instead of being pushed off the walls and who start and
stop at no more than 3 m/s² (the second walker comes to rest past its last waypoint instead of
being pushed back off the top wall; seed 0 reaches the goal at 15.75 s, seed 1 at 15.65 s
instead of 15.60 s), then the memory of returns that, beside a known wall, keeps only the
returns the layer bears out (seed 0's path moves from tick 189 on and reaches the goal at
15.65 s instead of 15.75 s, its least clearance 0.122 m instead of 0.127 m; seed 1 keeps its
path).
"""

from __future__ import annotations

import numpy as np
import pytest
from seeded_cases import PEOPLE_RECORDING, PEOPLE_SEEDS, people_log


@pytest.mark.parametrize("seed", PEOPLE_SEEDS)
def test_people_room_is_bit_identical(seed: int) -> None:
    with np.load(PEOPLE_RECORDING) as data:
        recorded = {k: data[k] for k in data.files}
    log = people_log(seed)
    for column, values in log.items():
        expected = recorded[f"{seed}/{column}"]
        assert values.shape == expected.shape, column
        assert np.array_equal(values, expected, equal_nan=True), column
