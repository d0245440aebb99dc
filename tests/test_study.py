"""The study runner: seeded, paired episodes; keyed resumes; sweeps; failures kept as data."""

from __future__ import annotations

import csv
import json
from pathlib import Path
from typing import Any

import pytest

from qpshare import QPShareError
from qpshare.apps.analysis import load_results
from qpshare.apps.cli import main
from qpshare.apps.study import (
    COLUMNS,
    StudyError,
    load_study_file,
    plan_episode,
    run_study,
    sidecar_path,
    summary_path,
)

KW: dict[str, Any] = {
    "families": ["room", "corridor"],
    "episodes": 2,
    "users": ["autonomous", "consistent"],
    "coordinators": ["paper", "qp-barrier"],
    "time_limit": 12.0,
    "scheduler": "serial",
    "progress": False,
}
CLOCK = {"wall_time", "solve_time_median", "solve_time_p99"}  # this machine, not the episode


def _rows(path: Path) -> list[dict[str, str]]:
    with path.open(newline="") as f:
        return list(csv.DictReader(f))


def _key(r: dict[str, str]) -> tuple[str, ...]:
    return (r["family"], r["episode"], r["user"], r["coordinator"])


def _metrics(rows: list[dict[str, str]]) -> dict[tuple[str, ...], dict[str, str]]:
    return {_key(r): {k: v for k, v in r.items() if k not in CLOCK} for r in rows}


def test_episodes_are_seeded_and_paired() -> None:
    a, b = plan_episode("room", 3), plan_episode("room", 3)
    assert a.spec == b.spec
    assert plan_episode("room", 4).spec != a.spec
    assert plan_episode("room", 3, base_seed=1).spec != a.spec


def test_an_interrupted_study_resumes_without_repeating_or_losing(tmp_path: Path) -> None:
    full = run_study(tmp_path / "full.csv", **KW)
    reference = _rows(full)
    assert len(reference) == 2 * 2 * 2 * 2
    assert list(reference[0]) == list(COLUMNS)
    assert all(r["error"] == "" for r in reference)
    assert max(float(r["time"]) for r in reference) <= 12.0  # the time limit holds
    # interrupt: keep one complete episode, half of another, and a line cut in the middle
    cut = tmp_path / "cut.csv"
    sidecar_path(full).rename(sidecar_path(cut))
    lines = full.read_text().splitlines(keepends=True)
    by_episode: dict[tuple[str, str], list[str]] = {}
    for line, row in zip(lines[1:], reference, strict=True):
        by_episode.setdefault((row["family"], row["episode"]), []).append(line)
    episodes = list(by_episode.values())
    cut.write_text(lines[0] + "".join(episodes[0]) + "".join(episodes[1][:2]) + episodes[1][2][:25])
    run_study(cut, **KW)
    resumed = _rows(cut)
    assert len(resumed) == len(reference)
    assert len({_key(r) for r in resumed}) == len(resumed)
    assert _metrics(resumed) == _metrics(reference)
    # a finished study runs nothing more
    before = cut.read_text()
    run_study(cut, **KW)
    assert cut.read_text() == before


def test_a_resume_with_other_parameters_is_refused(tmp_path: Path) -> None:
    out = run_study(tmp_path / "s.csv", **{**KW, "episodes": 1, "families": ["room"]})
    before = out.read_text()
    with pytest.raises(StudyError, match=r"seed 5 \(the file has 0\)"):
        run_study(out, **{**KW, "episodes": 1, "families": ["room"], "seed": 5})
    with pytest.raises(StudyError, match=r"families \[room, corridor\] \(the file has \[room\]\)"):
        run_study(out, **{**KW, "episodes": 1})
    with pytest.raises(StudyError, match="time_limit none"):
        run_study(out, **{**KW, "episodes": 1, "families": ["room"], "time_limit": None})
    assert out.read_text() == before
    # the command line: one line on stderr, exit 2, and the file untouched
    argv = ["study", "--out", str(out), "--families", "room", "--episodes", "1", "--seed", "5"]
    argv += ["--users", "autonomous", "consistent", "--coordinators", "paper", "qp-barrier"]
    argv += ["--time-limit", "12", "--scheduler", "serial", "--quiet"]
    assert main(argv) == 2
    assert out.read_text() == before
    # more episodes continue the study (episodes are seeded by index); --force-new starts over
    run_study(out, **{**KW, "episodes": 2, "families": ["room"]})
    assert len(_rows(out)) == 2 * 4
    assert json.loads(sidecar_path(out).read_text())["study"]["episodes"] == 2
    grown = out.read_text()
    run_study(out, **{**KW, "episodes": 1, "families": ["room"]})  # fewer: nothing run or lost
    assert out.read_text() == grown
    assert json.loads(sidecar_path(out).read_text())["study"]["episodes"] == 2
    run_study(out, **{**KW, "episodes": 1, "families": ["room"], "seed": 5, "force_new": True})
    rows = _rows(out)
    assert len(rows) == 4
    assert {r["seed"] for r in rows} == {str(plan_episode("room", 0, base_seed=5).seed)}


def test_a_csv_without_its_parameters_is_not_resumed(tmp_path: Path) -> None:
    out = tmp_path / "old.csv"
    out.write_text(",".join(COLUMNS) + "\n")
    out.write_text(out.read_text() + ",".join(["x"] * len(COLUMNS)) + "\n")
    with pytest.raises(StudyError, match="no record of its parameters"):
        run_study(out, **KW)


@pytest.mark.parametrize(
    ("option", "value", "message"),
    [
        ("workers", 0, "--workers must be at least 1, not 0"),
        ("workers", -3, "--workers must be at least 1, not -3"),
        ("episodes", 0, "episodes must be a whole number of at least 1, not 0"),
        ("scheduler", "", "--scheduler: expected"),
        ("time_limit", -1.0, "time_limit must be a positive number"),
        ("grid", {"delta": []}, "grid: delta expects a non-empty list"),
        ("grid", {"speed": [1.0]}, "grid: unknown parameter 'speed'"),
        ("grid", {"delta": [-0.5]}, "grid: delta = -0.5 is invalid for paper"),
    ],
)
def test_invalid_options_are_refused(tmp_path: Path, option: str, value: Any, message: str) -> None:
    with pytest.raises(StudyError, match=message):
        run_study(tmp_path / "x.csv", **{**KW, option: value})
    assert not (tmp_path / "x.csv").exists()


@pytest.mark.parametrize("argv", [["--workers", "0"], ["--workers", "-3"], ["--episodes", "0"]])
def test_invalid_counts_are_refused_by_the_command_line(
    argv: list[str], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    with pytest.raises(SystemExit) as exc:
        main(["study", "--out", str(tmp_path / "x.csv"), *argv])
    assert exc.value.code == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1
    assert f"argument {argv[0]}: must be at least 1" in err
    assert not (tmp_path / "x.csv").exists()


def test_bad_names_are_rejected(tmp_path: Path) -> None:
    with pytest.raises(QPShareError, match="unknown name 'magic'"):
        run_study(tmp_path / "x.csv", **{**KW, "coordinators": ["magic"]})
    with pytest.raises(QPShareError, match="unknown name 'telepathic'"):
        run_study(tmp_path / "x.csv", **{**KW, "users": ["telepathic"]})


def test_a_sweep_file_runs_every_combination_once(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    sweep = tmp_path / "sweep.yaml"
    sweep.write_text(
        "out: sweep.csv\nfamilies: [room]\nepisodes: 1\nusers: [autonomous]\n"
        "coordinators: [paper, qp-barrier]\ntime_limit: 8\nscheduler: serial\n"
        "grid:\n  delta: [0.3, 0.8]\n  barrier_gain: [0.5, 4]\n"
    )
    assert main(["study", "--file", str(sweep), "--quiet", "--parquet"]) == 0
    out = tmp_path / "sweep.csv"
    rows = _rows(out)
    assert list(rows[0])[4:6] == ["delta", "barrier_gain"]
    # the paper coordinator has no barrier: it runs once per delta, not once per combination
    runs = sorted((r["coordinator"], r["delta"], r["barrier_gain"]) for r in rows)
    assert runs == [
        ("paper", "0.3", ""),
        ("paper", "0.8", ""),
        ("qp-barrier", "0.3", "0.5"),
        ("qp-barrier", "0.3", "4.0"),
        ("qp-barrier", "0.8", "0.5"),
        ("qp-barrier", "0.8", "4.0"),
    ]
    # the parameters change what happens (a larger delta keeps the chair further away)
    by = {(r["coordinator"], r["delta"], r["barrier_gain"]): r for r in rows}
    assert by["paper", "0.3", ""]["path_length"] != by["paper", "0.8", ""]["path_length"]
    printed = capsys.readouterr().out
    assert "| coordinator | delta | barrier_gain | runs | success |" in printed
    assert "| paper | 0.3 | – | 1 |" in printed
    assert summary_path(out).read_text().endswith(printed.split("wrote")[0])
    # a rerun with a grid the file was not run with is refused
    sweep.write_text(sweep.read_text().replace("[0.5, 4]", "[0.5, 1.5]"))
    assert main(["study", "--file", str(sweep), "--quiet"]) == 2
    pytest.importorskip("pyarrow")
    table = load_results(out.with_suffix(".parquet"))
    assert len(table) == len(rows)
    assert table["barrier_gain"].isna().sum() == 2


def test_a_bad_study_file_names_its_problem(tmp_path: Path) -> None:
    f = tmp_path / "s.yaml"
    f.write_text("episodes: 2\nworkrs: 2\n")
    with pytest.raises(StudyError, match="unknown option 'workrs'"):
        load_study_file(f)
    f.write_text("grid: {delta: [0.3, fast]}\n")
    with pytest.raises(StudyError, match="delta has a value that is not a number"):
        load_study_file(f)
    with pytest.raises(StudyError, match="cannot read"):
        load_study_file(tmp_path / "missing.yaml")


def test_an_episode_that_raises_is_recorded_and_the_study_goes_on(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from qpshare.sim.simulator import Simulator

    real = Simulator.run
    calls = {"n": 0}

    def flaky(self: Simulator, seed: int | None = None) -> Any:
        calls["n"] += 1
        if calls["n"] == 3:
            raise RuntimeError("the wheel fell off")
        return real(self, seed)

    monkeypatch.setattr(Simulator, "run", flaky)
    out = run_study(tmp_path / "s.csv", **KW)
    rows = _rows(out)
    assert len(rows) == 16
    failed = [r for r in rows if r["error"]]
    assert len(failed) == 1
    assert failed[0]["error"].startswith("RuntimeError: the wheel fell off")
    assert failed[0]["reached"] == ""
    df = load_results(out)
    assert int(df["failed"].sum()) == 1
    assert sum(line.endswith("| 1 |") for line in summary_path(out).read_text().splitlines()) == 1
    # a failed run is data: a resume does not run it again
    before = out.read_text()
    run_study(out, **KW)
    assert out.read_text() == before
