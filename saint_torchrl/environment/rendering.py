"""A top-down drawing of the road and its vehicles in numpy: frames with no display and no X server.

:class:`TopDownRenderer` draws a scenario's lanes (their centre lines and widths from the
``.net.xml``, :class:`~saint_torchrl.environment.networks.RoadNetwork`) once, then each
frame copies that picture and stamps every vehicle on it as a rectangle of its length and
heading at its position (:class:`~saint_torchrl.environment.sumo.common.VehiclePlacements`, what
the simulation backend reports): equipped (ACC) vehicles red, the others yellow, as in
sumo-gui. It is what ``render_mode="rgb_array"`` returns, in the spirit of HighwayEnv's own
drawing; nothing here talks to SUMO.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from saint_torchrl.environment.networks import DEFAULT_LANE_WIDTH, RoadNetwork
from saint_torchrl.environment.sumo import EQUIPPED_COLOR, VehiclePlacements

__all__ = [
    "BACKGROUND_COLOR",
    "DEFAULT_RENDER_SIZE",
    "HUMAN_COLOR",
    "ROAD_COLOR",
    "TopDownRenderer",
    "check_render_region",
    "check_render_size",
]

DEFAULT_RENDER_SIZE = (1280, 720)  # px, the largest frame (width, height); it keeps the region's aspect
MAX_RENDER_SIDE = 8192  # px: a frame past this is a mistake (an 8192 x 8192 frame is 200 MB)
MIN_RENDER_SIDE = 16  # px
MARGIN = 10.0  # m of background around the network in the default region
VEHICLE_WIDTH = 1.8  # m, SUMO's default passenger-car width (the route files set no width)
MIN_HALF_SIZE = 1.0  # px: a vehicle is at least 2 x 2 pixels, however small the scale
BACKGROUND_COLOR = (235, 235, 235)
ROAD_COLOR = (90, 90, 90)
LANE_EDGE_COLOR = (150, 150, 150)  # the lighter line between lanes, where they are wide enough to show one
EQUIPPED_RGB = tuple(EQUIPPED_COLOR[:3])  # sumo-gui's colour of the equipped vehicles
HUMAN_COLOR = (250, 210, 0)  # sumo-gui's yellow, a little darker so it stands out on the light background
LANE_EDGE_MIN_WIDTH = 5.0  # px: narrower lanes are drawn without the line between them


def check_render_size(size: Sequence[int]) -> tuple[int, int]:
    """``size`` as ``(width, height)`` in pixels; ``ValueError`` naming ``render_size`` otherwise.

    Examples:
        >>> check_render_size((640, 360))
        (640, 360)
    """
    if (
        not isinstance(size, (tuple, list))
        or len(size) != 2
        or not all(isinstance(side, (int, np.integer)) and not isinstance(side, bool) for side in size)
        or not all(MIN_RENDER_SIDE <= side <= MAX_RENDER_SIDE for side in size)
    ):
        raise ValueError(
            f"render_size must be (width, height), two whole numbers of pixels in "
            f"[{MIN_RENDER_SIDE}, {MAX_RENDER_SIDE}], got {size!r}"
        )
    return int(size[0]), int(size[1])


def check_render_region(region: Sequence[float] | None) -> tuple[float, float, float, float] | None:
    """``region`` as ``(x_min, y_min, x_max, y_max)`` in network metres (or None); ``ValueError`` otherwise.

    Examples:
        >>> check_render_region([300, -100, 1100, 20])
        (300.0, -100.0, 1100.0, 20.0)
    """
    if region is None:
        return None
    try:
        x_min, y_min, x_max, y_max = (float(value) for value in region)
        valid = all(map(math.isfinite, (x_min, y_min, x_max, y_max))) and x_max > x_min and y_max > y_min
    except (TypeError, ValueError):
        valid = False
    if not valid:
        raise ValueError(
            f"render_region must be (x_min, y_min, x_max, y_max) in network metres with x_max > x_min and "
            f"y_max > y_min (None: the whole network), got {region!r}"
        )
    return x_min, y_min, x_max, y_max  # pyright: ignore[reportPossiblyUnbound]


class TopDownRenderer:
    """The road from above, its vehicles stamped on it: ``[H, W, 3]`` uint8 frames drawn in numpy.

    The frame shows ``region`` (default: every lane of the network and a 10 m margin) at
    one scale (pixels per metre) on both axes, the largest that fits ``size``, so one
    side of the frame is ``size``'s and the other follows the region's aspect ratio (the
    1.5 km on-ramp at the default size: 1280 x 90 px, 0.84 px/m; the roundabout 720 x 720),
    both rounded down to even numbers (video encoders refuse odd ones).
    North is up. Lanes are grey, with a lighter line between them where a lane is at least
    5 px wide; a vehicle is a rectangle of its length and SUMO's default width (1.8 m), at
    least 2 x 2 px, red when equipped, yellow otherwise.

    Args:
        network: the lanes to draw (``Scenario.network``).
        size: the largest frame, ``(width, height)`` in pixels.
        region: ``(x_min, y_min, x_max, y_max)`` in network metres, to draw a part of the
            network larger (the merge area, say); None: all of it.

    Examples:
        >>> from saint_torchrl import Scenario
        >>> from saint_torchrl.environment.sumo import VehiclePlacements
        >>> renderer = TopDownRenderer(Scenario.load("onramp").network)
        >>> renderer.shape, round(renderer.scale, 2)
        ((90, 1280, 3), 0.84)
        >>> cars = VehiclePlacements.from_rows([("acc_5", 500.0, -4.8, 90.0, 5.0)], {"acc_5"})
        >>> frame = renderer.draw(cars)
        >>> frame.dtype, int((frame == (220, 30, 30)).all(-1).sum()) > 0
        (dtype('uint8'), True)
    """

    def __init__(
        self,
        network: RoadNetwork,
        *,
        size: Sequence[int] = DEFAULT_RENDER_SIZE,
        region: Sequence[float] | None = None,
    ):
        width, height = check_render_size(size)
        shapes = {lane: np.asarray(points, np.float64) for lane, points in network.lane_shape.items() if points}
        if not shapes:
            raise ValueError("the network has no lane shapes to draw (RoadNetwork.read gives them)")
        bounds = check_render_region(region) or _bounds(shapes, network.lane_width)
        self.region = bounds
        x_min, y_min, x_max, y_max = bounds
        self.scale = min(width / (x_max - x_min), height / (y_max - y_min))  # px per m, both axes
        # both sides even: video encoders (H.264's 4:2:0 colour) refuse odd ones
        self.width = _even(min(width, round((x_max - x_min) * self.scale)))
        self.height = _even(min(height, round((y_max - y_min) * self.scale)))
        self._background = self._draw_road(shapes, network)

    @property
    def shape(self) -> tuple[int, int, int]:
        """The frames' shape, ``(height, width, 3)``."""
        return self.height, self.width, 3

    def to_pixels(self, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Network metres -> (column, row) in pixels, fractional (row 0 at the top: north is up)."""
        x_min, _, _, y_max = self.region
        return (np.asarray(x) - x_min) * self.scale, (y_max - np.asarray(y)) * self.scale

    def draw(self, placements: VehiclePlacements) -> np.ndarray:
        """A new frame: the road, and every vehicle of ``placements`` on it (equipped ones on top)."""
        frame = self._background.copy()
        if len(placements):
            for equipped, color in ((False, HUMAN_COLOR), (True, EQUIPPED_RGB)):
                chosen = placements.equipped == equipped
                if chosen.any():
                    self._stamp_vehicles(frame, placements, chosen, color)
        return frame

    # ----------------------------------------------------------------- drawing
    def _draw_road(self, shapes: dict[str, np.ndarray], network: RoadNetwork) -> np.ndarray:
        frame = np.empty(self.shape, np.uint8)
        frame[:] = BACKGROUND_COLOR
        widths = {lane: network.lane_width.get(lane, DEFAULT_LANE_WIDTH) * self.scale for lane in shapes}
        internal = [lane for lane in shapes if lane not in network.lane_edge]
        normal = [lane for lane in shapes if lane in network.lane_edge]
        for lane in internal:  # junctions first: the lanes that meet there are drawn over them
            self._stroke(frame, shapes[lane], widths[lane] / 2, ROAD_COLOR)
        edged = [lane for lane in normal if widths[lane] >= LANE_EDGE_MIN_WIDTH]
        for lane in normal:
            self._stroke(frame, shapes[lane], widths[lane] / 2, LANE_EDGE_COLOR if lane in edged else ROAD_COLOR)
        for lane in edged:  # the lane inside its edges: the line between two lanes is two edges wide
            self._stroke(frame, shapes[lane], widths[lane] / 2 - 1.0, ROAD_COLOR)
        return frame

    def _stroke(self, frame: np.ndarray, points: np.ndarray, half_width: float, color) -> None:
        """Paints the pixels whose centres lie within ``half_width`` px of the polyline ``points`` (m)."""
        half_width = max(half_width, 0.5)
        columns, rows = self.to_pixels(points[:, 0], points[:, 1])
        for (c0, r0), (c1, r1) in zip(zip(columns[:-1], rows[:-1]), zip(columns[1:], rows[1:])):
            left, right = int(max(min(c0, c1) - half_width, 0)), int(min(max(c0, c1) + half_width + 1, self.width))
            top, bottom = int(max(min(r0, r1) - half_width, 0)), int(min(max(r0, r1) + half_width + 1, self.height))
            if left >= right or top >= bottom:
                continue
            cc, rr = np.meshgrid(np.arange(left, right) + 0.5, np.arange(top, bottom) + 0.5)
            dc, dr = c1 - c0, r1 - r0
            length2 = dc * dc + dr * dr
            t = np.clip(((cc - c0) * dc + (rr - r0) * dr) / length2, 0.0, 1.0) if length2 > 0 else 0.0
            near = np.hypot(cc - (c0 + t * dc), rr - (r0 + t * dr)) <= half_width
            frame[top:bottom, left:right][near] = color

    def _stamp_vehicles(self, frame: np.ndarray, placements: VehiclePlacements, chosen: np.ndarray, color) -> None:
        """Paints the chosen vehicles' rectangles, all at once: each tests the pixels of a box around it."""
        heading = np.radians(placements.angle[chosen])
        # SUMO's heading: 0 north, clockwise; in pixels north is -row
        along_c, along_r = np.sin(heading), -np.cos(heading)
        length = placements.length[chosen] * self.scale
        front_c, front_r = self.to_pixels(placements.x[chosen], placements.y[chosen])
        centre_c, centre_r = front_c - along_c * length / 2, front_r - along_r * length / 2
        half_length = np.maximum(length / 2, MIN_HALF_SIZE)
        half_width = max(VEHICLE_WIDTH * self.scale / 2, MIN_HALF_SIZE)
        radius = int(math.ceil(max(float(half_length.max()), half_width))) + 1
        offsets = np.arange(-radius, radius + 1)
        columns = np.floor(centre_c).astype(np.int64)[:, None, None] + offsets[None, None, :]
        rows = np.floor(centre_r).astype(np.int64)[:, None, None] + offsets[None, :, None]
        dc = columns + 0.5 - centre_c[:, None, None]
        dr = rows + 0.5 - centre_r[:, None, None]
        ac, ar = along_c[:, None, None], along_r[:, None, None]
        inside = (np.abs(dc * ac + dr * ar) <= half_length[:, None, None]) & (np.abs(dr * ac - dc * ar) <= half_width)
        inside &= (columns >= 0) & (columns < self.width) & (rows >= 0) & (rows < self.height)
        frame[np.broadcast_to(rows, inside.shape)[inside], np.broadcast_to(columns, inside.shape)[inside]] = color


def _even(side: int) -> int:
    return max(2, side - side % 2)


def _bounds(shapes: dict[str, np.ndarray], widths: dict[str, float]) -> tuple[float, float, float, float]:
    points = np.concatenate(list(shapes.values()))
    pad = max(widths.values(), default=DEFAULT_LANE_WIDTH) / 2 + MARGIN
    (x_min, y_min), (x_max, y_max) = points.min(0) - pad, points.max(0) + pad
    return float(x_min), float(y_min), float(x_max), float(y_max)
