# Flat DQN baseline (train/flat_dqn.py): SB3 DQN end to end on flat-lane-change-v0, highway-env's
# meta-actions (LANE_LEFT, IDLE, LANE_RIGHT, FASTER, SLOWER) held for decision_period = 10 control
# steps (1 s, the decision layer's period), the hierarchical agent's observation (eq. (1) + a_ego).
# Reward: +10 on completing the lane change into the target lane, -100 on a collision (the project's
# collision_reward), -0.2 per second (FLAT_KEYS in highway_lc_hrl/baselines.py).
# exploration_steps is absolute (epsilon goes 1 -> final over that many learner steps).

# fast: the shipped model (highway_lc_hrl/pretrained/flat-dqn-v0.zip); about 5-10 min on 2 cores.
fast:
  env: {}
  total_timesteps: 30000
  algo:
    learning_rate: 5.0e-4
    buffer_size: 20000
    batch_size: 64
    gamma: 0.95
    learning_starts: 1000
    train_freq: 1
    gradient_steps: 1
    target_update_interval: 500
    exploration_initial_eps: 1.0
    exploration_final_eps: 0.05
    exploration_steps: 15000
    policy_kwargs:
      net_arch: [64, 64]

# paper: the paper's DQN settings (section IV.B: learning rate 5e-4, buffer 5,000, batch 64, epsilon
# 1 -> 0.1 over 300,000 steps) on a longer budget. Not run for the shipped model.
paper:
  env: {}
  total_timesteps: 400000
  algo:
    learning_rate: 5.0e-4
    buffer_size: 5000
    batch_size: 64
    gamma: 0.95
    learning_starts: 1000
    train_freq: 1
    gradient_steps: 1
    target_update_interval: 1000
    exploration_initial_eps: 1.0
    exploration_final_eps: 0.1
    exploration_steps: 300000
    policy_kwargs:
      net_arch: [64, 64]
