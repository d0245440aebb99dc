"""``qpshare drive``, ``map-info`` and ``navfn`` from the command line; the live source."""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import pytest

from qpshare.apps.cli import main
from qpshare.apps.mapinfo import map_info
from qpshare.planning.builtin_maps import builtin_map
from qpshare.planning.mapfile import load_map
from qpshare.planning.navigation import NavigationFunction

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
os.environ.setdefault("SDL_AUDIODRIVER", "dummy")
pygame = pytest.importorskip("pygame")

SHARED = Path(__file__).resolve().parents[1] / ".." / "shared" / "maps"
HOUSE = SHARED / "aws_small_house" / "map.yaml"


def _untimed(path: Path) -> list[str]:
    """The CSV's rows without the three wall-clock columns at the end."""
    return [row.rsplit(",", 3)[0] for row in path.read_text().splitlines()]


def test_drive_replays_an_events_file_headless(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    events = tmp_path / "e.yaml"
    events.write_text(
        "- {t: 0.0, press: up}\n- {t: 1.0, release: up}\n- {t: 1.5, click: [8.5, 3.2]}\n"
        "- {t: 2.0, quit: true}\n"
    )
    out = tmp_path / "run"
    assert main(["drive", "paper_room", "--events", str(events), "--out", str(out)]) == 0
    assert "wrote" in capsys.readouterr().out
    summary = json.loads((out / "summary.json").read_text())
    assert summary["metrics"]["reason"] == "quit" and summary["metrics"]["ticks"] == 40
    assert summary["metrics"]["goals"][-1]["goal"] == [8.5, 3.2]
    header = (out / "trajectory.csv").read_text().splitlines()[0]
    assert header.startswith("time,x,y,theta")
    frame = pygame.image.load(str(out / "frame.png"))
    pixels = pygame.surfarray.array3d(frame)
    assert frame.get_size() == (1200, 700) and len(np.unique(pixels.reshape(-1, 3), axis=0)) > 20
    # the recorded session replays to the same trajectory
    again = tmp_path / "again"
    assert (
        main(["drive", "paper_room", "--events", str(out / "events.yaml"), "--out", str(again)])
        == 0
    )
    assert _untimed(again / "trajectory.csv") == _untimed(out / "trajectory.csv")


def test_drive_errors_are_one_line(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    bad = tmp_path / "bad.yaml"
    bad.write_text("- {t: 0.0, press: up, click: [1, 2]}\n")
    assert main(["drive", "--events", str(bad), "--out", str(tmp_path)]) == 2
    assert "bad.yaml" in capsys.readouterr().err
    assert main(["drive", "--coordinator", "nope", "--events", str(bad)]) == 2


def test_drive_a_bare_map(tmp_path: Path) -> None:
    events = tmp_path / "e.yaml"
    events.write_text("- {t: 0.0, press: up}\n- {t: 0.5, quit: true}\n")
    assert main(["drive", str(HOUSE), "--events", str(events), "--out", str(tmp_path / "o")]) == 0
    log = (tmp_path / "o" / "trajectory.csv").read_text().splitlines()
    assert len(log) == 11


def test_map_info_goals_are_reachable_from_one_another(capsys: pytest.CaptureFixture[str]) -> None:
    grid = load_map(HOUSE)
    info = map_info(grid, 0.35, 4)
    assert info.extent == pytest.approx((-12.5, 12.5, -12.5, 12.5))
    assert info.free_area == pytest.approx(grid.free.sum() * 0.05**2)
    assert len(info.goals) == 4 and np.all(info.clearance > 0.35)
    nav = NavigationFunction(grid, info.goals[0], robot_radius=0.35)
    assert np.all(nav.is_reachable(info.goals))
    assert main(["map-info", str(HOUSE), "--goals", "3"]) == 0
    out = capsys.readouterr().out
    assert "25.00 m x 25.00 m" in out and "suggested goals" in out
    room = map_info(builtin_map("paper_room"))
    assert room.regions >= 1 and room.region_area < room.free_area


def test_navfn_takes_builtin_names(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    for name in ("corridor_doorway", "willow_corridor"):
        assert main(["navfn", name, "--out", str(tmp_path / f"{name}.png")]) == 0
        assert (tmp_path / f"{name}.png").is_file()
    assert main(["navfn", str(HOUSE), "--out", str(tmp_path / "h.png")]) == 2
    assert "reachable goals" in capsys.readouterr().err


def test_live_source_turns_pygame_input_into_events() -> None:
    from qpshare.apps.drive.render import Renderer
    from qpshare.apps.drive.source import LiveSource

    pygame.display.init()
    try:
        pygame.display.set_mode((1200, 700))
        renderer = Renderer(builtin_map("paper_room"))
        source = LiveSource(renderer)
        source.poll()
        px = renderer.to_screen(np.array([8.5, 3.2]))
        pygame.event.post(pygame.event.Event(pygame.KEYDOWN, key=pygame.K_UP))
        pygame.event.post(pygame.event.Event(pygame.KEYDOWN, key=pygame.K_SPACE))
        pygame.event.post(pygame.event.Event(pygame.KEYUP, key=pygame.K_UP))
        pygame.event.post(
            pygame.event.Event(pygame.MOUSEBUTTONDOWN, button=1, pos=(int(px[0]), int(px[1])))
        )
        pygame.event.post(pygame.event.Event(pygame.MOUSEBUTTONDOWN, button=3, pos=(10, 10)))
        pygame.event.post(pygame.event.Event(pygame.KEYDOWN, key=pygame.K_ESCAPE))
        events, actions = source.poll()
        assert [e.kind for e in events] == ["press", "release", "click", "clear", "quit"]
        assert events[0].key == "up" and actions == ["pause"]
        assert np.allclose(events[2].point, (8.5, 3.2), atol=renderer.grid.resolution * 1.5)
    finally:
        pygame.display.quit()


def test_live_loop_runs_in_real_time_and_stops_at_once(tmp_path: Path) -> None:
    import threading
    import time

    from qpshare.apps.drive.loop import drive

    def person() -> None:
        time.sleep(0.8)
        pygame.event.post(pygame.event.Event(pygame.KEYDOWN, key=pygame.K_UP))
        time.sleep(0.5)
        pygame.event.post(pygame.event.Event(pygame.KEYDOWN, key=pygame.K_ESCAPE))

    threading.Thread(target=person, daemon=True).start()
    start = time.perf_counter()
    result = drive("paper_room", out=tmp_path)
    wall = time.perf_counter() - start
    kinds = [e.kind for e in result.session.events]
    assert kinds == ["press", "quit"]
    assert 0.1 <= result.session.time <= wall + 0.05  # paced by the clock, never ahead of it
    assert (tmp_path / "events.yaml").is_file() and (tmp_path / "frame.png").is_file()


def test_zoomed_view_follows_the_chair_and_clicks_land_where_they_point() -> None:
    from qpshare.apps.drive.render import Renderer
    from qpshare.apps.drive.session import DriveSession
    from qpshare.apps.drive.target import open_target

    session = DriveSession(open_target(str(HOUSE)))
    session.tick()
    renderer = Renderer(session.scenario.grid)
    whole = renderer.to_screen(session.sim.q)
    renderer.set_zoom(4.0, session.sim.q)
    surface = pygame.Surface(renderer.size)
    renderer.draw(surface, session.sim)
    centre = renderer.to_screen(session.sim.q)
    assert np.allclose(centre, np.array(renderer.map_px) / 2, atol=1.0)  # the chair in the middle
    assert not np.allclose(centre, whole)
    rng = np.random.default_rng(0)
    for x, y in rng.uniform(0, renderer.map_px, (20, 2)):
        point = renderer.to_world(x, y)
        assert point is not None and np.allclose(renderer.to_screen(np.array(point)), (x, y))
    below = int(centre[1] + 0.5 * session.scenario.chair.radius * renderer.px_per_m)
    pixel = surface.get_at((int(centre[0]), below))  # the heading and arrows point elsewhere
    assert tuple(pixel)[:3] == (120, 170, 230)  # the chair's disc is drawn there
    renderer.set_zoom(0.5)
    assert renderer.zoom == 1.0 and renderer.view == (0.0, 0.0)
