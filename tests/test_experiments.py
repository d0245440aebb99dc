"""Every experiment script runs in its quick mode and writes its figures."""

from __future__ import annotations

import runpy
import sys
from pathlib import Path

import pytest
from conftest import ROOT, map_yamls

SCRIPTS = sorted(p for p in (ROOT / "experiments").glob("*.py") if not p.name.startswith("_"))


@pytest.mark.parametrize("script", SCRIPTS, ids=lambda p: p.stem)
def test_experiment_writes_its_figures(
    script: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.syspath_prepend(str(script.parent))
    monkeypatch.setattr(sys, "argv", [str(script), "--quick", "--out-dir", str(tmp_path)])
    runpy.run_path(str(script), run_name="__main__")
    pngs = sorted(tmp_path.glob("*.png"))
    assert pngs, "no figure written"
    assert all(p.read_bytes()[:4] == b"\x89PNG" and p.stat().st_size > 20_000 for p in pngs)
    if script.stem.startswith("fig7") and map_yamls():
        assert any("willow" in p.name for p in pngs)
