"""The line-level reading of a CARMEN log: tokens, laser lines, beam angles (see :mod:`.carmen`)."""

from __future__ import annotations

import gzip
import math
import re
import zlib
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from qpshare.control.chair import ChairParams
from qpshare.errors import RecordingError

DEFAULT_RANGE_MAX = 80.0
"""Maximum range of a laser line whose log does not give one [m]: a SICK LMS at cm resolution
(its "no return" codes, 81.83 to 81.91, lie beyond it)."""

_TYPE = re.compile(r"[A-Z][A-Z0-9_]*\Z")
_LASERS = ("ROBOTLASER1", "FLASER", "RLASER")
_UNIT = ChairParams()


class _BadLineError(Exception):
    """A line that cannot be read; the reader adds the file and line."""


def _float(token: str, what: str) -> float:
    try:
        return float(token)
    except ValueError:
        raise _BadLineError(f"garbled line: {what} is {token[:24]!r}, not a number") from None


def _digits(token: str) -> int:
    """Significant digits of a printed number: ``32.9068`` and ``1.13486e+09`` have 6."""
    mantissa = token.lower().partition("e")[0].lstrip("+-").replace(".", "").lstrip("0")
    return max(len(mantissa), 1)


def _resolution(value: float, digits: int) -> float:
    """The resolution of a number printed to ``digits`` significant digits."""
    if value == 0.0 or not math.isfinite(value):
        return 0.0
    return 10.0 ** (math.floor(math.log10(abs(value))) - digits + 1)


def beam_angles(
    n: int, fov: float | None = None, resolution: float | None = None
) -> NDArray[np.float64]:
    """Beam angles of a laser line relative to the laser's heading [rad].

    Args:
        n: Number of beams.
        fov: Field of view [rad]; the first beam is at −fov/2.  Without it, −π/2.
        resolution: Angle between beams [rad]; without it, π/(n − 1) for an odd count (181,
            361: −90° to +90°) and π/n for an even one (180, 360: −90° to +89° or +89.5°).

    Returns:
        The angles (n,), read-only.
    """
    if resolution is None:
        resolution = math.pi / (n - 1) if n % 2 == 1 and n > 1 else math.pi / max(n, 1)
    start = -0.5 * (math.pi if fov is None else fov)
    out = start + resolution * np.arange(n, dtype=np.float64)
    out.setflags(write=False)
    return out


@dataclass
class _Laser:
    """One laser line, parsed."""

    line: int
    kind: str
    readings: NDArray[np.float64]
    laser_pose: tuple[float, float, float]
    robot_pose: tuple[float, float, float] | None
    stamp: float
    digits: int
    velocity: tuple[float, float] | None = None
    config: tuple[float, float, float, float] | None = None  # start, fov, resolution, max


def _lines(path: Path) -> Iterator[tuple[int, str]]:
    with path.open("rb") as f:
        gz = f.read(2) == b"\x1f\x8b"
    opener = gzip.open if gz else open
    n = 0
    with opener(path, "rt", encoding="utf-8", errors="replace") as f:
        try:
            for n, line in enumerate(f, start=1):
                yield n, line
        except (EOFError, OSError, zlib.error) as exc:
            raise RecordingError(
                path, n + 1, f"the compressed file ends early or is corrupt ({exc})"
            ) from None


def _param_angle(value: str) -> float:
    """A CARMEN angle parameter: degrees when larger than a turn, else radians."""
    v = float(value)
    return math.radians(v) if abs(v) > 2.0 * math.pi + 1e-6 else v


def _parse_laser(kind: str, tokens: list[str], line: int) -> _Laser:
    if kind == "ROBOTLASER1":
        if len(tokens) < 10:
            raise _BadLineError(f"truncated {kind} line: {len(tokens)} fields")
        start, fov, res, rmax = (
            _float(tokens[k], name)
            for k, name in ((2, "start_angle"), (3, "fov"), (4, "resolution"), (5, "max range"))
        )
        n = _count(tokens[8])
        k = 9 + n
        if len(tokens) <= k:
            raise _BadLineError(
                f"truncated {kind} line: {len(tokens)} fields, {n} readings announced"
            )
        m = _count(tokens[k])
        k += 1 + m
        need = k + 12
        if len(tokens) < need:
            raise _BadLineError(f"truncated {kind} line: {len(tokens)} of {need} fields")
        readings = _readings(tokens[9 : 9 + n], kind)
        vals = [_float(tokens[k + i], f"field {k + i + 1}") for i in range(12)]
        _check_after(tokens, k + 12, kind, n)
        return _Laser(
            line,
            kind,
            readings,
            _pose(vals[0:3]),
            _pose(vals[3:6]),
            vals[11],
            _digits(tokens[k + 11]),
            (vals[6], vals[7]),
            (start, fov, res, rmax),
        )
    if len(tokens) < 2:
        raise _BadLineError(f"truncated {kind} line: no beam count")
    n = _count(tokens[1])
    need = 2 + n + 7
    if len(tokens) < need:
        raise _BadLineError(f"truncated {kind} line: {len(tokens)} of {need} fields ({n} readings)")
    readings = _readings(tokens[2 : 2 + n], kind)
    k = 2 + n
    vals = [_float(tokens[k + i], f"field {k + i + 1}") for i in range(7)]
    _check_after(tokens, k + 7, kind, n)
    return _Laser(
        line,
        kind,
        readings,
        _pose(vals[0:3]),
        _pose(vals[3:6]),
        vals[6],
        _digits(tokens[k + 6]),
    )


def _count(token: str) -> int:
    try:
        n = int(token)
    except ValueError:
        raise _BadLineError(f"garbled line: the beam count is {token[:24]!r}") from None
    if n < 0 or n > 100_000:
        raise _BadLineError(f"garbled line: a beam count of {n}")
    return n


def _readings(tokens: list[str], kind: str) -> NDArray[np.float64]:
    try:
        return np.array(list(map(float, tokens)), dtype=np.float64)
    except ValueError:
        bad = next(t for t in tokens if not _is_number(t))
        raise _BadLineError(f"garbled {kind} line: reading {bad[:24]!r} is not a number") from None


def _is_number(token: str) -> bool:
    try:
        float(token)
    except ValueError:
        return False
    return True


def _check_after(tokens: list[str], k: int, kind: str, n: int) -> None:
    """The field after the stamp is the host name: a number there means a wrong beam count."""
    if len(tokens) > k and _is_number(tokens[k]):
        raise _BadLineError(f"garbled {kind} line: {n} readings announced, but more numbers follow")


def _pose(vals: list[float]) -> tuple[float, float, float]:
    if not all(math.isfinite(v) for v in vals):
        raise _BadLineError("garbled line: a pose that is not finite")
    return (vals[0], vals[1], vals[2])
