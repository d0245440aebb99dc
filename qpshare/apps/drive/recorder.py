"""Writing a drive down: its events, and the trajectory and summary ``qpshare run`` writes."""

from __future__ import annotations

from pathlib import Path

from .events import save_events
from .session import DriveSession

__all__ = ["EVENTS_FILE", "write_session"]

EVENTS_FILE = "events.yaml"


def write_session(session: DriveSession, out: str | Path) -> dict[str, Path]:
    """Write ``events.yaml``, ``trajectory.csv`` and ``summary.json`` of a session.

    ``events.yaml`` replays the session with ``qpshare drive --events``; the CSV and the JSON
    are written by :meth:`~qpshare.sim.simulator.Episode.to_csv` and
    :meth:`~qpshare.sim.simulator.Episode.to_json`, as ``qpshare run`` writes them.

    Args:
        session: The session.
        out: Output folder (created).

    Returns:
        The paths written, by name (``events``, ``trajectory``, ``summary``).
    """
    folder = Path(out)
    folder.mkdir(parents=True, exist_ok=True)
    episode = session.episode()
    return {
        "events": save_events(session.events, folder / EVENTS_FILE),
        "trajectory": episode.to_csv(folder / "trajectory.csv"),
        "summary": episode.to_json(folder / "summary.json"),
    }
