# A small search over the gap-adjustment module's learning rate and its reward weights
# (eq. (11)-(12): w_dis, w_dv), Optuna's TPE through Ray Tune, ASHA stopping poor trials early
# on the success rate of the training episodes (reported every 10,000 steps).
# python -m train.sweep train/sweeps/gap_adjustment_lr.yml
name: gap_adjustment_lr
target: gap_adjustment
preset: fast
seeds: [0]
searcher: optuna
num_samples: 12
metric: success_rate
mode: max
scheduler: {type: asha, grace_period: 4, reduction_factor: 2, max_t: 12}
report_every: 10000
eval_episodes: 50
space:
  gap_adjustment.algo.learning_rate: {loguniform: [1.0e-4, 2.0e-3]}
  gap_adjustment.env.gap_adjustment_reward_weights: {choice: [[0.05, 0.1], [0.02, 0.1], [0.05, 0.3]]}
