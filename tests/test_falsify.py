"""``python -m evaluate.falsify``: the search space, the score, and a tiny CEM run whose cases replay."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest

from evaluate.agents import build_agent
from evaluate.falsify import main, overrides_for, search_space
from highway_lc_hrl.envs import default_config, scenario_config
from highway_lc_hrl.envs.config import merge_config


def _config(name: str) -> dict:
    config = default_config()
    merge_config(config, scenario_config(name))
    return config


def test_search_space_covers_the_scenario_events() -> None:
    names = {d.name for d in search_space(_config("mixed"))}
    assert {"cut_in.time_range", "cut_in_front.distance_range", "execution_brake.deceleration"} <= names
    assert "initial_condition.leader_speed" not in names  # the stalled car has no speed to search
    assert "cut_in.time_range" not in {d.name for d in search_space(_config("nominal"))}


def test_overrides_collapse_ranges_and_keep_the_gap_feasible() -> None:
    config = _config("cut-in")
    dims = search_space(config)
    low = overrides_for(dims, np.zeros(len(dims)), config)
    assert low["cut_in"]["time_range"] == [1.0, 1.0]
    ic = low["initial_condition"]
    assert ic["gap_length"] >= 40.0 and ic["ego_speed"] == pytest.approx(config["initial_speed_range"][0])
    # slowest leader, fastest follower: the gap is raised to the follower's braking distance
    unit = np.zeros(len(dims))
    unit[[d.name for d in dims].index("initial_condition.target_follower_speed")] = 1.0
    ic = overrides_for(dims, unit, config)["initial_condition"]
    v_f, v_l = ic["target_follower_speed"], ic["target_leader_speed"]
    assert ic["gap_length"] == pytest.approx(5.0 + 5.0 + (v_f - v_l) ** 2 / (2 * 4.0))


@pytest.mark.slow
def test_tiny_search_writes_replayable_cases(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "fz"
    (out / "cases").mkdir(parents=True)
    (out / "cases" / "case-09999.json").write_text("{}")  # a case of an earlier run in the same place
    summary = main(
        [
            "--agent",
            "flat-dqn",
            "--scenario",
            "cut-in",
            "--budget",
            "8",
            "--batch",
            "4",
            "--out",
            str(out),
            "--quiet",
        ]
    )
    rows = list(csv.DictReader((out / "evaluations.csv").open()))
    assert len(rows) == summary["evaluations"] == 8 and len(summary["batches"]) == 2
    assert summary["collisions"] == sum(r["collision"] == "True" for r in rows)
    assert summary["collisions"] >= 1  # flat-dqn collides in cut-ins (41 % in the report)
    assert summary["cases_reproduced"] == len(summary["cases"]) == summary["collisions"]
    # the directory holds this run's cases only, the earlier run's replaced
    assert sorted(p.name for p in (out / "cases").iterdir()) == sorted(
        Path(c["file"]).name for c in summary["cases"]
    )
    case = json.loads((out / summary["cases"][0]["file"]).read_text())
    assert main(["--replay", str(out / summary["cases"][0]["file"])])["reproduced"]
    assert case["agent"] == "flat-dqn" and case["scenario"] == "cut-in"
    assert "collisions" in capsys.readouterr().out


def test_bad_arguments_exit_2(capsys: pytest.CaptureFixture[str]) -> None:
    for argv in (
        ["--agent", "hrl", "--budget", "0"],
        ["--scenario", "cut-in"],
        ["--agent", "hrl", "--elite-fraction", "0.9"],
    ):
        with pytest.raises(SystemExit) as exc:
            main(argv)
        assert exc.value.code == 2
    assert "error" in capsys.readouterr().err
    assert build_agent("gap-acceptance", None).name == "gap-acceptance"
