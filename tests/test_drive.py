"""The drive: events, the session loop headless, recording and replay, the live source."""

from __future__ import annotations

import csv
import math
import threading
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from qpshare.apps.drive.events import (
    Event,
    EventsError,
    StickState,
    apply_dead_zone,
    load_events,
    save_events,
)
from qpshare.apps.drive.loop import run_replay
from qpshare.apps.drive.recorder import write_session
from qpshare.apps.drive.session import DriveSession
from qpshare.sim.scenarios import Scenario, load_scenario
from qpshare.sim.simulator import MODES, TIMING_COLUMNS


def _room(theta: float = 0.0) -> Scenario:
    """paper_room without a goal, the chair at (1, 4) facing theta."""
    return load_scenario({"map": "paper_room", "start": [1.0, 4.0, theta], "duration": 60.0})


def _events(*items: dict[str, object]) -> list[Event]:
    from qpshare.apps.drive.events import parse_event

    return sorted((parse_event(e, "test") for e in items), key=lambda e: e.t)


def test_dead_zone_and_stick_keys() -> None:
    assert apply_dead_zone(0.1, 0.05, 0.15) == (0.0, 0.0)
    f, left = apply_dead_zone(1.0, 0.0, 0.15)
    assert f == pytest.approx(1.0) and left == 0.0
    f, left = apply_dead_zone(0.575, 0.0, 0.15)  # halfway between the dead zone and full
    assert f == pytest.approx(0.5)
    state = StickState()
    state.apply(Event(0.0, "press", key="up"))
    state.apply(Event(0.0, "press", key="a"))
    assert state.value() == (1.0, 1.0)
    state.apply(Event(0.0, "press", key="down"))
    assert state.value() == (0.0, 1.0)  # up and down cancel
    state.apply(Event(0.0, "stick", stick=(0.3, -0.2)))
    assert state.value() == (0.0, 1.0)  # held keys win over the controller
    for key in ("up", "a", "down"):
        state.apply(Event(0.0, "release", key=key))
    assert state.value() == (0.3, -0.2)


def test_events_file_round_trip_and_errors(tmp_path: Path) -> None:
    events = _events(
        {"t": 0.0, "press": "up"},
        {"t": 3.0, "release": "up"},
        {"t": 3.5, "click": [2.0, 3.0]},
        {"t": 4.0, "stick": [0.5, -0.25]},
        {"t": 30.0, "quit": True},
    )
    path = save_events(events, tmp_path / "e.yaml")
    assert load_events(path) == events
    for bad in (
        "- {t: 1.0}\n",
        "- {t: 1.0, press: up, release: up}\n",
        "- {t: -1.0, press: up}\n",
        "- {t: 1.0, click: [1.0]}\n",
        "- {t: 1.0, stick: [2.0, 0.0]}\n",
        "- {t: 1.0, quit: false}\n",
        "- {t: 1.0, jump: up}\n",
        "{t: 1.0}\n",
    ):
        (tmp_path / "bad.yaml").write_text(bad)
        with pytest.raises(EventsError, match=r"bad\.yaml"):
            load_events(tmp_path / "bad.yaml")
    with pytest.raises(EventsError, match="not found"):
        load_events(tmp_path / "missing.yaml")


def test_chair_moves_while_a_key_is_held() -> None:
    session = DriveSession(_room(), "qp")
    run_replay(session, _events({"t": 1.0, "quit": True}))
    assert np.allclose(session.sim.q, session.trail[0])  # nobody at the stick: at rest
    session = DriveSession(_room(), "qp")
    run_replay(
        session,
        _events({"t": 0.0, "press": "up"}, {"t": 2.0, "release": "up"}, {"t": 4.0, "quit": True}),
    )
    log = session.sim.log()
    trail = np.asarray(session.trail)
    held = log["time"] < 2.0 - 1e-9
    assert np.all(np.isfinite(log["uhx"][held])) and np.all(np.isnan(log["uhx"][~held]))
    moved = trail[40] - trail[0]  # q after 2 s of the stick held forward, facing +x
    assert moved[0] > 1.0 and abs(moved[1]) < 0.05
    assert np.hypot(*(trail[-1] - trail[60])) < 1e-6  # at rest again 1 s after the release
    assert session.time == pytest.approx(4.0)


def test_click_sets_a_goal_the_chair_then_reaches_without_the_stick() -> None:
    session = DriveSession(_room(), "qp")
    run_replay(session, _events({"t": 0.5, "click": [8.5, 3.2]}), until=40.0)
    assert len(session.goals) == 1
    goal = session.goals[0]
    assert goal["set"] == pytest.approx(0.5) and goal["reached"] is not None
    log = session.sim.log()
    assert np.all(np.isnan(log["uhx"]))  # the stick was never touched
    i = int(np.searchsorted(log["time"], goal["reached"] - 1e-9))
    assert math.hypot(session.trail[i][0] - 8.5, session.trail[i][1] - 3.2) <= 0.25
    assert session.collisions == 0
    assert session.nav is None  # reaching the goal clears it, the drive goes on
    assert session.events[0].kind == "click" and session.events[0].clicked == pytest.approx(0.5)


def test_refused_goal_is_not_recorded() -> None:
    session = DriveSession(_room(), "qp")
    run_replay(session, _events({"t": 0.0, "click": [0.05, 0.05]}, {"t": 0.2, "quit": True}))
    assert session.nav is None and "refused" in session.message
    assert [e.kind for e in session.events] == ["quit"]


def test_coordinator_switch_takes_effect() -> None:
    """Driving at the wall behind the start: without a coordinator the chair hits it; switched
    to the scenario's QP after 0.2 s, it stops short."""
    events: list[dict[str, object]] = [{"t": 0.0, "press": "up"}, {"t": 4.0, "quit": True}]
    plain = DriveSession(_room(math.pi), "none")
    run_replay(plain, _events(*events))
    assert plain.collisions >= 1
    switched = DriveSession(_room(math.pi), "none")
    run_replay(switched, _events(*events, {"t": 0.2, "press": "1"}))
    assert switched.coordinator_name == "scenario"
    assert [s["coordinator"] for s in switched.switches] == ["none", "scenario"]
    assert switched.collisions == 0 and switched.sim.log()["clearance"].min() >= 0.0
    modes = [MODES[int(m)] for m in switched.sim.log()["mode"]]
    assert set(modes[:4]) == {"manual"}  # the stick straight to the chair until 0.2 s
    assert {"stopped", "obstacle_projected"} & set(modes[4:])


def _rows(path: Path) -> list[dict[str, str]]:
    with path.open() as f:
        return [
            {k: v for k, v in row.items() if k not in TIMING_COLUMNS} for row in csv.DictReader(f)
        ]


def test_recorded_session_replays_to_the_same_trajectory(tmp_path: Path) -> None:
    scenario = load_scenario("paper_room")
    first = DriveSession(scenario, background=True)
    events = _events(
        {"t": 0.0, "press": "left"},
        {"t": 0.8, "release": "left"},
        {"t": 1.0, "stick": [0.7, 0.2]},
        {"t": 2.5, "stick": [0.0, 0.0]},
        {"t": 3.0, "press": "c"},
        {"t": 3.0, "click": [4.0, 1.0]},
        {"t": 9.0, "clear": True},
        {"t": 9.5, "press": "down"},
        {"t": 11.0, "quit": True},
    )
    # live-like: the goal's φ is built in a background thread, so it takes effect later
    source = iter(events)
    pending: Event | None = next(source)
    wait_at = math.inf
    while True:
        while pending is not None and pending.t <= first.time + 1e-9:
            first.handle(pending)
            if pending.kind == "click":
                wait_at = first.time + 0.15  # the build is taken three ticks later
            pending = next(source, None)
        if first.quit:
            break
        if first.time >= wait_at - 1e-9 and first.pending is not None:
            first.pending.wait(60.0)
        first.tick()
    written = write_session(first, tmp_path / "first")
    assert first.goals[-1]["goal"] == [4.0, 1.0] and first.goals[-1]["ended"] == pytest.approx(9.0)
    recorded = load_events(written["events"])
    click = next(e for e in recorded if e.kind == "click")
    assert click.clicked == pytest.approx(3.0) and 3.0 - 1e-9 <= click.t <= 3.15 + 1e-9
    assert [e.kind for e in recorded] == [e.kind for e in events]
    second = DriveSession(load_scenario("paper_room"))
    run_replay(second, recorded)
    again = write_session(second, tmp_path / "second")
    a, b = _rows(written["trajectory"]), _rows(again["trajectory"])
    assert len(a) == 220 and a == b
    assert second.switches == first.switches


def test_background_build_keeps_the_chair_obeying_the_stick(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    from qpshare.apps.drive import navbuild

    # the build waits for a gate, so it is still running at the tick however fast it is
    gate = threading.Event()
    real = navbuild.build_navigation

    def gated(*args: Any, **kwargs: Any) -> Any:
        assert gate.wait(60.0)
        return real(*args, **kwargs)

    monkeypatch.setattr(navbuild, "build_navigation", gated)
    session = DriveSession(_room(), "qp", background=True)
    session.handle(Event(0.0, "press", key="up"))
    session.handle(Event(0.0, "click", point=(8.5, 3.2)))
    build = session.pending
    assert build is not None and "building φ" in build.progress()
    session.tick()
    assert not build.done  # still running at the tick
    assert session.sim.log()["uhx"][0] > 0.0  # the stick counts while φ is built
    gate.set()
    assert build.wait(60.0)
    session.poll()
    nav = session.nav
    assert nav is not None and nav.goal == (8.5, 3.2)
    assert session.events[-1].kind == "click" and session.events[-1].t == pytest.approx(
        session.time
    )


def test_control_planning_sim_and_the_session_do_not_load_pygame_or_gymnasium() -> None:
    import subprocess
    import sys

    code = (
        "import sys, qpshare.control, qpshare.planning, qpshare.sim\n"
        "import qpshare.control.coordinators, qpshare.sim.simulator\n"
        "import qpshare.apps.drive.session, qpshare.apps.drive.events, qpshare.apps.cli\n"
        "print(sorted(m for m in ('pygame', 'gymnasium') if m in sys.modules))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


def test_velocity_plane_clip_matches_brute_force() -> None:
    from matplotlib.path import Path as MplPath

    from qpshare.apps.drive.render import _clip

    rng = np.random.default_rng(5)
    square = np.array([[-1.1, -1.1], [1.1, -1.1], [1.1, 1.1], [-1.1, 1.1]])
    samples = rng.uniform(-1.1, 1.1, (4000, 2))
    for _ in range(20):
        k = int(rng.integers(1, 8))
        angles = rng.uniform(0, 2 * np.pi, k)
        G = np.stack([np.cos(angles), np.sin(angles)], axis=1)
        h = rng.uniform(-0.3, 0.8, k)
        poly = _clip(square, G, h)
        inside = np.all(samples @ G.T <= h, axis=1)
        if len(poly) < 3:
            assert inside.mean() < 0.01
            continue
        got = MplPath(poly).contains_points(samples)
        assert np.mean(got != inside) < 0.005  # only samples on the boundary may differ
