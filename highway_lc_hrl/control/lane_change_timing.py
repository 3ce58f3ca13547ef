"""How long a lane change, an abort or an emergency abort takes: ``t`` of the paper's eq. (5) and of
the quintic (eq. 14-16), chosen by comfort bounds (interpretation 3 of the execution layer in
``docs/paper-mapping.md``). Pure math over :func:`~highway_lc_hrl.control.quintic.comfortable_duration`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from highway_lc_hrl.control.quintic import REST_TO_REST_PEAK_ACCELERATION, comfortable_duration

__all__ = ["LaneChangeTiming", "positive"]


def positive(name: str, value: float) -> float:
    """``value`` as a float, checked finite and > 0 (the check of every timing and ego parameter).

    :raises ValueError: naming ``name`` otherwise.
    """
    v = float(value)
    if not (math.isfinite(v) and v > 0.0):
        raise ValueError(f"{name} must be a finite number > 0, got {value!r}")
    return v


@dataclass(frozen=True, slots=True)
class LaneChangeTiming:
    """The duration policy of a manoeuvre (the ego's comfort policy).

    :param fixed_duration: fixed manoeuvre duration [s] for lane changes and aborts; ``None``
        (default) for the comfort policy: the shortest duration, on a 0.05 s grid in
        ``[min_lane_change_duration, max_lane_change_duration]``, whose planned lateral acceleration
        and jerk stay within ``design_lateral_acceleration`` / ``design_lateral_jerk``.
    :param design_lateral_acceleration: planning bound on the reference's lateral acceleration
        [m/s^2]; the default 1.5 is half the ISO 11270 limit of 3.
    :param design_lateral_jerk: planning bound on the reference's (instantaneous) lateral jerk
        [m/s^3]; the default 2.5 is half the ISO 11270 limit of 5 (0.5 s average). With the defaults
        a 3.75 m lane change takes 4.5 s.
    :param min_lane_change_duration: shortest lane-change duration [s].
    :param max_lane_change_duration: longest lane-change or abort duration [s].
    :param abort_lateral_acceleration: planning bound for aborts [m/s^2] (an abort is evasive: it
        uses bounds nearer the ISO limits, since a longer abort travels further into the lane it
        abandons).
    :param abort_lateral_jerk: planning bound for aborts [m/s^3].
    :param min_abort_duration: shortest abort duration [s].
    :param emergency_lateral_acceleration: planning bound for emergency aborts [m/s^2] (the safety
        layer's response to a vehicle entering the target lane: the ISO 11270 comfort limit of 3
        does not bind an evasive manoeuvre).
    :param emergency_lateral_jerk: planning bound for emergency aborts [m/s^3].
    :param min_emergency_duration: shortest emergency abort duration [s].
    :param design_speed: a lane change is at least as long (in x) as one whose path keeps the
        lateral acceleration within ``design_lateral_acceleration`` at this speed [m/s] (15 m/s:
        57 m for a 3.75 m lane), so that a lane change started slowly stays gentle when the ego
        speeds up on it (the path is tracked whatever the speed); ``None`` for no such bound. It
        binds below about 12.7 m/s (the default 4.5 s at 57 m) and never beyond
        ``max_lane_change_duration``.
    :raises ValueError: for a bound that is not a finite number > 0, or a longest duration shorter
        than a shortest one.
    """

    fixed_duration: float | None = None
    design_lateral_acceleration: float = 1.5
    design_lateral_jerk: float = 2.5
    min_lane_change_duration: float = 4.0
    max_lane_change_duration: float = 10.0
    abort_lateral_acceleration: float = 2.5
    abort_lateral_jerk: float = 5.0
    min_abort_duration: float = 2.0
    emergency_lateral_acceleration: float = 4.0
    emergency_lateral_jerk: float = 10.0
    min_emergency_duration: float = 1.0
    design_speed: float | None = 15.0

    def __post_init__(self) -> None:
        for name in self.__slots__:
            value = getattr(self, name)
            if value is None and name in ("fixed_duration", "design_speed"):
                continue
            label = "lane_change_duration" if name == "fixed_duration" else name
            object.__setattr__(self, name, positive(label, value))  # frozen: the checked float
        if self.max_lane_change_duration < max(self.min_lane_change_duration, self.min_abort_duration):
            raise ValueError(
                "max_lane_change_duration must be >= min_lane_change_duration and min_abort_duration"
            )

    def duration(
        self,
        start: tuple[float, float, float],
        target_y: float,
        *,
        abort: bool,
        emergency: bool = False,
        longitudinal_speed: float = 0.0,
    ) -> float:
        """The duration [s] of a manoeuvre from ``start`` = (y [m], dy/dt [m/s], d2y/dt2 [m/s^2]) to
        the lane centre ``target_y`` [m] at rest laterally.

        :param abort: plan with the abort bounds.
        :param emergency: plan with the emergency bounds (before ``abort``).
        :param longitudinal_speed: dx/dt [m/s] the path is planned at (``design_speed``'s length
            floor applies to lane changes when it is > 0).
        """
        if self.fixed_duration is not None:
            return self.fixed_duration
        if emergency:
            return comfortable_duration(
                start,
                target_y,
                max_acceleration=self.emergency_lateral_acceleration,
                max_jerk=self.emergency_lateral_jerk,
                min_duration=self.min_emergency_duration,
                max_duration=self.max_lane_change_duration,
            )
        if abort:
            return comfortable_duration(
                start,
                target_y,
                max_acceleration=self.abort_lateral_acceleration,
                max_jerk=self.abort_lateral_jerk,
                min_duration=self.min_abort_duration,
                max_duration=self.max_lane_change_duration,
            )
        duration = comfortable_duration(
            start,
            target_y,
            max_acceleration=self.design_lateral_acceleration,
            max_jerk=self.design_lateral_jerk,
            min_duration=self.min_lane_change_duration,
            max_duration=self.max_lane_change_duration,
        )
        if self.design_speed is not None and longitudinal_speed > 0.0:
            # The path y(x) is tracked whatever the speed: a lane change started slowly must stay
            # gentle if the ego speeds up.
            length = self.floor_length(abs(target_y - start[0]))
            duration = min(max(duration, length / longitudinal_speed), self.max_lane_change_duration)
        return duration

    def floor_length(self, width: float) -> float:
        """The shortest lane-change path [m] in x that ``design_speed`` asks for over ``width`` [m]:
        the length whose peak lateral acceleration at ``design_speed`` is
        ``design_lateral_acceleration`` (the quintic's peak ``y''(x)`` is ``5.77 W / L^2``); 0
        without ``design_speed``."""
        if self.design_speed is None:
            return 0.0
        peak = REST_TO_REST_PEAK_ACCELERATION
        return self.design_speed * math.sqrt(peak * abs(width) / self.design_lateral_acceleration)
