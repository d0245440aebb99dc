"""Helpers shared by the experiment scripts: where the real maps and the figures live."""

from __future__ import annotations

import argparse
import os
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
FIGURES = ROOT / "experiments" / "figures"


def maps_dir() -> Path:
    """Folder of the shared real maps: ``QPSHARE_MAPS`` or ``../shared/maps`` beside the repo."""
    return Path(os.environ.get("QPSHARE_MAPS", ROOT.parent / "shared" / "maps"))


def parser(description: str) -> argparse.ArgumentParser:
    """Argument parser with the options every experiment takes."""
    p = argparse.ArgumentParser(description=description)
    p.add_argument("--quick", action="store_true", help="small, fast run (used by the tests)")
    p.add_argument("--out-dir", type=Path, default=FIGURES, help="folder for the figures")
    return p


def report(written: list[Path]) -> list[Path]:
    """Print the files an experiment wrote and hand them back."""
    for p in written:
        print(f"wrote {p}")
    return written
