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
