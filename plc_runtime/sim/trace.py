"""trace.csv: one row per scan of a simulation, in fixed columns and fixed number formats.

Columns (docs/scenarios.md explains each): scan time, zones, safety mode, fraction and stop,
the camera figures (k_s, closest distance, required S_p), the true distance from the robot's
points to the nearest joint of any person (ground truth from the world model, not what the
camera saw), the TCP, the robot's quadrants, the persons in the cell, the injected faults active
and the program's active faults. No paths and no wall-clock values, so the same run gives the
same bytes.
"""

from __future__ import annotations

import csv
import math
from pathlib import Path
from typing import TextIO

import numpy as np

from plc_runtime.image import FloatArray, InputImage, OutputImage
from plc_runtime.io.world import World

COLUMNS = (
    "scan", "t_s", "zone_left", "zone_right", "safety_mode", "safe_fraction", "stop", "stop_category",
    "k_s", "closest_distance_m", "required_sp_m", "true_distance_m", "tcp_x_m", "tcp_y_m", "tcp_z_m",
    "tcp_speed_mps", "robot_quadrant", "target_quadrant", "persons", "injected", "faults",
)  # fmt: skip


def _number(value: float, digits: int = 4) -> str:
    if math.isinf(value):
        return "inf" if value > 0 else "-inf"
    if math.isnan(value):
        return "nan"
    return f"{value:.{digits}f}"


def true_distance_m(world: World, t_s: float, robot_points_m: FloatArray | None) -> float:
    """Distance from the robot's points to the nearest joint of anyone in the scene (inf if nobody)."""
    if robot_points_m is None:
        return math.inf
    best = math.inf
    for _, _, joints in world.bodies(t_s):
        differences = joints[:, None, :] - robot_points_m[None, :, :]
        best = min(best, float(np.sqrt(np.min(np.einsum("ijk,ijk->ij", differences, differences)))))
    return best


class TraceWriter:
    """Writes the rows; ``row`` takes the scan's frozen images."""

    def __init__(self, path: str | Path):
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._file: TextIO = self.path.open("w", encoding="utf-8", newline="")
        self._writer = csv.writer(self._file, lineterminator="\n")
        self._writer.writerow(COLUMNS)
        self.rows = 0

    def row(
        self,
        inputs: InputImage,
        outputs: OutputImage,
        true_distance: float,
        persons: int,
        injected: list[str],
    ) -> None:
        geometry = inputs.robot.geometry
        if geometry is not None:
            tcp = geometry.points_m[0]
            tcp_cells = [
                _number(float(tcp[0])),
                _number(float(tcp[1])),
                _number(float(tcp[2])),
                _number(geometry.tcp_speed_mps),
            ]
        else:
            tcp_cells = ["", "", "", ""]
        self._writer.writerow(
            (
                outputs.scan,
                _number(outputs.t_s, 6),
                outputs.zones[0].name.lower(),
                outputs.zones[1].name.lower(),
                outputs.safety_mode.name,
                _number(outputs.safe_fraction),
                int(outputs.stop),
                outputs.stop_category,
                _number(outputs.k_s),
                _number(outputs.closest_distance_m),
                _number(outputs.required_sp_m),
                _number(true_distance),
                *tcp_cells,
                outputs.robot_quadrant,
                inputs.robot.target_quadrant,
                persons,
                "+".join(injected),
                "+".join(outputs.active_faults),
            )
        )
        self.rows += 1

    def close(self) -> None:
        self._file.close()
