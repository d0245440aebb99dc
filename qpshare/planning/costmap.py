"""The mapping module of the paper's Fig. 1: an obstacle layer over the static map.

The layer keeps log-odds of occupancy per cell of the static grid.  Every beam of a scan lowers
the log-odds of the cells it crosses (ray-tracing clearing, as in nav2's obstacle layer) and,
when it ends on a return, raises the log-odds of the end cell; a cell is occupied while its
log-odds are at or above a threshold, so one noisy return does not make a wall and one missed
beam does not erase one.  Positive evidence also fades with time (a half-life), so a person who
stood beside the chair and walked out of the sensors' view is forgotten rather than burnt into
the map.  Static occupied cells never change: a return within a few standard deviations of the
range noise of a static occupied square is that known wall seen with noise, and teaches the layer
nothing.  The static map's unknown cells are unseen space and block like walls until beams cross
them (twice with the defaults): space a beam has shown free is seen, and from then on such a cell
is a layer cell like any other (a return marks it, beams clear it).  An unknown cell that only
ever gives returns stays unseen.  Cells whose returns came from bodies seen moving can be marked
(:meth:`Costmap.mark_moving`, from a tracker's velocities): the evidence is the same, but the
replanner may plan through them when nothing else known reaches the goal (people walk on).

:meth:`Costmap.obstacle_points` gives what the obstacle rows are made of: the current returns
that the static map does not explain, and the exact nearest point of every static rim square and
every occupied layer square near the chair.  Near known walls the rows so see the wall's true
geometry whatever the noise (a door 10 cm wider than the chair stays passable under 2 cm of
range noise), a wall stays a wall when a sensor dies, and the blind spots beside and behind the
chair are covered by what the layer learnt.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy import ndimage

from qpshare.control.scan import Scan
from qpshare.planning import _costmap_kernels as _k
from qpshare.planning.grid import OccupancyGrid

__all__ = ["Costmap"]


class Costmap:
    """An obstacle layer of log-odds over a static grid, fed by scans.

    Args:
        grid: The static map (its unknown cells count as occupied until beams show them free).
        noise_std: Standard deviation of the sensors' range noise [m].
        explain_sigmas: A return within this many ``noise_std`` (and at least half a cell) of a
            static occupied square is that square.
        l_hit: Log-odds a return adds to its cell.
        l_miss: Log-odds a beam crossing a cell removes.
        threshold: Log-odds at and above which a cell is occupied (two returns with the defaults).
        l_max: Upper clamp (how much evidence a cell can store).
        l_min: Lower clamp.
        half_life: Time in which positive evidence halves [s]; ``inf`` never forgets.
        l_seen: Log-odds at and below which an unknown cell is seen free (two beams with the
            defaults; never when it exceeds ``-l_min``).
        presume: For the rows (:meth:`squares`), a cell within this distance of an occupied
            layer cell that no beam has shown free counts as occupied too [m] (whole cells,
            rounded up; 0 presumes nothing): the side of a sensed body that the sensors never
            saw, beside the chair in its blind sector, is presumed to go on where nothing has
            shown it does not.

    Raises:
        ValueError: A parameter is out of range.
    """

    def __init__(
        self,
        grid: OccupancyGrid,
        *,
        noise_std: float = 0.01,
        explain_sigmas: float = 3.0,
        l_hit: float = 0.85,
        l_miss: float = 0.4,
        threshold: float = 1.2,
        l_max: float = 3.5,
        l_min: float = -2.0,
        half_life: float = 15.0,
        l_seen: float = 0.6,
        presume: float = 0.1,
    ) -> None:
        for name, value in (
            ("noise_std", noise_std),
            ("explain_sigmas", explain_sigmas),
            ("l_hit", l_hit),
            ("l_miss", l_miss),
            ("threshold", threshold),
        ):
            if not math.isfinite(value) or value < 0.0:
                raise ValueError(f"{name}: expected a finite non-negative number, got {value!r}")
        if not (l_min <= 0.0 < threshold <= l_max):
            raise ValueError("expected l_min <= 0 < threshold <= l_max")
        if not (math.isfinite(l_seen) and l_seen > 0.0):
            raise ValueError(f"l_seen: expected a finite positive number, got {l_seen!r}")
        if not half_life > 0.0:
            raise ValueError(f"half_life: expected a positive number of seconds, got {half_life!r}")
        if not (math.isfinite(presume) and presume >= 0.0):
            raise ValueError(f"presume: expected a finite distance >= 0 [m], got {presume!r}")
        self._presume = math.ceil(presume / grid.resolution - 1e-9)
        self._grid = grid
        self._static = np.array(grid.blocked(True), dtype=bool, order="C")
        self._unseen = np.array(grid.unknown, dtype=bool, order="C")
        self._l_seen = float(l_seen)
        yaw = grid.origin[2]
        self._frame = np.array(
            [math.cos(yaw), math.sin(yaw), grid.origin[0], grid.origin[1], grid.resolution]
        )
        self._explain = max(explain_sigmas * noise_std / grid.resolution, 0.5)
        reach = math.ceil(self._explain) + 1
        self._near = np.ascontiguousarray(
            ndimage.binary_dilation(self._static, np.ones((2 * reach + 1,) * 2, dtype=bool))
        )
        self._params = (float(l_hit), float(l_miss), float(l_min), float(l_max))
        self._threshold = float(threshold)
        self._rate = 0.0 if math.isinf(half_life) else math.log(2.0) / float(half_life)
        self._evidence = np.zeros(grid.shape[0] * grid.shape[1], dtype=np.float32)
        self._evidence[grid.occupied.ravel()] = _k.STATIC
        self._stamp = np.zeros(grid.shape[0] * grid.shape[1])
        self._time = 0.0
        self._returns = np.zeros((0, 2))
        self._moved = np.full(grid.shape[0] * grid.shape[1], -math.inf)
        self._became: list[NDArray[np.int64]] = []
        self._left: list[NDArray[np.int64]] = []

    @property
    def grid(self) -> OccupancyGrid:
        """The static map."""
        return self._grid

    @property
    def static(self) -> NDArray[np.bool_]:
        """Static occupied cells and the unknown ones no beams have shown free (read only)."""
        out = self._static.view()
        out.flags.writeable = False
        return out

    @property
    def unseen(self) -> NDArray[np.bool_]:
        """Unknown cells of the static map that no beams have shown free (read only)."""
        out = self._unseen.view()
        out.flags.writeable = False
        return out

    @property
    def time(self) -> float:
        """Time of the last update [s]."""
        return self._time

    @property
    def returns(self) -> NDArray[np.float64]:
        """The returns of the last update that the static map does not explain (k, 2) [m]."""
        return self._returns

    def clear(self) -> None:
        """Forget everything the layer learnt."""
        self._static[:] = self._grid.blocked(True)
        self._unseen[:] = self._grid.unknown
        self._evidence[:] = 0.0
        self._evidence[self._grid.occupied.ravel()] = _k.STATIC
        self._stamp[:] = 0.0
        self._time = 0.0
        self._returns = np.zeros((0, 2))
        self._moved[:] = -math.inf
        self._became.clear()
        self._left.clear()

    def update(self, scans: Sequence[Scan], time: float) -> None:
        """Integrate scans taken at one instant.

        ``+inf`` ranges clear up to the sensor's maximum range, ``-inf`` ones mark a return at
        the minimum range, ``nan`` ones are ignored.

        Args:
            scans: The scans (laser, IR).
            time: Time of the scans [s]; not earlier than the last update.

        Raises:
            ValueError: The time runs backwards.
        """
        if not time >= self._time:
            raise ValueError(f"time: expected >= {self._time} s, got {time!r}")
        self._time = float(time)
        m = len(scans)
        sensors = np.empty((m, 5))
        starts = np.zeros(m + 1, dtype=np.int64)
        for s, scan in enumerate(scans):
            x, y, heading = scan.origin
            sensors[s] = (x, y, scan.range_min, scan.range_max, heading)
            starts[s + 1] = starts[s] + len(scan.ranges)
        l_hit, l_miss, l_min, l_max = self._params
        became, left, self._returns, _ = _k.integrate_scans(
            self._static,
            self._near,
            self._unseen,
            self._evidence,
            self._stamp,
            sensors,
            starts,
            np.concatenate([scan.ranges for scan in scans]) if m else np.zeros(0),
            np.concatenate([scan.angles for scan in scans]) if m else np.zeros(0),
            self._frame,
            self._time,
            self._rate,
            l_hit,
            l_miss,
            l_min,
            l_max,
            self._threshold,
            self._explain,
            self._l_seen,
        )
        if len(became):
            self._became.append(became)
        if len(left):
            self._left.append(left)

    def occupied(self) -> NDArray[np.bool_]:
        """Cells the layer holds occupied now (never a static occupied or unseen cell)."""
        flat = _k.occupied_now(self._evidence, self._stamp, self._time, self._rate, self._threshold)
        return flat.reshape(self._grid.shape)

    def bears_out(self, points: ArrayLike) -> NDArray[np.bool_]:
        """Whether the layer bears returns out, so that they are worth remembering.

        Beside a known wall, a return whose cell the layer does not hold occupied is one the
        evidence has not borne out: a wall seen with noise now and then gives a return a few
        standard deviations off it, just beyond what the static map explains.  Away from the
        static map a return is borne out as it is (the side of a body seen once, at a glancing
        angle, is still a body), and so are points off the map, which the layer cannot judge.

        Args:
            points: World points (k, 2) of returns [m].

        Returns:
            Booleans (k,).
        """
        pts = np.ascontiguousarray(points, dtype=float).reshape(-1, 2)
        return _k.borne_out(
            pts,
            self._evidence,
            self._stamp,
            self._near,
            self._time,
            self._rate,
            self._threshold,
            self._frame,
        )

    def log_odds(self) -> NDArray[np.float64]:
        """The layer's log-odds of every cell now, positive evidence decayed (rows, cols).

        ``-inf`` at static occupied cells; 0 where nothing was ever seen.
        """
        e = self._evidence.astype(np.float64)
        positive = e > 0.0
        e[positive] *= np.exp(-self._rate * (self._time - self._stamp[positive]))
        return e.reshape(self._grid.shape)

    def mark_moving(self, points: ArrayLike, time: float) -> None:
        """Note that returns in these cells came from bodies seen moving (people) at ``time``.

        The layer's evidence is unchanged: :meth:`moving` tells the planner which of its
        occupied cells a moving body marked, so that a person walking ahead is not taken for a
        wall that closes the way (:class:`~qpshare.planning.replan.Replanner`).

        Args:
            points: World points (k, 2) of returns whose bodies moved [m]; points off the map
                are ignored.
            time: Time they were seen [s].
        """
        pts = np.asarray(points, dtype=float).reshape(-1, 2)
        pts = pts[np.all(np.isfinite(pts), axis=1)]
        if not len(pts):
            return
        rc = self._grid.world_to_cell(pts)
        rc = rc[self._grid.contains(rc)]
        self._moved[rc[:, 0] * self._grid.shape[1] + rc[:, 1]] = float(time)

    def marked(self, since: float) -> NDArray[np.bool_]:
        """Cells a moving body marked at or after ``since`` [s], occupied now or not.

        Returns:
            Booleans (rows, cols).
        """
        return (self._moved >= since).reshape(self._grid.shape)

    def moving(self, since: float) -> NDArray[np.bool_]:
        """Cells the layer holds occupied now that a moving body marked at or after ``since``.

        Args:
            since: Earliest time of a mark that counts [s].

        Returns:
            Booleans (rows, cols).
        """
        return self.occupied() & self.marked(since)

    def take_changes(self) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
        """Flat indices of the cells that became occupied and that were cleared since last asked.

        Fading evidence is not reported here; :meth:`occupied` sees it.
        """
        became = np.concatenate(self._became) if self._became else np.zeros(0, dtype=np.int64)
        left = np.concatenate(self._left) if self._left else np.zeros(0, dtype=np.int64)
        self._became.clear()
        self._left.clear()
        return became, left

    def squares(self, q: ArrayLike, reach: float) -> NDArray[np.float64]:
        """The nearest point of every static rim square and occupied layer square near q.

        The static squares are the occupied ones and the unseen unknown ones; of those, the rim
        (with a 4-neighbour that is neither) is what the nearest point of an obstacle lies on.

        Args:
            q: The controlled point [m].
            reach: Distance from q within which squares count [m] (the chair's radius plus the
                activation distance suffices).

        Returns:
            World points (k, 2) [m].
        """
        p = np.asarray(q, dtype=float).reshape(2)
        return _k.nearest_squares(
            self._static,
            self._evidence,
            self._stamp,
            self._time,
            self._rate,
            self._threshold,
            float(p[0]),
            float(p[1]),
            reach / self._grid.resolution,
            self._frame,
            self._presume,
        )

    def obstacle_points(self, q: ArrayLike, reach: float) -> NDArray[np.float64]:
        """The points the obstacle rows are made of near q: :attr:`returns` and :meth:`squares`.

        Args:
            q: The controlled point [m].
            reach: As for :meth:`squares` [m].

        Returns:
            World points (k, 2) [m].
        """
        return np.vstack([self._returns, self.squares(q, reach)])
