"""The six named invariants the verifier checks, each on every explored transition (no_deadlock on
every explored state), written from the cell's config and docs/safety.md, not from the program.

Each check sees the letter of the scan, the letter of the scan before (the held inputs), the
search's memory of the last fresh camera letter, the faults latched before the scan, and the
OutputImage.
"""

from __future__ import annotations

from dataclasses import dataclass

from plc_runtime.config.cell import QUADRANTS, CellConfig
from plc_runtime.image import OutputImage
from plc_runtime.logic.camera import CameraStage
from plc_runtime.logic.verify.alphabet import Alphabet

INVARIANTS = (
    "never_faster_than_zones",
    "fault_latches",
    "stale_never_speeds_up",
    "estop_stops",
    "protective_field_stops",
    "no_deadlock",
)
_SLACK = 1e-12
_ZONE_OF = {"free": 0, "warning": 1, "pulses_missing": 0}  # any other scanner value: danger (2)


@dataclass(frozen=True, slots=True)
class Violation:
    invariant: str
    detail: str


@dataclass(frozen=True, slots=True)
class Facts:
    """What one letter means for the invariants (computed once per letter)."""

    allowed: float  # the fraction the zones and the camera allow
    camera: str
    camera_stale: bool
    reset_high: bool
    estop_open: str  # "" when closed
    robot_quadrants: tuple[int, ...]
    protective: tuple[str, ...]  # scanners with the protective field occupied in a robot quadrant
    stale: tuple[str, ...]  # scanners stale in a robot quadrant
    causes: frozenset[str]  # latched faults whose cause the letter shows


class Invariants:
    """The checks for one cell and one alphabet."""

    def __init__(self, cfg: CellConfig, alphabet: Alphabet):
        self.cfg = cfg
        self.alphabet = alphabet
        speeds = cfg.speeds
        self.fractions = (speeds.normal_fraction, speeds.warning_fraction, speeds.danger_fraction)
        self.mode = cfg.cell.mode
        self.working = QUADRANTS.index(cfg.robot.working_quadrant)
        self.estop_present = cfg.safety.estop_present
        stage = CameraStage(cfg)
        self.stale_bound = stage.stale_bound
        human = stage.human_speed_mps
        self.camera_bound = {
            value: stage._bound(d_m, human).fraction_bound
            for value in alphabet.groups[alphabet.index["camera"]].values
            if (d_m := alphabet.camera_distance_m(value)) is not None
        }
        self._facts: dict[tuple[int, ...], Facts] = {}

    # -- what the inputs allow -----------------------------------------------------------------
    def robot_quadrants(self, letter: tuple[int, ...]) -> tuple[int, ...]:
        """Where the robot is: its TCP's and its target's quadrant when connected, else the working
        quadrant; every quadrant outside mode proposed."""
        a = self.alphabet
        if self.mode != "proposed":
            return (0, 1)
        if a.value(letter, "robot_link") == "disconnected":
            return (self.working,)
        tcp = QUADRANTS.index(a.value(letter, "robot_tcp"))
        return tuple(sorted({tcp, QUADRANTS.index(a.value(letter, "robot_target"))}))

    def zone_bound(self, letter: tuple[int, ...]) -> float:
        a = self.alphabet
        worst = 0
        quadrants = self.robot_quadrants(letter)
        for s, q in enumerate(a.scanner_quadrants):
            if q in quadrants:
                worst = max(worst, _ZONE_OF.get(a.groups[s].values[letter[s]], 2))
        if self.mode == "autonomous":
            return self.fractions[0] if worst == 0 else 0.0
        return self.fractions[worst]

    def camera_allows(self, value: str) -> float:
        if not self.alphabet.camera_applies or value == "nobody":
            return 1.0
        if value in ("stale", "invalid"):
            return self.stale_bound
        return self.camera_bound[value]

    def facts(self, letter: tuple[int, ...]) -> Facts:
        known = self._facts.get(letter)
        if known is not None:
            return known
        a = self.alphabet
        camera = a.value(letter, "camera")
        quadrants = self.robot_quadrants(letter)
        values = [a.groups[s].values[letter[s]] for s in range(a.scanner_count)]
        names = [a.groups[s].name for s in range(a.scanner_count)]
        in_robot = [q in quadrants for q in a.scanner_quadrants]
        estop = a.value(letter, "estop") if self.estop_present else "closed"
        causes = set()
        if "stale" in values:
            causes.add("scanner_stale")
        if estop != "closed":
            causes.add("estop")
        if a.value(letter, "robot_link") == "heartbeat_frozen":
            causes.add("robot_link_lost")
        if a.value(letter, "lyapunov") == "high":
            causes.add("lyapunov_violation")
        facts = Facts(
            allowed=min(self.zone_bound(letter), self.camera_allows(camera)),
            camera=camera,
            camera_stale=a.camera_applies and camera in ("stale", "invalid"),
            reset_high=a.value(letter, "reset") == "high",
            estop_open="" if estop == "closed" else estop,
            robot_quadrants=quadrants,
            protective=tuple(
                n for n, v, r in zip(names, values, in_robot, strict=True) if r and v == "protective"
            ),
            stale=tuple(n for n, v, r in zip(names, values, in_robot, strict=True) if r and v == "stale"),
            causes=frozenset(causes),
        )
        self._facts[letter] = facts
        return facts

    # -- the checks ----------------------------------------------------------------------------
    def check(
        self,
        before: tuple[int, ...],
        letter: tuple[int, ...],
        fresh_camera: str,
        last_faults: tuple[str, ...],
        out: OutputImage,
    ) -> list[Violation]:
        now = self.facts(letter)
        was = self.facts(before)
        found: list[Violation] = []
        fraction = out.safe_fraction
        if not fraction <= now.allowed + _SLACK:
            found.append(
                Violation("never_faster_than_zones", f"fraction {fraction:g} > {now.allowed:g} allowed")
            )

        if last_faults:
            reset_edge = now.reset_high and not was.reset_high
            for name in last_faults:
                if name in out.active_faults:
                    continue
                if not reset_edge:
                    found.append(Violation("fault_latches", f"fault {name} cleared without a Reset edge"))
                elif name in now.causes:
                    found.append(
                        Violation("fault_latches", f"fault {name} cleared while its cause is present")
                    )

        if now.camera_stale:
            held = min(self.camera_allows(fresh_camera), self.stale_bound)
            if not fraction <= held + _SLACK:
                found.append(
                    Violation(
                        "stale_never_speeds_up",
                        f"camera {now.camera}: fraction {fraction:g} above {held:g} "
                        f"(the last fresh frame, {fresh_camera}, capped)",
                    )
                )
        if now.stale and fraction > 0.0:
            found.append(
                Violation(
                    "stale_never_speeds_up",
                    f"{now.stale[0]} stale in the robot's quadrant: fraction {fraction:g}",
                )
            )

        if now.estop_open and was.estop_open and (not out.stop or out.stop_category not in (0, 1)):
            found.append(
                Violation(
                    "estop_stops",
                    f"e-stop {now.estop_open} for 2 scans: stop {out.stop}, category {out.stop_category}",
                )
            )

        if fraction > 0.0:
            for name in now.protective:
                if name in was.protective:
                    found.append(
                        Violation(
                            "protective_field_stops",
                            f"{name} protective field occupied in the robot's quadrant for 2 scans: "
                            f"fraction {fraction:g}",
                        )
                    )
        return found
