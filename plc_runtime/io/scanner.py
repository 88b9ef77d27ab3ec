"""A first safety laser scanner model: a person's floor position against rectangular fields.

Each scanner guards one quadrant with a protective and a warning field, both rectangles over
that quadrant's half of the monitored area, from ``area.near_x_m`` to ``near_x_m + depth_m``.
Its outputs at time t show what was in the fields ``response_time_s`` earlier (the device's
worst-case response), as OSSD pairs (True = free) and warning bits (True = free).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

from plc_runtime.config import AreaConfig, ScannerConfig
from plc_runtime.image import OssdPair, ScannerFrame

Positions = Callable[[float], Sequence[tuple[float, float]]]

TEST_PULSE_PERIOD_S = 0.040  # each OSSD tests itself this often, the two channels half a period apart


@dataclass(frozen=True, slots=True)
class Rect:
    x_min: float
    x_max: float
    y_min: float
    y_max: float

    def contains(self, x: float, y: float) -> bool:
        return self.x_min <= x <= self.x_max and self.y_min <= y <= self.y_max


def field_rect(area: AreaConfig, quadrant: str, depth_m: float) -> Rect:
    half = area.width_m / 2.0
    if quadrant == "left":
        y_min, y_max = area.centre_y_m, area.centre_y_m + half
    else:
        y_min, y_max = area.centre_y_m - half, area.centre_y_m
    return Rect(area.near_x_m, area.near_x_m + depth_m, y_min, y_max)


class FieldScanner:
    """Scanner frames as a pure function of time and the people's positions."""

    def __init__(self, cfg: ScannerConfig, area: AreaConfig, frame_period_s: float = 0.030):
        self.name = cfg.name
        self.response_time_s = cfg.response_time_s
        self.frame_period_s = frame_period_s
        self.protective = field_rect(area, cfg.quadrant, cfg.protective_field.depth_m)
        self.warning = field_rect(area, cfg.quadrant, cfg.warning_field.depth_m)

    def frame(self, t_s: float, positions: Positions) -> ScannerFrame:
        seen = positions(t_s - self.response_time_s)
        protective_free = not any(self.protective.contains(x, y) for x, y in seen)
        warning_free = not any(self.warning.contains(x, y) for x, y in seen)
        number = int(t_s // self.frame_period_s)
        return ScannerFrame(
            name=self.name,
            frame=number,
            capture_t_s=number * self.frame_period_s,
            # The card counts pulse slots by time; a channel that is low has no pulses to check.
            ossd=(
                OssdPair(
                    protective_free,
                    protective_free,
                    int(t_s / TEST_PULSE_PERIOD_S),
                    int(t_s / TEST_PULSE_PERIOD_S + 0.5),
                ),
            ),
            warning_free=(warning_free,),
        )
