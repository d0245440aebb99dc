"""Closed loop of the safety layer (issue 11): at-fault and struck collisions, qp vs pass-through.

Seeded episodes on the built-in scenarios (one of them on the shared Willow Garage map): the
scenario's start and goal, two to five unmodelled circles on the straight line between them, and
a person crossing it by the social force (30 % of them inattentive: they walk into the chair).
Careless, noisy and tremor users (the last two wrap a careless one) drive each episode twice,
once through the default ``qp`` coordinator and once through a pass-through coordinator that
filters nothing, so the figure means something.  Episodes run in turn until the wall-time
budget is spent; the results go to ``experiments/results/safety_closed_loop.{json,md}``.

    python experiments/safety_closed_loop.py --budget 480
"""

from __future__ import annotations

import json
import time
from collections import defaultdict
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from _common import ROOT, maps_dir, parser, report

from qpshare.control.chair import ChairState
from qpshare.control.coordinators_passthrough import PassThroughCoordinator
from qpshare.errors import QPShareError
from qpshare.sim.people import Crowd, Person
from qpshare.sim.scenarios import COORDINATORS, Scenario, load_scenario, make_coordinator
from qpshare.sim.simulator import Simulator
from qpshare.sim.users import Careless, Noisy, Tremor, User
from qpshare.sim.world import Circle, World

USERS = ("careless", "noisy", "tremor")
ARMS = ("qp", "passthrough")


def _user(kind: str, goal: tuple[float, float]) -> User:
    base = Careless(target=goal)
    if kind == "noisy":
        return Noisy(base, std=0.3)
    if kind == "tremor":
        return Tremor(base)
    return base


def _episode(scenario: Scenario, seed: int) -> tuple[list[Circle], Crowd | None]:
    """Circles on the line from start to goal and a crossing person, drawn from the seed."""
    rng = np.random.default_rng(seed)
    free = World(scenario.grid)
    q0 = ChairState(*scenario.start).q(scenario.chair.d)
    goal = np.asarray(scenario.goal, dtype=float)
    circles: list[Circle] = []
    for _ in range(int(rng.integers(2, 6))):
        s = rng.uniform(0.2, 0.85)
        c = q0 + s * (goal - q0) + rng.normal(0.0, 0.4, 2)
        r = float(rng.uniform(0.1, 0.35))
        far = min(np.hypot(*(c - q0)), np.hypot(*(c - goal))) > r + scenario.chair.radius + 0.3
        if far and free.distance(c, 0.0) > r:
            circles.append(Circle((float(c[0]), float(c[1])), r))
    mid = q0 + rng.uniform(0.3, 0.7) * (goal - q0)
    along = (goal - q0) / max(float(np.hypot(*(goal - q0))), 1e-9)
    side = np.array([-along[1], along[0]]) * float(rng.uniform(2.0, 4.0))
    a, b = mid + side, mid - side
    if free.distance(a, 0.0) > 0.3 and free.distance(b, 0.0) > 0.3:
        person = Person(
            (float(a[0]), float(a[1])),
            ((float(b[0]), float(b[1])),),
            speed=float(rng.uniform(0.8, 1.3)),
            start_time=float(rng.uniform(0.0, 8.0)),
        )
        return circles, Crowd([person], scenario.grid, inattentive=0.3)
    return circles, None


def run(budget: float, names: list[str]) -> dict[str, Any]:
    """Episodes until ``budget`` seconds of wall time are spent."""
    scenarios = {n: load_scenario(n) for n in names}
    counts: dict[str, dict[str, int]] = defaultdict(lambda: defaultdict(int))
    qp_collisions: list[dict[str, Any]] = []
    t0 = time.perf_counter()
    seed = 0
    while time.perf_counter() - t0 < budget:
        name = names[seed % len(names)]
        user = USERS[(seed // len(names)) % len(USERS)]
        scenario = scenarios[name]
        assert scenario.goal is not None
        for arm in ARMS:
            circles, crowd = _episode(scenario, seed)
            coordinator = (
                make_coordinator(COORDINATORS["qp"], scenario.chair)
                if arm == "qp"
                else PassThroughCoordinator(scenario.chair)
            )
            sim = Simulator(
                World(scenario.grid, [*circles, *(crowd.obstacles if crowd else ())]),
                coordinator,
                scenario.start,
                scenario.navigation(),
                _user(user, scenario.goal),
                scenario.chair,
                dt=scenario.tick,
                duration=min(scenario.duration, 40.0),
                stall_time=10.0,
                people=crowd,
            )
            m = sim.run(seed=seed).metrics
            key = f"{arm}/{user}"
            c = counts[key]
            c["episodes"] += 1
            c["ticks"] += int(m["ticks"])
            c["at_fault"] += int(m["collisions_at_fault"])
            c["struck"] += int(m["collisions_struck"])
            c["episodes_at_fault"] += int(m["collisions_at_fault"] > 0)
            c["episodes_struck"] += int(m["collisions_struck"] > 0)
            c["reached"] += int(bool(m["reached"]))
            if arm == "qp" and m["collisions"]:
                qp_collisions.append(
                    {
                        "scenario": name,
                        "user": user,
                        "seed": seed,
                        "time": m["time"],
                        "at_fault": m["collisions_at_fault"],
                        "person": crowd is not None,
                    }
                )
        seed += 1
    return {
        "scenarios": names,
        "budget_s": budget,
        "wall_s": time.perf_counter() - t0,
        "paired_episodes": seed,
        "counts": {k: dict(v) for k, v in sorted(counts.items())},
        "qp_collisions": qp_collisions,
    }


def _markdown(res: dict[str, Any]) -> str:
    lines = [
        "# Safety closed loop (issue 11): at-fault vs struck collisions",
        "",
        f"{res['paired_episodes']} seeded episodes, each driven by `qp` and by a pass-through "
        f"coordinator, on {', '.join(res['scenarios'])}; {res['wall_s']:.0f} s of wall time.",
        "Each episode ends at its first collision (or the goal, a stall, 40 s).",
        "",
        "| coordinator | user | episodes | ticks | at fault | struck | reached |",
        "|---|---|---:|---:|---:|---:|---:|",
    ]
    for key, c in res["counts"].items():
        arm, user = key.split("/")
        lines.append(
            f"| {arm} | {user} | {c['episodes']} | {c['ticks']} | {c['at_fault']} | "
            f"{c['struck']} | {c['reached']} |"
        )
    lines += ["", "Collisions of `qp` (scenario, user, seed, time [s], at fault):", ""]
    lines += [
        f"- {c['scenario']} {c['user']} seed {c['seed']} at {c['time']:.2f} s: "
        f"{'at fault' if c['at_fault'] else 'struck'}"
        for c in res["qp_collisions"]
    ]
    return "\n".join(lines) + "\n"


def _figure(res: dict[str, Any], path: Path) -> Path:
    fig, ax = plt.subplots(figsize=(7, 3.5), dpi=120)
    keys = list(res["counts"])
    x = np.arange(len(keys))
    fault = [res["counts"][k]["at_fault"] for k in keys]
    struck = [res["counts"][k]["struck"] for k in keys]
    ax.bar(x - 0.2, fault, 0.4, label="at fault (chair moving toward it)", color="tab:red")
    ax.bar(x + 0.2, struck, 0.4, label="struck (at rest or moving away)", color="tab:blue")
    ax.set_xticks(x, [k.replace("/", "\n") for k in keys])
    ax.set_ylabel("collisions")
    ax.set_title(f"{res['paired_episodes']} paired episodes")
    ax.legend()
    ax.grid(axis="y", alpha=0.3)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return path


def main() -> list[Path]:
    """Run and write the results and the figure."""
    p = parser(__doc__ or "")
    p.add_argument("--budget", type=float, default=480.0, help="wall time to spend [s]")
    args = p.parse_args()
    names = ["paper_room", "paper_room_user", "corridor_doorway"]
    if (maps_dir() / "willow_full_navtut").is_dir():
        names.append("willow_corridor")
    try:
        res = run(8.0 if args.quick else args.budget, names)
    except QPShareError as exc:
        raise SystemExit(str(exc)) from exc
    out_dir = args.out_dir
    results = out_dir if args.quick else ROOT / "experiments" / "results"
    out_dir.mkdir(parents=True, exist_ok=True)
    results.mkdir(parents=True, exist_ok=True)
    written = [
        results / "safety_closed_loop.json",
        results / "safety_closed_loop.md",
    ]
    written[0].write_text(json.dumps(res, indent=2))
    written[1].write_text(_markdown(res))
    written.append(_figure(res, out_dir / "safety_closed_loop.png"))
    print(_markdown(res))
    return report(written)


if __name__ == "__main__":
    main()
