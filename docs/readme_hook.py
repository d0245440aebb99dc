"""MkDocs hook: the README is the front page, and every page shows the repository's figures.

The README and the pages in ``docs/`` link figures by their place in the repository
(``experiments/figures/...`` from the README, ``../experiments/figures/...`` from a page), so
they read right on the repository's own page.  This hook hands the README to MkDocs as
``index.md``, adds every figure they link at its repository path, and points the links there.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

from mkdocs.structure.files import File, Files
from mkdocs.structure.pages import Page

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
_IMAGE = re.compile(r"!\[[^\]]*\]\(([^)\s]+)\)")


def _images(page: Path) -> set[Path]:
    base = page.parent
    return {(base / t).resolve() for t in _IMAGE.findall(page.read_text())}


def on_files(files: Files, config: Any) -> Files:
    """Add the README as ``index.md`` and every figure the guide links."""
    readme = ROOT / "README.md"
    files.append(File.generated(config, "index.md", abs_src_path=str(readme)))
    pages = [readme, *sorted(DOCS.glob("*.md"))]
    for image in sorted(set().union(*(_images(p) for p in pages))):
        if image.is_file() and image.is_relative_to(ROOT) and not image.is_relative_to(DOCS):
            uri = image.relative_to(ROOT).as_posix()
            files.append(File.generated(config, uri, abs_src_path=str(image)))
    return files


def on_page_markdown(markdown: str, page: Page, config: Any, files: Files) -> str:
    """Point the README's links into ``docs/`` at the pages, and the pages' at the figures."""
    if page.file.src_uri == "index.md":
        return markdown.replace("](docs/", "](")
    return markdown.replace("](../experiments/", "](experiments/")
