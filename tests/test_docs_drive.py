"""The README example of docs/drive.md prints what the page says it prints."""

from __future__ import annotations

import contextlib
import io
import re
from pathlib import Path

import pytest

pytest.importorskip("gymnasium")

PAGE = Path(__file__).resolve().parents[1] / "docs" / "drive.md"


def test_random_policy_example_prints_as_documented() -> None:
    text = PAGE.read_text()
    match = re.search(r"```python\n(.*?)```\n\nprints\n\n```text\n(.*?)```", text, re.S)
    assert match is not None, "docs/drive.md: the example and its output are missing"
    code, expected = match.groups()
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        exec(compile(code, str(PAGE), "exec"), {"__name__": "__docs__"})
    assert out.getvalue() == expected
