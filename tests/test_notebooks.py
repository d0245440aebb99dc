"""The notebooks execute headless in a fresh kernel, so they cannot rot."""

from __future__ import annotations

import json
from pathlib import Path

import nbformat
import pytest
from conftest import ROOT
from nbclient import NotebookClient

NOTEBOOKS = sorted((ROOT / "notebooks").glob("*.ipynb"))


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.stem)
def test_notebook_executes(path: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("QPSHARE_ROOT", str(ROOT))
    monkeypatch.setenv("QPSHARE_NOTEBOOK_OUT", str(tmp_path))
    monkeypatch.setenv("QPSHARE_STUDY_CSV", str(tmp_path / "none.csv"))  # run the small batch
    nb = nbformat.read(path, as_version=4)  # type: ignore[no-untyped-call]
    NotebookClient(
        nb, timeout=600, kernel_name="python3", resources={"metadata": {"path": str(tmp_path)}}
    ).execute()
    outputs = [o for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", [])]
    assert not [o for o in outputs if o.get("output_type") == "error"]
    text = "".join(o.get("text", "") for o in outputs if o.get("output_type") == "stream")
    assert "reaches the goal" in text
    if path.stem == "qp_vs_paper":  # its figures go where it was told, not into the checkout
        assert (tmp_path / "study_outcomes.png").is_file()


COMMITTED = ROOT / "experiments" / "results" / "study.csv.gz"


@pytest.mark.skipif(not COMMITTED.is_file(), reason="no committed study results")
def test_notebook_reads_the_committed_study(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("QPSHARE_ROOT", str(ROOT))
    monkeypatch.setenv("QPSHARE_NOTEBOOK_OUT", str(tmp_path))
    monkeypatch.setenv("QPSHARE_STUDY_CSV", str(COMMITTED))
    path = ROOT / "notebooks" / "qp_vs_paper.ipynb"
    nb = nbformat.read(path, as_version=4)  # type: ignore[no-untyped-call]
    NotebookClient(
        nb, timeout=600, kernel_name="python3", resources={"metadata": {"path": str(tmp_path)}}
    ).execute()
    text = "".join(
        o.get("text", "")
        for c in nb.cells
        if c.cell_type == "code"
        for o in c.get("outputs", [])
        if o.get("output_type") == "stream"
    )
    asked = json.loads(COMMITTED.with_name("study.params.json").read_text())["study"]
    assert f"{asked['episodes']} episodes per family" in text
