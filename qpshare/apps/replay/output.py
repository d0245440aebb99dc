"""What a replay writes: the per-scan CSV, ``summary.json``, the figure and, on request, a bag."""

from __future__ import annotations

from pathlib import Path

from qpshare.apps.replay.run import ReplayResult

__all__ = ["write_replay"]


def write_replay(
    result: ReplayResult,
    out: str | Path,
    *,
    figure: bool = True,
    bag: str | Path | None = None,
    bag_storage: str = "sqlite3",
) -> list[Path]:
    """Write ``replay.csv``, ``summary.json``, ``replay.png`` and, on request, a bag.

    Args:
        result: The replay.
        out: Output folder.
        figure: Also draw the figure.
        bag: Write the filtered commands (and the user's) to this bag: a ``.bag`` file is ROS 1,
            anything else a ROS 2 bag folder.
        bag_storage: ``sqlite3`` or ``mcap`` for a ROS 2 bag.

    Returns:
        The files written.
    """
    folder = Path(out)
    folder.mkdir(parents=True, exist_ok=True)
    written = [result.to_csv(folder / "replay.csv"), result.to_json(folder / "summary.json")]
    if figure:
        from qpshare.apps.plotting.maps import save_figure
        from qpshare.apps.plotting.replay import replay_figure

        written.append(save_figure(replay_figure(result), folder / "replay.png"))
    if bag is not None:
        from qpshare.apps.replay.rosbag_write import write_commands

        written.append(write_commands(result, bag, storage=bag_storage))
    return written
