"""Evaluation scripts: ``python -m evaluate`` (one agent on one scenario), ``python -m evaluate.figures``
(the paper's Fig. 6-8), ``python -m evaluate.report`` (every agent on every scenario -> docs/results.md).

They only orchestrate: the metrics are :mod:`highway_lc_hrl.metrics`, the baselines
:mod:`highway_lc_hrl.baselines`, the scenarios :mod:`highway_lc_hrl.envs.scenarios`.
"""
