"""The README's "Adding a behaviour" examples run as printed and do what they say."""

from __future__ import annotations

import contextlib
import io
import re
import sys
import types

import numpy as np
import pytest
from conftest import ROOT

from qpshare.control.tick import Tick


def _section_code(title: str) -> list[str]:
    text = (ROOT / "README.md").read_text()
    section = text.split(f"## {title}\n", 1)[1].split("\n## ", 1)[0]
    return re.findall(r"```python\n(.*?)```", section, flags=re.S)


def test_adding_a_behaviour_runs_as_printed(monkeypatch: pytest.MonkeyPatch) -> None:
    blocks = _section_code("Adding a behaviour")
    assert len(blocks) == 3
    module = types.ModuleType("readme_example")  # a dataclass needs its module in sys.modules
    monkeypatch.setitem(sys.modules, module.__name__, module)
    namespace = module.__dict__
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        for block in blocks:
            exec(compile(block, "README.md", "exec"), namespace)
    lines = out.getvalue().splitlines()
    reason, distance, _ = lines[0].split()
    assert reason == "goal" and float(distance) >= 0.8 - 1e-3
    reason, worst, gave_way = lines[1].split()
    assert reason == "goal" and float(worst) > 2.05 and int(gave_way) > 0
    assert "'leader': 'goal'" in lines[2] and "'follower': 'goal'" in lines[2]
    # the symbolic form gives the hand-written rows
    wet, wet_too = namespace["wet"], namespace["wet_too"]
    rng = np.random.default_rng(5)
    for _ in range(50):
        tick = Tick(rng.uniform(0, 10, 2), 0.0)
        a, b = wet.rows(tick), wet_too.rows(tick)
        np.testing.assert_allclose(a.G, b.G, atol=1e-12)
        np.testing.assert_allclose(a.h, b.h, atol=1e-12)


def test_without_the_behaviour_the_chair_crosses_the_wet_floor() -> None:
    """The example is not vacuous: the plan alone passes closer than the radius."""
    from qpshare import NavigationFunction, QPCoordinator, Simulator, World, builtin_map

    grid = builtin_map("paper_room")
    nav = NavigationFunction(grid, goal=(8.5, 3.2), robot_radius=0.35, clearance_weight=2.0)
    qp = QPCoordinator(stop_rule="none", barrier_gain=1.5, speed_limits=True)
    episode = Simulator(World(grid), qp, start=(1.0, 4.0, 0.0), nav=nav).run(seed=0)
    q = np.stack([episode.log["qx"], episode.log["qy"]], axis=1)
    assert np.hypot(*(q - (5.3, 5.9)).T).min() < 0.5
