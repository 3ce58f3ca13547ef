"""The hierarchy: macro-step discounts, the SMDP buffer, the composed agent and its bundle."""

from __future__ import annotations

import copy
import json
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import torch as th
from stable_baselines3 import DQN
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.utils import set_random_seed

import highway_lc_hrl  # noqa: F401
from highway_lc_hrl import QuadraticQ
from highway_lc_hrl.hierarchy import (
    HierarchicalAgent,
    LaneChangeDecisionEnv,
    LongitudinalModule,
    MacroStepWrapper,
)
from highway_lc_hrl.hierarchy.agent import BundleError
from highway_lc_hrl.hierarchy.smdp_buffer import SMDPReplayBuffer

CONFIG = {"decision_period": 4, "gamma": 0.9, "duration": 6.0}


def _smdp_dqn(env: LaneChangeDecisionEnv) -> DQN:
    """A small DQN on the SMDP buffer (gamma 0.9, as CONFIG), learning after 20 decisions."""
    return DQN(
        "MlpPolicy",
        env,
        gamma=0.9,
        replay_buffer_class=SMDPReplayBuffer,
        replay_buffer_kwargs={"gamma": 0.9},
        learning_starts=20,
        buffer_size=200,
        seed=3,
        policy_kwargs={"net_arch": [16, 16]},
    )


@pytest.fixture(scope="module")
def models() -> tuple[DQN, QuadraticQ, QuadraticQ]:
    th.set_num_threads(1)
    cf = QuadraticQ("MlpPolicy", gym.make("highway_lc_hrl:car-following-v0"), learning_starts=50, seed=1)
    cf.learn(80)
    ga = QuadraticQ("MlpPolicy", gym.make("highway_lc_hrl:gap-adjustment-v0"), learning_starts=50, seed=2)
    ga.learn(80)
    dqn = _smdp_dqn(LaneChangeDecisionEnv(config=CONFIG))
    dqn.learn(40)
    return dqn, cf, ga


def test_buffer_stores_gamma_to_the_k(models: tuple) -> None:
    """Each stored discount is gamma^k with k the macro step's true length (cut short at the time limit)."""
    env = LaneChangeDecisionEnv(config={**CONFIG, "duration": 5.8})
    buffer = SMDPReplayBuffer(100, env.observation_space, env.action_space, gamma=0.9)
    obs, _ = env.reset(seed=0)
    lengths = []
    for _ in range(20):
        next_obs, reward, terminated, truncated, info = env.step(0)
        lengths.append(info["macro_steps"])
        buffer.add(
            obs[None], next_obs[None], np.array([[0]]), np.array([reward]), np.array([terminated]), [info]
        )
        obs = next_obs
        if terminated or truncated:
            obs, _ = env.reset(seed=1)
    assert 4 in lengths and any(k < 4 for k in lengths), lengths  # 58 steps: 14 full macro steps and one of 2
    np.testing.assert_allclose(buffer.discounts[: len(lengths), 0], [0.9**k for k in lengths], rtol=1e-6)
    sample = buffer.sample(16)
    assert sample.discounts is not None and sample.discounts.shape == (16, 1)


class _MacroSteps(BaseCallback):
    """Records ``info["macro_steps"]`` (k) of every transition the learner collects."""

    def __init__(self) -> None:
        super().__init__()
        self.k: list[int] = []

    def _on_step(self) -> bool:
        self.k += [int(info["macro_steps"]) for info in self.locals["infos"]]
        return True


def test_dqn_trains_on_the_smdp_buffer() -> None:
    th.set_num_threads(1)
    # 58 control steps per episode: macro steps of 4 and a last one of 2 (or shorter on a crash).
    dqn = _smdp_dqn(LaneChangeDecisionEnv(config={**CONFIG, "duration": 5.8}))
    recorder = _MacroSteps()
    dqn.learn(40, callback=recorder)
    buffer: SMDPReplayBuffer = dqn.replay_buffer  # type: ignore[assignment]
    k = np.array(recorder.k)
    assert buffer.pos == len(k) == 40 and (k == 4).any() and (k < 4).any(), k
    # Every transition DQN collected is stored with gamma^k of its own macro step.
    np.testing.assert_allclose(buffer.discounts[:40, 0], 0.9**k, rtol=1e-6)

    # And DQN's TD target reads them: one gradient step on the same batch moves the weights
    # differently when the stored discounts are replaced by the one-step gamma.
    params = copy.deepcopy(dqn.policy.state_dict())
    optimizer = copy.deepcopy(dqn.policy.optimizer.state_dict())

    def one_step(discounts: np.ndarray) -> dict[str, th.Tensor]:
        buffer.discounts[:40, 0] = discounts
        set_random_seed(0)  # the same batch
        dqn.train(gradient_steps=1, batch_size=32)
        after = {name: value.clone() for name, value in dqn.policy.state_dict().items()}
        dqn.policy.load_state_dict(params)
        dqn.policy.optimizer.load_state_dict(copy.deepcopy(optimizer))  # (it keeps the tensors it gets)
        return after

    smdp, one_step_gamma, smdp_again = one_step(0.9**k), one_step(np.full(40, 0.9)), one_step(0.9**k)
    assert all(th.equal(smdp[name], smdp_again[name]) for name in smdp)  # each step starts afresh
    assert not all(th.equal(smdp[name], one_step_gamma[name]) for name in smdp)


def test_buffer_rejects_a_mismatched_gamma() -> None:
    env = LaneChangeDecisionEnv(config={**CONFIG, "gamma": 0.99})
    with pytest.raises(ValueError, match="gamma"):
        DQN(
            "MlpPolicy",
            env,
            gamma=0.9,
            replay_buffer_class=SMDPReplayBuffer,
            replay_buffer_kwargs={"gamma": 0.9},
            learning_starts=5,
            buffer_size=50,
        ).learn(10)


def test_buffer_rejects_transitions_without_macro_steps() -> None:
    env = gym.make("highway_lc_hrl:car-following-v0")
    buffer = SMDPReplayBuffer(10, env.observation_space, env.action_space)
    obs = np.zeros((1, 7), dtype=np.float32)
    with pytest.raises(ValueError, match="macro_steps"):
        buffer.add(obs, obs, np.zeros((1, 1)), np.zeros(1), np.zeros(1), [{}])


def test_macro_step_uses_the_module_the_decision_selects() -> None:
    calls: list[str] = []
    wrapper = MacroStepWrapper(
        gym.make("highway_lc_hrl:lane-change-v0", config=CONFIG),
        car_following_policy=lambda o: calls.append("cf") or -1.0,
        gap_adjustment_policy=lambda o: calls.append("ga") or 1.0,
    )
    wrapper.reset(seed=0)
    wrapper.step(0)
    assert calls == ["cf"] * 4
    calls.clear()
    _, _, _, _, info = wrapper.step(1)
    assert calls == ["ga"] * info["macro_steps"]
    with pytest.raises(ValueError, match="lane-change-v0"):
        MacroStepWrapper(gym.make("highway_lc_hrl:car-following-v0"))


def test_agent_holds_its_decision_for_a_period(models: tuple) -> None:
    dqn, cf, ga = models
    agent = HierarchicalAgent(dqn, cf, ga, env_config=CONFIG)
    queried: list[int] = []
    original = dqn.predict

    def counting_predict(obs, *args, **kwargs):  # type: ignore[no-untyped-def]
        queried.append(1)
        return original(obs, *args, **kwargs)

    dqn.predict = counting_predict  # type: ignore[method-assign]
    try:
        env = agent.make_env()
        obs, _ = env.reset(seed=0)
        agent.reset()
        for _ in range(9):
            action = agent.predict(obs)[0]
            assert env.action_space.contains(action)
            obs, *_ = env.step(action)
    finally:
        dqn.predict = original  # type: ignore[method-assign]
    assert len(queried) == 3  # steps 0, 4 and 8


def test_agent_acceleration_comes_from_the_selected_module(models: tuple) -> None:
    dqn, cf, ga = models
    agent = HierarchicalAgent(dqn, cf, ga, env_config=CONFIG)
    obs, _ = agent.make_env().reset(seed=1)
    action, _ = agent.predict(obs, state=None, episode_start=True)
    module = LongitudinalModule(ga if action["decision"] == 1 else cf)
    assert action["acceleration"][0] == pytest.approx(module(obs), abs=1e-6)
    with pytest.raises(ValueError, match="shape"):
        agent.predict(np.zeros(6, dtype=np.float32))


def test_bundle_round_trip_gives_identical_predictions(models: tuple, tmp_path: Path) -> None:
    agent = HierarchicalAgent(*models, env_config=CONFIG, metadata={"seed": 7})
    agent.save(tmp_path / "b")
    manifest = json.loads((tmp_path / "b" / "manifest.json").read_text())
    assert {"packages", "env_config", "parts", "metadata"} <= set(manifest)
    assert manifest["packages"]["stable-baselines3"]
    loaded = HierarchicalAgent.load(tmp_path / "b")
    assert loaded.metadata["seed"] == 7 and loaded.decision_period == 4
    env = agent.make_env()
    obs, _ = env.reset(seed=5)
    agent.reset()
    loaded.reset()
    for _ in range(12):
        a, b = agent.predict(obs)[0], loaded.predict(obs)[0]
        assert a["decision"] == b["decision"]
        np.testing.assert_array_equal(a["acceleration"], b["acceleration"])
        obs, _, terminated, truncated, _ = env.step(a)
        if terminated or truncated:
            break
    for p, q in zip(
        agent.decision_model.policy.parameters(), loaded.decision_model.policy.parameters(), strict=True
    ):
        assert th.equal(p, q)


@pytest.mark.parametrize(
    ("damage", "match"),
    [
        (lambda d: (d / "manifest.json").unlink(), "manifest.json is missing"),
        (lambda d: (d / "manifest.json").write_text("{not json"), "not valid JSON"),
        (lambda d: (d / "gap_adjustment.zip").unlink(), "'gap_adjustment'.*missing"),
        (lambda d: (d / "decision.zip").write_bytes(b"garbage"), "'decision'.*corrupt"),
        (
            lambda d: (d / "manifest.json").write_text(
                (d / "manifest.json").read_text().replace('"format_version": 1', '"format_version": 99')
            ),
            "format_version",
        ),
    ],
)
def test_damaged_bundle_fails_naming_the_part(models: tuple, tmp_path: Path, damage, match: str) -> None:  # type: ignore[no-untyped-def]
    HierarchicalAgent(*models, env_config=CONFIG).save(tmp_path / "b")
    damage(tmp_path / "b")
    with pytest.raises(BundleError, match=match):
        HierarchicalAgent.load(tmp_path / "b")


def test_missing_bundle_directory(tmp_path: Path) -> None:
    with pytest.raises(BundleError, match="does not exist"):
        HierarchicalAgent.load(tmp_path / "nope")


def test_agent_rejects_mismatched_models(models: tuple) -> None:
    _, cf, ga = models
    with pytest.raises(ValueError, match="Discrete"):
        HierarchicalAgent(cf, cf, ga)


def test_pretrained_agent_loads_and_acts() -> None:
    """The shipped bundle loads on CPU, carries its manifest, and drives lane-change-v0."""
    agent = HierarchicalAgent.pretrained()
    manifest = json.loads((HierarchicalAgent.pretrained_path() / "manifest.json").read_text())
    assert manifest["metadata"]["command"].startswith("python -m train.pipeline")
    env = agent.make_env()
    obs, _ = env.reset(seed=1_000_000)
    agent.reset()
    decisions = set()
    for _ in range(30):
        action, _ = agent.predict(obs)
        assert env.action_space.contains(action)
        decisions.add(int(action["decision"]))
        obs, _, terminated, truncated, _ = env.step(action)
        if terminated or truncated:
            break
    assert decisions <= {0, 1}
    env.close()


def test_pretrained_parts_are_small() -> None:
    """Each shipped part is well under 1 MB (the optimiser state is not shipped)."""
    for part in HierarchicalAgent.pretrained_path().glob("*.zip"):
        assert part.stat().st_size < 500_000, part
