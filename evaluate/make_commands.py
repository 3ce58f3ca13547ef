"""The commands that make the shipped models (printed when one is missing, run by
``python -m evaluate.report --train-missing``).

A module of its own, outside :func:`evaluate.core.source_fingerprint`: these strings do not change
any evaluation's numbers, so naming the command of a newly shipped model does not invalidate the
report's cached cells. ``tests/test_evaluate.py`` checks each against its bundle's manifest.
"""

from __future__ import annotations

#: Agent -> the command that makes its shipped model.
MAKE_COMMANDS: dict[str, str] = {
    "hrl": "python -m train.pipeline --seed 4 --preset fast --install",
    "td3": "python -m train.pipeline --seed 1 --preset fast --module-algorithm TD3 --install",
    "flat-dqn": "python -m train.flat_dqn --seed 0 --preset fast --install",
}
MAKE_COMMANDS["hrl-now"] = MAKE_COMMANDS["hrl"]  # the ablation runs the hrl bundle
