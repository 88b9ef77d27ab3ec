"""Plane geometry of the cell floor: polygons (scanner fields), signed distances, poses and bearings.

Pure functions on plain tuples, shared by the config checks (is a field a simple polygon, is it
inside the scanner's view) and the scanner model (how deep does a leg reach into a field). A
polygon is a sequence of (x, y) corners in order, either orientation, implicitly closed.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

Point = tuple[float, float]


def rectangle(x_min: float, x_max: float, y_min: float, y_max: float) -> tuple[Point, ...]:
    return ((x_min, y_min), (x_max, y_min), (x_max, y_max), (x_min, y_max))


def area(polygon: Sequence[Point]) -> float:
    """Unsigned area (shoelace)."""
    total = 0.0
    n = len(polygon)
    for i in range(n):
        x0, y0 = polygon[i]
        x1, y1 = polygon[(i + 1) % n]
        total += x0 * y1 - x1 * y0
    return abs(total) / 2.0


def contains(polygon: Sequence[Point], x: float, y: float) -> bool:
    """Even-odd rule; points on an edge may go either way (callers use signed_distance for margins)."""
    inside = False
    n = len(polygon)
    x0, y0 = polygon[n - 1]
    for i in range(n):
        x1, y1 = polygon[i]
        if (y1 > y) != (y0 > y) and x < (x0 - x1) * (y - y1) / (y0 - y1) + x1:
            inside = not inside
        x0, y0 = x1, y1
    return inside


def _segment_distance(x: float, y: float, a: Point, b: Point) -> float:
    ax, ay = a
    dx, dy = b[0] - ax, b[1] - ay
    length2 = dx * dx + dy * dy
    u = 0.0 if length2 == 0.0 else max(0.0, min(1.0, ((x - ax) * dx + (y - ay) * dy) / length2))
    return math.hypot(x - ax - u * dx, y - ay - u * dy)


def signed_distance(polygon: Sequence[Point], x: float, y: float) -> float:
    """Distance from (x, y) to the polygon's boundary: positive inside, negative outside."""
    n = len(polygon)
    nearest = min(_segment_distance(x, y, polygon[i], polygon[(i + 1) % n]) for i in range(n))
    return nearest if contains(polygon, x, y) else -nearest


def _cross(o: Point, a: Point, b: Point) -> float:
    return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])


def _segments_cross(p1: Point, p2: Point, q1: Point, q2: Point) -> bool:
    """Proper or touching intersection of two closed segments."""
    d1, d2 = _cross(q1, q2, p1), _cross(q1, q2, p2)
    d3, d4 = _cross(p1, p2, q1), _cross(p1, p2, q2)
    if ((d1 > 0) != (d2 > 0)) and ((d3 > 0) != (d4 > 0)) and d1 != 0 and d2 != 0 and d3 != 0 and d4 != 0:
        return True

    def on_segment(a: Point, b: Point, c: Point) -> bool:
        return min(a[0], b[0]) <= c[0] <= max(a[0], b[0]) and min(a[1], b[1]) <= c[1] <= max(a[1], b[1])

    return (
        (d1 == 0 and on_segment(q1, q2, p1))
        or (d2 == 0 and on_segment(q1, q2, p2))
        or (d3 == 0 and on_segment(p1, p2, q1))
        or (d4 == 0 and on_segment(p1, p2, q2))
    )


def is_simple(polygon: Sequence[Point]) -> bool:
    """True if no two non-adjacent edges meet (the polygon does not cross itself)."""
    n = len(polygon)
    edges = [(polygon[i], polygon[(i + 1) % n]) for i in range(n)]
    for i in range(n):
        for j in range(i + 1, n):
            if j == i + 1 or (i == 0 and j == n - 1):
                continue
            if _segments_cross(*edges[i], *edges[j]):
                return False
    return True


def to_frame(points: Sequence[Point], x_m: float, y_m: float, yaw_rad: float) -> tuple[Point, ...]:
    """Points given relative to a pose (x, y, yaw) expressed in the frame the pose is in."""
    c, s = math.cos(yaw_rad), math.sin(yaw_rad)
    return tuple((x_m + c * px - s * py, y_m + s * px + c * py) for px, py in points)


def bearing(x_m: float, y_m: float, yaw_rad: float, px: float, py: float) -> float:
    """Angle of point (px, py) seen from a pose (x, y, yaw), in (-pi, pi], 0 = straight ahead."""
    angle = math.atan2(py - y_m, px - x_m) - yaw_rad
    return math.atan2(math.sin(angle), math.cos(angle))


def boundary_samples(polygon: Sequence[Point], step_m: float = 0.01) -> list[Point]:
    """The corners and points every ``step_m`` along each edge (for checks against a curved limit)."""
    samples: list[Point] = []
    n = len(polygon)
    for i in range(n):
        (x0, y0), (x1, y1) = polygon[i], polygon[(i + 1) % n]
        pieces = max(1, math.ceil(math.hypot(x1 - x0, y1 - y0) / step_m))
        samples.extend((x0 + (x1 - x0) * k / pieces, y0 + (y1 - y0) * k / pieces) for k in range(pieces))
    return samples
