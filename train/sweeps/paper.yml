# The paper preset (400k steps per stage) over 3 training seeds.
# python -m train.sweep train/sweeps/paper.yml
name: paper
target: pipeline
preset: paper
seeds: [0, 1, 2]
report_every: 20000
eval_episodes: 100
cpus_per_trial: 1
