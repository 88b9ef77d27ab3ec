"""The robot's stopping table (ISO 10218-1 Annex B): stopping time and distance per stop category and speed.

Pure data and its look-up: ``robot/stopping.py`` measures the rows from the robot model, and
every distance of ``check`` and of the camera stage takes its T_s and S_s from here, the larger
of the row and the robot's specified performance (docs/safety.md "Stopping table").
"""

from __future__ import annotations

from dataclasses import dataclass

from plc_runtime.logic.distances import StoppingModel, stopping_time_at_s

TABLE_SPEEDS_MPS: tuple[float, ...] = (0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.8, 1.0)
CATEGORIES: tuple[int, ...] = (0, 1, 2)
ZONE_STOP_CATEGORY = 2  # a field or the camera stops the robot with a category 2 stop (a safeguard stop)


@dataclass(frozen=True, slots=True)
class StoppingRow:
    category: int
    speed_mps: float
    time_s: float  # from the stop command reaching the robot to standstill
    distance_m: float  # TCP path over that time


@dataclass(frozen=True, slots=True)
class StoppingTable:
    """Rows per category, speeds ascending, monotone (the conservative envelope of the measured rows)."""

    rows: tuple[StoppingRow, ...]

    def of(self, category: int) -> tuple[StoppingRow, ...]:
        return tuple(row for row in self.rows if row.category == category)

    def row_at(self, category: int, speed_mps: float) -> StoppingRow:
        """The row of the next faster speed (conservative); above the table, the last row scaled
        with the speed (time linearly, distance with its square)."""
        rows = self.of(category)
        if not rows:
            raise KeyError(f"no stopping rows for category {category}")
        for row in rows:
            if row.speed_mps >= speed_mps - 1e-12:
                return row
        last = rows[-1]
        ratio = speed_mps / last.speed_mps
        return StoppingRow(category, speed_mps, last.time_s * ratio, last.distance_m * ratio * ratio)


def monotone(rows: list[StoppingRow]) -> tuple[StoppingRow, ...]:
    """Each category's rows made non-decreasing in speed: a row never below a slower one."""
    out: list[StoppingRow] = []
    for category in sorted({row.category for row in rows}):
        time_s = distance_m = 0.0
        for row in sorted((r for r in rows if r.category == category), key=lambda r: r.speed_mps):
            time_s, distance_m = max(time_s, row.time_s), max(distance_m, row.distance_m)
            out.append(StoppingRow(category, row.speed_mps, time_s, distance_m))
    return tuple(out)


@dataclass(frozen=True, slots=True)
class GoverningStop:
    """T_s and S_s at one speed: the larger of the specified performance and the measured row."""

    time_s: float
    distance_m: float
    specified_time_s: float
    measured_time_s: float
    governs: str  # "specified" | "measured"


def governing_stop(
    table: StoppingTable | None,
    speed_mps: float,
    full_speed_mps: float,
    specified_full_s: float,
    model: StoppingModel,
    category: int = ZONE_STOP_CATEGORY,
) -> GoverningStop:
    """The stop that counts at ``speed_mps``: the specified stopping time (scaled by the stopping
    model) against the table's row at the next faster speed; the larger time governs, and the
    distance is the larger of the specified model's and the row's."""
    specified_s = stopping_time_at_s(speed_mps, full_speed_mps, specified_full_s, model)
    factor = 0.5 if model == "braking" else 1.0
    specified_m = factor * speed_mps * specified_s
    if table is None or speed_mps <= 0.0:
        return GoverningStop(specified_s, specified_m, specified_s, 0.0, "specified")
    row = table.row_at(category, speed_mps)
    if row.time_s > specified_s:
        return GoverningStop(
            row.time_s, max(row.distance_m, specified_m), specified_s, row.time_s, "measured"
        )
    return GoverningStop(specified_s, max(row.distance_m, specified_m), specified_s, row.time_s, "specified")
