"""ISO 13857's safety distances for the upper limbs that the split line needs: reaching across, reaching over.

Values in mm, transcribed from ISO 13857:2019 (docs/safety.md "Split line" cites the public
source): Table 4, the arm free up to the shoulder, s_r >= 850 mm; Table 2 (high risk), the
horizontal distance c from a protective structure of height b to a hazard zone whose nearest
point is at height a. Between two reference values the one giving the greater distance counts
(the standard's own rule): a is rounded up to the next row, b down to the next column.
"""

from __future__ import annotations

import bisect

REACH_ACROSS_MM = 850.0  # ISO 13857:2019 Table 4, upper limb up to the shoulder (and armpit)

# Table 2 columns: height b of the protective structure (mm)
OVER_B_MM: tuple[float, ...] = (1000, 1200, 1400, 1600, 1800, 2000, 2200, 2400, 2500, 2700)
# Table 2 rows: height a of the hazard zone (mm), descending as printed, and c per column (mm)
OVER_ROWS_MM: tuple[tuple[float, tuple[float, ...]], ...] = (
    (2700, (0, 0, 0, 0, 0, 0, 0, 0, 0, 0)),
    (2600, (900, 800, 700, 600, 600, 500, 400, 300, 100, 0)),
    (2400, (1100, 1000, 900, 800, 700, 600, 400, 300, 100, 0)),
    (2200, (1300, 1200, 1000, 900, 800, 600, 400, 300, 0, 0)),
    (2000, (1400, 1300, 1100, 900, 800, 600, 400, 0, 0, 0)),
    (1800, (1500, 1400, 1100, 900, 800, 600, 0, 0, 0, 0)),
    (1600, (1500, 1400, 1100, 900, 800, 500, 0, 0, 0, 0)),
    (1400, (1500, 1400, 1100, 900, 800, 0, 0, 0, 0, 0)),
    (1200, (1500, 1400, 1100, 900, 700, 0, 0, 0, 0, 0)),
    (1000, (1500, 1400, 1000, 800, 0, 0, 0, 0, 0, 0)),
    (800, (1500, 1300, 900, 600, 0, 0, 0, 0, 0, 0)),
    (600, (1400, 1300, 800, 0, 0, 0, 0, 0, 0, 0)),
    (400, (1400, 1200, 400, 0, 0, 0, 0, 0, 0, 0)),
    (200, (1200, 900, 0, 0, 0, 0, 0, 0, 0, 0)),
    (0, (1100, 500, 0, 0, 0, 0, 0, 0, 0, 0)),
)


def reach_over_mm(hazard_height_mm: float, structure_height_mm: float) -> tuple[float, str]:
    """(c, rule) of Table 2 for a hazard zone up to ``hazard_height_mm`` behind a structure of
    ``structure_height_mm``. A structure lower than 1000 mm is no protective structure for
    reaching over: the reach across (Table 4) applies instead."""
    if structure_height_mm < OVER_B_MM[0]:
        return REACH_ACROSS_MM, (
            f"b = {structure_height_mm:.0f} mm < 1000 mm is no structure to reach over: "
            f"ISO 13857 Table 4 s_r = {REACH_ACROSS_MM:.0f} mm"
        )
    column = bisect.bisect_right(OVER_B_MM, structure_height_mm) - 1  # b rounded down
    rows_ascending = sorted(OVER_ROWS_MM, key=lambda row: row[0])
    heights = [a for a, _ in rows_ascending]
    index = min(len(heights) - 1, bisect.bisect_left(heights, hazard_height_mm))  # a rounded up
    # a hazard zone reaching from the floor up to a: every row up to a is part of it
    worst = max(rows_ascending[i][1][column] for i in range(index + 1))
    return worst, (
        f"ISO 13857 Table 2 (high risk): hazard zone up to a = {hazard_height_mm:.0f} mm (row "
        f"{heights[index]:.0f}), b = {structure_height_mm:.0f} mm (column {OVER_B_MM[column]:.0f}): "
        f"c = {worst:.0f} mm"
    )


def reach_across_mm(hazard_height_mm: float, divider_height_mm: float) -> tuple[float, str]:
    """C of the split line: how far a hand reaches across it, with or without a divider."""
    if divider_height_mm <= 0.0:
        return (
            REACH_ACROSS_MM,
            f"no divider: ISO 13857 Table 4, arm up to the shoulder, s_r = {REACH_ACROSS_MM:.0f} mm",
        )
    c_mm, rule = reach_over_mm(hazard_height_mm, divider_height_mm)
    return min(c_mm, REACH_ACROSS_MM), rule
