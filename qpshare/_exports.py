"""Lazy re-exports for the package ``__init__`` modules.

A package's names are imported from their modules on first use, so importing one layer (say
``qpshare.control``) loads that layer alone and not the simulator or the applications that the
top level also re-exports.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable, Mapping
from typing import Any


def lazy_exports(
    package: str, names: Mapping[str, str]
) -> tuple[Callable[[str], Any], Callable[[], list[str]]]:
    """Module-level ``__getattr__`` and ``__dir__`` that import each name from its module.

    Args:
        package: The package's ``__name__``.
        names: Each exported name and the module it lives in (absolute, or relative to
            ``package`` when it starts with a dot).

    Returns:
        ``(__getattr__, __dir__)`` for the package's namespace.
    """

    def getattr_(name: str) -> Any:
        module = names.get(name)
        if module is None:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        return getattr(importlib.import_module(module, package), name)

    def dir_() -> list[str]:
        return sorted(names)

    return getattr_, dir_
