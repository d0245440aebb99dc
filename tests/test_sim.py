from __future__ import annotations

import csv
import json
import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from qpshare.control.coordinators import PaperCoordinator, QPCoordinator
from qpshare.sim.scenarios import Scenario, load_scenario
from qpshare.sim.simulator import LOG_COLUMNS, TIMING_COLUMNS, Simulator
from qpshare.sim.users import (
    Autonomous,
    Careless,
    Consistent,
    GoalDirected,
    Noisy,
    Observation,
    Scripted,
    Tremor,
)
from qpshare.sim.world import World


def _obs(
    t: float = 1.0, theta: float = 0.0, plan: tuple[float, float] | None = (1.0, 0.0)
) -> Observation:
    return Observation(
        t,
        np.array([0.0, 0.0, theta]),
        np.array([0.25, 0.0]),
        None if plan is None else np.asarray(plan, float),
    )


def test_users_return_sticks_in_the_square_or_none() -> None:
    rng = np.random.default_rng(0)
    assert Autonomous().command(_obs()) is None
    script = Scripted([(0.0, 2.0, 0.5, -0.2)])
    assert script.command(_obs(1.0)) == (0.5, -0.2)
    assert script.command(_obs(3.0)) is None
    goal = GoalDirected((0.25, 3.0), start=0.5)
    goal.reset(rng)
    assert goal.command(_obs(0.1)) is None
    f, left = goal.command(_obs(1.0))  # type: ignore[misc]
    assert f == pytest.approx(0.0, abs=1e-12)
    assert left == pytest.approx(1.0)
    assert goal.command(Observation(2.0, np.zeros(3), np.array([0.25, 2.9]))) is None  # let go
    assert goal.command(_obs(3.0)) is None  # and stays let go
    consistent = Consistent(angle=0.0, gain=0.8)
    assert consistent.command(_obs(theta=math.pi / 2)) == pytest.approx((0.0, -0.8))
    assert consistent.command(_obs(plan=None)) is None
    careless = Careless(target=(2.25, 1.0))
    assert max(abs(v) for v in careless.command(_obs())) == pytest.approx(1.0)  # type: ignore[union-attr]
    for wrapper in (
        Noisy(Scripted([(0.0, 9.0, 1.0, 0.0)]), std=0.5),
        Tremor(Scripted([(0.0, 9.0, 0.9, 0.0)]), amplitude=0.5),
    ):
        wrapper.reset(np.random.default_rng(1))
        a = [wrapper.command(_obs(t)) for t in np.arange(0, 2, 0.05)]
        wrapper.reset(np.random.default_rng(1))
        b = [wrapper.command(_obs(t)) for t in np.arange(0, 2, 0.05)]
        assert a == b
        assert all(s is not None and -1 <= s[0] <= 1 and -1 <= s[1] <= 1 for s in a)
        assert len({s for s in a}) > 5


def _with_user(scenario: Scenario, spec: dict[str, object]) -> Simulator:
    return replace(scenario, user_spec=spec).simulator()


def _same_log(a: dict[str, np.ndarray], b: dict[str, np.ndarray]) -> bool:
    cols = [c for c in LOG_COLUMNS if c not in TIMING_COLUMNS]
    return all(np.array_equal(a[c], b[c], equal_nan=True) for c in cols)


def test_the_same_seed_gives_the_same_log_bit_for_bit() -> None:
    scenario = load_scenario("paper_room_user")
    sim = _with_user(scenario, dict(scenario.user_spec, noise=0.2))
    sim.duration = 6.0
    a = sim.run(seed=7).log
    b = sim.run(seed=7).log
    c = _with_user(scenario, dict(scenario.user_spec, noise=0.2))
    c.duration = 6.0
    assert _same_log(a, b)
    assert _same_log(a, c.run(seed=7).log)
    assert not _same_log(a, sim.run(seed=8).log)


@pytest.mark.parametrize("coordinator", ["paper", "qp"])
def test_builtin_room_reaches_the_goal_without_collision(coordinator: str) -> None:
    from qpshare.sim.scenarios import COORDINATORS

    scenario = load_scenario("paper_room").with_coordinator(COORDINATORS[coordinator])
    ep = scenario.simulator().run(0)
    m = ep.metrics
    assert m["reached"]
    assert m["reason"] == "goal"
    assert m["collisions"] == 0
    assert m["min_clearance"] > 0
    q = np.stack([ep.log["qx"], ep.log["qy"]], 1)
    assert m["path_length"] >= float(np.sum(np.hypot(*np.diff(q, axis=0).T)))
    assert m["path_length"] > math.dist(q[0], scenario.goal) - 0.3  # type: ignore[arg-type]
    assert m["goal_progress"] > 0.95
    assert set(ep.modes()) >= {"autonomous", "obstacle_projected"}


def test_episode_ends_on_collision_and_timeout() -> None:
    scenario = load_scenario("corridor_doorway")
    grid = scenario.grid
    careless = Simulator(
        World(grid),
        PaperCoordinator(delta=1e-6, gamma_limit=math.pi),
        (1.0, 2.9, math.pi / 2),
        user=Careless(),
        duration=20.0,
    )
    m = careless.run(0).metrics
    assert m["reason"] == "collision"
    assert m["collisions"] == 1
    idle = Simulator(World(grid), QPCoordinator(), (1.0, 2.9, 0.0), duration=1.0)
    m = idle.run(0).metrics
    assert m["reason"] == "timeout"
    assert m["ticks"] == 20
    assert m["path_length"] == 0.0
    with pytest.raises(RuntimeError, match="ended"):
        idle.step()


def test_log_writes_csv_and_json(tmp_path: Path) -> None:
    sim = load_scenario("paper_room").simulator()
    sim.duration = 2.0
    ep = sim.run(3)
    ep.to_csv(tmp_path / "t.csv")
    ep.to_json(tmp_path / "s.json", include_log=True)
    rows = list(csv.DictReader((tmp_path / "t.csv").open()))
    assert len(rows) == ep.metrics["ticks"] == 40
    assert rows[0]["mode"] in {"autonomous", "obstacle_projected"}  # from rest
    assert float(rows[5]["qx"]) == ep.log["qx"][5]
    data = json.loads((tmp_path / "s.json").read_text())
    assert data["seed"] == 3
    assert data["metrics"]["ticks"] == 40
    assert data["log"]["time"][1] == pytest.approx(0.05)


def test_a_chair_that_does_not_move_stalls() -> None:
    scenario = load_scenario("corridor_doorway")
    idle = Simulator(
        World(scenario.grid), QPCoordinator(), (1.0, 2.9, 0.0), duration=30.0, stall_time=4.0
    )
    m = idle.run(0).metrics
    assert m["reason"] == "stalled"
    assert m["time"] == pytest.approx(4.0)
