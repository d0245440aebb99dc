"""The README's examples run as printed, print what the README says they print, and do it."""

from __future__ import annotations

import contextlib
import io
import re
import sys
import types
from pathlib import Path

import numpy as np
import pytest
from conftest import ROOT

from qpshare.control.barrier import BarrierBehaviour
from qpshare.control.tick import Tick


def _section_code(title: str) -> list[str]:
    text = (ROOT / "README.md").read_text()
    section = text.split(f"## {title}\n", 1)[1].split("\n## ", 1)[0]
    return re.findall(r"```python\n(.*?)```", section, flags=re.S)


def _promised(blocks: list[str]) -> list[str | None]:
    """What each ``print`` of the blocks is said to print (its trailing comment), in order."""
    out: list[str | None] = []
    for block in blocks:
        for line in block.splitlines():
            if line.startswith("print("):
                comment = re.search(r"\)\s+#\s*(.+)$", line)
                out.append(comment.group(1).strip() if comment else None)
    return out


def _run(blocks: list[str], monkeypatch: pytest.MonkeyPatch) -> tuple[dict[str, object], list[str]]:
    module = types.ModuleType("readme_example")  # a dataclass needs its module in sys.modules
    monkeypatch.setitem(sys.modules, module.__name__, module)
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        for block in blocks:
            exec(compile(block, "README.md", "exec"), module.__dict__)
    return module.__dict__, out.getvalue().splitlines()


def test_the_promised_output_is_read_from_the_comments() -> None:
    assert _promised(["x = 1\nprint(x)  # 1 m\nprint(2)\n"]) == ["1 m", None]


def test_the_api_example_prints_what_qpshare_run_prints(
    monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    monkeypatch.chdir(tmp_path)
    blocks = _section_code("The Python API")
    _, lines = _run(blocks, monkeypatch)
    assert lines == ["goal 16.55 s 0.114 m"]
    assert _promised(blocks) == lines
    from qpshare.sim.scenarios import COORDINATORS, load_scenario

    scenario = load_scenario("paper_room").with_coordinator(COORDINATORS["qp-nomap"])
    m = scenario.simulator().run(0).metrics  # the same run as a scenario
    assert f"{m['reason']} {m['time']:.2f} s {m['min_clearance']:.3f} m" == lines[0]
    assert (tmp_path / "trajectory.csv").is_file()


def test_adding_a_behaviour_runs_as_printed(monkeypatch: pytest.MonkeyPatch) -> None:
    blocks = _section_code("Adding a behaviour")
    assert len(blocks) == 3
    namespace, lines = _run(blocks, monkeypatch)
    for promised, printed in zip(_promised(blocks), lines, strict=True):
        if promised is not None:
            assert printed == promised
    reason, distance, _ = lines[0].split()
    assert reason == "goal" and float(distance) >= 0.8 - 1e-3
    reason, worst, gave_way = lines[1].split()
    assert reason == "goal" and float(worst) > 2.05 and int(gave_way) > 0
    assert "'leader': 'goal'" in lines[2] and "'follower': 'goal'" in lines[2]
    # the symbolic form gives the hand-written rows
    wet, wet_too = namespace["wet"], namespace["wet_too"]
    assert isinstance(wet, BarrierBehaviour) and isinstance(wet_too, BarrierBehaviour)
    rng = np.random.default_rng(5)
    for _ in range(50):
        tick = Tick(rng.uniform(0, 10, 2), 0.0)
        a, b = wet.rows(tick), wet_too.rows(tick)
        assert a is not None and b is not None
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
