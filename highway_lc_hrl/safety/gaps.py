"""Gaps of a lane: the (rear, front) pairs of consecutive vehicles, and the candidates a decision names.

A **gap** of lane ``k`` is a pair ``(rear, front)`` of consecutive perceived vehicles claiming
``k`` (:mod:`highway_lc_hrl.safety.corridor`: in it, or moving into it), ordered along the lane;
either may be absent: the gap behind the last vehicle has no rear, the gap ahead of the first no
front, an empty lane has one gap with neither. Vehicles farther than the perception distance from
the ego are not perceived, so they bound no gap.

The **candidates** of a lane, relative to the ego at longitudinal position ``s``:

- ``beside``: the gap that contains ``s`` (``rear.s < s <= front.s``). Its vehicles are the
  nearest claimers behind and ahead of the ego, the ones the start rule checks, so "beside" is the
  gap a lane change could start into now. (The issue asked for "the gap whose centre is nearest";
  for gaps of unequal lengths that can be the gap behind or ahead of the ego, which the ego is not
  in, and an open gap has no centre: see ``docs/paper-mapping.md``.)
- ``behind``: the next gap behind ``beside`` (it exists when ``beside`` has a rear vehicle: that
  vehicle is its front);
- ``ahead``: the next gap ahead of ``beside`` (it exists when ``beside`` has a front vehicle).

Pure functions of :class:`~highway_lc_hrl.safety.corridor.TrackedVehicle` lists: testable on a
hand-built road without an env.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

from highway_lc_hrl.safety.corridor import TrackedVehicle

#: The candidate gaps a decision may name, in decision order (1, 2, 3 of the ``gaps`` decision space).
CANDIDATES: tuple[str, ...] = ("behind", "beside", "ahead")


@dataclass(frozen=True, slots=True)
class Gap:
    """A gap of one lane: its rear and front vehicles (either may be ``None``).

    :param lane: the lane number (a position in :attr:`Corridor.lanes
        <highway_lc_hrl.safety.corridor.Corridor.lanes>`).
    :param rear: the vehicle behind the gap, or ``None`` (the gap is open behind).
    :param front: the vehicle ahead of the gap, or ``None`` (the gap is open ahead).
    """

    lane: int
    rear: TrackedVehicle | None
    front: TrackedVehicle | None

    @property
    def length(self) -> float:
        """Centre-to-centre distance from the rear to the front vehicle [m]; ``inf`` if open."""
        if self.rear is None or self.front is None:
            return math.inf
        return self.front.s - self.rear.s

    def contains(self, s: float) -> bool:
        """Whether longitudinal position ``s`` [m] lies in the gap (``rear.s < s <= front.s``, as
        :func:`~highway_lc_hrl.safety.corridor.nearest_in_lane` counts a vehicle at ``s`` as ahead)."""
        return (self.rear is None or self.rear.s < s) and (self.front is None or s <= self.front.s)

    def same_vehicles(self, other: Gap) -> bool:
        """Whether both gaps are bounded by the same vehicles (by identity)."""
        return _vehicle(self.rear) is _vehicle(other.rear) and _vehicle(self.front) is _vehicle(other.front)


def _vehicle(t: TrackedVehicle | None) -> object | None:
    return None if t is None else t.vehicle


def lane_gaps(
    tracked: list[TrackedVehicle], lane: int, s: float, perception_distance: float = math.inf
) -> list[Gap]:
    """Every gap of lane ``lane``, from the rearmost to the foremost.

    :param tracked: the tracked vehicles (the ego excluded).
    :param lane: the lane number.
    :param s: the ego's longitudinal position [m] (perception is measured from it).
    :param perception_distance: vehicles farther than this from ``s`` [m] are ignored.
    :return: ``n + 1`` gaps for ``n`` perceived claimers (one open gap for an empty lane).
    """
    claimers = sorted(
        (t for t in tracked if lane in t.lanes and abs(t.s - s) <= perception_distance),
        key=lambda t: t.s,
    )
    bounds: list[TrackedVehicle | None] = [None, *claimers, None]
    return [Gap(lane, rear, front) for rear, front in itertools.pairwise(bounds)]


def candidate_gaps(
    tracked: list[TrackedVehicle], lane: int, s: float, perception_distance: float = math.inf
) -> dict[str, Gap | None]:
    """The candidates of lane ``lane`` (see the module docstring): ``behind``, ``beside``, ``ahead``.

    :param tracked: the tracked vehicles (the ego excluded).
    :param lane: the lane number.
    :param s: the ego's longitudinal position [m].
    :param perception_distance: the perception range [m].
    :return: candidate name -> gap; ``beside`` always exists, ``behind`` / ``ahead`` are ``None``
        when there is no vehicle behind / ahead of the ego in that lane.
    """
    gaps = lane_gaps(tracked, lane, s, perception_distance)
    index = next(i for i, gap in enumerate(gaps) if gap.contains(s))
    return {
        "behind": gaps[index - 1] if index > 0 else None,
        "beside": gaps[index],
        "ahead": gaps[index + 1] if index + 1 < len(gaps) else None,
    }


def find_gap(
    tracked: list[TrackedVehicle],
    lane: int,
    rear: object | None,
    front: object | None,
    s: float,
    perception_distance: float = math.inf,
) -> Gap:
    """The gap bounded by the vehicles ``rear`` and ``front`` now, from fresh tracks.

    A bounding vehicle that no longer claims the lane or is no longer perceived is dropped (the gap
    opens on that side). Vehicles that entered the lane between the two since are not bounds: the
    chosen gap stays the one between the same two vehicles (the start rule still checks the
    nearest claimers).

    :param tracked: the tracked vehicles (the ego excluded).
    :param lane: the lane number.
    :param rear: the vehicle object behind the gap, or ``None``.
    :param front: the vehicle object ahead of the gap, or ``None``.
    :param s: the ego's longitudinal position [m].
    :param perception_distance: the perception range [m].
    """
    found: dict[int, TrackedVehicle] = {}
    for t in tracked:
        if lane in t.lanes and abs(t.s - s) <= perception_distance:
            found[id(t.vehicle)] = t
    new_rear = found.get(id(rear)) if rear is not None else None
    new_front = found.get(id(front)) if front is not None else None
    return Gap(lane, new_rear, new_front)
