"""The cell program: one scan turns an InputImage into an OutputImage (pure, deterministic).

Owns the cell's safety logic as the PSS 4000 of the seed cell would run it: the zone of each
quadrant from its scanners, the primary speed law U(d) for the robot's quadrant, the stop
request, and the latched faults that only a Reset edge clears. No clock, socket or logging in
here; the executor passes ``t`` and ``dt`` in the image.
"""

from __future__ import annotations

from dataclasses import dataclass

from plc_runtime.config import QUADRANTS, CellConfig
from plc_runtime.image import InputImage, OutputImage, SafetyMode, ScannerFrame, Zone
from plc_runtime.logic.standard import RTrig

# Fault bits of output int register 39 (DESIGN 6); the journal uses the names.
FAULT_BITS: dict[str, int] = {
    "watchdog": 1 << 0,
    "scanner_stale": 1 << 1,
}


@dataclass(frozen=True, slots=True)
class QuadrantZone:
    zone: Zone
    cause: str
    stale: bool


def zone_of_quadrant(frames: list[ScannerFrame], names: list[str], t_s: float, max_age_s: float) -> QuadrantZone:
    """Danger if any protective field is occupied or any frame is stale, warning if a warning field is."""
    zone, cause, stale = Zone.NORMAL, "", False
    for frame, name in zip(frames, names):
        if t_s - frame.capture_t_s > max_age_s:
            return QuadrantZone(Zone.DANGER, f"{name}.stale", True)
        if not all(pair.level_a and pair.level_b for pair in frame.ossd):
            return QuadrantZone(Zone.DANGER, f"{name}.protective_field", stale)
        if zone is Zone.NORMAL and not all(frame.warning_free):
            zone, cause = Zone.WARNING, f"{name}.warning_field"
    return QuadrantZone(zone, cause, stale)


class CellProgram:
    """The zone program of the seed cell (walking-skeleton depth: zones, U(d), latched faults)."""

    def __init__(self, cfg: CellConfig):
        self.cfg = cfg
        self._scanners_of = {
            quadrant: [i for i, s in enumerate(cfg.scanners) if s.quadrant == quadrant] for quadrant in QUADRANTS
        }
        self._names = [s.name for s in cfg.scanners]
        # A frame older than its scanner's response time plus a few scans is treated as stale.
        self._max_age_s = max(s.response_time_s for s in cfg.scanners) + 5 * cfg.scan.period_s
        speeds = cfg.speeds
        self._fraction = {
            Zone.NORMAL: speeds.normal_fraction,
            Zone.WARNING: speeds.warning_fraction,
            Zone.DANGER: speeds.danger_fraction,
        }
        self._robot_quadrant = QUADRANTS.index(cfg.robot.working_quadrant)
        self._reset_edge = RTrig()
        self._latched: set[str] = set()
        self._zone_stop_latched = False

    def scan(self, image: InputImage) -> OutputImage:
        reset = self._reset_edge(image.commands.reset)
        zones: list[QuadrantZone] = []
        for quadrant in QUADRANTS:
            indices = self._scanners_of[quadrant]
            zones.append(
                zone_of_quadrant(
                    [image.scanners[i] for i in indices], [self._names[i] for i in indices], image.t_s, self._max_age_s
                )
            )
        present = {"watchdog"} if image.watchdog_tripped else set()
        if any(z.stale for z in zones):
            present.add("scanner_stale")
        if reset:
            self._latched &= present  # a Reset edge clears only faults whose cause is gone
        self._latched |= present

        robot_zone = zones[self._robot_quadrant]
        fraction = self._fraction[robot_zone.zone]
        if self.cfg.safety.restart == "manual":
            if robot_zone.zone is Zone.DANGER:
                self._zone_stop_latched = True
            elif reset:
                self._zone_stop_latched = False
        zone_stop = robot_zone.zone is Zone.DANGER or self._zone_stop_latched

        stop_category = -1
        if self._latched:
            mode, cause, fraction, stop_category = SafetyMode.PROTECTIVE_STOP, sorted(self._latched)[0], 0.0, 1
        elif image.commands.stop_request:
            mode, cause, fraction, stop_category = SafetyMode.SAFEGUARD_STOP, "stop_request", 0.0, 2
        elif zone_stop:
            cause = robot_zone.cause or "zone_stop_latched"
            mode, fraction, stop_category = SafetyMode.SAFEGUARD_STOP, 0.0, 2
        elif robot_zone.zone is Zone.WARNING:
            mode, cause = SafetyMode.REDUCED, robot_zone.cause
        else:
            mode, cause = SafetyMode.NORMAL, ""
        fault_bits = 0
        for name in self._latched:
            fault_bits |= FAULT_BITS[name]
        return OutputImage(
            scan=image.scan,
            t_s=image.t_s,
            safe_fraction=fraction,
            stop=stop_category >= 0,
            stop_category=stop_category,
            safety_mode=mode,
            zones=(zones[0].zone, zones[1].zone),
            robot_quadrant=self._robot_quadrant,
            zone_causes=(zones[0].cause, zones[1].cause),
            mode_cause=cause,
            fault_bits=fault_bits,
            active_faults=tuple(sorted(self._latched)),
        )
