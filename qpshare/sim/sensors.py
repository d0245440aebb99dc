"""Simulated range sensors: the paper's front laser and rear IR proximity sensors (§3).

Scans follow REP 117: ``+inf`` means no return within range, ``-inf`` an object closer than the
minimum range, ``nan`` an invalid reading (a dropout).  Ranges are exact (see
:mod:`qpshare.sim._raycast`) before noise is added.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
from numba import njit
from numpy.typing import NDArray

from qpshare.control.scan import Scan
from qpshare.errors import InputError
from qpshare.sim import _raycast
from qpshare.sim.world import World

__all__ = ["IRSensors", "Laser", "cast"]


def cast(
    world: World,
    x: float,
    y: float,
    heading: float,
    first_angle: float,
    step: float,
    n: int,
    max_range: float,
    t: float,
) -> NDArray[np.float64]:
    """Exact ranges of a fan of beams in the true world [m] (``inf``: nothing within max_range).

    Args:
        world: The true world.
        x: Sensor x [m].
        y: Sensor y [m].
        heading: Sensor heading in the world [rad].
        first_angle: First beam relative to the heading [rad].
        step: Angle between beams [rad].
        n: Number of beams.
        max_range: Maximum range [m].
        t: Time, for moving obstacles [s].

    Returns:
        Ranges (n,) [m].
    """
    grid = world.grid
    res = grid.resolution
    yaw = grid.origin[2]
    gx, gy = grid.point_to_grid(x, y)
    circles, segments = world.grid_shapes(t)
    out: NDArray[np.float64] = _raycast.cast_fan(
        world.free_space,
        gx,
        gy,
        heading - yaw,
        first_angle,
        step,
        n,
        max_range / res,
        circles,
        segments,
    )
    ranges: NDArray[np.float64] = out * res
    return ranges


@njit(cache=True)
def _rep117(
    r: NDArray[np.float64],
    scale: float,
    noise: NDArray[np.float64],
    drop: NDArray[np.bool_],
    range_min: float,
    range_max: float,
) -> NDArray[np.float64]:
    # in place: scale [m per unit of r], noise, dropouts and the REP 117 values
    for i in range(r.shape[0]):
        v = r[i] * scale
        if math.isfinite(v):
            v += noise[i]
        if drop[i]:
            v = np.nan
        elif v > range_max:
            v = np.inf
        elif v < range_min:
            v = -np.inf
        r[i] = v
    return r


def _draws(
    n: int, noise_std: float, dropout: float, rng: np.random.Generator | None
) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
    """Range noise [m] and dropouts of n beams, drawn from rng in :func:`_finish`'s order."""
    noise, drop = _none(n)
    if rng is not None and noise_std > 0.0:
        noise = np.asarray(rng.normal(0.0, noise_std, n), dtype=np.float64)
    if rng is not None and dropout > 0.0:
        drop = np.asarray(rng.random(n) < dropout, dtype=np.bool_)
    return noise, drop


@functools.lru_cache(maxsize=8)
def _none(n: int) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
    # no noise and no dropout, shared read-only by every scan of n beams
    noise, drop = np.zeros(n), np.zeros(n, dtype=np.bool_)
    noise.setflags(write=False)
    drop.setflags(write=False)
    return noise, drop


def _finish(
    exact: NDArray[np.float64],
    range_min: float,
    range_max: float,
    noise_std: float,
    dropout: float,
    rng: np.random.Generator | None,
) -> NDArray[np.float64]:
    """Noise, dropout and the REP 117 values on exact ranges [m], in place."""
    noise, drop = _draws(exact.shape[0], noise_std, dropout, rng)
    out: NDArray[np.float64] = _rep117(exact, 1.0, noise, drop, range_min, range_max)
    return out


@dataclass(frozen=True)
class Laser:
    """A planar laser scanner at the front of the chair (the paper's: 180° at 0.5°).

    Attributes:
        fov: Field of view [rad], centred on the heading.
        angular_resolution: Angle between beams [rad].
        range_min: Minimum range [m].
        range_max: Maximum range [m].
        noise_std: Standard deviation of Gaussian range noise [m].
        dropout: Probability that a beam returns ``nan``.
        offset: Mount position ahead of the wheel axle [m].
    """

    fov: float = math.pi
    angular_resolution: float = math.radians(0.5)
    range_min: float = 0.05
    range_max: float = 8.0
    noise_std: float = 0.01
    dropout: float = 0.0
    offset: float = 0.45
    # per instance, set in __post_init__ (declared here for the type checker, not as fields)
    _fan: ClassVar[tuple[int, float, float, float]]
    _angles: ClassVar[NDArray[np.float64]]

    def __post_init__(self) -> None:
        if not (0.0 < self.fov <= 2.0 * math.pi) or not self.angular_resolution > 0.0:
            raise ValueError("Laser: fov must be in (0, 2π] and angular_resolution positive")
        if not 0.0 <= self.range_min < self.range_max:
            raise ValueError("Laser: expected 0 <= range_min < range_max")
        if self.noise_std < 0.0 or not 0.0 <= self.dropout <= 1.0:
            raise ValueError("Laser: noise_std must be >= 0 and dropout in [0, 1]")
        n = round(self.fov / self.angular_resolution) + 1
        # what every scan reads: beams, first beam, the range limits as floats, the angles
        fan = (n, -0.5 * self.fov, float(self.range_min), float(self.range_max))
        object.__setattr__(self, "_fan", fan)
        object.__setattr__(self, "_angles", _fan_angles(self.fov, self.angular_resolution, n))

    @property
    def n_beams(self) -> int:
        """Number of beams (361 for the defaults)."""
        return round(self.fov / self.angular_resolution) + 1

    @property
    def angles(self) -> NDArray[np.float64]:
        """Beam angles relative to the heading [rad]."""
        return _fan_angles(self.fov, self.angular_resolution, self.n_beams)

    def scan(
        self,
        world: World,
        pose: NDArray[np.float64] | tuple[float, float, float],
        t: float = 0.0,
        rng: np.random.Generator | None = None,
    ) -> Scan:
        """Sweep the true world from the chair's pose.

        Args:
            world: The true world.
            pose: Axle pose of the chair (x [m], y [m], θ [rad]).
            t: Time, for moving obstacles [s].
            rng: Generator for noise and dropout; None gives exact ranges.

        Returns:
            The scan.
        """
        # cast() and _finish() in two compiled calls, with the same floats
        sx, sy, th = _mount(pose, self.offset)
        n, a0, lo, hi = self._fan
        grid = world.grid
        res = grid.resolution
        gx, gy = grid.point_to_grid(sx, sy)
        circles, segments = world.grid_shapes(t)
        noise, drop = _draws(n, self.noise_std, self.dropout, rng)
        cells = _raycast.cast_fan(
            world.free_space,
            gx,
            gy,
            th - grid.origin[2],
            a0,
            self.angular_resolution,
            n,
            self.range_max / res,
            circles,
            segments,
        )
        ranges: NDArray[np.float64] = _rep117(cells, res, noise, drop, lo, hi)
        if type(t) is not float:
            return Scan(self._angles, ranges, (sx, sy, th), lo, hi, stamp=t)
        return Scan._trusted(self._angles, ranges, (sx, sy, th), lo, hi, t)


def _mount(
    pose: NDArray[np.float64] | tuple[float, float, float], offset: float
) -> tuple[float, float, float]:
    """World pose of a sensor mounted ``offset`` ahead of the axle [m, m, rad]."""
    x, y, th = pose
    x, y, th = float(x), float(y), float(th)
    return x + offset * math.cos(th), y + offset * math.sin(th), th


@functools.lru_cache(maxsize=32)
def _fan_angles(fov: float, step: float, n: int) -> NDArray[np.float64]:
    out = np.asarray(-0.5 * fov + step * np.arange(n), dtype=float)
    out.setflags(write=False)
    return out


@functools.lru_cache(maxsize=32)
def _axes(bearings: tuple[float, ...]) -> NDArray[np.float64]:
    out = np.asarray(bearings, dtype=float)
    out.setflags(write=False)
    return out


@functools.lru_cache(maxsize=32)
def _cone_rays(bearings: tuple[float, ...], cone: float, k: int) -> NDArray[np.float64]:
    """Ray angles of every cone relative to the heading, cone after cone [rad]."""
    offsets = np.zeros(1) if k == 1 else np.linspace(-0.5 * cone, 0.5 * cone, k)
    out = np.asarray((np.asarray(bearings)[:, None] + offsets[None, :]).ravel(), dtype=float)
    out.setflags(write=False)
    return out


@dataclass(frozen=True)
class IRSensors:
    """Rear infrared proximity sensors: a few narrow cones behind the chair.

    Each sensor reports the nearest object within its cone (sampled by ``rays_per_cone`` rays),
    about 0.1 to 0.8 m away like a Sharp GP2Y0A21 sensor.  They share one mount point near the
    axle.  The paper places IR sensors on the back only; the defaults add one on each side,
    because a 180° laser ahead of q leaves the sides of the chair's disc unseen, and a chair
    sliding past an obstacle turns into it there.

    Attributes:
        bearings: Cone axes relative to the chair's heading [rad].
        cone: Full opening angle of each cone [rad].
        rays_per_cone: Rays sampling each cone.
        range_min: Minimum range [m].
        range_max: Maximum range [m].
        noise_std: Standard deviation of Gaussian range noise [m].
        dropout: Probability that a sensor returns ``nan``.
        offset: Mount position ahead of the wheel axle [m] (negative: behind).
    """

    bearings: tuple[float, ...] = tuple(
        math.radians(a) for a in (90.0, 135.0, 180.0, -135.0, -90.0)
    )
    cone: float = math.radians(15.0)
    rays_per_cone: int = 7
    range_min: float = 0.1
    range_max: float = 0.8
    noise_std: float = 0.01
    dropout: float = 0.0
    offset: float = 0.0
    # per instance, set in __post_init__ (declared here for the type checker, not as fields)
    _rays: ClassVar[NDArray[np.float64]]
    _axes: ClassVar[NDArray[np.float64]]
    _limits: ClassVar[tuple[float, float] | None]

    def __post_init__(self) -> None:
        # what every scan reads, made once: the rays, the beams' axes, and the range limits as
        # a scan of these axes stores them, if the scan's own checks pass (else None: every
        # scan is then built checked, and raises)
        bearings = tuple(self.bearings)
        axes = _axes(bearings)
        try:
            probe = Scan(axes, np.zeros(len(axes)), (0.0, 0.0, 0.0), self.range_min, self.range_max)
            limits: tuple[float, float] | None = (probe.range_min, probe.range_max)
        except InputError:
            limits = None
        object.__setattr__(self, "_rays", _cone_rays(bearings, self.cone, self.rays_per_cone))
        object.__setattr__(self, "_axes", axes)
        object.__setattr__(self, "_limits", limits)

    def _exact(
        self, world: World, x: float, y: float, heading: float, t: float
    ) -> NDArray[np.float64]:
        grid = world.grid
        gx, gy = grid.point_to_grid(x, y)
        circles, segments = world.grid_shapes(t)
        angles = self._rays + (heading - grid.origin[2])
        r = _raycast.cast_rays(
            world.free_space,
            gx,
            gy,
            angles,
            self.range_max / grid.resolution,
            circles,
            segments,
        )
        exact: NDArray[np.float64] = r.reshape(len(self.bearings), -1).min(axis=1) * grid.resolution
        return exact

    def scan(
        self,
        world: World,
        pose: NDArray[np.float64] | tuple[float, float, float],
        t: float = 0.0,
        rng: np.random.Generator | None = None,
    ) -> Scan:
        """Read every sensor once.

        Args:
            world: The true world.
            pose: Axle pose of the chair (x [m], y [m], θ [rad]).
            t: Time, for moving obstacles [s].
            rng: Generator for noise and dropout; None gives exact ranges.

        Returns:
            A scan with one beam per sensor, at the cone axes.
        """
        sx, sy, th = _mount(pose, self.offset)
        exact = self._exact(world, sx, sy, th, t)
        ranges = _finish(exact, self.range_min, self.range_max, self.noise_std, self.dropout, rng)
        if self._limits is not None and type(t) is float:
            return Scan._trusted(self._axes, ranges, (sx, sy, th), *self._limits, t)
        return Scan(
            self._axes,
            ranges,
            (sx, sy, th),
            self.range_min,
            self.range_max,
            stamp=t,
        )
