"""Benchmarks, each reported as a ratio to a baseline measured in the same run.

The machine this runs on is shared and noisy, so absolute times are medians over repeats and
every figure that matters is also given relative to a reference implementation timed alongside.
"""

from qpshare.apps.bench.cases import random_problem, random_rect_grid, random_tick
from qpshare.apps.bench.control import bench_behaviours, bench_tick, tick_report
from qpshare.apps.bench.navfn import NavfnBenchmark, bench_navfn
from qpshare.apps.bench.scan import bench_scan
from qpshare.apps.bench.solvers import (
    BackendFigures,
    bench_coordinators,
    bench_solvers,
    coordinators_report,
    fastest_exact,
    solvers_report,
)
from qpshare.apps.bench.timing import time_call, time_call_each

__all__ = [
    "BackendFigures",
    "NavfnBenchmark",
    "bench_behaviours",
    "bench_coordinators",
    "bench_navfn",
    "bench_scan",
    "bench_solvers",
    "bench_tick",
    "coordinators_report",
    "fastest_exact",
    "random_problem",
    "random_rect_grid",
    "random_tick",
    "solvers_report",
    "tick_report",
    "time_call",
    "time_call_each",
]
