"""The record of one episode: the log of every tick, the metrics, and writing them."""

from __future__ import annotations

import csv
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from qpshare.control.tick import Mode
from qpshare.jsonio import write_json

__all__ = ["LOG_COLUMNS", "MODES", "TIMING_COLUMNS", "Episode"]

LOG_COLUMNS = (
    "time",
    "x",
    "y",
    "theta",
    "qx",
    "qy",
    "uhx",
    "uhy",
    "ux",
    "uy",
    "v_cmd",
    "omega_cmd",
    "v",
    "omega",
    "mode",
    "n_active",
    "n_rows",
    "clearance",
    "violated",
    "violation",
    "phi",
    "slack",
    "t_sense",
    "t_gradient",
    "t_decide",
)
TIMING_COLUMNS = ("t_sense", "t_gradient", "t_decide")
MODES = tuple(m.value for m in Mode)


@dataclass
class Episode:
    """The log and metrics of one episode.

    The same seed gives the same log bit for bit, except the wall-clock columns
    (:data:`TIMING_COLUMNS`), which measure this machine rather than the episode.

    Attributes:
        log: Column name to array, one entry per tick (``mode`` holds :data:`MODES` indices).
        metrics: Summary figures (see :meth:`~qpshare.sim.simulator.Simulator.run`).
        seed: The seed of the episode.
    """

    log: dict[str, NDArray[np.float64]]
    metrics: dict[str, Any]
    seed: int | None = None

    def modes(self) -> list[str]:
        """Mode name of every tick."""
        return [MODES[int(i)] for i in self.log["mode"]]

    def to_csv(self, path: str | Path) -> Path:
        """Write the log as CSV (mode as its name)."""
        out = Path(path)
        out.parent.mkdir(parents=True, exist_ok=True)
        names = self.modes()
        with out.open("w", newline="") as f:
            w = csv.writer(f)
            w.writerow(LOG_COLUMNS)
            for i in range(len(names)):
                w.writerow(
                    [names[i] if c == "mode" else repr(float(self.log[c][i])) for c in LOG_COLUMNS]
                )
        return out

    def to_json(self, path: str | Path, include_log: bool = False) -> Path:
        """Write the metrics (and optionally the log) as strict JSON (undefined values are null)."""
        data: dict[str, Any] = {"seed": self.seed, "metrics": self.metrics}
        if include_log:
            data["log"] = {c: self.log[c] for c in LOG_COLUMNS}
        return write_json(path, data)
