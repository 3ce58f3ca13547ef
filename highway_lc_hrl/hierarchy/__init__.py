"""The hierarchy: the decision layer's macro step and SMDP replay buffer, and the composed agent.

The torch-based parts are imported lazily so that making the envs does not import torch.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from highway_lc_hrl.hierarchy.macro_step import LaneChangeDecisionEnv, MacroStepError, MacroStepWrapper

if TYPE_CHECKING:
    from highway_lc_hrl.hierarchy.agent import HierarchicalAgent, LongitudinalModule
    from highway_lc_hrl.hierarchy.smdp_buffer import SMDPReplayBuffer

_LAZY = {
    "HierarchicalAgent": "highway_lc_hrl.hierarchy.agent",
    "LongitudinalModule": "highway_lc_hrl.hierarchy.agent",
    "SMDPReplayBuffer": "highway_lc_hrl.hierarchy.smdp_buffer",
}

__all__ = [
    "HierarchicalAgent",
    "LaneChangeDecisionEnv",
    "LongitudinalModule",
    "MacroStepError",
    "MacroStepWrapper",
    "SMDPReplayBuffer",
]


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'highway_lc_hrl.hierarchy' has no attribute {name!r}")
