# The paper's settings (section IV.B): learning rate 5e-4, replay buffer 5,000, batch 64, epsilon
# decayed from 1 to 0.1 over 300,000 steps, the Q-function networks of Fig. 3 (A: 150, B: 200-200,
# C: 150, C initialised at -60), a decision Q-network with two fully connected layers.
# What the paper leaves open (discount, training length, learning starts, target updates, layer
# width of the DQN) is chosen here and listed in docs/paper-mapping.md.

env: {}

car_following:
  total_timesteps: 400000
  algo:
    learning_rate: 5.0e-4
    buffer_size: 5000
    batch_size: 64
    gamma: 0.95
    learning_starts: 1000
    exploration_initial_eps: 1.0
    exploration_final_eps: 0.1
    exploration_steps: 300000
    policy_kwargs:
      net_arch: {a: [150], b: [200, 200], c: [150]}
      initial_c: -60.0
      optimizer_kwargs: {fused: true}

  td3:
    learning_rate: 5.0e-4
    buffer_size: 5000
    batch_size: 64
    gamma: 0.95
    learning_starts: 1000
    action_noise_std: 0.1
    policy_kwargs:
      net_arch: [128, 128]
      optimizer_kwargs: {fused: true}

gap_adjustment:
  total_timesteps: 400000
  algo:
    learning_rate: 5.0e-4
    buffer_size: 5000
    batch_size: 64
    gamma: 0.95
    learning_starts: 1000
    exploration_initial_eps: 1.0
    exploration_final_eps: 0.1
    exploration_steps: 300000
    policy_kwargs:
      net_arch: {a: [150], b: [200, 200], c: [150]}
      initial_c: -60.0
      optimizer_kwargs: {fused: true}

  td3:
    learning_rate: 5.0e-4
    buffer_size: 5000
    batch_size: 64
    gamma: 0.95
    learning_starts: 1000
    action_noise_std: 0.1
    policy_kwargs:
      net_arch: [128, 128]
      optimizer_kwargs: {fused: true}

decision:
  reward_scale: 0.05  # DQN's Huber loss learns values of order 1; the logs keep the true rewards
  total_timesteps: 400000
  algo:
    learning_rate: 5.0e-4
    buffer_size: 5000
    batch_size: 64
    gamma: 0.95
    learning_starts: 1000
    exploration_initial_eps: 1.0
    exploration_final_eps: 0.1
    exploration_steps: 300000
    target_update_interval: 1000
    policy_kwargs:
      net_arch: [64, 64]
      optimizer_kwargs: {fused: true}

# The flat DQN baseline (train/flat_dqn.py, see fast.yml) with the paper's DQN settings (section
# IV.B: learning rate 5e-4, buffer 5,000, batch 64, epsilon 1 -> 0.1 over 300,000 steps) on a longer
# budget. Not run for the shipped model.
flat_dqn:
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

# highway-env's canonical learning recipe (train/highway_dqn.py), the peer of highway-lane-change-v0:
# scripts/sb3_highway_dqn.py of the HighwayEnv repository, unchanged: SB3 DQN on highway-fast-v0
# with its own Kinematics observation and DiscreteMetaAction, MLP [256, 256], lr 5e-4, buffer
# 15,000, learning_starts 200, batch 32, gamma 0.8, train_freq 1, one gradient step, target update
# every 50 steps, 20,000 steps; epsilon as SB3's defaults (1 -> 0.05 over 10 % of the run). The
# same in both presets: it is the recipe a highway-env user would run.
highway_dqn:
  total_timesteps: 20000
  algo:
    learning_rate: 5.0e-4
    buffer_size: 15000
    learning_starts: 200
    batch_size: 32
    gamma: 0.8
    train_freq: 1
    gradient_steps: 1
    target_update_interval: 50
    exploration_initial_eps: 1.0
    exploration_final_eps: 0.05
    exploration_steps: 2000
    policy_kwargs:
      net_arch: [256, 256]

# The decision layer on highway-lane-change-v0 (train/highway.py): the learner and budget of
# highway-env's recipe above (MLP [256, 256], lr 5e-4, buffer 15,000, batch 32, target update 50,
# 20,000 decisions of 1 s, epsilon 1 -> 0.05 over 2,000), so that the comparison isolates the
# hierarchy; gamma 0.978 per 0.1 s control step is the recipe's 0.8 per 1 s decision (0.978^10).
# The env's rewards are highway-env's own (per control step, in [0, 1]): no reward scale.
highway_decision:
  total_timesteps: 20000
  algo:
    learning_rate: 5.0e-4
    buffer_size: 15000
    learning_starts: 200
    batch_size: 32
    gamma: 0.978
    train_freq: 1
    gradient_steps: 1
    target_update_interval: 50
    exploration_initial_eps: 1.0
    exploration_final_eps: 0.05
    exploration_steps: 2000
    policy_kwargs:
      net_arch: [256, 256]
