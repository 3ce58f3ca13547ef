"""The paper's straight road as a SUMO network, and the map between the two simulators' frames.

highway-env (this package's road, :func:`~highway_lc_hrl.road.straight_road_network`): lane ``k``
is centred on ``y = k w`` (``w`` = ``lane_width``), ``y`` points to the driver's right (down on
screen), lane 0 is the leftmost; a vehicle's position is its centre, its heading ``theta`` [rad] is
measured from +x towards +y.

SUMO: one edge ``seg`` from ``(x_start, 0)`` to ``(x_end, 0)`` with ``lanes_count`` lanes of width
``w`` spread to its right (``spreadType="right"``), so ``y`` points up and SUMO's lane 0 is the
rightmost; a vehicle's position is the middle of its front bumper, its angle [deg] is a compass
angle (0 north, 90 east, clockwise).

So our lane ``k`` is SUMO's lane ``n - 1 - k``; ``x`` is the same in both; ``y_sumo = y_left - y``
with ``y_left`` the centre of SUMO's leftmost lane; ``angle = 90 + degrees(theta)``; and the front
bumper lies ``L / 2`` ahead of the centre along the heading. :class:`FrameMap` holds these maps
(pure functions, tested both ways); :func:`build_network` writes the network with SUMO's own
``netconvert`` (shipped in the ``eclipse-sumo`` wheel) and caches it per geometry.
"""

from __future__ import annotations

import hashlib
import math
import subprocess
from dataclasses import dataclass
from pathlib import Path

#: The edge's id, and SUMO's id of its lane ``i`` (counted from the right).
EDGE_ID = "seg"
#: Length [m] to which the network's ends are rounded out, so that most episodes share one file.
EXTENT_STEP = 500.0


def sumo_lane_id(sumo_index: int) -> str:
    """SUMO's id of lane ``sumo_index`` of the edge (0 is the rightmost)."""
    return f"{EDGE_ID}_{sumo_index}"


@dataclass(frozen=True, slots=True)
class FrameMap:
    """The map between highway-env's and SUMO's frames (see the module docstring).

    :param lanes_count: number of lanes [-].
    :param lane_width: lane width w [m].
    :param x_start: x where the lanes start [m] (SUMO's lane positions are measured from it).
    """

    lanes_count: int
    lane_width: float
    x_start: float

    @property
    def y_left(self) -> float:
        """SUMO's y [m] of the centre of its leftmost lane (our lane 0)."""
        return -0.5 * self.lane_width

    def sumo_lane(self, lane: int) -> int:
        """SUMO's lane index of our lane ``lane``.

        :raises ValueError: for a lane that is not on the road.
        """
        if not 0 <= lane < self.lanes_count:
            raise ValueError(f"lane {lane} is not on a road of {self.lanes_count} lanes")
        return self.lanes_count - 1 - lane

    def our_lane(self, sumo_index: int) -> int:
        """Our lane number of SUMO's lane ``sumo_index``."""
        return self.lanes_count - 1 - sumo_index

    def to_sumo(self, x: float, y: float, heading: float, length: float) -> tuple[float, float, float]:
        """A vehicle's pose in SUMO's frame.

        :param x: centre x [m] (ours).
        :param y: centre y [m] (ours, to the right).
        :param heading: heading [rad] (ours).
        :param length: vehicle length [m].
        :return: (front bumper x [m], front bumper y [m], compass angle [deg]).
        """
        half = 0.5 * length
        front_x = x + half * math.cos(heading)
        front_y = y + half * math.sin(heading)
        return front_x, self.y_left - front_y, 90.0 + math.degrees(heading)

    def from_sumo(
        self, front_x: float, front_y: float, angle: float, length: float
    ) -> tuple[float, float, float]:
        """A SUMO pose in our frame (the inverse of :meth:`to_sumo`).

        :param front_x: front bumper x [m] (SUMO).
        :param front_y: front bumper y [m] (SUMO, up).
        :param angle: compass angle [deg].
        :param length: vehicle length [m].
        :return: (centre x [m], centre y [m], heading [rad] in (-pi, pi]).
        """
        heading = math.radians(angle - 90.0)
        heading = math.atan2(math.sin(heading), math.cos(heading))
        y_front = self.y_left - front_y
        half = 0.5 * length
        return front_x - half * math.cos(heading), y_front - half * math.sin(heading), heading

    def depart_position(self, x: float, length: float) -> float:
        """SUMO's ``departPos`` [m] of a vehicle centred at ``x`` [m] on a lane, heading along it:
        its front bumper's distance from the lane start."""
        return x - self.x_start + 0.5 * length


def rounded_extent(start: float, end: float, step: float = EXTENT_STEP) -> tuple[float, float]:
    """``(start, end)`` [m] rounded out to multiples of ``step`` [m]."""
    return math.floor(start / step) * step, math.ceil(end / step) * step


def build_network(
    directory: Path,
    lanes_count: int,
    lane_width: float,
    x_start: float,
    x_end: float,
    speed_limit: float,
) -> Path:
    """The SUMO network of the straight road (see the module docstring), built by ``netconvert``
    once per geometry into ``directory`` and reused after.

    :param directory: where the network files go (created if missing).
    :param lanes_count: number of lanes [-], >= 1.
    :param lane_width: lane width [m], > 0.
    :param x_start: x of the lanes' start [m].
    :param x_end: x of their end [m], > ``x_start``.
    :param speed_limit: the lanes' speed [m/s], > 0.
    :return: the ``.net.xml`` file.
    :raises ValueError: for a bad geometry.
    :raises RuntimeError: when ``netconvert`` fails (its message included).
    """
    if lanes_count < 1:
        raise ValueError(f"lanes_count must be >= 1, got {lanes_count!r}")
    if not (math.isfinite(lane_width) and lane_width > 0):
        raise ValueError(f"lane_width must be > 0 m, got {lane_width!r}")
    if not (math.isfinite(x_start) and math.isfinite(x_end) and x_end > x_start):
        raise ValueError(f"the road must end after it starts, got x_start={x_start!r}, x_end={x_end!r}")
    if not (math.isfinite(speed_limit) and speed_limit > 0):
        raise ValueError(f"speed_limit must be > 0 m/s, got {speed_limit!r}")
    key = f"{lanes_count}|{lane_width!r}|{x_start!r}|{x_end!r}|{speed_limit!r}"
    name = hashlib.sha256(key.encode()).hexdigest()[:16]
    directory.mkdir(parents=True, exist_ok=True)
    net = directory / f"road-{name}.net.xml"
    if net.exists():
        return net
    nodes = directory / f"road-{name}.nod.xml"
    edges = directory / f"road-{name}.edg.xml"
    nodes.write_text(
        "<nodes>\n"
        f'  <node id="start" x="{x_start!r}" y="0.0"/>\n'
        f'  <node id="end" x="{x_end!r}" y="0.0"/>\n'
        "</nodes>\n"
    )
    edges.write_text(
        f'<edges>\n  <edge id="{EDGE_ID}" from="start" to="end" numLanes="{lanes_count}" '
        f'speed="{speed_limit!r}" width="{lane_width!r}" spreadType="right"/>\n</edges>\n'
    )
    partial = net.with_suffix(".partial.xml")
    command = [
        netconvert_binary(),
        "--node-files",
        str(nodes),
        "--edge-files",
        str(edges),
        "--output-file",
        str(partial),
        "--offset.disable-normalization",
        "true",
        "--no-turnarounds",
        "true",
        "--precision",
        "6",
        "--no-warnings",
        "true",
    ]
    result = subprocess.run(command, capture_output=True, text=True, check=False)
    if result.returncode != 0 or not partial.exists():
        raise RuntimeError(
            f"netconvert failed ({result.returncode}): {result.stderr.strip() or result.stdout}"
        )
    partial.replace(net)  # atomic: a concurrent builder never reads half a file
    return net


def netconvert_binary() -> str:
    """The path of SUMO's ``netconvert`` (from the ``eclipse-sumo`` wheel, or ``SUMO_HOME``).

    :raises RuntimeError: when SUMO is not installed.
    """
    try:
        import sumolib
    except ImportError as exc:
        raise RuntimeError(
            "SUMO is not installed: pip install 'highway-lc-hrl[sumo]' (eclipse-sumo, libsumo, sumolib)"
        ) from exc
    return str(sumolib.checkBinary("netconvert"))
