"""The README's benchmark table is the one ``qpshare bench readme`` writes."""

from __future__ import annotations

import math
import re
from pathlib import Path

import pytest

from qpshare.apps.bench.readme import BEGIN, END, ROWS, measure, render, replace_table
from qpshare.errors import QPShareError

README = Path(__file__).parents[1] / "README.md"
NUMBER = re.compile(r"\d+(\.\d+)?")


def _table_labels(text: str) -> list[str]:
    block = text[text.index(BEGIN) + len(BEGIN) : text.index(END)]
    rows = [line for line in block.splitlines() if line.startswith("| ")]
    return [row.split(" | ")[0].removeprefix("| ") for row in rows[1:]]


def test_the_readme_table_has_the_generated_rows() -> None:
    assert _table_labels(README.read_text(encoding="utf-8")) == list(ROWS)


def test_a_quick_measurement_fills_every_row_with_figures() -> None:
    rows = measure(quick=True)
    assert [r.what for r in rows] == list(ROWS)
    for r in rows:
        for cell in (r.qpshare, r.baseline, r.ratio):
            values = [float(m.group()) for m in NUMBER.finditer(cell)]
            assert values, (r.what, cell)
            assert all(math.isfinite(v) and v > 0 for v in values), (r.what, cell)
    table = render(rows, 1.0)
    assert _table_labels(f"{BEGIN}\n{table}\n{END}") == list(ROWS)


def test_the_table_is_replaced_between_its_markers_only() -> None:
    text = f"before\n{BEGIN}\nold table\n{END}\nafter\n"
    out = replace_table(text, "new table")
    assert out == f"before\n{BEGIN}\nnew table\n{END}\nafter\n"
    assert replace_table(out, "new table") == out


@pytest.mark.parametrize("text", ["no markers", f"{END}\n{BEGIN}"])
def test_a_readme_without_the_block_is_refused(text: str) -> None:
    with pytest.raises(QPShareError, match="no benchmark block"):
        replace_table(text, "table")
