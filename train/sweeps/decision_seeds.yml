# The fast preset's decision layer retrained over each seed's own modules (`modules_from`, {seed}:
# the trial's seed), as `python -m train.pipeline --seed N --preset fast --modules-from
# models/seeds/hrl/seed-N` does for one seed: for an env or decision-layer change that the modules'
# tasks do not read (docs/paper-mapping.md, "The decision layers retrained in the env they run in").
# python -m train.sweep train/sweeps/decision_seeds.yml
# The decision stage runs two env processes (decision.n_envs: 2), so one trial at a time fills 2 cores.
name: decision_seeds
target: decision
preset: fast
modules_from: models/seeds/hrl/seed-{seed}
seeds: [0, 1, 2, 3, 4]
report_every: 5000
eval_episodes: 100
cpus_per_trial: 2
