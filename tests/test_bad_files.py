"""Bad map and scenario files give a typed one-line error naming the file and the field."""

from __future__ import annotations

import io
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml
from PIL import Image

from qpshare.errors import MapError, QPShareError, ScenarioError
from qpshare.planning.mapfile import MAX_CELLS, load_map
from qpshare.sim.scenarios import HERE, load_scenario

MAP_META: dict[str, Any] = {
    "image": "m.pgm",
    "resolution": 0.05,
    "origin": [0.0, 0.0, 0.0],
    "occupied_thresh": 0.65,
    "free_thresh": 0.196,
    "negate": 0,
}


def _map(tmp_path: Path, meta: dict[str, Any] | None = None, image: bytes | None = None) -> Path:
    if image is None:
        buf = io.BytesIO()
        Image.fromarray(np.full((20, 30), 254, dtype=np.uint8)).save(buf, format="PPM")
        image = buf.getvalue()
    (tmp_path / "m.pgm").write_bytes(image)
    path = tmp_path / "m.yaml"
    path.write_text(yaml.safe_dump(meta if meta is not None else MAP_META))
    return path


def _one_line_naming(exc: BaseException, path: Path, field: str | None = None) -> None:
    msg = str(exc)
    assert "\n" not in msg
    assert str(path) in msg
    if field is not None:
        assert f"'{field}'" in msg, msg


def test_a_header_that_declares_a_huge_image_is_refused_before_decoding(tmp_path: Path) -> None:
    path = _map(tmp_path, image=b"P5\n100000 100000\n255\n" + bytes(1000))
    with pytest.raises(MapError) as err:
        load_map(path)
    _one_line_naming(err.value, path, "image")
    side = math.isqrt(MAX_CELLS) + 1
    path = _map(tmp_path, image=f"P5\n{side} {side}\n255\n".encode() + bytes(10))
    with pytest.raises(MapError, match="MAX_CELLS"):
        load_map(path)


def test_a_png_decompression_bomb_is_refused(tmp_path: Path) -> None:
    buf = io.BytesIO()
    Image.new("L", (9000, 9000), 254).save(buf, format="PNG")  # 81 M cells in ~80 kB
    path = _map(tmp_path, {**MAP_META, "image": "m.png"})
    (tmp_path / "m.png").write_bytes(buf.getvalue())
    with pytest.raises(MapError) as err:
        load_map(path)
    _one_line_naming(err.value, path, "image")


@pytest.mark.parametrize("resolution", [1e-300, 1e300, -0.05, 0.0, float("nan"), float("inf")])
def test_absurd_resolutions_are_refused(tmp_path: Path, resolution: float) -> None:
    path = _map(tmp_path, {**MAP_META, "resolution": resolution})
    with pytest.raises(MapError) as err:
        load_map(path)
    _one_line_naming(err.value, path, "resolution")


def test_binary_and_non_utf8_map_yaml(tmp_path: Path) -> None:
    path = tmp_path / "m.yaml"
    path.write_bytes(b"\x89PNG\r\n\x1a\n\x00\xff\xfe")
    with pytest.raises(MapError) as err:
        load_map(path)
    _one_line_naming(err.value, path)
    path.write_bytes("image: m.pgm\nresolution: 0.05\n# caf\u00e9\n".encode("latin-1"))
    with pytest.raises(MapError, match="UTF-8"):
        load_map(path)


GOOD: dict[str, Any] = {
    "map": "paper_room",
    "start": [1.0, 4.0, 0.0],
    "goal": [8.5, 3.2],
    "obstacles": [{"circle": {"center": [4.39, 5.21], "radius": 0.3}}],
}


def _scenario(tmp_path: Path, data: Any) -> Path:
    path = tmp_path / "s.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def test_a_binary_scenario_is_a_scenario_error(tmp_path: Path) -> None:
    path = tmp_path / "s.yaml"
    path.write_bytes(bytes(range(256)))
    with pytest.raises(ScenarioError) as err:
        load_scenario(path)
    _one_line_naming(err.value, path)


@pytest.mark.parametrize(
    ("change", "field"),
    [
        ({"start": [0.05, 4.0, 0.0]}, "start"),  # inside the room's wall
        ({"start": [4.1, 5.2, 0.0]}, "start"),  # q inside the circle obstacle
        ({"goal": [4.39, 5.21]}, "goal"),  # inside the circle obstacle
        ({"goal": [0.02, 3.0]}, "goal"),  # inside a wall
    ],
)
def test_a_start_or_goal_inside_something_blames_the_right_field(
    tmp_path: Path, change: dict[str, Any], field: str
) -> None:
    path = _scenario(tmp_path, {**GOOD, **change})
    with pytest.raises(ScenarioError) as err:
        load_scenario(path)
    _one_line_naming(err.value, path, field)


def test_people_in_a_scenario_walk_and_avoid(tmp_path: Path) -> None:
    walkers = [{"start": [6.0, 2.0], "waypoints": [[6.0, 6.0]], "speed": 1.0}]
    path = _scenario(tmp_path, {**GOOD, "people": {"walkers": walkers, "inattentive": 0.0}})
    scenario = load_scenario(path)
    assert len(scenario.people) == 1
    sim = scenario.simulator()
    assert sim.people is not None
    for _ in range(40):
        sim.step()
    assert sim.people.position[0, 1] > 3.0
    crossing = {"center": [6.0, 2.0], "radius": 0.25, "waypoints": [[0.0, 4.0]], "speed": 1.0}
    converted = load_scenario(
        _scenario(
            tmp_path,
            {**GOOD, "obstacles": [{"circle": crossing}], "people": {"social_waypoints": True}},
        )
    )
    assert converted.obstacles == [] and converted.people[0].waypoints == ((6.0, 6.0),)
    bad = _scenario(tmp_path, {**GOOD, "people": {"walkers": [{"start": [1, 2]}]}})
    with pytest.raises(ScenarioError, match=r"people\.walkers\[0\]\.waypoints"):
        load_scenario(bad)


# ---------------------------------------------------------------- fuzz

_WEIRD: list[Any] = [
    None, True, -1, 0, 1e-300, 1e300, float("nan"), float("inf"), "", "x" * 300, [], [1],
    [1, 2, 3, 4], {"a": 1}, "\x00", [float("nan")] * 3, -1e9, 2**70,
]  # fmt: skip


def _mutate_bytes(rng: np.random.Generator, data: bytes) -> bytes:
    b = bytearray(data)
    kind = rng.integers(4)
    if kind == 0 and b:
        for _ in range(int(rng.integers(1, 8))):
            b[int(rng.integers(len(b)))] = int(rng.integers(256))
    elif kind == 1:
        b = b[: int(rng.integers(len(b) + 1))]
    elif kind == 2:
        at = int(rng.integers(len(b) + 1))
        b[at:at] = bytes(rng.integers(0, 256, int(rng.integers(1, 32))).tolist())
    else:
        b = bytearray(rng.integers(0, 256, int(rng.integers(1, 200))).tolist())
    return bytes(b)


def _only_typed(load: Any, path: Path, kind: type[Exception]) -> None:
    """Load, and let through only an error of ``kind`` on one line naming the file."""
    caught: Exception | None = None
    try:
        load(path)
    except kind as exc:
        caught = exc
    if caught is not None:
        assert "\n" not in str(caught) and str(path) in str(caught), str(caught)


def test_fuzzed_map_files_give_only_map_errors(tmp_path: Path) -> None:
    rng = np.random.default_rng(11)
    good = _map(tmp_path)
    image = (tmp_path / "m.pgm").read_bytes()
    text = good.read_bytes()
    for case in range(150):
        kind = case % 3
        if kind == 0:  # a field set to something odd
            meta = dict(MAP_META)
            key = list(MAP_META)[int(rng.integers(len(MAP_META)))]
            meta[key] = _WEIRD[int(rng.integers(len(_WEIRD)))]
            path = tmp_path / "m.yaml"
            path.write_text(yaml.safe_dump(meta))
            (tmp_path / "m.pgm").write_bytes(image)
        elif kind == 1:  # the YAML's bytes mutated
            path = tmp_path / "m.yaml"
            path.write_bytes(_mutate_bytes(rng, text))
            (tmp_path / "m.pgm").write_bytes(image)
        else:  # the image's bytes mutated
            path = _map(tmp_path)
            (tmp_path / "m.pgm").write_bytes(_mutate_bytes(rng, image))
        _only_typed(load_map, path, MapError)


def test_fuzzed_scenario_files_give_only_typed_errors(tmp_path: Path) -> None:
    rng = np.random.default_rng(12)
    text = (HERE / "paper_room.yaml").read_bytes()
    data = yaml.safe_load(text)
    keys = ["start", "goal", "obstacles", "user", "coordinator", "tick", "duration", "seed",
            "robot", "sensors", "people", "map", "navigation"]  # fmt: skip
    path = tmp_path / "s.yaml"
    for case in range(150):
        if case % 2 == 0:
            mutated = dict(data)
            mutated[keys[int(rng.integers(len(keys)))]] = _WEIRD[int(rng.integers(len(_WEIRD)))]
            path.write_text(yaml.safe_dump(mutated))
        else:
            path.write_bytes(_mutate_bytes(rng, text))
        _only_typed(load_scenario, path, QPShareError)
