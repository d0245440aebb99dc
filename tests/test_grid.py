from __future__ import annotations

import math
import zlib
from pathlib import Path

import numpy as np
import pytest
import yaml
from PIL import Image
from scipy import ndimage

from qpshare import MapError, OccupancyGrid, load_map
from qpshare.planning._edt import squared_edt
from qpshare.planning.builtin_maps import BUILTIN_MAPS, builtin_map


def _read_pgm(path: Path) -> np.ndarray:
    data = path.read_bytes()
    tokens: list[bytes] = []
    i = 0
    while len(tokens) < 4:
        while data[i : i + 1].isspace():
            i += 1
        if data[i : i + 1] == b"#":
            while data[i : i + 1] not in (b"\n", b"\r"):
                i += 1
            continue
        j = i
        while not data[j : j + 1].isspace():
            j += 1
        tokens.append(data[i:j])
        i = j
    magic, w, h, maxval = tokens[0], int(tokens[1]), int(tokens[2]), int(tokens[3])
    assert maxval == 255
    if magic == b"P5":
        return np.frombuffer(data[i + 1 : i + 1 + w * h], dtype=np.uint8).reshape(h, w)
    assert magic == b"P2"
    values = [int(t) for t in data[i:].split()]
    return np.array(values[: w * h], dtype=np.uint8).reshape(h, w)


def _read_png_gray(path: Path) -> np.ndarray:
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    pos, idat, width, height = 8, b"", 0, 0
    while pos < len(data):
        length = int.from_bytes(data[pos : pos + 4], "big")
        kind = data[pos + 4 : pos + 8]
        body = data[pos + 8 : pos + 8 + length]
        if kind == b"IHDR":
            width, height = int.from_bytes(body[:4], "big"), int.from_bytes(body[4:8], "big")
            assert body[8] == 8
            assert body[9] == 0
            assert body[12] == 0
        elif kind == b"IDAT":
            idat += body
        pos += 12 + length
    raw = zlib.decompress(idat)
    out = np.zeros((height, width), dtype=np.int64)
    prev = np.zeros(width, dtype=np.int64)
    for r in range(height):
        ftype = raw[r * (width + 1)]
        line = np.frombuffer(raw[r * (width + 1) + 1 : (r + 1) * (width + 1)], np.uint8)
        cur = line.astype(np.int64).copy()
        if ftype == 1:
            for c in range(1, width):
                cur[c] = (cur[c] + cur[c - 1]) & 255
        elif ftype == 2:
            cur = (cur + prev) & 255
        elif ftype == 3:
            for c in range(width):
                left = cur[c - 1] if c else 0
                cur[c] = (cur[c] + (left + prev[c]) // 2) & 255
        elif ftype == 4:
            for c in range(width):
                a = cur[c - 1] if c else 0
                b = prev[c]
                cc = prev[c - 1] if c else 0
                p = a + b - cc
                pa, pb, pc = abs(p - a), abs(p - b), abs(p - cc)
                pred = a if pa <= pb and pa <= pc else (b if pb <= pc else cc)
                cur[c] = (cur[c] + pred) & 255
        out[r] = cur
        prev = cur
    return out.astype(np.uint8)


def test_every_real_map_matches_an_independent_parse(real_map: Path) -> None:
    meta = yaml.safe_load(real_map.read_text())
    image = real_map.parent / meta["image"]
    pixels = _read_pgm(image) if image.suffix == ".pgm" else _read_png_gray(image)
    negate = bool(meta.get("negate", 0))
    shade = 255 - pixels.astype(float) if negate else pixels.astype(float)
    occ = (255.0 - shade) / 255.0
    occupied = occ > meta["occupied_thresh"]
    free = occ < meta["free_thresh"]
    grid = load_map(real_map)
    assert grid.shape == pixels.shape
    assert grid.resolution == pytest.approx(meta["resolution"])
    assert grid.origin == pytest.approx(tuple(meta["origin"]))
    assert int(grid.occupied.sum()) == int(occupied.sum())
    assert int(grid.free.sum()) == int(free.sum())
    assert int(grid.unknown.sum()) == int((~occupied & ~free).sum())
    np.testing.assert_array_equal(grid.occupied, occupied[::-1])
    assert grid.occupied.sum() > 0


def _write_map(
    tmp: Path, pixels: np.ndarray, img_mode: str, ext: str = "png", **fields: object
) -> Path:
    image = tmp / f"map.{ext}"
    Image.fromarray(pixels, mode=img_mode).save(image)
    meta = {
        "image": image.name,
        "resolution": 0.1,
        "origin": [0.0, 0.0, 0.0],
        "occupied_thresh": 0.65,
        "free_thresh": 0.196,
        "negate": 0,
    }
    meta.update(fields)
    path = tmp / "map.yaml"
    path.write_text(yaml.safe_dump(meta))
    return path


# ROS1 map_server: occ = (255 - avg) / 255; occ > 0.65 -> occupied, occ < 0.196 -> free.
LEVELS = np.array([[0, 80, 89, 90, 150, 205, 206, 230, 254, 255]], dtype=np.uint8)
OCC = (255.0 - LEVELS.astype(float)) / 255.0


def test_trinary_thresholds_follow_map_server(tmp_path: Path) -> None:
    grid = load_map(_write_map(tmp_path, LEVELS, "L"))
    np.testing.assert_array_equal(grid.occupied[0], OCC[0] > 0.65)
    np.testing.assert_array_equal(grid.free[0], OCC[0] < 0.196)


def test_negate_swaps_black_and_white(tmp_path: Path) -> None:
    grid = load_map(_write_map(tmp_path, LEVELS, "L", negate=1))
    occ = LEVELS[0].astype(float) / 255.0
    np.testing.assert_array_equal(grid.occupied[0], occ > 0.65)
    np.testing.assert_array_equal(grid.free[0], occ < 0.196)


def test_rgb_pixels_are_averaged(tmp_path: Path) -> None:
    rgb = np.zeros((1, 3, 3), dtype=np.uint8)
    rgb[0, 0] = (255, 255, 0)  # mean 170: occ 0.333 -> unknown
    rgb[0, 1] = (255, 255, 255)  # free
    rgb[0, 2] = (60, 0, 0)  # mean 20: occupied
    grid = load_map(_write_map(tmp_path, rgb, "RGB"))
    assert grid.unknown[0].tolist() == [True, False, False]
    assert grid.occupied[0].tolist() == [False, False, True]


def test_scale_mode_uses_alpha_for_unknown(tmp_path: Path) -> None:
    rgba = np.zeros((1, 3, 4), dtype=np.uint8)
    rgba[0, 0] = (150, 150, 150, 255)  # in between, opaque: scale value, free for us
    rgba[0, 1] = (150, 150, 150, 0)  # in between, transparent: unknown
    rgba[0, 2] = (10, 10, 10, 0)  # dark: occupied whatever alpha
    grid = load_map(_write_map(tmp_path, rgba, "RGBA", mode="scale"))
    assert grid.unknown[0].tolist() == [False, True, False]
    assert grid.occupied[0].tolist() == [False, False, True]


def test_raw_mode_reads_values_as_percent(tmp_path: Path) -> None:
    # raw: value = pixel; > 65 occupied, outside 0..100 unknown.
    grey = np.array([[0, 50, 66, 100, 101, 255]], dtype=np.uint8)
    grid = load_map(_write_map(tmp_path, grey, "L", mode="raw"))
    assert grid.occupied[0].tolist() == [False, False, True, True, False, False]
    assert grid.unknown[0].tolist() == [False, False, False, False, True, True]


def test_ascii_pgm_and_row_flip(tmp_path: Path) -> None:
    (tmp_path / "m.pgm").write_text("P2\n# comment\n3 2\n255\n0 254 254\n254 254 205\n")
    (tmp_path / "m.yaml").write_text(
        "image: m.pgm\nresolution: 0.5\norigin: [1.0, 2.0, 0.0]\n"
        "occupied_thresh: 0.65\nfree_thresh: 0.196\nnegate: 0\n"
    )
    grid = load_map(tmp_path / "m.yaml")
    assert grid.shape == (2, 3)
    assert grid.occupied.tolist() == [[False, False, False], [True, False, False]]
    assert grid.unknown.tolist() == [[False, False, True], [False, False, False]]
    np.testing.assert_allclose(grid.cell_to_world([1, 0]), [1.25, 2.75])


@pytest.mark.parametrize("yaw", [0.0, 0.7])
def test_save_load_round_trip(tmp_path: Path, yaw: float) -> None:
    rng = np.random.default_rng(5)
    occ = rng.random((17, 23)) < 0.3
    unk = ~occ & (rng.random(occ.shape) < 0.2)
    grid = OccupancyGrid(occ, resolution=0.07, origin=(-1.5, 2.25, yaw), unknown=unk)
    back = load_map(grid.save(tmp_path / "out.yaml"))
    np.testing.assert_array_equal(back.occupied, occ)
    np.testing.assert_array_equal(back.unknown, unk)
    assert back.resolution == pytest.approx(0.07)
    assert back.origin == pytest.approx((-1.5, 2.25, yaw))


def test_real_map_round_trip(real_map: Path, tmp_path: Path) -> None:
    grid = load_map(real_map)
    back = load_map(grid.save(tmp_path / "copy.yaml"))
    np.testing.assert_array_equal(back.occupied, grid.occupied)
    np.testing.assert_array_equal(back.unknown, grid.unknown)


@pytest.mark.parametrize("yaw", [0.0, 0.3, -2.0, math.pi / 2])
def test_world_cell_round_trip(yaw: float) -> None:
    rng = np.random.default_rng(1)
    grid = OccupancyGrid(np.zeros((40, 30), bool), resolution=0.05, origin=(3.0, -4.0, yaw))
    cells = np.stack([rng.integers(0, 40, 500), rng.integers(0, 30, 500)], axis=1)
    np.testing.assert_array_equal(grid.world_to_cell(grid.cell_to_world(cells)), cells)
    # a point anywhere inside a cell maps to that cell
    jitter = rng.uniform(-0.49, 0.49, (500, 2)) * 0.05
    c, s = math.cos(yaw), math.sin(yaw)
    rot = np.stack([c * jitter[:, 0] - s * jitter[:, 1], s * jitter[:, 0] + c * jitter[:, 1]], 1)
    np.testing.assert_array_equal(grid.world_to_cell(grid.cell_to_world(cells) + rot), cells)
    corner = np.array([3.0 + 0.01 * (c - s), -4.0 + 0.01 * (s + c)])  # (0.01, 0.01) in the grid
    assert grid.world_to_cell(corner).tolist() == [0, 0]


def test_edt_matches_scipy() -> None:
    rng = np.random.default_rng(2)
    for _ in range(50):
        shape = tuple(rng.integers(1, 40, 2))
        feat = rng.random(shape) < rng.uniform(0.0, 0.3)
        ours = squared_edt(feat)
        if not feat.any():
            assert np.all(np.isinf(ours))
            continue
        ref = ndimage.distance_transform_edt(~feat) ** 2
        np.testing.assert_allclose(ours, ref, atol=1e-9)


def test_inflate_matches_brute_force_disc() -> None:
    rng = np.random.default_rng(3)
    for _ in range(30):
        rows, cols = rng.integers(5, 25, 2)
        res = float(rng.uniform(0.02, 0.2))
        occ = rng.random((rows, cols)) < 0.08
        radius = float(rng.uniform(0.0, 5.0)) * res
        grown = OccupancyGrid(occ, resolution=res).inflate(radius).occupied
        rr, cc = np.mgrid[0:rows, 0:cols]
        expect = np.zeros_like(occ)
        for r, c in np.argwhere(occ):
            expect |= (rr - r) ** 2 + (cc - c) ** 2 <= (radius / res) ** 2 + 1e-9
        np.testing.assert_array_equal(grown, expect)


def test_inflate_grows_unknown_too_unless_asked() -> None:
    occ = np.zeros((9, 9), bool)
    unk = np.zeros((9, 9), bool)
    unk[4, 4] = True
    grid = OccupancyGrid(occ, resolution=1.0, unknown=unk)
    assert grid.inflate(1.0).occupied.sum() == 5
    assert grid.inflate(1.0, unknown_as_obstacle=False).occupied.sum() == 0


def test_builtin_maps_have_the_promised_size() -> None:
    room = builtin_map("paper_room")
    assert room.resolution == 0.05
    assert room.size == pytest.approx((10.0, 8.0))
    assert set(BUILTIN_MAPS) >= {"paper_room", "corridor_doorway"}
    with pytest.raises(MapError, match="no built-in map"):
        builtin_map("nope")


# ---------------------------------------------------------------- errors

GOOD = {
    "image": "map.png",
    "resolution": 0.1,
    "origin": [0.0, 0.0, 0.0],
    "occupied_thresh": 0.65,
    "free_thresh": 0.196,
}


def _yaml(tmp: Path, meta: object) -> Path:
    Image.fromarray(np.full((4, 4), 254, np.uint8)).save(tmp / "map.png")
    path = tmp / "map.yaml"
    path.write_text(yaml.safe_dump(meta))
    return path


@pytest.mark.parametrize(
    "field", ["image", "resolution", "origin", "occupied_thresh", "free_thresh"]
)
def test_missing_field_is_named(tmp_path: Path, field: str) -> None:
    meta = {k: v for k, v in GOOD.items() if k != field}
    path = _yaml(tmp_path, meta)
    with pytest.raises(MapError, match=rf"map\.yaml.*'{field}'"):
        load_map(path)


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("resolution", 0),
        ("resolution", -0.1),
        ("resolution", float("nan")),
        ("resolution", "abc"),
        ("resolution", float("inf")),
        ("origin", [0, 0]),
        ("origin", "zero"),
        ("origin", [0, "a", 0]),
        ("occupied_thresh", 1.5),
        ("free_thresh", 0.9),
        ("mode", "fancy"),
        ("negate", 3),
        ("image", 5),
        ("image", "missing.png"),
    ],
)
def test_invalid_field_is_named(tmp_path: Path, field: str, value: object) -> None:
    path = _yaml(tmp_path, {**GOOD, field: value})
    with pytest.raises(MapError, match=rf"map\.yaml.*'{field}'"):
        load_map(path)


def test_missing_yaml_file(tmp_path: Path) -> None:
    with pytest.raises(MapError, match="not found"):
        load_map(tmp_path / "nope.yaml")


def test_not_yaml_or_not_a_mapping(tmp_path: Path) -> None:
    (tmp_path / "a.yaml").write_text("image: [unclosed\n")
    with pytest.raises(MapError, match=r"a\.yaml"):
        load_map(tmp_path / "a.yaml")
    (tmp_path / "b.yaml").write_text("- 1\n- 2\n")
    with pytest.raises(MapError, match="mapping"):
        load_map(tmp_path / "b.yaml")


def test_unreadable_image(tmp_path: Path) -> None:
    path = _yaml(tmp_path, GOOD)
    (tmp_path / "map.png").write_bytes(b"this is not an image")
    with pytest.raises(MapError, match=r"'image'.*cannot read"):
        load_map(path)
    assert isinstance(MapError("x"), ValueError)


def test_grid_constructor_rejects_bad_input() -> None:
    ok = np.zeros((3, 3), bool)
    with pytest.raises(MapError, match="resolution"):
        OccupancyGrid(ok, resolution=float("nan"))
    with pytest.raises(MapError, match="resolution"):
        OccupancyGrid(ok, resolution=0.0)
    with pytest.raises(MapError, match="occupied"):
        OccupancyGrid(np.zeros((3, 3)), resolution=1.0)
    with pytest.raises(MapError, match="occupied"):
        OccupancyGrid(np.zeros(3, bool), resolution=1.0)
    with pytest.raises(MapError, match="origin"):
        OccupancyGrid(ok, resolution=1.0, origin=(0.0, float("nan"), 0.0))
    with pytest.raises(MapError, match="unknown"):
        OccupancyGrid(ok, resolution=1.0, unknown=np.zeros((2, 2), bool))
    with pytest.raises(MapError, match="both"):
        OccupancyGrid(np.ones((3, 3), bool), resolution=1.0, unknown=np.ones((3, 3), bool))
    with pytest.raises(MapError, match="radius"):
        OccupancyGrid(ok, resolution=1.0).inflate(-1.0)


def test_grid_arrays_are_read_only() -> None:
    grid = OccupancyGrid(np.zeros((3, 3), bool), resolution=1.0)
    with pytest.raises(ValueError, match="read-only"):
        grid.occupied[0, 0] = True
