# The fast preset: the paper's learning rate (5e-4), replay buffer (5,000), batch (64), epsilon
# 1 -> 0.1 and networks (Fig. 3), with shorter runs (epsilon decayed over 20,000 steps instead of
# 300,000) so that `python -m train.pipeline --preset fast --parallel` fits in 30 minutes on 2 cores.
# Every choice the paper leaves open is listed, with its reason, in docs/paper-mapping.md.

# The comfort floor (docs/paper-mapping.md, "Modules trained under the floor"): every stage learns
# with the learned modules' deceleration command floored at -2.5 m/s^2 (the safety layer's braking is
# not floored), so the shipped modules brake like an ACC (ISO 15622). The paper preset keeps the
# paper's setting (no floor).
env:
  deceleration_limit: 2.5

car_following:
  total_timesteps: 80000
  algo:
    learning_rate: 5.0e-4
    buffer_size: 5000
    batch_size: 64
    gamma: 0.95
    learning_starts: 1000
    exploration_initial_eps: 1.0
    exploration_final_eps: 0.1
    exploration_steps: 20000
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
  total_timesteps: 120000
  algo:
    learning_rate: 5.0e-4
    buffer_size: 5000
    batch_size: 64
    gamma: 0.98
    learning_starts: 1000
    exploration_initial_eps: 1.0
    exploration_final_eps: 0.1
    exploration_steps: 20000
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
  # The training envs' traffic, drawn per episode (train/env_profiles.py): half the episodes the
  # paper's (the defaults), the rest denser traffic whose drivers keep their own IDM time headway,
  # so the decision layer learns which gap to take when gaps are short and when they stay short
  # (docs/paper-mapping.md, "Where dense fails", "Drivers who keep short gaps"). Evaluation is
  # unaffected.
  env_profiles:
    - weight: 0.5
      env: {}
    - weight: 0.25
      env:
        vehicles_count: 12
        traffic_headway_range: [1.0, 2.5]
        gap_length_range: [30.0, 80.0]
        traffic_time_headway_range: [1.0, 2.0]
    - weight: 0.25
      env:
        vehicles_count: 16
        traffic_headway_range: [0.7, 1.6]
        gap_length_range: [15.0, 50.0]
        traffic_time_headway_range: [0.8, 1.5]
  # The bundle's agent keeps its lane for at most 5 s per episode, then chooses among the gaps
  # (HierarchicalAgent keep_budget; the DQN's training is unchanged; docs/paper-mapping.md, "A budget
  # for waiting": SUMO Krauss dense 57 -> 65 % over three seeds, highway-env's scenarios level).
  keep_budget: 5.0
  # The executor aligns the ego in a chosen gap that fits the start rule and keeps that gap against
  # a decision naming another one (docs/paper-mapping.md, "Aligning in the gap": dense 95.0 -> 97.8 %
  # on development seeds over five training seeds with the layers trained without them, "Training
  # the decision layer with the alignment" for layers trained with them). The decision layer learns
  # with them on, so the bundle runs with what it learned on; the module stages never see them.
  env:
    gap_alignment: 1.5
    gap_commitment: true
  # 120,000 decisions: at 60,000 the greedy layers complete fewer lane changes (nominal 97.8 against
  # 99.2 %, dense 92.2 against 95.0 % over five seeds), although the training returns level off by
  # then (docs/paper-mapping.md, "Training length of the decision layer").
  total_timesteps: 120000
  # Two training envs (SubprocVecEnv, one per core): the env, not the DQN, is this stage's cost.
  # SB3 applies gradient_steps per vectorised step, so 2 keeps one update per 4 decisions; epsilon
  # and the target period count decisions (README, Speed: 1.6x the decisions/s, learning inside
  # the same seed's intervals). Bundles trained before 2026-12-24, the shipped ones among them, used
  # one env: `--n-envs 1 --set decision.algo.gradient_steps=1` reproduces them.
  n_envs: 2
  algo:
    learning_rate: 5.0e-4
    buffer_size: 5000
    batch_size: 64
    gamma: 0.99
    gradient_steps: 2
    learning_starts: 1000
    exploration_initial_eps: 1.0
    exploration_final_eps: 0.1
    exploration_steps: 20000
    target_update_interval: 1000
    policy_kwargs:
      net_arch: [64, 64]
      optimizer_kwargs: {fused: true}

# The flat DQN baseline (train/flat_dqn.py): SB3 DQN end to end on flat-lane-change-v0, highway-env's
# meta-actions (LANE_LEFT, IDLE, LANE_RIGHT, FASTER, SLOWER) held for decision_period = 10 control
# steps (1 s, the decision layer's period), the hierarchical agent's observation (eq. (1) + a_ego).
# Reward: +10 on completing the lane change into the target lane, -100 on a collision (the project's
# collision_reward), -0.2 per second (FLAT_KEYS in highway_lc_hrl/baselines.py). The shipped model
# (the bundle highway_lc_hrl/pretrained/flat-dqn-v0/); about 5-10 min on 2 cores.
flat_dqn:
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
