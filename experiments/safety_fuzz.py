"""The long mode of the safety layer's property tests: 10⁵ adversarial ticks and more.

Draws raw control inputs from plausible to absurd (``tests/fuzz_cases.py``: NaN, ±inf, 1e308,
denormals, wrong shapes, stale stamps, dead and half-blind scans), builds each tick and lets
every named coordinator decide on it, asserting the invariants of issue 11: nothing raises but
``InputError``, every command is finite, a fault stops the chair, no command moves toward unknown
space, a QP answer that says ``optimal`` is within every hard row it kept and within the chair's
limits where they are rows, and what the motors execute is within the chair's limits.

Written: ``figures/safety_fuzz.png`` (what the cases were, how the coordinators answered, and
how long a decision took) and ``results/safety_fuzz_summary.md``.  The suite runs the same
invariants on a few thousand cases (``tests/test_safety_properties.py``); ``QPSHARE_FUZZ=N``
runs N there too.

Usage: ``python experiments/safety_fuzz.py [--quick] [--cases N] [--seed S] [--out-dir DIR]``
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from _common import ROOT, parser, report
from hypothesis import HealthCheck, Phase, given, seed, settings
from matplotlib.figure import Figure

sys.path.insert(0, str(ROOT / "tests"))
from fuzz_cases import Stats, check, coordinators, raw_inputs

from qpshare.apps.plotting import save_figure


def run(cases: int, seed_value: int) -> tuple[Stats, float]:
    """Run the cases; a failing one raises (hypothesis shrinks it first)."""
    coords = coordinators()
    stats = Stats()

    @seed(seed_value)
    @settings(
        max_examples=cases,
        deadline=None,
        database=None,
        phases=[Phase.generate, Phase.shrink],
        suppress_health_check=list(HealthCheck),
    )
    @given(raw_inputs())
    def one(kw: dict[str, object]) -> None:
        check(kw, coords, stats)

    t0 = time.perf_counter()
    one()
    return stats, time.perf_counter() - t0


def _figure(stats: Stats, cases: int) -> Figure:
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.8))
    ax = axes[0]
    outcomes = ["tick", "fault", "InputError"]
    ax.bar(outcomes, [stats.outcomes[o] for o in outcomes], color=["C0", "C3", "C7"])
    ax.set_title(f"{stats.cases:,} fuzzed cases: what build_tick made of them")
    ax.set_ylabel("cases")
    flags = stats.flags.most_common(10)
    text = "\n".join(f"{k}: {v:,}" for k, v in flags)
    ax.text(0.98, 0.97, text, transform=ax.transAxes, ha="right", va="top", fontsize=8)
    ax = axes[1]
    modes = sorted(stats.modes, key=lambda m: -stats.modes[m])
    ax.barh(modes, [stats.modes[m] for m in modes], color="C2")
    ax.set_xscale("log")
    ax.set_title("modes of every decision (all 5 coordinators)")
    ax.set_xlabel("decisions (0 unsafe)")
    ax = axes[2]
    for name, times in stats.times.items():
        t = np.sort(np.asarray(times)) * 1e6
        ax.plot(t, 1.0 - np.arange(len(t)) / len(t), label=name)
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("decision time [µs]")
    ax.set_ylabel("fraction of decisions slower")
    ax.set_title("decision time per coordinator")
    ax.legend(fontsize=8)
    fig.suptitle(
        f"Safety layer under {cases:,} adversarial ticks: no exception but InputError, "
        "every command finite, within its rows and the chair's limits"
    )
    fig.tight_layout()
    return fig


def main(argv: list[str] | None = None) -> list[Path]:
    p = parser(__doc__.splitlines()[0])
    p.add_argument("--cases", type=int, default=100_000, help="number of fuzzed cases")
    p.add_argument("--seed", type=int, default=11, help="hypothesis seed")
    p.add_argument(
        "--summary",
        type=Path,
        default=ROOT / "experiments" / "results" / "safety_fuzz_summary.md",
    )
    args = p.parse_args(argv)
    cases = 300 if args.quick else args.cases
    stats, elapsed = run(cases, args.seed)
    written = [save_figure(_figure(stats, cases), args.out_dir / "safety_fuzz.png")]
    if not args.quick:
        lines = [
            "# Safety layer under fuzzed ticks",
            "",
            f"`python experiments/safety_fuzz.py --cases {cases} --seed {args.seed}`: "
            f"{stats.cases:,} cases, {sum(stats.modes.values()):,} decisions, "
            f"{elapsed:.0f} s; every invariant held (the run stops at the first that does not).",
            "",
            "| outcome | cases |",
            "| --- | ---: |",
            *(f"| {k} | {v:,} |" for k, v in stats.outcomes.most_common()),
            "",
            "| flag | ticks |",
            "| --- | ---: |",
            *(f"| `{k}` | {v:,} |" for k, v in stats.flags.most_common()),
            "",
            "| mode | decisions |",
            "| --- | ---: |",
            *(f"| {k} | {v:,} |" for k, v in stats.modes.most_common()),
            "",
            "| fallback | decisions |",
            "| --- | ---: |",
            *(f"| {k} | {v:,} |" for k, v in stats.fallbacks.most_common()),
            "",
            "| coordinator | decision p50 [µs] | p99 [µs] | max [µs] |",
            "| --- | ---: | ---: | ---: |",
            *(
                f"| {name} | {np.percentile(t, 50) * 1e6:.0f} | {np.percentile(t, 99) * 1e6:.0f}"
                f" | {np.max(t) * 1e6:.0f} |"
                for name, t in stats.times.items()
            ),
        ]
        args.summary.parent.mkdir(parents=True, exist_ok=True)
        args.summary.write_text("\n".join(lines) + "\n")
        written.append(args.summary)
    return report(written)


if __name__ == "__main__":
    main()
