"""The collaborative speed of the ``pfl`` mode, from ISO/TS 15066 Annex A (transient contact).

Power-and-force limiting lets the robot touch a person as long as the energy of a transient
contact stays below what the exposed body region tolerates. Annex A (A.3, A.5) models the contact
as two masses and a spring: the robot's effective mass ``m_R = M / 2 + m_L`` (M the moving mass of
the arm, m_L the payload), the body region's effective mass ``m_H`` and spring constant ``k``, the
reduced mass ``mu = 1 / (1/m_H + 1/m_R)``. The largest force the region may take in a transient
contact, ``F_T`` (twice the quasi-static limit of Table A.2), gives the largest relative speed

    v_max = F_T / sqrt(mu * k)

(all energy ``mu v^2 / 2`` stored in the spring, ``F^2 / 2k``). The task decides which regions it
exposes: the stent gun's operator reaches over the table with hand and forearm, so the speed is the
smallest over those two. The speed fraction of ``pfl`` is that speed over ``speeds.full_tcp_mps``
(capped at 1). Pure: the cell config in, numbers out; docs/kpi.md cites the values.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from plc_runtime.config.cell import CellConfig

TRANSIENT_FACTOR = 2.0  # ISO/TS 15066 Table A.2, note: transient limits are twice the quasi-static ones


@dataclass(frozen=True, slots=True)
class BodyRegion:
    """One body region of ISO/TS 15066 Tables A.2 (force) and A.3 (effective mass, spring constant)."""

    name: str
    quasi_static_force_n: float
    spring_n_per_mm: float
    effective_mass_kg: float

    @property
    def transient_force_n(self) -> float:
        return TRANSIENT_FACTOR * self.quasi_static_force_n


# ISO/TS 15066:2016 Table A.2 (maximum permissible quasi-static force per body region) and Table A.3
# (effective spring constant and effective mass); docs/kpi.md names the public copies they are from.
REGIONS: dict[str, BodyRegion] = {
    "hand_fingers": BodyRegion("hand and fingers", 140.0, 75.0, 0.6),
    "lower_arm_wrist": BodyRegion("lower arm and wrist joint", 160.0, 40.0, 2.0),
    "upper_arm_elbow": BodyRegion("upper arm and elbow joint", 150.0, 30.0, 3.0),
}
EXPOSED_REGIONS = ("hand_fingers", "lower_arm_wrist")  # the assembly: reaching over the table

# The arms' moving masses: the sum of UR's published link masses (robot/ur5.py ARMS[...].masses_kg;
# tests/study/test_collaborative.py keeps the two equal). logic/ may not import robot/.
ARM_MOVING_MASS_KG = {"ur5": 17.0489, "ur5e": 17.7}


@dataclass(frozen=True, slots=True)
class RegionSpeed:
    region: BodyRegion
    reduced_mass_kg: float
    speed_mps: float


@dataclass(frozen=True, slots=True)
class CollaborativeSpeed:
    """The result: the robot's effective mass, each exposed region's speed, the governing one."""

    moving_mass_kg: float
    payload_kg: float
    effective_mass_kg: float
    regions: tuple[RegionSpeed, ...]
    full_tcp_mps: float

    @property
    def governing(self) -> RegionSpeed:
        return min(self.regions, key=lambda r: r.speed_mps)

    @property
    def speed_mps(self) -> float:
        return self.governing.speed_mps

    @property
    def fraction(self) -> float:
        """The speed fraction of ``pfl``: the collaborative speed over full speed, at most 1."""
        return min(1.0, self.speed_mps / self.full_tcp_mps)


def effective_robot_mass_kg(moving_mass_kg: float, payload_kg: float) -> float:
    """ISO/TS 15066 A.3: m_R = M / 2 + m_L."""
    return moving_mass_kg / 2.0 + payload_kg


def reduced_mass_kg(human_kg: float, robot_kg: float) -> float:
    return 1.0 / (1.0 / human_kg + 1.0 / robot_kg)


def transient_speed_mps(region: BodyRegion, robot_kg: float) -> float:
    """The largest relative speed of a transient contact with ``region`` (ISO/TS 15066 A.5)."""
    mu = reduced_mass_kg(region.effective_mass_kg, robot_kg)
    return region.transient_force_n / math.sqrt(mu * region.spring_n_per_mm * 1e3)


def collaborative_speed(cfg: CellConfig, regions: tuple[str, ...] = EXPOSED_REGIONS) -> CollaborativeSpeed:
    moving = ARM_MOVING_MASS_KG[cfg.robot.model]
    payload = cfg.robot.payload_kg
    m_r = effective_robot_mass_kg(moving, payload)
    speeds = tuple(
        RegionSpeed(
            REGIONS[name],
            reduced_mass_kg(REGIONS[name].effective_mass_kg, m_r),
            transient_speed_mps(REGIONS[name], m_r),
        )
        for name in regions
    )
    return CollaborativeSpeed(moving, payload, m_r, speeds, cfg.speeds.full_tcp_mps)


def collaborative_lines(cfg: CellConfig) -> list[str]:
    """``plc-runtime check``'s block: every term of the pfl mode's speed."""
    result = collaborative_speed(cfg)
    lines = [
        "pfl mode: collaborative speed, ISO/TS 15066 Annex A, transient contact",
        f"  robot effective mass m_R = M/2 + m_L = {result.moving_mass_kg:.2f}/2 + {result.payload_kg:.2f} "
        f"= {result.effective_mass_kg:.2f} kg ({cfg.robot.model} moving links, payload)",
    ]
    for r in result.regions:
        region = r.region
        lines.append(
            f"  {region.name}: F_T = 2 x {region.quasi_static_force_n:.0f} N, "
            f"k = {region.spring_n_per_mm:.0f} N/mm, m_H = {region.effective_mass_kg:.1f} kg, "
            f"mu = {r.reduced_mass_kg:.3f} kg: v = F_T / sqrt(mu k) = {r.speed_mps:.3f} m/s"
        )
    lines.append(
        f"  collaborative speed {result.speed_mps:.3f} m/s ({result.governing.region.name} governs); "
        f"pfl speed fraction min(1, {result.speed_mps:.3f} / {result.full_tcp_mps:.3f}) "
        f"= {result.fraction:.3f}"
    )
    return lines
