"""The documentation site builds from the docstrings and the README, warnings as errors."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

from conftest import ROOT


def test_the_site_builds_strictly(tmp_path: Path) -> None:
    proc = subprocess.run(
        [sys.executable, "-m", "mkdocs", "build", "--strict", "--site-dir", str(tmp_path)],
        cwd=ROOT,
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    front = (tmp_path / "index.html").read_text()
    assert "Quick start" in front and "experiments/figures/fig8_left_qp.png" in front
    assert (tmp_path / "experiments" / "figures" / "fig8_left_qp.png").is_file()
    control = (tmp_path / "api" / "control" / "index.html").read_text()
    for name in ("QPCoordinator", "build_tick", "ChairParams", "SymbolicConstraint"):
        assert name in control
    assert not (tmp_path / "readme_hook.py").exists()


def test_every_public_module_has_its_api_page() -> None:
    pages = "".join(p.read_text() for p in (ROOT / "docs" / "api").glob("*.md"))
    documented = set(re.findall(r"^::: (qpshare[\w.]*)", pages, flags=re.M))
    package = ROOT / "qpshare"
    for layer in ("control", "planning", "sim", "apps"):
        for path in sorted((package / layer).iterdir()):
            name = path.stem
            if name.startswith("_") or not (
                path.suffix == ".py" or (path / "__init__.py").is_file()
            ):
                continue
            assert f"qpshare.{layer}.{name}" in documented, f"qpshare.{layer}.{name}"
