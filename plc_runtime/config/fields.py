"""The scanners' fields in the cell frame: the rectangle shorthand, field sets, the view check.
"""

from __future__ import annotations

import math

from plc_runtime import geometry
from plc_runtime.config.cell import AreaConfig, FieldSetConfig, PolygonConfig, Pose2D, Quadrant, ScannerConfig


def shorthand_rectangle(area: AreaConfig, quadrant: Quadrant, depth_m: float) -> tuple[geometry.Point, ...]:
    """The rectangle shorthand: the quadrant's half of the area, ``near_x_m`` to ``near_x_m + depth_m``."""
    half = area.width_m / 2.0
    y_min, y_max = (
        (area.centre_y_m, area.centre_y_m + half)
        if quadrant == "left"
        else (area.centre_y_m - half, area.centre_y_m)
    )
    return geometry.rectangle(area.near_x_m, area.near_x_m + depth_m, y_min, y_max)


def _in_cell(polygon: PolygonConfig, mount: Pose2D) -> PolygonConfig:
    if polygon.frame == "cell":
        return polygon
    return PolygonConfig(geometry.to_frame(polygon.points_m, mount.x_m, mount.y_m, mount.yaw_rad), "cell")


def scanner_field_sets(scanner: ScannerConfig, area: AreaConfig) -> tuple[FieldSetConfig, ...]:
    """The scanner's field sets with every polygon in the cell frame; the shorthand is field set 0."""
    if scanner.field_sets:
        return tuple(
            FieldSetConfig(
                tuple(_in_cell(p, scanner.mount) for p in fs.protective_fields),
                tuple(_in_cell(p, scanner.mount) for p in fs.warning_fields),
                fs.name,
            )
            for fs in scanner.field_sets
        )
    protective = scanner.protective_field.depth_m if scanner.protective_field is not None else 0.0
    warning = scanner.warning_field.depth_m if scanner.warning_field is not None else 0.0
    return (
        FieldSetConfig(
            (PolygonConfig(shorthand_rectangle(area, scanner.quadrant, protective)),),
            (PolygonConfig(shorthand_rectangle(area, scanner.quadrant, warning)),),
            "shorthand",
        ),
    )


def outside_view(scanner: ScannerConfig, polygon: PolygonConfig, range_m: float) -> geometry.Point | None:
    """The first boundary point of a (cell-frame) polygon the scanner cannot see, or None."""
    mount = scanner.mount
    half_angle = math.radians(scanner.opening_angle_deg) / 2.0
    for x, y in geometry.boundary_samples(polygon.points_m):
        distance = math.hypot(x - mount.x_m, y - mount.y_m)
        if distance < 1e-9:
            continue
        bearing = geometry.bearing(mount.x_m, mount.y_m, mount.yaw_rad, x, y)
        if distance > range_m + 1e-9 or abs(bearing) > half_angle + 1e-9:
            return (x, y)
    return None
