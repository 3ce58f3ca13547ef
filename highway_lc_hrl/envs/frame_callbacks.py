"""The env's per-frame callbacks: the public seam the metrics and video recorders subscribe to.

:class:`FrameCallbacks` is a mixin of :class:`~highway_lc_hrl.envs.base.LaneChangeBaseEnv`; the env
calls :meth:`FrameCallbacks.run_frame_callbacks` after each simulation frame of a control step.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable
from typing import Any

__all__ = ["FrameCallback", "FrameCallbacks"]

#: A per-frame callback: called with the env after every simulation frame (see
#: :meth:`FrameCallbacks.add_frame_callback`).
FrameCallback = Callable[[Any], None]


class FrameCallbacks:
    """Per-frame callbacks of an env (a mixin: each env keeps its own registry).

    The env calls :meth:`run_frame_callbacks` after each simulation frame of a control step.
    """

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        self._frame_callbacks: dict[int, FrameCallback] = {}
        self._frame_callback_ids = itertools.count()
        super().__init__(*args, **kwargs)

    def add_frame_callback(self, callback: FrameCallback) -> int:
        """Call ``callback(env)`` after every simulation frame, from now on (across resets).

        A frame is one ``road.step(dt)`` of ``dt = 1 / simulation_frequency`` s inside a control step;
        the callback runs right after it, with ``env.steps`` already counting the frame; for the frame
        that ends a control step, after that step's bookkeeping (executor, measurements, events), so
        that what it sees (a rendered frame, the phase) is the state the step returns. Callbacks run
        in the order they were added; one may remove itself.

        :param callback: the function to call, with this env as its argument.
        :return: a handle for :meth:`remove_frame_callback`.
        """
        handle = next(self._frame_callback_ids)
        self._frame_callbacks[handle] = callback
        return handle

    def run_frame_callbacks(self) -> None:
        """Call every registered callback with this env (the env does, after each frame)."""
        for callback in tuple(self._frame_callbacks.values()):
            callback(self)

    def remove_frame_callback(self, handle: int) -> None:
        """Stop calling the callback that :meth:`add_frame_callback` returned ``handle`` for.

        :param handle: the handle.
        :raises KeyError: for a handle that is not (or no longer) registered.
        """
        if handle not in self._frame_callbacks:
            raise KeyError(f"no frame callback with handle {handle!r}")
        del self._frame_callbacks[handle]
