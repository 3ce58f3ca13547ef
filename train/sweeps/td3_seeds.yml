# The fast pipeline with SB3 TD3 modules in place of QuadraticQ, over 3 training seeds (the `td3`
# agent of the report; issue 10 asks for its spread over seeds too).
# python -m train.sweep train/sweeps/td3_seeds.yml   (2 trials at a time on 2 cores)
name: td3_seeds
target: pipeline
preset: fast
module_algorithm: TD3
seeds: [0, 1, 2]
report_every: 5000
eval_episodes: 100
cpus_per_trial: 1
