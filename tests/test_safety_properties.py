"""Property-based tests of build_tick and every named coordinator (issue 11).

A few thousand hypothesis examples run in the suite.  The long mode sets the number of examples
per test with ``QPSHARE_FUZZ=100000`` (``experiments/safety_fuzz.py`` runs it and draws the
figure).  The invariants are those of :mod:`fuzz_cases`.
"""

from __future__ import annotations

import os
from typing import Any

from fuzz_cases import check, coordinators, raw_inputs
from hypothesis import HealthCheck, given, settings

LONG = int(os.environ.get("QPSHARE_FUZZ", "0"))
EXAMPLES = LONG or 2500
COORDS = coordinators()


@settings(
    max_examples=EXAMPLES,
    deadline=None,
    database=None,
    derandomize=not LONG,  # the suite is reproducible; the long mode explores
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)
@given(raw_inputs())
def test_no_exception_but_input_error_and_every_command_safe(kw: dict[str, Any]) -> None:
    check(kw, COORDS)
