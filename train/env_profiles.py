"""Traffic profiles: a training distribution over env configs, one drawn per episode.

A stage section of a preset may hold ``env_profiles``, a list of ``{weight, env}`` entries: at every
reset a training env draws one entry with probability ``weight / sum(weights)`` and starts the
episode with its ``env`` keys over the stage's env config (``reset(options={"config": ...})``, the
env's own seam). The decision layer of the fast preset learns this way over light and dense
traffic (``docs/paper-mapping.md``, "Where ``dense`` fails"); the paper trains on one scenario.

Only training draws profiles: the bundle's ``manifest.json`` keeps the stage's env config, so an
evaluation of the trained agent meets the scenario it is asked for, not the mix. The draws use their
own generator, seeded by the env's seeded reset (``reset(seed=s)``; later resets continue it), so a
training seed gives the same sequence of profiles and the same episodes.
"""

from __future__ import annotations

import copy
from collections.abc import Mapping, Sequence
from typing import Any

import gymnasium as gym
import numpy as np

from highway_lc_hrl.envs.config import merge_config
from highway_lc_hrl.envs.validation import validate_config
from train.common import merge_env_keys
from train.presets import check_env_profiles

__all__ = ["EnvProfiles"]

#: Mixed into the reset seed, so that the profile draws do not replay the env's own random stream.
_STREAM = 0x9F0F11E5


class EnvProfiles(gym.Wrapper):
    """Start each episode of a ``highway_lc_hrl`` env under one of several config profiles.

    Every profile sets the same keys (the union over the profiles; a key a profile leaves out takes
    the value the env had when wrapped), so no profile leaks into the next episode.

    :param env: an env whose base is a :class:`~highway_lc_hrl.envs.base.LaneChangeBaseEnv` (or a
        wrapper of one, such as ``lane-change-decision-v0``), passing ``reset``'s ``options`` on.
    :param profiles: ``[{"weight": w, "env": {key: value}}, ...]``, weights > 0.
    :raises ValueError: for a malformed profile, or one whose keys or values the env rejects (named).
    """

    def __init__(self, env: gym.Env, profiles: Sequence[Mapping[str, Any]]) -> None:
        super().__init__(env)
        checked = check_env_profiles("EnvProfiles", profiles)
        base = env.unwrapped
        config = getattr(base, "config", None)
        if not isinstance(config, dict) or not hasattr(base, "pending_config"):
            raise ValueError(f"EnvProfiles needs a highway_lc_hrl lane-change env, got {type(base).__name__}")
        keys = sorted({key for entry in checked for key in entry["env"]})
        self.overlays: list[dict[str, Any]] = []
        for i, entry in enumerate(checked):
            overlay = {key: copy.deepcopy(entry["env"].get(key, config.get(key))) for key in keys}
            candidate = copy.deepcopy(config)
            try:
                merge_config(candidate, overlay)
                validate_config(candidate)
            except ValueError as exc:
                raise ValueError(f"env_profiles[{i}]: {exc}") from exc
            self.overlays.append(overlay)
        weights = np.array([entry["weight"] for entry in checked], dtype=float)
        #: probability of each profile
        self.probabilities: np.ndarray = weights / weights.sum()
        self._rng = np.random.default_rng(_STREAM)
        #: index of the running episode's profile (None before the first reset)
        self.profile: int | None = None

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[Any, dict]:
        """Draw a profile and reset the env under it; ``info["env_profile"]`` is its index.

        :param seed: the episode's seed; it also reseeds the profile draws.
        :param options: passed on; a ``"config"`` in it applies over the profile.
        :raises ValueError: for an ``options["config"]`` the env rejects.
        """
        if seed is not None:
            self._rng = np.random.default_rng([_STREAM, int(seed)])
        self.profile = int(self._rng.choice(len(self.overlays), p=self.probabilities))
        config = merge_env_keys(self.overlays[self.profile], (options or {}).get("config") or {})
        obs, info = self.env.reset(seed=seed, options={**(options or {}), "config": config})
        info["env_profile"] = self.profile
        return obs, info
