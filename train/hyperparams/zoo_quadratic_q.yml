# rl-baselines3-zoo hyperparameters for QuadraticQ (highway_lc_hrl.algos.quadratic_q).
# rl-zoo3 knows only its own algorithms: register this one first (rl_zoo3.utils.ALGOS["quadratic_q"] =
# QuadraticQ), then call rl_zoo3.train.train() with `--algo quadratic_q -conf <this file>` (see the README).
# Keys are QuadraticQ constructor arguments, plus the zoo's own (n_timesteps, policy, noise_type, ...).

# Control benchmark, used by benchmarks/quadratic_q_vs_td3.py. Not from the paper: a budget of 20k steps
# (as rl-zoo3's TD3 entry for Pendulum-v1) needs a shorter epsilon decay than the paper's 300k steps, a
# larger buffer and gamma 0.98 (also rl-zoo3's TD3 value for this task).
Pendulum-v1:
  n_timesteps: 20000
  policy: 'MlpPolicy'
  gamma: 0.98
  learning_rate: !!float 1e-3
  buffer_size: 200000
  learning_starts: 1000
  batch_size: 64
  exploration_initial_eps: 1.0
  exploration_final_eps: 0.1
  exploration_steps: 10000

# The paper's adjustment layer (section IV.B): learning rate 5e-4, replay buffer 5000, batch 64,
# epsilon 1 -> 0.1 over 300,000 steps, networks of Fig. 3, C initialised at -60. Not in the paper:
# gamma 0.95, learning_starts 1000, 400k steps (the choices of train/hyperparams/paper.yml).
# Pass `--gym-packages highway_lc_hrl` so that rl-zoo3 finds the env.
car-following-v0:
  n_timesteps: !!float 4e5
  policy: 'MlpPolicy'
  gamma: 0.95
  learning_starts: 1000
  learning_rate: !!float 5e-4
  buffer_size: 5000
  batch_size: 64
  exploration_initial_eps: 1.0
  exploration_final_eps: 0.1
  exploration_steps: 300000
  policy_kwargs: "dict(net_arch=dict(a=[150], b=[200, 200], c=[150]), initial_c=-60.0)"
