"""``highway-lane-change-v0``: highway-env's highway with our ego and lane changes to both sides."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest

import highway_lc_hrl  # noqa: F401
from highway_lc_hrl.envs import rewards
from highway_lc_hrl.envs.highway import SIDE_DECISIONS, HighwayLaneChangeEnv

KEEP = 0
LEFT_BESIDE = next(d for d, sc in SIDE_DECISIONS.items() if sc == ("left", "beside"))
RIGHT_BESIDE = next(d for d, sc in SIDE_DECISIONS.items() if sc == ("right", "beside"))


def _act(decision: int, acceleration: float = 0.0) -> dict:
    return {"decision": decision, "acceleration": np.array([acceleration], dtype=np.float32)}


def test_the_initial_traffic_is_highway_fast_v0s_for_a_seed() -> None:
    ours = gym.make("highway_lc_hrl:highway-lane-change-v0")
    theirs = gym.make("highway-fast-v0")
    for seed in (0, 7):
        ours.reset(seed=seed)
        theirs.reset(seed=seed)
        a, b = ours.unwrapped.road.vehicles, theirs.unwrapped.road.vehicles
        assert len(a) == len(b) == 21
        for mine, stock in zip(a, b, strict=True):
            assert np.allclose(mine.position, stock.position) and float(mine.speed) == float(stock.speed)
            assert mine.lane_index == stock.lane_index
        assert type(a[1]).__name__ == "IDMVehicle" and a[1].enable_lane_change  # MOBIL traffic


def test_both_env_checkers_pass() -> None:
    from gymnasium.utils.env_checker import check_env
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    env = gym.make("highway_lc_hrl:highway-lane-change-v0", config={"duration": 3.0})
    check_env(env.unwrapped, skip_render_check=True)
    sb3_check_env(env.unwrapped, warn=False)
    assert env.action_space["decision"].n == 7 and env.observation_space.shape == (37,)


def _sparse(lane: int) -> gym.Env:
    # three cars far apart: the ego's neighbourhood is empty
    config = {"vehicles_count": 3, "vehicles_density": 0.02, "initial_lane_id": lane, "duration": 25.0}
    return gym.make("highway_lc_hrl:highway-lane-change-v0", config=config)


def test_lane_changes_to_both_sides_and_none_past_the_edge() -> None:
    env = _sparse(1)
    env.reset(seed=1)
    u: HighwayLaneChangeEnv = env.unwrapped

    def until(decision: int, side: str, count: int) -> None:
        for _ in range(100):
            _, _, terminated, truncated, info = env.step(_act(decision))
            assert not (terminated or truncated)
            if info["lane_changes"][side] == count:
                return
        raise AssertionError(f"no {side} lane change completed in 10 s")

    until(LEFT_BESIDE, "left", 1)
    assert int(u.vehicle.lane_index[2]) == 0 and u.side == "left"
    until(RIGHT_BESIDE, "right", 1)
    assert int(u.vehicle.lane_index[2]) == 1 and u.side == "right"
    until(RIGHT_BESIDE, "right", 2)
    assert int(u.vehicle.lane_index[2]) == 2
    # at the road's right edge a right decision keeps the lane
    for _ in range(30):
        _, _, _, _, info = env.step(_act(RIGHT_BESIDE))
    assert int(u.vehicle.lane_index[2]) == 2 and info["lane_changes"] == {"left": 1, "right": 2}
    assert u.phase == "following"


def test_the_candidate_gaps_of_a_side_without_a_lane_read_as_absent() -> None:
    env = _sparse(0)
    obs, _ = env.reset(seed=2)
    u = env.unwrapped
    features = u.observation_type.decode(obs)
    assert all(features[f"left_{c}_exists"] == 0.0 for c in ("behind", "beside", "ahead"))
    assert features["right_beside_exists"] == 1.0  # the lane to the right always has the gap beside
    assert features["right_beside_dx_front"] == pytest.approx(u.config["observation"]["perception_distance"])


def test_traffic_changes_lane_and_the_reward_is_highway_envs() -> None:
    env = gym.make("highway_lc_hrl:highway-lane-change-v0", config={"duration": 20.0})
    env.reset(seed=3)
    u = env.unwrapped
    start = {id(v): v.lane_index for v in u.road.vehicles[1:]}
    info: dict = {}
    for _ in range(200):
        _, reward, terminated, truncated, info = env.step(_act(KEEP))
        if terminated or truncated:
            break
    moved = [v for v in u.road.vehicles[1:] if v.lane_index != start[id(v)]]
    assert moved, "no MOBIL lane change in 20 s of highway-fast traffic"
    terms = info["rewards"]
    expected = rewards.highway_env_reward(
        float(u.vehicle.crashed), terms["right_lane_reward"], terms["high_speed_reward"], 1.0, u.config
    )
    assert info["highway_env_reward"] == pytest.approx(expected)
    forward = float(u.vehicle.speed) * np.cos(float(u.vehicle.heading))
    assert terms["high_speed_reward"] == pytest.approx(np.clip((forward - 20.0) / 10.0, 0.0, 1.0))
    assert reward == pytest.approx(expected + terms["comfort"])  # lane_change_reward 0 by default


@pytest.mark.parametrize(
    ("update", "message"),
    [
        ({"reward_speed_range": [30.0, 20.0]}, "reward_speed_range"),
        ({"initial_lane_id": 3}, r"initial_lane_id' must be None or a lane in \[0, 3\)"),
        ({"decision_space": "paper"}, "decision_space' must be 'gaps'"),
        ({"vehicles_density": 0.0}, "vehicles_density' must be a finite number > 0"),
        ({"traffic_lane_changes": False}, "traffic_lane_changes' must be True in highway-lane-change-v0"),
        (
            {"cut_in": {"time_range": [1.0, 2.0], "offset_range": [0.0, 1.0]}},
            "events and sampler do not apply",
        ),
    ],
)
def test_bad_config_is_a_clear_error(update: dict, message: str) -> None:
    env = gym.make("highway_lc_hrl:highway-lane-change-v0")
    before = dict(env.unwrapped.config)
    with pytest.raises(ValueError, match=message):
        env.unwrapped.configure(update)
    assert env.unwrapped.config == before


def test_the_peer_recipe_trains_on_a_tiny_budget_with_the_recipes_settings(tmp_path) -> None:
    import json
    from dataclasses import replace

    import torch as th
    from stable_baselines3 import DQN

    from train.common import TrainArgs
    from train.highway_dqn import train_highway_dqn

    early = {"highway_dqn.algo.learning_starts": 30}
    args = TrainArgs(seed=0, total_timesteps=70, out=str(tmp_path / "a"), verbose=0, overrides=early)
    a = train_highway_dqn(args)
    b = train_highway_dqn(replace(args, out=str(tmp_path / "b")))
    model_a, model_b = DQN.load(a), DQN.load(b)
    pa, pb = model_a.policy.state_dict(), model_b.policy.state_dict()
    assert all(th.equal(pa[k], pb[k]) for k in pa)  # the same seed, the same weights
    assert model_a._n_updates >= 35 and model_a.gamma == 0.8 and model_a.batch_size == 32
    assert model_a.target_update_interval == 50 and model_a.replay_buffer.buffer_size == 15000
    assert [layer.out_features for layer in model_a.q_net.q_net if hasattr(layer, "out_features")] == [
        256,
        256,
        5,
    ]
    record = json.loads((tmp_path / "a" / "run.json").read_text())
    assert record["env_id"] == "highway-fast-v0" and record["env_overrides"] == {}


def test_the_hierarchy_trains_on_the_highway_and_its_bundle_acts_there(tmp_path) -> None:
    import json

    from highway_lc_hrl.files import pretrained_path
    from highway_lc_hrl.hierarchy import HierarchicalAgent
    from highway_lc_hrl.hierarchy.bundle import BundleError
    from train.common import TrainArgs
    from train.highway import train_highway

    early = {"highway_decision.algo.learning_starts": 20}
    out = tmp_path / "models" / "seed-0"
    args = TrainArgs(seed=0, total_timesteps=40, out=str(out), verbose=0, overrides=early)
    bundle = train_highway(args, pretrained_path("hrl-v0"), "test")
    manifest = json.loads((bundle / "manifest.json").read_text())
    assert manifest["env_id"] == "highway_lc_hrl:highway-lane-change-v0"
    record = json.loads((out / "decision" / "run.json").read_text())
    assert record["env_id"] == "highway-lane-change-decision-v0" and record["env_config"] == {"gamma": 0.978}
    agent = HierarchicalAgent.load(bundle)
    assert agent.env_id == "highway_lc_hrl:highway-lane-change-v0" and agent.observation_shape == (37,)
    assert agent.decision_model.action_space.n == 7
    env = agent.make_env({"duration": 2.0})
    obs, _ = env.reset(seed=0)
    agent.reset()
    action = agent.predict(obs)[0]
    assert 0 <= action["decision"] < 7 and env.action_space.contains(action)
    # the comparison runs it on the highway, its episode measured like the others'
    from evaluate import highway

    doc = tmp_path / "results.md"
    runs = ["--agents", "hrl-highway", "--episodes", "1", "--hrl-models", str(tmp_path / "models")]
    results = highway.main([*runs, "--out", str(tmp_path / "runs"), "--doc", str(doc)])
    (episode,) = results["hrl-highway"][0]
    assert (
        episode.duration > 1.0
        and episode.mean_speed > 10.0
        and "| `hrl-highway` | 0 | 1 |" in doc.read_text()
    )
    # the shipped lane-change bundle keeps acting in lane-change-v0 (no env_id: the default)
    assert HierarchicalAgent.pretrained().env_id == "highway_lc_hrl:lane-change-v0"
    manifest["env_id"] = "highway_lc_hrl:merge-v0"
    (bundle / "manifest.json").write_text(json.dumps(manifest))
    with pytest.raises(BundleError, match="env_id 'highway_lc_hrl:merge-v0' is not an env an agent acts in"):
        HierarchicalAgent.load(bundle)


def test_the_collision_witness_agrees_with_the_executors_attribution() -> None:
    from highway_lc_hrl.safety.fault import CollisionWitness

    # the ego drives flat out into a slow leader, no guard: at fault, role leader (by the executor)
    config = {
        "safety_guard": None,
        "rss": None,
        "vehicles_count": 3,
        "initial_condition": {"ego_speed": 30.0, "leader_speed": 15.0, "leader_distance": 40.0},
    }
    env = gym.make("highway_lc_hrl:lane-change-v0", config=config)
    env.reset(seed=3)
    u = env.unwrapped
    witness = CollisionWitness(u.road, u.vehicle)
    frames = {"n": 0}

    def observe(_env: object) -> None:
        frames["n"] += 1
        witness.observe(frames["n"] / u.config["simulation_frequency"])

    u.add_frame_callback(observe)
    info: dict = {}
    for _ in range(100):
        _, _, terminated, _, info = env.step(_act(0, 5.0))
        if terminated:
            break
    assert info["crashed"] and witness.collision is not None
    assert witness.collision.at_fault == info["at_fault_collision"] is True
    assert witness.collision.kind == info["collision"]["kind"] == "front"


def test_the_highway_comparison_writes_its_section(tmp_path) -> None:
    from evaluate import highway

    doc = tmp_path / "results.md"
    doc.write_text("# Results\n")
    args = ["--agents", "idm-mobil", "--episodes", "1", "--out", str(tmp_path / "runs"), "--doc", str(doc)]
    results = highway.main(args)
    (episode,) = results["idm-mobil"][0]
    assert episode.seed == 1_000_000 and 25.0 <= episode.duration <= 30.0 and episode.distance > 400.0
    assert episode.peak_lateral_acceleration >= 0.0 and math.isfinite(episode.highway_env_return)
    text = doc.read_text()
    assert text.startswith("# Results\n") and "| `idm-mobil` | 0 | 1 |" in text
    assert (tmp_path / "runs" / "idm-mobil" / "seed-0" / "episodes.csv").is_file()
    assert "1 cells run, 0 reused" in text


def test_the_highway_comparison_reuses_its_cells_only_when_made_alike(tmp_path, monkeypatch) -> None:
    from evaluate import highway

    doc = tmp_path / "results.md"
    args = ["--agents", "idm-mobil", "--episodes", "1", "--out", str(tmp_path / "runs"), "--doc", str(doc)]
    first = highway.main(args)
    calls = []
    real = highway.run_agent

    def counting(*a: object) -> list:
        calls.append(a)
        return real(*a)  # type: ignore[arg-type]

    monkeypatch.setattr(highway, "run_agent", counting)
    again = highway.main(args)
    assert calls == [] and again == first  # the cached episodes, read back field for field
    assert "0 cells run, 1 reused" in doc.read_text()
    highway.main([*args, "--fresh"])
    assert len(calls) == 1
    highway.main([*args[:3], "2", *args[4:]])  # other episodes: run again
    assert len(calls) == 2
    cell = tmp_path / "runs" / "idm-mobil" / "seed-0" / "cell.json"
    cell.write_text(cell.read_text().replace('"format": 1', '"format": 0'))
    highway.main([*args[:3], "2", *args[4:]])  # another cache format: run again
    assert len(calls) == 3


def test_the_shipped_highway_bundle_loads_and_acts_on_the_highway() -> None:
    from highway_lc_hrl.hierarchy import HierarchicalAgent

    agent = HierarchicalAgent.pretrained("hrl-highway-v0")
    assert agent.env_id == "highway_lc_hrl:highway-lane-change-v0" and agent.metadata["seed"] == 0
    env = agent.make_env({"duration": 3.0})
    obs, _ = env.reset(seed=1_000_000)
    agent.reset()
    for _ in range(30):
        obs, _, terminated, truncated, info = env.step(agent.predict(obs)[0])
        if terminated or truncated:
            break
    assert not info["crashed"] and info["speed"] > 15.0
