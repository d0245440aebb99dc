"""MkDocs hook: the README is the guide's front page, with the figures it shows.

The README stays the one source of the guide's text; this hook hands it to MkDocs as
``index.md`` and adds every image it links, so links resolve as they do on the repository page.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

from mkdocs.structure.files import File, Files

ROOT = Path(__file__).resolve().parents[1]


def on_files(files: Files, config: Any) -> Files:
    """Add the README as ``index.md`` and the images it links."""
    readme = ROOT / "README.md"
    files.append(File.generated(config, "index.md", abs_src_path=str(readme)))
    for target in sorted(set(re.findall(r"!\[[^\]]*\]\(([^)\s]+)\)", readme.read_text()))):
        path = ROOT / target
        if path.is_file():
            files.append(File.generated(config, target, abs_src_path=str(path)))
    return files
