"""Closed loop of the safety layer (issue 11): at-fault and struck collisions, qp vs pass-through.

Seeded episodes on the built-in scenarios (one of them on the shared Willow Garage map): the
scenario's start and goal, two to five unmodelled circles on the straight line between them, and
a person crossing it by the social force (30 % of them inattentive: they walk into the chair).
Careless, noisy and tremor users (the last two wrap a careless one) drive each episode through
the default ``qp`` coordinator (``qp+map``: the mapping layer, replanning and the tracker of
moving returns, wired as :meth:`~qpshare.sim.scenarios.Scenario.simulator` wires them); every
``--passthrough-every``-th seed also through a pass-through coordinator that filters nothing, so
the figure means something, and every ``--untracked-every``-th through ``qp`` without the
tracker.  The person's walk is kept clear of the walls and circles (the people avoid walls but
could start outside the map and walk through a wall block, which is where the at-fault
collisions of the first run came from: a person stepping out of a wall beside the chair).

Episodes run in chunks on a process pool; each finished episode is appended to a JSON-lines
file, so an interrupted run resumes where it stopped (``--fresh`` starts again).  The summary goes
to ``experiments/results/safety_closed_loop.{json,md}``.

    python experiments/safety_closed_loop.py --episodes 15000 --workers 2
"""

from __future__ import annotations

import json
import math
import time
from collections import defaultdict
from collections.abc import Iterable, Iterator
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from dataclasses import replace
from multiprocessing import get_context
from pathlib import Path
from typing import Any

import matplotlib
from numpy.typing import NDArray

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from _common import ROOT, maps_dir, parser, report

from qpshare.apps.plotting import save_figure
from qpshare.control.chair import ChairState
from qpshare.control.coordinators_passthrough import PassThroughCoordinator
from qpshare.errors import QPShareError
from qpshare.sim.people import Person
from qpshare.sim.scenarios import Scenario, load_scenario
from qpshare.sim.simulator import Simulator
from qpshare.sim.users import Careless, Noisy, Tremor, User
from qpshare.sim.world import Circle, World

USERS = ("careless", "noisy", "tremor")
ARMS = ("qp", "qp-untracked", "passthrough")
INATTENTIVE = 0.3
DURATION = 40.0
PERSON_CLEARANCE = 0.3
"""A person's radius (0.25 m) and 5 cm: the free room a crossing keeps from walls and circles."""
STEP = 0.05
MIN_CROSSING = 1.0

_SCENARIOS: dict[str, Scenario] = {}
_FREE: dict[str, World] = {}
"""Per scenario, its grid as a world without obstacles: its distance field is built once."""


def _user(kind: str, goal: tuple[float, float]) -> User:
    base = Careless(target=goal)
    if kind == "noisy":
        return Noisy(base, std=0.3)
    if kind == "tremor":
        return Tremor(base)
    return base


def _scenario(name: str) -> Scenario:
    """The scenario, loaded once per process (its navigation function with it)."""
    if name not in _SCENARIOS:
        scenario = load_scenario(name)
        scenario.navigation()
        _SCENARIOS[name] = scenario
    return _SCENARIOS[name]


def assignment(seed: int, names: list[str]) -> tuple[str, str]:
    """The scenario and the user of a seed (they cycle, so every chunk mixes them)."""
    return names[seed % len(names)], USERS[(seed // len(names)) % len(USERS)]


def _free(scenario: Scenario) -> World:
    """The scenario's grid as a world without obstacles, built once per process."""
    world = _FREE.get(scenario.name)
    if world is None or world.grid is not scenario.grid:
        world = _FREE[scenario.name] = World(scenario.grid)
    return world


def _distance(free: World, circles: NDArray[np.float64], p: NDArray[np.float64]) -> float:
    """:meth:`World.distance` at t = 0 of ``free``'s grid with these circles (k, 3) [m].

    The same arithmetic, on the grid's distance field that ``free`` has built once, instead of
    a new world (and its distance transform) for every episode.
    """
    d = free.distance(p, 0.0)
    if len(circles):
        gap = np.hypot(*(circles[:, :2] - p).T) - circles[:, 2]
        d = min(d, max(0.0, float(gap.min())))
    return float(d)


def _free_reach(
    world: World,
    start: NDArray[np.float64],
    direction: NDArray[np.float64],
    longest: float,
    free: World | None = None,
) -> float:
    """How far from ``start`` along ``direction`` a person can walk in the world [m].

    Every point on the way, in steps of 5 cm, lies inside the map with :data:`PERSON_CLEARANCE`
    to the walls and the circles: the people avoid the walls but not the circles, and a person
    who walked through either would step out of it next to the chair unseen.  ``free``, the
    same grid without obstacles, lends its distance field when ``world`` holds only circles.
    """
    grid = world.grid
    snap = world.snapshot(0.0)
    fast = free is not None and free.grid is grid and not len(snap.segments)
    reach = 0.0
    for s in np.arange(STEP, longest + 1e-9, STEP):
        p = start + s * direction
        inside = bool(grid.contains(grid.world_to_cell(p.reshape(1, 2)))[0])
        if not inside:
            break
        gap = _distance(free, snap.circles, p) if fast and free else world.distance(p, 0.0)
        if gap <= PERSON_CLEARANCE:
            break
        reach = float(s)
    return reach


def draw(scenario: Scenario, seed: int) -> tuple[list[Circle], Person | None]:
    """Circles on the line from start to goal and a person crossing it, drawn from the seed.

    The person crosses the line at a random point, from up to 2–4 m on one side to as far on
    the other, each side cut short where the walk would meet a wall or a circle; no person when
    less than :data:`MIN_CROSSING` remains.
    """
    rng = np.random.default_rng(seed)
    free = _free(scenario)
    q0 = ChairState(*scenario.start).q(scenario.chair.d)
    assert scenario.goal is not None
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
    normal = np.array([-along[1], along[0]])
    side = float(rng.uniform(2.0, 4.0))
    speed = float(rng.uniform(0.8, 1.3))
    start_time = float(rng.uniform(0.0, 8.0))
    world = World(scenario.grid, [*scenario.obstacles, *circles])
    if world.snapshot(0.0).segments.size:
        gap = world.distance(mid, 0.0)
    else:
        gap = _distance(free, world.snapshot(0.0).circles, mid)
    if gap <= PERSON_CLEARANCE:
        return circles, None
    plus = _free_reach(world, mid, normal, side, free)
    minus = _free_reach(world, mid, -normal, side, free)
    if plus + minus < MIN_CROSSING:
        return circles, None
    a, b = mid + plus * normal, mid - minus * normal
    person = Person(
        (float(a[0]), float(a[1])),
        ((float(b[0]), float(b[1])),),
        speed=speed,
        start_time=start_time,
    )
    return circles, person


def simulator(name: str, user: str, seed: int, arm: str) -> tuple[Simulator, bool]:
    """The simulator of one episode, and whether it has a person in it."""
    base = _scenario(name)
    assert base.goal is not None
    circles, person = draw(base, seed)
    scenario = replace(
        base,
        obstacles=[*base.obstacles, *circles],
        people=(person,) if person is not None else (),
        inattentive=INATTENTIVE,
        duration=min(base.duration, DURATION),
        stall_time=10.0,
    )
    scenario._nav = base._nav  # replace() drops the cached navigation function
    sim = scenario.simulator()
    sim.user = _user(user, base.goal)
    if arm == "passthrough":
        sim.coordinator = PassThroughCoordinator(scenario.chair)
        sim.planner = None
    elif arm == "qp-untracked":
        sim.tracker = None
    return sim, person is not None


def episode(name: str, user: str, seed: int, arm: str) -> dict[str, Any]:
    """Run one episode and keep what the summary needs (its wall and CPU time [s] too)."""
    t0, c0 = time.perf_counter(), time.process_time()
    sim, has_person = simulator(name, user, seed, arm)
    m = sim.run(seed=seed).metrics
    return {
        "scenario": name,
        "user": user,
        "seed": seed,
        "arm": arm,
        "ticks": int(m["ticks"]),
        "time": float(m["time"]),
        "reason": m["reason"],
        "reached": bool(m["reached"]),
        "at_fault": int(m["collisions_at_fault"]),
        "struck": int(m["collisions_struck"]),
        "person": has_person,
        "wall_s": time.perf_counter() - t0,
        "cpu_s": time.process_time() - c0,
    }


def _chunk(tasks: list[tuple[str, str, int, str]]) -> list[dict[str, Any]]:
    return [episode(*t) for t in tasks]


def tasks(
    names: list[str],
    episodes: int,
    strides: dict[str, int],
    done: set[tuple[int, str]],
    first: int = 0,
    only: frozenset[str] = frozenset(),
) -> list[tuple[str, str, int, str]]:
    """Every (scenario, user, seed, arm) still to run, seeds ``first`` .. ``first + episodes − 1``.

    ``strides`` gives each arm's seed stride (``qp`` runs every seed; 0 leaves an arm out);
    ``only``, when not empty, keeps the seeds of those scenarios (their assignment unchanged).
    """
    out = []
    for seed in range(first, first + episodes):
        name, user = assignment(seed, names)
        if only and name not in only:
            continue
        for arm in ARMS:
            stride = strides.get(arm, 1)
            if stride <= 0 or seed % stride:
                continue
            if (seed, arm) not in done:
                out.append((name, user, seed, arm))
    return out


def _chunks(items: list[Any], size: int) -> Iterator[list[Any]]:
    for i in range(0, len(items), size):
        yield items[i : i + size]


def read_records(path: Path) -> list[dict[str, Any]]:
    """The episodes of an earlier run (a torn last line from a kill is skipped)."""
    if not path.is_file():
        return []
    out = []
    for line in path.read_text().splitlines():
        try:
            out.append(json.loads(line))
        except json.JSONDecodeError:
            continue
    return out


def run(
    names: list[str],
    episodes: int,
    strides: dict[str, int],
    workers: int,
    budget: float,
    store: Path,
    chunk: int = 4,
    first: int = 0,
    only: frozenset[str] = frozenset(),
) -> tuple[list[dict[str, Any]], float]:
    """Run what is not yet in ``store`` until done or ``budget`` seconds of wall time are spent.

    Returns:
        Every record in the store (earlier and new) and the wall time spent now [s].
    """
    records = read_records(store)
    done = {(int(r["seed"]), str(r["arm"])) for r in records}
    todo = tasks(names, episodes, strides, done, first, only)
    t0 = time.perf_counter()
    store.parent.mkdir(parents=True, exist_ok=True)
    with store.open("a") as out:

        def keep(batch: Iterable[dict[str, Any]]) -> None:
            for r in batch:
                records.append(r)
                out.write(json.dumps(r) + "\n")
            out.flush()

        if workers <= 1:
            for part in _chunks(todo, chunk):
                if time.perf_counter() - t0 > budget:
                    break
                keep(_chunk(part))
        else:
            parts = _chunks(todo, chunk)
            # spawn, not fork: the compiled kernels may have started OpenMP threads in this
            # process (--verify runs episodes here), and a forked OpenMP runtime aborts
            with ProcessPoolExecutor(workers, mp_context=get_context("spawn")) as pool:
                pending: set[Future[list[dict[str, Any]]]] = set()
                while True:
                    while len(pending) < 2 * workers and time.perf_counter() - t0 < budget:
                        batch = next(parts, None)
                        if batch is None:
                            break
                        pending.add(pool.submit(_chunk, batch))
                    if not pending:
                        break
                    finished, pending = wait(pending, return_when=FIRST_COMPLETED)
                    for f in finished:
                        keep(f.result())
                    n = len(records)
                    print(f"\r{n} episodes, {time.perf_counter() - t0:.0f} s", end="", flush=True)
            print()
    return records, time.perf_counter() - t0


def verify(records: list[dict[str, Any]], count: int) -> int:
    """Run the first ``count`` stored episodes of each arm again and compare every field.

    A store written by one version of the code and resumed by another is only one experiment if
    the two give the same episodes: this checks it (the wall time excepted).

    Returns:
        How many episodes were run again.

    Raises:
        SystemExit: An episode came out differently.
    """
    again = 0
    for arm in ARMS:
        for r in [r for r in records if r["arm"] == arm][:count]:
            now = episode(r["scenario"], r["user"], int(r["seed"]), arm)
            differ = [k for k in r if k not in ("wall_s", "cpu_s") and now[k] != r[k]]
            if differ:
                raise SystemExit(f"seed {r['seed']} {arm}: {differ} differ: {r} vs {now}")
            again += 1
    return again


def summarise(
    records: list[dict[str, Any]],
    names: list[str],
    strides: dict[str, int],
    wall: float,
    new: int = 0,
    workers: int = 1,
) -> dict[str, Any]:
    """Counts per arm and user, every collision of ``qp``, and what this run cost.

    ``wall`` is the wall time of this invocation [s] and ``new`` how many episodes it ran (the
    others came from the store); ``episode_wall_s_total`` adds up each stored episode's own
    time, from building its simulator to its end, over every run that wrote the store, and
    ``episode_cpu_s_total`` their CPU time (what a quiet machine needs: on a shared one the wall
    time of an episode includes the other processes' turns).
    """
    counts: dict[str, dict[str, int]] = defaultdict(lambda: defaultdict(int))
    for r in sorted(records, key=lambda r: (r["seed"], r["arm"])):
        c = counts[f"{r['arm']}/{r['user']}"]
        c["episodes"] += 1
        c["ticks"] += r["ticks"]
        c["at_fault"] += r["at_fault"]
        c["struck"] += r["struck"]
        c["episodes_at_fault"] += int(r["at_fault"] > 0)
        c["episodes_struck"] += int(r["struck"] > 0)
        c["reached"] += int(r["reached"])
        c["with_person"] += int(r["person"])
    by_arm = {arm: [r for r in records if r["arm"] == arm] for arm in ARMS}
    return {
        "scenarios": names,
        "strides": strides,
        "this_run": {
            "episodes": new,
            "wall_s": wall,
            "workers": workers,
            "episodes_per_s": new / wall if wall > 0.0 else math.nan,
        },
        "episode_wall_s_total": sum(float(r["wall_s"]) for r in records),
        "episode_cpu_s_total": sum(float(r.get("cpu_s", math.nan)) for r in records),
        "episodes": {arm: len(rs) for arm, rs in by_arm.items()},
        "at_fault_episodes": {
            arm: sum(r["at_fault"] > 0 for r in rs) for arm, rs in by_arm.items()
        },
        "struck_episodes": {arm: sum(r["struck"] > 0 for r in rs) for arm, rs in by_arm.items()},
        "reached": {arm: sum(r["reached"] for r in rs) for arm, rs in by_arm.items()},
        "ticks": sum(r["ticks"] for r in records),
        "counts": {k: dict(v) for k, v in sorted(counts.items())},
        "collisions": {
            arm: sorted(
                (
                    {k: r[k] for k in ("scenario", "user", "seed", "time", "at_fault", "person")}
                    for r in by_arm[arm]
                    if r["at_fault"] or r["struck"]
                ),
                key=lambda r: r["seed"],
            )
            for arm in ("qp", "qp-untracked")
        },
    }


def markdown(res: dict[str, Any]) -> str:
    """The summary as a Markdown page."""
    n, fault, strides = res["episodes"], res["at_fault_episodes"], res["strides"]
    run = res["this_run"]
    lines = [
        "# Safety closed loop (issue 11): at-fault vs struck collisions",
        "",
        f"{n['qp']} seeded episodes through `qp` (qp+map: the mapping layer, replanning and the "
        f"tracker of moving returns) on {', '.join(res['scenarios'])}; every "
        f"{strides['passthrough']}th seed also through a pass-through coordinator "
        f"({n['passthrough']} episodes) and every {strides['qp-untracked']}th through `qp` "
        f"without the tracker ({n['qp-untracked']}).  Careless, noisy and tremor users; a "
        "person crossing (30 % inattentive) where the map leaves room for a crossing.  Each "
        "episode ends at its first collision (or the goal, a 10 s stall, 40 s).",
        "",
        f"- `qp`: **{fault['qp']}** of {n['qp']} episodes with an at-fault collision "
        f"({res['struck_episodes']['qp']} struck, {res['reached']['qp']} reached the goal).",
        f"- pass-through: K = **{fault['passthrough']}** of {n['passthrough']} episodes with an "
        "at-fault collision.",
        f"- `qp` without the tracker: {fault['qp-untracked']} of {n['qp-untracked']}.",
        f"- This run: {run['episodes']} episodes in {run['wall_s']:.0f} s of wall time on "
        f"{run['workers']} worker(s) ({run['episodes_per_s']:.2f} episodes/s); all stored "
        f"episodes took {res['episode_wall_s_total']:.0f} worker-seconds "
        f"({res['episode_cpu_s_total']:.0f} s of CPU).",
        "",
        "| coordinator | user | episodes | with a person | ticks | at fault | struck | reached |",
        "|---|---|---:|---:|---:|---:|---:|---:|",
    ]
    for key, c in res["counts"].items():
        arm, user = key.split("/")
        lines.append(
            f"| {arm} | {user} | {c['episodes']} | {c['with_person']} | {c['ticks']} | "
            f"{c['at_fault']} | {c['struck']} | {c['reached']} |"
        )
    for arm in ("qp", "qp-untracked"):
        lines += ["", f"Collisions of `{arm}` (scenario, user, seed, time [s], whose):", ""]
        lines += [
            f"- {c['scenario']} {c['user']} seed {c['seed']} at {c['time']:.2f} s: "
            f"{'at fault' if c['at_fault'] else 'struck'}"
            for c in res["collisions"][arm]
        ]
    return "\n".join(lines) + "\n"


def _figure(res: dict[str, Any], path: Path) -> Path:
    fig, ax = plt.subplots(figsize=(7, 3.5), dpi=120)
    keys = list(res["counts"])
    x = np.arange(len(keys))
    fault = [res["counts"][k]["episodes_at_fault"] for k in keys]
    struck = [res["counts"][k]["episodes_struck"] for k in keys]
    ax.bar(x - 0.2, fault, 0.4, label="at fault (chair moving toward it)", color="tab:red")
    ax.bar(x + 0.2, struck, 0.4, label="struck (at rest or moving away)", color="tab:blue")
    ax.set_xticks(x, [k.replace("/", "\n") for k in keys])
    ax.set_ylabel("episodes")
    ax.set_yscale("symlog")
    n = res["episodes"]
    ax.set_title(f"{n['qp']} qp, {n['passthrough']} pass-through episodes")
    ax.legend()
    ax.grid(axis="y", alpha=0.3)
    fig.tight_layout()
    return save_figure(fig, path, dpi=120)


def main() -> list[Path]:
    """Run and write the results and the figure."""
    p = parser(__doc__ or "")
    p.add_argument("--episodes", type=int, default=15000, help="qp episodes (seeds 0..N-1)")
    p.add_argument("--first-seed", type=int, default=0, help="first seed (seeds F..F+N-1)")
    p.add_argument("--only", nargs="*", default=[], help="run only the seeds of these scenarios")
    p.add_argument("--passthrough-every", type=int, default=5, help="pass-through seed stride")
    p.add_argument(
        "--untracked-every", type=int, default=7, help="seed stride of qp without the tracker"
    )
    p.add_argument("--workers", type=int, default=2, help="processes")
    p.add_argument("--budget", type=float, default=float("inf"), help="wall time to spend [s]")
    p.add_argument(
        "--store", type=Path, default=None, help="JSON-lines store of the episodes (default out/)"
    )
    p.add_argument("--fresh", action="store_true", help="forget the episodes of an earlier run")
    p.add_argument(
        "--verify",
        type=int,
        default=0,
        help="first run again this many stored episodes of each arm and stop if any differs",
    )
    args = p.parse_args()
    names = ["paper_room", "paper_room_user", "corridor_doorway"]
    if (maps_dir() / "willow_full_navtut").is_dir():
        names.append("willow_corridor")
    out_dir = args.out_dir
    results = out_dir if args.quick else ROOT / "experiments" / "results"
    out_dir.mkdir(parents=True, exist_ok=True)
    results.mkdir(parents=True, exist_ok=True)
    store = args.store or (out_dir if args.quick else ROOT / "out") / "safety_closed_loop.jsonl"
    if args.fresh or args.quick:
        store.unlink(missing_ok=True)
    if args.verify:
        print(f"{verify(read_records(store), args.verify)} stored episodes came out the same")
    episodes, workers = (8, 1) if args.quick else (args.episodes, args.workers)
    strides = {"qp": 1, "passthrough": args.passthrough_every, "qp-untracked": args.untracked_every}
    try:
        before = len(read_records(store))
        records, wall = run(
            names,
            episodes,
            strides,
            workers,
            args.budget,
            store,
            first=args.first_seed,
            only=frozenset(args.only),
        )
    except QPShareError as exc:
        raise SystemExit(str(exc)) from exc
    res = summarise(records, names, strides, wall, len(records) - before, workers)
    written = [results / "safety_closed_loop.json", results / "safety_closed_loop.md"]
    written[0].write_text(json.dumps(res, indent=2))
    written[1].write_text(markdown(res))
    written.append(_figure(res, out_dir / "safety_closed_loop.png"))
    print(markdown(res))
    return report(written)


if __name__ == "__main__":
    main()
