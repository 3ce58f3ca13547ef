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
from highway_lc_hrl.algos.quadratic_q.policies import b_head_plan
from highway_lc_hrl.hierarchy import (
    HierarchicalAgent,
    LaneChangeDecisionEnv,
    LongitudinalModule,
    MacroStepError,
    MacroStepWrapper,
)
from highway_lc_hrl.hierarchy.agent import AgentState
from highway_lc_hrl.hierarchy.bundle import BundleError, bundle_sha256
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


class _FailsOnCall:
    """A longitudinal policy that returns ``value`` [m/s^2], except on call ``fail_on`` (1-based)."""

    def __init__(self, fail_on: int, value: float = 0.5, bad: float | None = None) -> None:
        self.fail_on, self.value, self.bad, self.calls = fail_on, value, bad, 0

    def __call__(self, obs: np.ndarray) -> float:
        self.calls += 1
        if self.calls == self.fail_on:
            if self.bad is not None:
                return self.bad
            raise RuntimeError("policy blew up")
        return self.value


def test_macro_step_failing_part_way_reports_the_partial_step_and_needs_a_reset() -> None:
    """A policy failing on its 3rd call: MacroStepError with the 2 steps taken, then no stale stepping."""
    policy = _FailsOnCall(fail_on=3)
    wrapper = MacroStepWrapper(
        gym.make("highway_lc_hrl:lane-change-v0", config=CONFIG), car_following_policy=policy
    )
    wrapper.reset(seed=0)
    with pytest.raises(MacroStepError, match="after 2 of 4 control steps") as caught:
        wrapper.step(0)
    error = caught.value
    assert isinstance(error.__cause__, RuntimeError) and "blew up" in str(error.__cause__)
    assert error.control_steps == 2 and len(error.step_rewards) == 2
    assert wrapper.base.control_steps == 2
    # The reported observation is the inner env's current one, not the one the macro step started from.
    np.testing.assert_array_equal(error.observation, wrapper.base.observation_type.observe())
    with pytest.raises(RuntimeError, match="call reset"):
        wrapper.step(0)
    assert wrapper.base.control_steps == 2  # the refused step did not advance anything
    wrapper.reset(seed=0)
    policy.fail_on = -1
    _, _, _, _, info = wrapper.step(0)
    assert info["macro_steps"] == 4 and wrapper.base.control_steps == 4


def test_macro_step_failing_on_its_first_call_changes_nothing() -> None:
    """An out-of-range output before any control step: ValueError, nothing advanced, stepping goes on."""
    policy = _FailsOnCall(fail_on=1, bad=99.0)
    wrapper = MacroStepWrapper(
        gym.make("highway_lc_hrl:lane-change-v0", config=CONFIG), car_following_policy=policy
    )
    obs, _ = wrapper.reset(seed=0)
    with pytest.raises(ValueError, match="acceleration_range"):
        wrapper.step(0)
    assert wrapper.base.control_steps == 0
    np.testing.assert_array_equal(wrapper.base.observation_type.observe(), obs)
    _, _, _, _, info = wrapper.step(0)
    assert info["macro_steps"] == 4 and wrapper.base.control_steps == 4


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
    module = LongitudinalModule(cf if action["decision"] == 0 else ga)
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


def test_bundle_checksum_covers_the_manifest_and_parts_only(models: tuple, tmp_path: Path) -> None:
    """A training run's logs beside the parts leave the checksum alone; a copy elsewhere has the
    same one; a changed manifest or part changes it."""
    import shutil

    HierarchicalAgent(*models, env_config=CONFIG).save(tmp_path / "b")
    reference = bundle_sha256(tmp_path / "b")
    (tmp_path / "b" / "logs").mkdir()
    (tmp_path / "b" / "logs" / "events.out").write_bytes(b"tensorboard")
    assert bundle_sha256(tmp_path / "b") == reference
    shutil.copytree(tmp_path / "b", tmp_path / "copy", ignore=shutil.ignore_patterns("logs"))
    assert bundle_sha256(tmp_path / "copy") == reference
    manifest = tmp_path / "copy" / "manifest.json"
    manifest.write_text(manifest.read_text().replace('"seed"', '"seed" ', 1) + "\n")
    assert bundle_sha256(tmp_path / "copy") != reference
    (tmp_path / "b" / "decision.zip").write_bytes(b"garbage")
    with pytest.raises(BundleError, match=r"'decision'.*corrupt"):
        bundle_sha256(tmp_path / "b")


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
    assert agent.env_config["decision_space"] == "gaps"  # the shipped agent chooses target gaps
    assert decisions <= {0, 1, 2, 3} and decisions - {0}  # it chose a gap within 30 steps
    env.close()


def test_pretrained_parts_are_small() -> None:
    """Each shipped part is well under 1 MB (the optimiser state is not shipped)."""
    for part in HierarchicalAgent.pretrained_path().glob("*.zip"):
        assert part.stat().st_size < 500_000, part


def _edit_manifest(directory: Path, edit) -> None:  # type: ignore[no-untyped-def]
    manifest = json.loads((directory / "manifest.json").read_text())
    edit(manifest)
    (directory / "manifest.json").write_text(json.dumps(manifest))


def _replace_part(directory: Path, part: str, content: bytes) -> None:
    """Overwrite a part and record its new SHA-256, so that only the content is wrong."""
    import hashlib

    (directory / f"{part}.zip").write_bytes(content)
    digest = hashlib.sha256(content).hexdigest()
    _edit_manifest(directory, lambda m: m["parts"][part].update(sha256=digest))


def _zip_bytes(entries: dict[str, bytes]) -> bytes:
    import io
    import zipfile

    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, "w") as z:
        for name, data in entries.items():
            z.writestr(name, data)
    return buffer.getvalue()


def _set_algorithm(part: str, name: str):  # type: ignore[no-untyped-def]
    return lambda d: _edit_manifest(d, lambda m: m["parts"][part].update(algorithm=name))


def _set_file(part: str, file: object):  # type: ignore[no-untyped-def]
    return lambda d: _edit_manifest(d, lambda m: m["parts"][part].update(file=file))


def _outside_copy(d: Path) -> None:
    """A part moved next to the bundle and referenced as ``../``: it must not be read."""
    import shutil

    shutil.copy(d / "car_following.zip", d.parent / "outside.zip")
    _edit_manifest(d, lambda m: m["parts"]["car_following"].update(file="../outside.zip"))


def _absolute_copy(d: Path) -> None:
    import shutil

    shutil.copy(d / "car_following.zip", d.parent / "absolute.zip")
    _edit_manifest(d, lambda m: m["parts"]["car_following"].update(file=str(d.parent / "absolute.zip")))


def _env_config(update):  # type: ignore[no-untyped-def]
    def edit(m: dict) -> None:
        m["env_config"]["observation"].update(update.get("observation", {}))
        m["env_config"].update({k: v for k, v in update.items() if k != "observation"})

    return lambda d: _edit_manifest(d, edit)


@pytest.mark.parametrize(
    ("damage", "match"),
    [
        # corrupt parts whose SHA-256 matches the manifest
        (lambda d: _replace_part(d, "decision", b"garbage"), "'decision'.*cannot be loaded as DQN"),
        (
            lambda d: _replace_part(d, "car_following", _zip_bytes({"other": b"x"})),
            "'car_following'.*cannot be loaded as QuadraticQ",
        ),
        (
            lambda d: _replace_part(d, "gap_adjustment", _zip_bytes({"data": b"{", "policy.pth": b"\x80"})),
            "'gap_adjustment'.*cannot be loaded",
        ),
        # the manifest's algorithm against the zip
        (_set_algorithm("car_following", "DQN"), "'car_following'.*declared DQN.*QuadraticQPolicy"),
        (_set_algorithm("decision", "QuadraticQ"), "'decision'.*QuadraticQ"),
        (_set_algorithm("gap_adjustment", "TD3"), "'gap_adjustment'.*TD3"),
        (_set_algorithm("decision", "PPO"), "unknown algorithm 'PPO'"),
        (_set_algorithm("decision", ["DQN"]), "unknown algorithm"),
        # part paths confined to the bundle
        (_outside_copy, "'car_following' file '../outside.zip' must be a bare file name"),
        (_absolute_copy, "'car_following' file .* must be a bare file name"),
        (_set_file("decision", "sub/decision.zip"), "'decision' file 'sub/decision.zip'"),
        (_set_file("decision", None), "'decision' file None"),
        (_set_file("decision", ".."), "'decision' file '..'"),
        # env_config against the models' spaces
        (
            _env_config({"observation": {"observe_follower_speed": True}}),
            "observes.*env_config 'observation'",
        ),
        (_env_config({"observation": {"normalize": False}}), "observes.*'normalize': False"),
        (
            _env_config({"acceleration_range": [-3.0, 3.0], "rss": {"min_braking": 3.0}}),
            "acts in \\[-5.0, 5.0\\].*acceleration_range",
        ),
        (lambda d: _edit_manifest(d, lambda m: m.pop("env_config")), "env_config must be a JSON object"),
        (lambda d: _edit_manifest(d, lambda m: m.update(env_config=None)), "env_config.*got None"),
        (lambda d: _edit_manifest(d, lambda m: m.update(packages=["torch"])), "packages must map"),
    ],
)
def test_every_broken_bundle_is_a_bundle_error_naming_it(
    models: tuple,
    tmp_path: Path,
    damage,  # type: ignore[no-untyped-def]
    match: str,
) -> None:
    HierarchicalAgent(*models, env_config=CONFIG).save(tmp_path / "b")
    damage(tmp_path / "b")
    with pytest.raises(BundleError, match=match):
        HierarchicalAgent.load(tmp_path / "b")


def test_bundle_trained_at_another_noise_level_loads(models: tuple, tmp_path: Path) -> None:
    """Sensor noise widens the observation box; a noise-free model with a noisy env_config is consistent."""
    HierarchicalAgent(*models, env_config=CONFIG).save(tmp_path / "b")
    _env_config({"observation": {"noise_std": 0.05}})(tmp_path / "b")
    assert HierarchicalAgent.load(tmp_path / "b").env_config["observation"]["noise_std"] == 0.05


def test_bundle_package_versions_are_recorded_and_a_mismatch_warned(models: tuple, tmp_path: Path) -> None:
    import warnings

    from highway_lc_hrl.hierarchy.bundle import BundleVersionWarning, package_versions

    HierarchicalAgent(*models, env_config=CONFIG).save(tmp_path / "b")
    manifest = json.loads((tmp_path / "b" / "manifest.json").read_text())
    assert manifest["packages"] == package_versions()
    with warnings.catch_warnings():
        warnings.simplefilter("error", BundleVersionWarning)
        HierarchicalAgent.load(tmp_path / "b")  # same versions: no warning
    _edit_manifest(tmp_path / "b", lambda m: m["packages"].update({"stable-baselines3": "1.8.0"}))
    with pytest.warns(BundleVersionWarning, match=r"stable-baselines3 1\.8\.0 \(installed"):
        HierarchicalAgent.load(tmp_path / "b")
    # A manifest written before versions were recorded loads, silently.
    _edit_manifest(tmp_path / "b", lambda m: m.pop("packages"))
    with warnings.catch_warnings():
        warnings.simplefilter("error", BundleVersionWarning)
        HierarchicalAgent.load(tmp_path / "b")


@pytest.mark.parametrize(
    ("name", "decision_space"), [("hrl-v0", "gaps"), ("hrl-paper-v0", "paper"), ("td3-v0", "gaps")]
)
def test_shipped_bundles_load_without_a_version_warning(name: str, decision_space: str) -> None:
    import warnings

    from highway_lc_hrl.hierarchy.bundle import BundleVersionWarning

    with warnings.catch_warnings():
        warnings.simplefilter("error", BundleVersionWarning)
        agent = HierarchicalAgent.pretrained(name)
    assert agent.decision_period == 10
    # the previous release's agent loads in the paper's decision space (LEGACY_DEFAULTS)
    assert agent.env_config["decision_space"] == decision_space
    assert agent.decision_model.action_space.n == (4 if decision_space == "gaps" else 2)


def test_module_fast_path_gives_exactly_the_models_predictions(models: tuple) -> None:
    """QuadraticQ modules skip SB3's per-call set-up and run only the B head: same numbers, bit for bit."""
    _, cf, ga = models
    rng = np.random.default_rng(0)
    for model in (cf, ga):
        module = LongitudinalModule(model)
        low, high = model.observation_space.low, model.observation_space.high
        for obs in rng.uniform(np.maximum(low, -3.0), np.minimum(high, 3.0), (200, low.shape[0])).astype(
            np.float32
        ):
            expected, _ = model.predict(obs, deterministic=True)
            assert module(obs) == float(expected[0])
        model.policy.set_training_mode(True)  # a module that was trained on after it was wrapped
        obs = np.zeros(low.shape[0], dtype=np.float32)
        assert module(obs) == float(model.predict(obs, deterministic=True)[0][0])
        assert not model.policy.training
        with pytest.raises(ValueError, match="finite observation"):
            module(np.full(low.shape[0], np.nan, dtype=np.float32))
    # a B head the direct-call plan does not cover (another activation) keeps the network's forward
    other = QuadraticQ(
        "MlpPolicy",
        gym.make("highway_lc_hrl:car-following-v0"),
        policy_kwargs={"net_arch": {"a": [8], "b": [8, 8], "c": [8]}, "activation_fn": th.nn.LeakyReLU},
        seed=1,
    )
    with th.no_grad():  # a B head that is not zero, so that the two paths have something to differ on
        for p in other.policy.q_net.b_net.parameters():
            p.uniform_(-0.5, 0.5)
    module = LongitudinalModule(other)
    assert b_head_plan(other.policy.q_net, other.observation_space) is None
    assert b_head_plan(cf.policy.q_net, cf.observation_space) is not None
    for obs in rng.uniform(-1, 1, (20, cf.observation_space.shape[0])).astype(np.float32):
        assert module(obs) == float(other.predict(obs, deterministic=True)[0][0])
    # the plan reads the weights in place: a module trained on after it was wrapped is followed
    module = LongitudinalModule(cf)
    obs = np.full(cf.observation_space.shape[0], 0.3, dtype=np.float32)
    before = module(obs)
    saved = [p.detach().clone() for p in cf.policy.q_net.b_net.parameters()]
    with th.no_grad():
        for p in cf.policy.q_net.b_net.parameters():
            p.add_(0.05)
    try:
        assert module(obs) == float(cf.predict(obs, deterministic=True)[0][0]) != before
    finally:
        with th.no_grad():
            for p, value in zip(cf.policy.q_net.b_net.parameters(), saved, strict=True):
                p.copy_(value)
    # the greedy action is the B head of eq. (7)'s coefficients
    obs_t = th.as_tensor(rng.uniform(-1, 1, (5, 7)).astype(np.float32))
    with th.no_grad():
        assert th.equal(cf.policy.q_net(obs_t), cf.policy.q_net.coefficients(obs_t)[1])


def test_amend_env_config_changes_an_executor_setting_and_says_so(models: tuple, tmp_path: Path) -> None:
    from highway_lc_hrl.hierarchy.bundle import amend_env_config

    bundle = tmp_path / "b"
    HierarchicalAgent(*models, env_config={**CONFIG, "lateral_acceleration_limit": None}).save(bundle)
    before = (bundle / "manifest.json").read_text()
    for changes, reason, match in (
        ({"decision_period": 2}, "x", "cannot be amended"),
        ({}, "x", "no changes"),
        ({"lateral_acceleration_limit": 3.0}, " ", "reason"),
        ({"lateral_acceleration_limit": -1.0}, "x", "lateral_acceleration_limit"),
    ):
        with pytest.raises(ValueError, match=match):
            amend_env_config(bundle, changes, reason)
    assert (bundle / "manifest.json").read_text() == before  # nothing half-written
    amend_env_config(bundle, {"lateral_acceleration_limit": 3.0}, "measured")
    loaded = HierarchicalAgent.load(bundle)  # the parts' SHA-256 still match
    assert loaded.env_config["lateral_acceleration_limit"] == 3.0
    record = json.loads((bundle / "manifest.json").read_text())["metadata"]["env_config_amendments"]
    assert record == [
        {"changes": {"lateral_acceleration_limit": {"from": None, "to": 3.0}}, "reason": "measured"}
    ]


def test_shipped_bundle_runs_with_the_comfort_settings_it_was_trained_with() -> None:
    # Trained with the fast preset as it stands (modules 2026-12-24, the decision layer over them
    # retrained 2026-12-25, fourteenth session): the lateral envelope, the comfort floor, the
    # command's rate limit, the guard's onset rate, the release of the emergency brake, the
    # pull-out path, the braking onset and the creep speed were all in its decision layer's training
    # env, so its manifest carries them and no amendment.
    agent = HierarchicalAgent.pretrained()
    assert agent.env_config["lateral_acceleration_limit"] == 3.0
    assert agent.env_config["deceleration_limit"] == 2.5
    env = agent.make_env()
    config = env.unwrapped.config
    assert config["deceleration_limit"] == 2.5
    assert config["jerk_limit"] == config["guard_jerk_limit"] == 2.0
    assert config["emergency_release"] is True
    assert "decision_amendments" not in agent.metadata
    # its keep budget is the fast preset's, written by the training itself
    from train.presets import stage_settings

    decision = stage_settings("fast", "decision")
    assert agent.keep_budget == decision.keep_budget == 5.0
    # its decision layer learned with the gap alignment and commitment on (the fast preset's
    # decision env, 2026-12-25): they are the training's own keys, not an amendment
    for key in ("gap_alignment", "gap_commitment"):
        assert agent.env_config[key] == decision.env_config[key] == config[key]
    # no amendments: pull_out_gap, guard_braking_onset and queue_creep_speed are its training
    # config's own (they were amendments of the layer shipped before, models/seeds/hrl-amended)
    assert "env_config_amendments" not in agent.metadata
    for key, value in (("pull_out_gap", 1.0), ("guard_braking_onset", True), ("queue_creep_speed", 1.5)):
        assert agent.env_config[key] == value
    assert config["pull_out_gap"] == 1.0 and config["guard_braking_onset"] is True
    assert config["queue_creep_speed"] == 1.5
    env.close()


def _keeping_dqn(dqn: DQN, observations: list[np.ndarray], shift: str) -> DQN:
    """A copy of ``dqn`` whose "keep" (0) Q-value is raised: the best one for about half the
    observations (``shift="median"``) or for all of them (``"all"``)."""
    keeping = copy.deepcopy(dqn)
    with th.no_grad():
        q = keeping.q_net(th.as_tensor(np.stack(observations))).numpy()
        margin = q[:, 1:].max(axis=1) - q[:, 0]
        keeping.q_net.q_net[-1].bias[0] += float(
            np.median(margin) if shift == "median" else margin.max() + 1.0
        )
    return keeping


def _observations(agent: HierarchicalAgent, random: int) -> list[np.ndarray]:
    env = agent.make_env()
    rng = np.random.default_rng(0)
    space = env.observation_space
    observations = [env.reset(seed=s)[0] for s in range(5)]
    return observations + [rng.uniform(space.low, space.high).astype(np.float32) for _ in range(random)]


def test_a_spent_keep_budget_takes_the_best_q_value_among_the_other_decisions(models: tuple) -> None:
    trained, cf, ga = models
    observations = _observations(HierarchicalAgent(*models, env_config=CONFIG), 200)
    dqn = _keeping_dqn(trained, observations, "median")
    free = HierarchicalAgent(dqn, cf, ga, env_config=CONFIG)
    never = HierarchicalAgent(dqn, cf, ga, env_config=CONFIG, keep_budget=0)
    assert free.keep_budget is None and never.keep_budget == 0.0
    kept = 0
    for obs in observations:
        with th.no_grad():
            q = dqn.q_net(th.as_tensor(obs.reshape(1, -1))).numpy().reshape(-1)
        free_decision = free.predict(obs, episode_start=True)[0]["decision"]
        assert free_decision == int(np.argmax(q)) == int(dqn.predict(obs, deterministic=True)[0])
        assert never.predict(obs, episode_start=True)[0]["decision"] == 1 + int(np.argmax(q[1:]))
        kept += free_decision == 0
    assert 0 < kept < len(observations)  # the budget changed some decisions, not all
    # exploring draws of a spent budget stay among the other decisions, and cover them
    dqn.exploration_rate = 1.0
    drawn = {
        never.predict(observations[0], episode_start=True, deterministic=False)[0]["decision"]
        for _ in range(60)
    }
    assert drawn == {1, 2, 3}


def test_the_keep_budget_counts_the_time_kept_in_an_episode(models: tuple) -> None:
    trained, cf, ga = models
    observations = _observations(HierarchicalAgent(*models, env_config=CONFIG), 0)
    dqn = _keeping_dqn(trained, observations, "all")  # keeps whenever it may
    # CONFIG: a decision every 4 control steps of 0.1 s. A budget of 2.5 s allows the keeps that
    # start below it: at 0, 0.4, ..., 2.4 s (7 of them, 2.8 s kept), then the best other decision.
    agent = HierarchicalAgent(dqn, cf, ga, env_config=CONFIG, keep_budget=2.5)
    obs = observations[0]
    with th.no_grad():
        best_other = 1 + int(np.argmax(dqn.q_net(th.as_tensor(obs.reshape(1, -1))).numpy()[0, 1:]))
    for _ in range(2):  # a new episode gets the whole budget again
        state = None
        decisions = []
        for step in range(48):
            action, state = agent.predict(obs, state=state, episode_start=step == 0)
            decisions.append(action["decision"])
        assert decisions == [0] * 28 + [best_other] * 20
        assert state.keep_steps == 28
    assert agent.may_keep(AgentState(keep_steps=24)) and not agent.may_keep(AgentState(keep_steps=25))


@pytest.mark.parametrize(
    ("budget", "error", "match"),
    [
        (-1.0, ValueError, ">= 0"),
        (float("nan"), ValueError, ">= 0"),
        (float("inf"), ValueError, "finite"),
        ("5", TypeError, "number"),
        (True, TypeError, "number"),
    ],
)
def test_bad_keep_budgets_are_refused(models: tuple, budget, error, match: str) -> None:  # type: ignore[no-untyped-def]
    with pytest.raises(error, match=match):
        HierarchicalAgent(*models, env_config=CONFIG, keep_budget=budget)
    agent = HierarchicalAgent(*models, env_config=CONFIG, keep_budget=3.0)
    with pytest.raises(error, match=match):
        agent.keep_budget = budget
    assert agent.keep_budget == 3.0  # unchanged


def test_keep_budget_round_trip_and_amendment(models: tuple, tmp_path: Path) -> None:
    from highway_lc_hrl.hierarchy.bundle import amend_keep_budget

    bundle = tmp_path / "b"
    HierarchicalAgent(*models, env_config=CONFIG, keep_budget=5).save(bundle)
    assert json.loads((bundle / "manifest.json").read_text())["keep_budget"] == 5.0
    assert HierarchicalAgent.load(bundle).keep_budget == 5.0
    before = (bundle / "manifest.json").read_text()
    for budget, reason, error, match in ((1.0, " ", ValueError, "reason"), (-2.0, "x", ValueError, ">= 0")):
        with pytest.raises(error, match=match):
            amend_keep_budget(bundle, budget, reason)
    assert (bundle / "manifest.json").read_text() == before  # nothing half-written
    amend_keep_budget(bundle, None, "measured")
    manifest = json.loads((bundle / "manifest.json").read_text())
    assert "keep_budget" not in manifest
    assert manifest["metadata"]["decision_amendments"] == [
        {"keep_budget": {"from": 5.0, "to": None}, "reason": "measured"}
    ]
    assert HierarchicalAgent.load(bundle).keep_budget is None
    _edit_manifest(bundle, lambda m: m.update(keep_budget="5"))
    with pytest.raises(BundleError, match="keep_budget"):
        HierarchicalAgent.load(bundle)
