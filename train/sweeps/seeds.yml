# The fast pipeline over 5 training seeds (issue: several seeds are a result, one is not).
# python -m train.sweep train/sweeps/seeds.yml   (2 trials at a time on 2 cores)
# The fast preset's decision stage runs two env processes (decision.n_envs: 2): with two trials
# at once both trials share the two cores then; cpus_per_trial: 2 runs one trial at a time instead.
name: seeds
target: pipeline
preset: fast
seeds: [0, 1, 2, 3, 4]
report_every: 5000
eval_episodes: 100
cpus_per_trial: 1
