"""Tests of QuadraticQ (issue 4): SB3 behaviour, the paper's structure and initial values, real learning.

Budgets are tiny, as in SB3's own tests; the two learning tests use problems whose answer is known:
``IdentityEnvBox`` (greedy action = observation) and a scalar discounted LQR whose optimal linear feedback
and Q-function come from the Riccati equation (``tests/_quadratic_q_lqr_env.py``).
"""

from __future__ import annotations

import json
import subprocess
import sys
import zipfile
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
import torch as th
from gymnasium import spaces
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.envs import IdentityEnv, IdentityEnvBox
from stable_baselines3.common.evaluation import evaluate_policy
from stable_baselines3.common.logger import KVWriter, Logger
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.noise import NormalActionNoise
from stable_baselines3.common.utils import polyak_update
from stable_baselines3.common.vec_env import DummyVecEnv
from torch import nn

sys.path.insert(0, str(Path(__file__).parent))
from _quadratic_q_lqr_env import ScalarLQREnv, solve_discounted_lqr

from highway_lc_hrl import QuadraticQ
from highway_lc_hrl.algos.quadratic_q import QuadraticQPolicy
from highway_lc_hrl.algos.quadratic_q.policies import b_head_plan
from highway_lc_hrl.algos.quadratic_q.quadratic_q import polyak

th.set_num_threads(1)

REPO = Path(__file__).resolve().parents[1]
TINY: dict[str, Any] = dict(learning_starts=100, buffer_size=250, batch_size=32)


class _BoxEnv(gym.Env[np.ndarray, np.ndarray]):
    """Random observations, a multi-dimensional asymmetric action box, reward ``-|a - centre|^2``.

    :param action_shape: shape of the action box
    :param ep_length: episode length [steps]
    """

    def __init__(self, action_shape: tuple[int, ...] = (2, 3), ep_length: int = 20) -> None:
        self.observation_space = spaces.Box(-1.0, 1.0, shape=(4,), dtype=np.float32)
        n = int(np.prod(action_shape))
        low = np.linspace(-3.0, 0.0, n, dtype=np.float32).reshape(action_shape)
        self.action_space = spaces.Box(
            low, low + np.linspace(0.5, 4.0, n, dtype=np.float32).reshape(action_shape)
        )
        self.ep_length = ep_length
        self._t = 0

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict]:
        super().reset(seed=seed)
        self._t = 0
        return self.observation_space.sample(), {}

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict]:
        self._t += 1
        centre = (self.action_space.low + self.action_space.high) / 2
        reward = -float(np.sum((np.asarray(action) - centre) ** 2))
        return self.observation_space.sample(), reward, False, self._t >= self.ep_length, {}


class _RecordingWriter(KVWriter):
    """Keeps every key/value the SB3 logger dumps."""

    def __init__(self) -> None:
        self.records: list[dict[str, Any]] = []

    def write(self, key_values: dict[str, Any], key_excluded: dict[str, Any], step: int = 0) -> None:
        self.records.append(dict(key_values))

    def keys(self) -> set[str]:
        return {key for record in self.records for key in record}


class _CountingCallback(BaseCallback):
    """Counts ``on_step`` calls and records the training start and end."""

    def __init__(self) -> None:
        super().__init__()
        self.steps, self.started, self.ended = 0, False, False

    def _on_training_start(self) -> None:
        self.started = True

    def _on_step(self) -> bool:
        self.steps += 1
        return True

    def _on_training_end(self) -> None:
        self.ended = True


def _params(model: QuadraticQ) -> dict[str, th.Tensor]:
    return {k: v.detach().clone() for k, v in model.policy.state_dict().items()}


def _assert_same_params(p1: dict[str, th.Tensor], p2: dict[str, th.Tensor]) -> None:
    assert p1.keys() == p2.keys()
    for key in p1:
        assert th.equal(p1[key], p2[key]), key


# ----------------------------------------------------------------------------------------------- layout


def test_public_import_and_policy_alias() -> None:
    from highway_lc_hrl.algos.quadratic_q import QuadraticQ as Direct

    assert QuadraticQ is Direct
    assert QuadraticQ.policy_aliases["MlpPolicy"] is QuadraticQPolicy


def test_algos_do_not_import_highway_env() -> None:
    code = (
        "import sys; import highway_lc_hrl.algos; import highway_lc_hrl.algos.quadratic_q; "
        "bad = sorted(m for m in sys.modules if m.split('.')[0] in ('highway_env', 'rl_zoo3')); "
        "assert not bad, bad"
    )
    result = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, cwd=REPO, check=False
    )
    assert result.returncode == 0, result.stderr


# ------------------------------------------------------------------------------ structure (Fig. 3, eq. 7)


def _linear_sizes(net: nn.Module) -> list[tuple[int, int]]:
    return [(m.in_features, m.out_features) for m in net.modules() if isinstance(m, nn.Linear)]


def test_networks_follow_fig3_and_are_configurable() -> None:
    model = QuadraticQ("MlpPolicy", "Pendulum-v1", seed=0)
    q = model.policy.q_net
    assert _linear_sizes(q.a_net) == [(3, 150), (150, 1)]
    assert _linear_sizes(q.b_net) == [(3, 200), (200, 200), (200, 1)]
    assert _linear_sizes(q.c_net) == [(3, 150), (150, 1)]
    assert sum(isinstance(m, nn.ReLU) for m in q.b_net.modules()) == 2

    custom = QuadraticQ(
        "MlpPolicy",
        "Pendulum-v1",
        policy_kwargs=dict(net_arch=dict(a=[8, 8], b=[16]), activation_fn=dict(c=nn.Tanh)),
    )
    q = custom.policy.q_net
    assert _linear_sizes(q.a_net) == [(3, 8), (8, 8), (8, 1)]
    assert _linear_sizes(q.b_net) == [(3, 16), (16, 1)]
    assert _linear_sizes(q.c_net) == [(3, 150), (150, 1)]
    assert any(isinstance(m, nn.Tanh) for m in q.c_net.modules())
    assert not any(isinstance(m, nn.Tanh) for m in q.a_net.modules())


def test_paper_initial_values_and_defaults() -> None:
    model = QuadraticQ("MlpPolicy", _BoxEnv(), seed=3)
    obs = np.random.default_rng(0).uniform(-1, 1, size=(50, 4)).astype(np.float32)
    with th.no_grad():
        a, b, c = model.policy.coefficients(obs)
        _, b_target, c_target = model.policy.coefficients(obs, target=True)
    assert a.shape == b.shape == (50, 6) and c.shape == (50, 1)
    # B = 0 (the middle of the box) and C = -60 exactly; A at its documented near-zero start.
    assert th.equal(b, th.zeros_like(b)) and th.equal(b_target, b)
    assert th.equal(c, th.full_like(c, -60.0)) and th.equal(c_target, c)
    assert th.allclose(a, th.full_like(a, -1e-3), rtol=1e-4)
    # Section IV.B hyperparameters are the defaults.
    assert model.learning_rate == 5e-4 and model.buffer_size == 5000 and model.batch_size == 64
    assert (model.exploration_initial_eps, model.exploration_final_eps) == (1.0, 0.1)
    assert model.exploration_steps == 300_000
    # And the greedy action of a fresh model is the middle of the box, in env units.
    action, _ = model.predict(obs, deterministic=True)
    centre = (model.action_space.low + model.action_space.high) / 2
    np.testing.assert_allclose(action, np.broadcast_to(centre, action.shape), atol=1e-6)


def test_initial_a_and_c_are_configurable() -> None:
    model = QuadraticQ("MlpPolicy", "Pendulum-v1", policy_kwargs=dict(initial_a=-0.5, initial_c=3.0))
    with th.no_grad():
        a, _, c = model.policy.coefficients(np.zeros(3, dtype=np.float32))
    assert a.item() == pytest.approx(-0.5, rel=1e-5) and c.item() == 3.0


def test_closed_form_maximum_and_action_units() -> None:
    model = QuadraticQ("MlpPolicy", _BoxEnv(), seed=1)
    with th.no_grad():  # move away from the (state-independent) initial outputs
        for p in model.policy.q_net.parameters():
            p.add_(th.randn_like(p))
    rng = np.random.default_rng(1)
    obs = rng.uniform(-1, 1, size=(32, 4)).astype(np.float32)
    with th.no_grad():
        a, b, c = model.policy.coefficients(obs)
        assert th.all(a < 0) and th.all(b.abs() <= 1)
        assert th.allclose(model.policy.q_value(obs, b), c)
        for _ in range(20):  # any action in the box is no better than B
            actions = th.as_tensor(rng.uniform(-1, 1, size=(32, 6)), dtype=th.float32)
            assert th.all(model.policy.q_value(obs, actions) <= c + 1e-5)
        # Env units: same Q, B = predict(deterministic=True).
        env_actions = model.policy.unscale_action(actions.numpy().reshape(32, 2, 3))
        q_env = model.policy.q_value(obs, env_actions, action_units=True)
        assert th.allclose(q_env, model.policy.q_value(obs, actions), atol=1e-4)
        a_env, b_env, c_env = model.policy.coefficients(obs, action_units=True)
        greedy, _ = model.predict(obs, deterministic=True)
        np.testing.assert_allclose(b_env.numpy(), greedy.reshape(32, 6), atol=1e-5)
        flat_env = th.as_tensor(env_actions.reshape(32, 6))
        assert th.allclose((a_env * (b_env - flat_env) ** 2).sum(1, keepdim=True) + c_env, q_env, atol=1e-3)


# ---------------------------------------------------------------------------------------- SB3 behaviour


@pytest.mark.parametrize("n_envs", [1, 2])
@pytest.mark.parametrize("noise", [False, True])
def test_run(n_envs: int, noise: bool) -> None:
    env = DummyVecEnv([lambda: Monitor(IdentityEnvBox(ep_length=20)) for _ in range(n_envs)])
    action_noise = NormalActionNoise(np.zeros(1), 0.1 * np.ones(1)) if noise else None
    model = QuadraticQ("MlpPolicy", env, action_noise=action_noise, seed=0, **TINY)
    writer = _RecordingWriter()
    model.set_logger(Logger(folder=None, output_formats=[writer]))
    calls = _CountingCallback()
    model.learn(200, log_interval=1, callback=calls)
    assert model.num_timesteps == 200
    assert calls.steps == 200 // n_envs and calls.started and calls.ended
    assert model._n_updates > 0
    expected = {
        "train/loss",
        "train/A_mean",
        "train/B_mean",
        "train/C_mean",
        "train/learning_rate",
        "train/n_updates",
        "rollout/exploration_rate",
        "rollout/ep_rew_mean",
        "rollout/ep_len_mean",
        "time/fps",
        "time/total_timesteps",
    }
    assert expected <= writer.keys()
    losses = [r["train/loss"] for r in writer.records if "train/loss" in r]
    assert all(np.isfinite(losses))


@pytest.mark.filterwarnings("ignore::tqdm.TqdmExperimentalWarning")
def test_tensorboard_progress_bar_and_huber(tmp_path: Path) -> None:
    model = QuadraticQ(
        "MlpPolicy", IdentityEnvBox(ep_length=20), loss="huber", tensorboard_log=str(tmp_path), seed=0, **TINY
    )
    model.learn(150, progress_bar=True, tb_log_name="qq")
    assert list(tmp_path.glob("qq_1/events.out.tfevents.*"))


def test_multidimensional_box_learns_its_shape() -> None:
    model = QuadraticQ("MlpPolicy", _BoxEnv(), seed=0, **TINY)
    model.learn(150)
    assert model.replay_buffer is not None and model.replay_buffer.actions.shape[-1] == 6
    # Buffer actions are rescaled to [-1, 1] (SB3 convention).
    stored = model.replay_buffer.actions[: model.replay_buffer.pos]
    assert stored.min() >= -1.0 and stored.max() <= 1.0
    assert stored.min() < -0.5 and stored.max() > 0.5


@pytest.mark.parametrize("vectorized", [False, True])
def test_predict_shapes_and_bounds(vectorized: bool) -> None:
    env = _BoxEnv()
    env.observation_space.seed(0)
    model = QuadraticQ("MlpPolicy", env, seed=0)
    with th.no_grad():
        for p in model.policy.q_net.b_net.parameters():
            p.add_(3 * th.randn_like(p))  # push B around, into saturation too
    obs = np.stack([env.observation_space.sample() for _ in range(7)])
    if not vectorized:
        obs = obs[0]
    shape = (7, 2, 3) if vectorized else (2, 3)
    low, high = env.action_space.low, env.action_space.high
    greedy, _ = model.predict(obs, deterministic=True)
    model.exploration_rate = 1.0
    explored, _ = model.predict(obs, deterministic=False)
    for actions in (greedy, explored):
        assert actions.shape == shape
        assert np.all(actions >= low) and np.all(actions <= high)
    assert not np.allclose(explored, greedy)
    model.exploration_rate = 0.0
    np.testing.assert_array_equal(model.predict(obs, deterministic=False)[0], greedy)


def test_batched_prediction_equals_single_predictions() -> None:
    env = _BoxEnv()
    env.observation_space.seed(1)
    model = QuadraticQ("MlpPolicy", env, seed=1)
    with th.no_grad():
        for p in model.policy.q_net.b_net.parameters():
            p.add_(0.1 * th.randn_like(p))
    obs = np.stack([env.observation_space.sample() for _ in range(7)])
    batched, _ = model.predict(obs, deterministic=True)
    single = np.stack([model.predict(o, deterministic=True)[0] for o in obs])
    # Equal up to float32 round-off (batched and single matrix products accumulate differently).
    np.testing.assert_allclose(single, batched, atol=1e-5)
    assert np.ptp(batched, axis=0).min() > 1e-3  # the actions do depend on the observation


def test_greedy_action_is_predict_bit_for_bit() -> None:
    """The greedy fast path (the B head's layers called directly) gives ``predict``'s numbers for a
    batch, bit for bit, and falls back to ``predict`` for a layout it does not cover."""
    model = QuadraticQ("MlpPolicy", "Pendulum-v1", seed=3)
    with th.no_grad():  # a B head that is not zero, so that the two paths have something to differ on
        for p in model.policy.q_net.b_net.parameters():
            p.uniform_(-0.5, 0.5)
    assert b_head_plan(model.policy.q_net, model.observation_space) is not None
    obs = np.random.default_rng(0).uniform(-2.0, 2.0, (64, 3)).astype(np.float32)
    expected, _ = model.policy.predict(obs, deterministic=True)
    greedy = model.policy.greedy_action(obs)
    assert greedy.dtype == expected.dtype and greedy.shape == expected.shape == (64, 1)
    assert np.array_equal(greedy, expected) and np.ptp(greedy) > 0.1
    env = _BoxEnv()  # a multi-dimensional action box, and an activation the plan does not cover
    env.observation_space.seed(0)
    other = QuadraticQ("MlpPolicy", env, policy_kwargs={"activation_fn": nn.LeakyReLU}, seed=0)
    with th.no_grad():
        for p in other.policy.q_net.b_net.parameters():
            p.add_(th.randn_like(p))
    assert b_head_plan(other.policy.q_net, other.observation_space) is None
    batch = np.stack([env.observation_space.sample() for _ in range(5)])
    expected, _ = other.policy.predict(batch, deterministic=True)
    assert np.array_equal(other.policy.greedy_action(batch), expected)


def test_the_greedy_fast_path_learns_the_weights_predict_learns(monkeypatch: pytest.MonkeyPatch) -> None:
    """SB3's loop asks for the greedy action at every env step; taking it from the fast path
    (:meth:`QuadraticQPolicy.greedy_action`) instead of ``predict`` changes nothing that is learned."""

    def weights(fast: bool) -> dict[str, th.Tensor]:
        kwargs = {**TINY, "learning_starts": 50}
        model = QuadraticQ("MlpPolicy", "Pendulum-v1", exploration_steps=200, seed=5, **kwargs)
        assert b_head_plan(model.policy.q_net, model.observation_space) is not None
        if not fast:
            monkeypatch.setattr(model.policy, "_greedy_plan", lambda: None)  # predict() every step
        model.learn(300)
        return {k: v.clone() for k, v in model.policy.state_dict().items()}

    fast, slow = weights(True), weights(False)
    assert fast.keys() == slow.keys()
    assert all(th.equal(fast[k], slow[k]) for k in fast)
    untrained = QuadraticQ("MlpPolicy", "Pendulum-v1", seed=5, **TINY).policy.state_dict()
    assert not th.equal(fast["q_net.b_net.4.weight"], untrained["q_net.b_net.4.weight"])  # it learned


def test_wrong_observation_shape_is_rejected() -> None:
    model = QuadraticQ("MlpPolicy", "Pendulum-v1")
    with pytest.raises(ValueError, match="observation shape"):
        model.predict(np.zeros(5, dtype=np.float32))


def test_epsilon_is_absolute_and_survives_save_load(tmp_path: Path) -> None:
    def expected(steps: int) -> float:
        return 1.0 - 0.9 * min(steps, 400) / 400

    model = QuadraticQ("MlpPolicy", IdentityEnvBox(ep_length=20), exploration_steps=400, seed=0, **TINY)
    assert model.exploration_rate == 1.0
    model.learn(120)
    # Independent of learn(total_timesteps): 120 steps into a 400-step schedule, not the end of it.
    assert model.exploration_rate == pytest.approx(expected(120))
    model.save(tmp_path / "m.zip")
    loaded = QuadraticQ.load(tmp_path / "m.zip", env=IdentityEnvBox(ep_length=20))
    assert loaded.exploration_rate == pytest.approx(expected(120)) and loaded.num_timesteps == 120
    loaded.learn(150, reset_num_timesteps=False)
    assert loaded.num_timesteps == 270 and loaded.exploration_rate == pytest.approx(expected(270))
    loaded.learn(200, reset_num_timesteps=False)
    assert loaded.exploration_rate == pytest.approx(0.1)
    loaded.learn(50)  # reset_num_timesteps=True restarts the schedule with the step count
    assert loaded.exploration_rate == pytest.approx(expected(50))


def test_save_load_and_set_parameters(tmp_path: Path) -> None:
    env = IdentityEnvBox(ep_length=20)
    model = QuadraticQ("MlpPolicy", env, seed=0, policy_kwargs=dict(net_arch=dict(b=[32, 32])), **TINY)
    model.learn(250)
    obs = np.linspace(-1, 1, 11, dtype=np.float32)[:, None]
    before, _ = model.predict(obs, deterministic=True)
    params = _params(model)
    model.save(tmp_path / "qq")
    del model

    loaded = QuadraticQ.load(tmp_path / "qq")
    np.testing.assert_array_equal(loaded.predict(obs, deterministic=True)[0], before)
    _assert_same_params(_params(loaded), params)
    assert loaded.policy.net_arch["b"] == [32, 32]
    assert loaded.buffer_size == 250 and loaded.batch_size == 32 and loaded.exploration_steps == 300_000
    # The optimizer state comes back too: it is what makes continued training identical.
    assert loaded.policy.optimizer.state_dict()["state"]
    # The parameter lists are not saved (they are the networks' tensors, saved with the policy)
    # and are rebuilt as views of the loaded networks, which the updates and polyak then move.
    with zipfile.ZipFile(tmp_path / "qq.zip") as archive:
        data = json.loads(archive.read("data"))
    assert not {"_q_parameters", "_q_target_parameters", "q_net", "q_net_target"} & set(data)
    assert all(p is q for p, q in zip(loaded._q_parameters, loaded.q_net.parameters(), strict=True))
    assert all(
        p is q for p, q in zip(loaded._q_target_parameters, loaded.q_net_target.parameters(), strict=True)
    )

    other = QuadraticQ("MlpPolicy", env, seed=123, policy_kwargs=dict(net_arch=dict(b=[32, 32])))
    assert not np.array_equal(other.predict(obs, deterministic=True)[0], before)
    other.set_parameters(loaded.get_parameters())
    np.testing.assert_array_equal(other.predict(obs, deterministic=True)[0], before)
    _assert_same_params(_params(other), params)


def _seeded_run(seed: int) -> tuple[dict[str, th.Tensor], list[float]]:
    env = Monitor(IdentityEnvBox(ep_length=20))
    model = QuadraticQ(
        "MlpPolicy", env, seed=seed, action_noise=NormalActionNoise(np.zeros(1), np.ones(1) * 0.1), **TINY
    )
    model.learn(300)
    return _params(model), env.get_episode_rewards()


def test_foreach_adam_is_the_default_and_learns_bit_for_bit_as_the_loop() -> None:
    """The multi-tensor Adam (on by default) gives the weights of torch's per-tensor loop."""
    runs = []
    for optimizer_kwargs in (None, {"foreach": False}):
        env = Monitor(IdentityEnvBox(ep_length=20))
        model = QuadraticQ(
            "MlpPolicy",
            env,
            seed=5,
            policy_kwargs=None if optimizer_kwargs is None else {"optimizer_kwargs": optimizer_kwargs},
            **TINY,
        )
        assert model.policy.optimizer.param_groups[0]["foreach"] is (optimizer_kwargs is None)
        model.learn(300)
        runs.append(_params(model))
    _assert_same_params(*runs)
    assert model.policy.optimizer_kwargs == {"foreach": False}  # the user's kwargs, unchanged
    fused = QuadraticQ("MlpPolicy", env, policy_kwargs={"optimizer_kwargs": {"fused": True}}, **TINY)
    assert (
        fused.policy.optimizer.param_groups[0]["fused"]
        and not fused.policy.optimizer.param_groups[0]["foreach"]
    )
    sgd = QuadraticQ("MlpPolicy", env, policy_kwargs={"optimizer_class": th.optim.SGD}, **TINY)
    assert sgd.policy.optimizer.param_groups[0]["foreach"] is None  # not ours to choose
    # train() clips with foreach=True: the same norm and gradients as the per-tensor loop
    gen = th.Generator().manual_seed(0)
    for scale in (1e-3, 1.0, 1e3):
        grads = [th.randn(p.shape, generator=gen) * scale for p in model.policy.q_net.parameters()]
        norms = []
        for foreach in (None, True):
            params = [th.zeros(g.shape, requires_grad=True) for g in grads]
            for p, g in zip(params, grads, strict=True):
                p.grad = g.clone()
            norm = th.nn.utils.clip_grad_norm_(params, 10.0, foreach=foreach)
            norms.append((norm, [p.grad for p in params]))
        assert th.equal(norms[0][0], norms[1][0])
        assert all(th.equal(a, b) for a, b in zip(norms[0][1], norms[1][1], strict=True))


def test_same_seed_gives_identical_runs() -> None:
    params_1, curve_1 = _seeded_run(7)
    params_2, curve_2 = _seeded_run(7)
    assert len(curve_1) == 15
    assert curve_1 == curve_2
    _assert_same_params(params_1, params_2)
    params_3, curve_3 = _seeded_run(8)
    assert curve_3 != curve_1
    assert any(not th.equal(params_1[k], params_3[k]) for k in params_1)


@pytest.mark.parametrize(
    ("done", "truncated", "bootstraps"), [(False, False, True), (True, False, False), (True, True, True)]
)
def test_td_target_is_closed_form(done: bool, truncated: bool, bootstraps: bool) -> None:
    """One fresh-model update: Q(s, a) = -1e-3 (0 - a)^2 - 60, target r + gamma (1 - done) C_target(s')."""
    model = QuadraticQ("MlpPolicy", IdentityEnvBox(), gamma=0.9, buffer_size=10, seed=0)
    model.set_logger(Logger(folder=None, output_formats=[]))
    assert model.replay_buffer is not None
    info = {"TimeLimit.truncated": True} if truncated else {}
    model.replay_buffer.add(
        np.array([[0.2]]), np.array([[0.5]]), np.array([[0.4]]), np.array([1.5]), np.array([done]), [info]
    )
    model.train(gradient_steps=1, batch_size=1)
    q = -1e-3 * 0.4**2 - 60.0
    target = 1.5 + (0.9 * -60.0 if bootstraps else 0.0)
    assert model.logger.name_to_value["train/loss"] == pytest.approx((q - target) ** 2, rel=1e-5)


@pytest.mark.parametrize(("eps", "sigma"), [(0.0, None), (0.0, 10.0), (1.0, None)])
def test_collected_actions(eps: float, sigma: float | None) -> None:
    """Greedy B = 0 (no updates), plus clipped noise, or uniform random actions, stored in [-1, 1]."""
    noise = NormalActionNoise(np.zeros(1), sigma * np.ones(1)) if sigma else None
    model = QuadraticQ(
        "MlpPolicy",
        "Pendulum-v1",
        learning_starts=0,
        gradient_steps=0,
        exploration_initial_eps=eps,
        exploration_final_eps=eps,
        action_noise=noise,
        seed=0,
    )
    model.learn(200)
    assert model.replay_buffer is not None
    stored = model.replay_buffer.actions[:200, 0, 0]
    if eps == 0.0 and sigma is None:
        assert np.all(stored == 0.0)
    elif sigma is not None:  # N(0, 10) clipped into the box: most actions on its faces
        assert np.all(np.abs(stored) <= 1.0) and np.mean(np.abs(stored) == 1.0) > 0.8
    else:  # uniform on [-1, 1]: mean 0, std 1/sqrt(3)
        assert np.all(np.abs(stored) < 1.0)
        assert abs(stored.mean()) < 0.15 and stored.std() == pytest.approx(3**-0.5, abs=0.06)


def test_target_network_updates() -> None:
    env = IdentityEnvBox(ep_length=20)
    frozen = QuadraticQ("MlpPolicy", env, target_update_interval=10**6, seed=0, **TINY)
    initial = {k: v.clone() for k, v in frozen.q_net_target.state_dict().items()}
    frozen.learn(150)
    _assert_same_params(frozen.q_net_target.state_dict(), initial)
    assert not th.equal(frozen.q_net.c_net[-1].bias, frozen.q_net_target.c_net[-1].bias)

    hard = QuadraticQ("MlpPolicy", env, tau=1.0, target_update_interval=1, seed=0, **TINY)
    hard.learn(150)
    _assert_same_params(hard.q_net_target.state_dict(), hard.q_net.state_dict())

    soft = QuadraticQ("MlpPolicy", env, tau=0.1, seed=0, **TINY)
    soft.learn(150)
    target, online = soft.q_net_target.c_net[-1].bias, soft.q_net.c_net[-1].bias
    assert target.item() != online.item() and target.item() != -60.0


@pytest.mark.parametrize("tau", [0.005, 0.1, 1.0])
def test_polyak_is_sb3s_polyak_update_bit_for_bit(tau: float) -> None:
    gen = th.Generator().manual_seed(0)
    params = [th.randn(shape, generator=gen) for shape in ((150, 7), (150,), (1, 150), (1,))]
    ours = [th.randn(p.shape, generator=gen) for p in params]
    sb3 = [t.clone() for t in ours]
    for _ in range(3):
        polyak(params, ours, tau)
        polyak_update(params, sb3, tau)
    for a, b in zip(ours, sb3, strict=True):
        assert th.equal(a, b)
    with pytest.raises(ValueError, match="2 parameters for 1 targets"):
        polyak(params[:2], ours[:1], tau)


# ------------------------------------------------------------------------------------------ bad input


def test_non_box_action_space_is_rejected() -> None:
    with pytest.raises(TypeError, match="Discrete"):
        QuadraticQ("MlpPolicy", IdentityEnv(dim=3))
    with pytest.raises(TypeError, match="Box"):
        QuadraticQPolicy(spaces.Box(-1, 1, (2,)), spaces.Discrete(3), lambda _: 1e-3)


def test_unbounded_box_is_rejected() -> None:
    env = _BoxEnv()
    env.action_space = spaces.Box(-np.inf, np.inf, shape=(2,))
    with pytest.raises(ValueError, match="bounded"):
        QuadraticQ("MlpPolicy", env)


@pytest.mark.parametrize(
    ("name", "value"),
    [
        ("buffer_size", -1),
        ("buffer_size", 0),
        ("batch_size", 0),
        ("learning_starts", -5),
        ("learning_rate", -1e-3),
        ("tau", 0.0),
        ("tau", 1.5),
        ("gamma", 1.01),
        ("exploration_initial_eps", 1.5),
        ("exploration_final_eps", -0.1),
        ("exploration_steps", 0),
        ("exploration_steps", -300),
        ("exploration_steps", 1.5),
        ("target_update_interval", 0),
        ("gradient_steps", -2),
        ("max_grad_norm", 0.0),
        ("loss", "l1"),
    ],
)
def test_bad_hyperparameters_name_the_problem(name: str, value: Any) -> None:
    with pytest.raises(ValueError, match=rf"{name} must be .*got {value!r}"):
        QuadraticQ("MlpPolicy", "Pendulum-v1", **{name: value})


def test_integral_floats_are_accepted_as_counts() -> None:
    model = QuadraticQ("MlpPolicy", "Pendulum-v1", buffer_size=5e3, exploration_steps=3e5)  # yaml !!float
    assert model.buffer_size == 5000 and isinstance(model.buffer_size, int)
    assert model.exploration_steps == 300_000 and isinstance(model.exploration_steps, int)


@pytest.mark.parametrize(
    ("policy_kwargs", "match"),
    [
        (dict(initial_a=0.0), "initial_a"),
        (dict(initial_a=0.2), "initial_a"),
        (dict(net_arch=dict(q=[4])), "unknown keys"),
        (dict(net_arch=dict(a=[0])), "positive ints"),
        (dict(net_arch=[64, 64]), "dict"),
    ],
)
def test_bad_policy_kwargs_name_the_problem(policy_kwargs: dict[str, Any], match: str) -> None:
    with pytest.raises((ValueError, TypeError), match=match):
        QuadraticQ("MlpPolicy", "Pendulum-v1", policy_kwargs=policy_kwargs)


# ------------------------------------------------------------------------------------------- learning


@pytest.mark.slow
def test_learns_identity_env_box() -> None:
    model = QuadraticQ(
        "MlpPolicy", IdentityEnvBox(eps=0.5), learning_rate=1e-3, gamma=0.95, exploration_steps=500, seed=0
    )
    model.learn(1000)
    eval_env = IdentityEnvBox(eps=0.5)
    eval_env.action_space.seed(0)  # its observations are draws from the action space
    evaluate_policy(model, Monitor(eval_env), n_eval_episodes=10, reward_threshold=90, warn=False)


@pytest.mark.slow
def test_recovers_lqr_optimal_feedback() -> None:
    """Scalar discounted LQR, x' = x + u, reward -(x^2 + u^2), gamma 0.9, u in [-2, 2].

    Riccati: P = 1.5884, K = 0.5884, Q* = -2.4296 (u + K x)^2 - P x^2. Tolerances, on x in [-1, 1]:
    the fitted gain within 10 % of K, B(x) within 0.15 (action units) of -K x everywhere, the curvature A
    within 20 % of -(r + gamma b^2 P).
    """
    gamma = 0.9
    solution = solve_discounted_lqr(a=1.0, b=1.0, q=1.0, r=1.0, gamma=gamma)
    assert solution.k == pytest.approx(0.5884, abs=1e-4) and solution.a_coef == pytest.approx(
        -2.4296, abs=1e-4
    )
    model = QuadraticQ(
        "MlpPolicy",
        ScalarLQREnv(a=1.0, b=1.0, q=1.0, r=1.0, u_max=2.0),
        gamma=gamma,
        learning_rate=1e-3,
        tau=0.02,
        learning_starts=200,
        exploration_steps=1500,
        seed=0,
    )
    model.learn(3000)
    x = np.linspace(-1.0, 1.0, 41, dtype=np.float32)[:, None]
    with th.no_grad():
        a, b, _ = model.policy.coefficients(x, action_units=True)
    b_np, a_np = b.numpy()[:, 0], a.numpy()[:, 0]
    gain = -float(np.polyfit(x[:, 0], b_np, 1)[0])
    assert gain == pytest.approx(solution.k, rel=0.10)
    assert np.max(np.abs(b_np + solution.k * x[:, 0])) < 0.15
    assert float(np.mean(a_np)) == pytest.approx(solution.a_coef, rel=0.20)
    np.testing.assert_allclose(model.predict(x, deterministic=True)[0][:, 0], b_np, atol=1e-5)


# -------------------------------------------------------------------------------------------- rl-zoo3


def test_rl_zoo3_trains_and_saves(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    import rl_zoo3.train
    import rl_zoo3.utils

    monkeypatch.setitem(rl_zoo3.utils.ALGOS, "quadratic_q", QuadraticQ)
    argv = [
        "train",
        *("--algo", "quadratic_q", "--env", "Pendulum-v1"),
        *("-conf", str(REPO / "train/hyperparams/zoo_quadratic_q.yml")),
        *("-n", "300", "--eval-freq", "-1", "--seed", "0", "--num-threads", "1", "--verbose", "0"),
        *("-f", str(tmp_path), "-params", "learning_starts:100"),
    ]
    monkeypatch.setattr(sys, "argv", argv)
    rl_zoo3.train.train()
    saved = tmp_path / "quadratic_q" / "Pendulum-v1_1" / "Pendulum-v1.zip"
    model = QuadraticQ.load(saved)
    assert model.num_timesteps == 300 and model.gamma == 0.98 and model.exploration_steps == 10_000
    assert model._n_updates > 0


class _FaultyEnv(_BoxEnv):
    """``_BoxEnv`` (one episode of 1000 steps) whose step ``at`` returns ``value`` as its ``what``.

    :param what: ``"reward"``, ``"observation"`` or ``"reset"`` (the reset observation).
    :param at: the faulty env step (1-based) [steps]
    :param value: the value returned there
    """

    def __init__(self, what: str, at: int = 150, value: float = float("nan")) -> None:
        super().__init__(action_shape=(1,), ep_length=1000)
        self.what, self.at, self.value, self.steps = what, at, value, 0

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict]:
        obs, info = super().reset(seed=seed, options=options)
        if self.what == "reset":
            obs = np.full_like(obs, self.value)
        return obs, info

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict]:
        obs, reward, terminated, truncated, info = super().step(action)
        self.steps += 1
        if self.steps == self.at:
            if self.what == "reward":
                reward = self.value
            elif self.what == "observation":
                obs = obs.copy()
                obs[1] = self.value
        return obs, reward, terminated, truncated, info


@pytest.mark.parametrize(
    ("what", "value", "match"),
    [
        ("reward", float("nan"), "env 0 returned a non-finite reward at env step 150"),
        ("reward", float("-inf"), "non-finite reward at env step 150"),
        ("observation", float("nan"), "env 0 returned a non-finite observation at env step 150"),
        ("observation", float("inf"), "non-finite observation at env step 150"),
        ("reset", float("nan"), "reset observation is not finite"),
    ],
)
def test_non_finite_data_raises_at_the_step_it_happens(what: str, value: float, match: str) -> None:
    from highway_lc_hrl.algos.quadratic_q import NonFiniteError

    env = _FaultyEnv(what, at=150, value=value)
    model = QuadraticQ("MlpPolicy", env, seed=0, **TINY)
    with pytest.raises(NonFiniteError, match=match):
        model.learn(300)
    assert what == "reset" or model.num_timesteps == 150
    for name, p in model.policy.state_dict().items():
        assert th.isfinite(p).all(), name  # nothing non-finite reached the networks
    assert model.replay_buffer is not None and np.isfinite(model.replay_buffer.rewards).all()


def test_non_finite_loss_raises_before_the_update() -> None:
    """Finite rewards of 3e38 overflow the squared TD error: the update is refused, not applied."""
    from highway_lc_hrl.algos.quadratic_q import NonFiniteError

    env = _FaultyEnv("reward", at=50, value=3e38)
    model = QuadraticQ("MlpPolicy", env, seed=0, **{**TINY, "buffer_size": 60, "batch_size": 60})
    model.learn(100)  # warm-up only: no gradient step yet
    before = _params(model)
    with pytest.raises(NonFiniteError, match="TD loss is inf at gradient step 1"):
        model.learn(10, reset_num_timesteps=False)
    _assert_same_params(before, _params(model))


@pytest.mark.parametrize("bound", [1e7, 1e30])
def test_action_bounds_beyond_the_documented_magnitude_are_refused(bound: float) -> None:
    from highway_lc_hrl.algos.quadratic_q import MAX_ACTION_MAGNITUDE

    assert MAX_ACTION_MAGNITUDE == 1e6
    env = _BoxEnv()
    env.action_space = spaces.Box(-bound, bound, shape=(2,), dtype=np.float32)
    with pytest.raises(ValueError, match=r"magnitude <= 1e\+06 \(MAX_ACTION_MAGNITUDE\)"):
        QuadraticQ("MlpPolicy", env)
    env.action_space = spaces.Box(-1e6, 1e6, shape=(2,), dtype=np.float32)
    QuadraticQ("MlpPolicy", env)  # at the limit: accepted


def test_zero_width_action_dimension_is_refused() -> None:
    env = _BoxEnv()
    env.action_space = spaces.Box(np.array([-1.0, 2.0]), np.array([1.0, 2.0]), dtype=np.float32)
    with pytest.raises(ValueError, match="high > low"):
        QuadraticQ("MlpPolicy", env)


@pytest.mark.parametrize("bad", [float("nan"), float("inf")])
def test_predict_refuses_a_non_finite_observation(bad: float) -> None:
    model = QuadraticQ("MlpPolicy", "Pendulum-v1")
    obs = np.array([1.0, 0.0, bad], dtype=np.float32)
    with pytest.raises(ValueError, match="finite observation"):
        model.predict(obs, deterministic=True)
    with pytest.raises(ValueError, match="finite observation"):
        model.predict(np.stack([np.zeros(3, np.float32), obs]))


class _TrainCounter(nn.ReLU):
    """An activation with its own ``train`` (counts the calls), as a user's module might have."""

    calls = 0

    def train(self, mode: bool = True) -> _TrainCounter:
        type(self).calls += 1
        return super().train(mode)


def test_set_training_mode_gives_nn_module_trains_state_and_honours_overrides() -> None:
    """The policy sets every submodule's ``training`` flag directly where all keep
    ``nn.Module.train`` (the same state as ``train(mode)``), and calls ``train`` otherwise."""
    env = IdentityEnvBox(ep_length=10)
    model = QuadraticQ("MlpPolicy", env, learning_starts=10, seed=0)
    policy = model.policy
    for mode in (True, False, True):
        policy.set_training_mode(mode)
        assert policy.training is mode
        assert all(m.training is mode for m in policy.q_net.modules())
        assert not any(m.training for m in policy.q_net_target.modules())  # the target stays in eval
    custom = QuadraticQ("MlpPolicy", env, policy_kwargs={"activation_fn": _TrainCounter}, seed=0)
    custom.policy.set_training_mode(False)
    before = _TrainCounter.calls
    custom.policy.set_training_mode(True)
    assert _TrainCounter.calls > before  # the override ran
    assert all(m.training for m in custom.policy.q_net.modules())
