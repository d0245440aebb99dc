"""Field-by-field reading of a scenario mapping, naming the file and the field in every error."""

from __future__ import annotations

import math
from typing import Any

import yaml

from qpshare.errors import ScenarioError

__all__ = ["Fields", "yaml_problem"]


def yaml_problem(exc: yaml.YAMLError) -> str:
    """PyYAML's several-line message as one line: what is wrong and where.

    Args:
        exc: The parser's error.

    Returns:
        For example ``"expected ',' or ']', but got '<stream end>' (line 3, column 9)"``.
    """
    problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
    mark = getattr(exc, "problem_mark", None)
    where = f" (line {mark.line + 1}, column {mark.column + 1})" if mark is not None else ""
    return f"{problem}{where}"


class Fields:
    """Reads fields of one mapping, naming them in errors.

    Args:
        data: The mapping.
        where: File name for error messages.
        path: Dotted path of the mapping inside the file.
    """

    def __init__(self, data: Any, where: str, path: str) -> None:
        if not isinstance(data, dict):
            raise ScenarioError(f"{where}: field '{path}' must be a mapping, got {data!r}")
        self.data = data
        self.where = where
        self.path = path

    def name(self, key: str) -> str:
        """The dotted path of ``key`` in the file."""
        return f"{self.path}.{key}" if self.path else key

    def fail(self, key: str, what: str) -> ScenarioError:
        """The error for field ``key``: file, field and what is wrong."""
        return ScenarioError(f"{self.where}: field '{self.name(key)}': {what}")

    def known(self, allowed: set[str]) -> None:
        """Refuse any field not in ``allowed``."""
        for key in self.data:
            if key not in allowed:
                raise self.fail(str(key), f"unknown field (expected one of {sorted(allowed)})")

    def number(
        self,
        key: str,
        default: float | None = None,
        *,
        positive: bool = False,
        minimum: float | None = None,
    ) -> float:
        """A finite number, optionally positive or at least ``minimum``."""
        if key not in self.data:
            if default is None:
                raise self.fail(key, "missing")
            return default
        v = self.data[key]
        if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(float(v)):
            raise self.fail(key, f"expected a finite number, got {v!r}")
        if positive and v <= 0:
            raise self.fail(key, f"expected a positive number, got {v!r}")
        if minimum is not None and v < minimum:
            raise self.fail(key, f"expected a number >= {minimum}, got {v!r}")
        return float(v)

    def vector(
        self, key: str, n: int, default: tuple[float, ...] | None = None
    ) -> tuple[float, ...]:
        """A list of ``n`` finite numbers."""
        if key not in self.data:
            if default is None:
                raise self.fail(key, "missing")
            return default
        v = self.data[key]
        ok = isinstance(v, list | tuple) and len(v) == n
        ok = ok and all(not isinstance(x, bool) and isinstance(x, int | float) for x in v)
        if not ok or not all(math.isfinite(float(x)) for x in v):
            raise self.fail(key, f"expected a list of {n} finite numbers, got {v!r}")
        return tuple(float(x) for x in v)

    def boolean(self, key: str, default: bool) -> bool:
        """``true`` or ``false``."""
        v = self.data.get(key, default)
        if not isinstance(v, bool):
            raise self.fail(key, f"expected true or false, got {v!r}")
        return v

    def string(self, key: str, default: str | None = None, choices: tuple[str, ...] = ()) -> str:
        """A string, one of ``choices`` when they are given."""
        if key not in self.data:
            if default is None:
                raise self.fail(key, "missing")
            return default
        v = self.data[key]
        if not isinstance(v, str) or (choices and v not in choices):
            raise self.fail(
                key,
                f"expected one of {list(choices)}, got {v!r}"
                if choices
                else f"expected a string, got {v!r}",
            )
        return v

    def sub(self, key: str) -> Fields:
        """The fields of the nested mapping ``key`` (empty when it is absent)."""
        return Fields(self.data.get(key, {}), self.where, self.name(key))
