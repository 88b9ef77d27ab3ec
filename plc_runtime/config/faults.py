"""The fault plan of a scenario: which fault, on which target, from when to when.

A plan entry has a kind (exactly the list in ``FAULT_KINDS``), a start time, and a duration or
"until reset" (it ends when the next ``reset_edge`` of the plan presses the Reset button).
Devices ask the plan what is active at a time (``FaultPlan.active``), which keeps them pure
functions of time; the scan side asks which entries start or end between two scan times
(``FaultPlan.boundaries``), to journal them and to act on the scan itself (``scan_overrun``).
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, Literal, get_args

from plc_runtime.config.schema import rule

FaultKind = Literal[
    "ossd_stuck_low",
    "ossd_stuck_high",
    "discrepancy",
    "test_pulse_missing",
    "scanner_frozen",
    "scanner_dropout",
    "field_set_wrong",
    "camera_dropout",
    "camera_frozen",
    "camera_nan",
    "camera_latency",
    "estop",
    "reset_static",
    "reset_edge",
    "robot_link_loss",
    "scan_overrun",
]
FAULT_KINDS: tuple[str, ...] = get_args(FaultKind)
SCANNER_KINDS = frozenset({
    "ossd_stuck_low", "ossd_stuck_high", "discrepancy", "test_pulse_missing",
    "scanner_frozen", "scanner_dropout", "field_set_wrong",
})  # fmt: skip
CAMERA_KINDS = frozenset({"camera_dropout", "camera_frozen", "camera_nan", "camera_latency"})
CHANNEL_KINDS = frozenset({"ossd_stuck_low", "ossd_stuck_high", "discrepancy", "test_pulse_missing"})
DEFAULT_RESET_PRESS_S = 0.3  # a person's press of the Reset button

# The target a journal line names for faults that are not on a scanner.
TARGETS = {
    **{kind: "camera" for kind in CAMERA_KINDS},
    "estop": "estop",
    "reset_static": "reset_button",
    "reset_edge": "reset_button",
    "robot_link_loss": "robot_link",
    "scan_overrun": "scan",
}


@dataclass(frozen=True, slots=True)
class FaultConfig:
    kind: FaultKind = field(metadata=rule(doc="What goes wrong (docs/scenarios.md lists every kind)"))
    start_s: float = field(metadata=rule(ge=0, doc="When it starts (scenario time)"))
    duration_s: float | None = field(
        default=None, metadata=rule(gt=0, doc="How long it lasts (reset_edge: the press; default 0.3)")
    )
    until_reset: bool = field(
        default=False, metadata=rule(doc="Lasts until the plan's next reset_edge instead")
    )
    device: str = field(default="", metadata=rule(doc="Scanner faults: the scanner's name"))
    channel: Literal["", "a", "b", "both"] = field(
        default="",
        metadata=rule(doc="OSSD faults: the channel (default a; discrepancy b; test_pulse_missing both)"),
    )
    pair: int = field(
        default=0, metadata=rule(ge=0, doc="OSSD faults: the OSSD pair (= protective field index)")
    )
    lag_s: float = field(
        default=0.0,
        metadata=rule(ge=0, doc="discrepancy: 0 = the channel is inverted, > 0 = it lags by this"),
    )
    field_set: int = field(
        default=-1, metadata=rule(ge=-1, doc="field_set_wrong: the set reported (-1 = the commanded one + 1)")
    )
    latency_s: float = field(
        default=0.5, metadata=rule(gt=0, doc="camera_latency: capture to delivery meanwhile")
    )
    overrun_s: float = field(
        default=0.1, metadata=rule(gt=0, doc="scan_overrun: how long the one scan executes")
    )
    skew_s: float = field(
        default=0.004, metadata=rule(ge=0, doc="estop: channel b opens and closes this much after channel a")
    )

    @property
    def target(self) -> str:
        return self.device if self.kind in SCANNER_KINDS else TARGETS[self.kind]

    @property
    def resolved_channel(self) -> str:
        if self.channel:
            return self.channel
        return {"discrepancy": "b", "test_pulse_missing": "both"}.get(self.kind, "a")


@dataclass(frozen=True, slots=True)
class FaultWindow:
    """One plan entry resolved to [start_s, end_s); scan_overrun has end_s == start_s (one scan)."""

    index: int
    config: FaultConfig
    start_s: float
    end_s: float

    @property
    def kind(self) -> str:
        return self.config.kind

    def active(self, t_s: float) -> bool:
        return self.start_s <= t_s < self.end_s

    def details(self) -> dict[str, Any]:
        """What a journal line says about the fault, after ``kind`` and ``phase``."""
        c = self.config
        out: dict[str, Any] = {"device": c.target}
        if c.kind in CHANNEL_KINDS:
            out["pair"] = c.pair
            out["channel"] = c.resolved_channel
        if c.kind == "discrepancy":
            out["lag_s"] = c.lag_s
        if c.kind == "field_set_wrong":
            out["field_set"] = c.field_set
        if c.kind == "camera_latency":
            out["latency_s"] = c.latency_s
        if c.kind == "scan_overrun":
            out["overrun_s"] = c.overrun_s
        if c.until_reset:
            out["until"] = "reset"
        return out


def plan_problems(
    faults: Sequence[FaultConfig], source: str, scanners: dict[str, int] | None = None
) -> list[str]:
    """Checks across entries; ``scanners`` maps each scanner of the cell to its number of OSSD pairs."""
    where = f"{source}: faults"
    problems: list[str] = []
    resets = sorted(f.start_s for f in faults if f.kind == "reset_edge")
    for i, f in enumerate(faults):
        at = f"{where}[{i}]"
        if f.kind == "scan_overrun":
            if f.duration_s is not None or f.until_reset:
                problems.append(
                    f"{at}: scan_overrun lasts one scan; give overrun_s, not duration_s or until_reset"
                )
        elif f.kind in ("reset_edge", "reset_static"):
            if f.until_reset:
                problems.append(f"{at}.until_reset: {f.kind} is the Reset button itself; give duration_s")
            if f.kind == "reset_static" and f.duration_s is None:
                problems.append(f"{at}.duration_s: missing key (how long Reset is held TRUE)")
        elif (f.duration_s is None) == (not f.until_reset):
            problems.append(f"{at}: give exactly one of duration_s and until_reset: true")
        if (
            f.until_reset
            and f.kind not in ("reset_edge", "reset_static")
            and not any(r > f.start_s for r in resets)
        ):
            problems.append(f"{at}.until_reset: needs a reset_edge entry after start_s ({f.start_s:g})")
        if f.kind in SCANNER_KINDS:
            if scanners is not None and f.device not in scanners:
                known = ", ".join(scanners)
                problems.append(f"{at}.device: must name a scanner of the cell ({known}), got {f.device!r}")
            elif scanners is not None and f.kind in CHANNEL_KINDS and f.pair >= scanners[f.device]:
                problems.append(f"{at}.pair: {f.device} has {scanners[f.device]} OSSD pair(s), got {f.pair}")
        elif f.device:
            problems.append(f"{at}.device: only scanner faults name a device, got {f.device!r}")
        if f.channel and f.kind not in CHANNEL_KINDS:
            problems.append(f"{at}.channel: only OSSD faults have a channel, got {f.channel!r}")
        if f.channel == "both" and f.kind != "test_pulse_missing":
            problems.append(f"{at}.channel: {f.kind} affects one channel (a or b), got 'both'")
    windows = resolve(faults)
    for i, a in enumerate(windows):
        for b in windows[i + 1 :]:
            if (
                a.kind == b.kind
                and a.config.target == b.config.target
                and a.start_s < b.end_s
                and b.start_s < a.end_s
            ):
                problems.append(f"{where}[{b.index}]: overlaps faults[{a.index}] (same kind and target)")
    return problems


def resolve(faults: Sequence[FaultConfig]) -> list[FaultWindow]:
    """Each entry as a window; "until reset" ends at the next reset_edge's press."""
    resets = sorted(f.start_s for f in faults if f.kind == "reset_edge")
    windows: list[FaultWindow] = []
    for i, f in enumerate(faults):
        if f.kind == "scan_overrun":
            end = f.start_s
        elif f.kind == "reset_edge":
            end = f.start_s + (f.duration_s if f.duration_s is not None else DEFAULT_RESET_PRESS_S)
        elif f.until_reset:
            end = next((r for r in resets if r > f.start_s), math.inf)
        else:
            end = f.start_s + (f.duration_s or 0.0)
        windows.append(FaultWindow(i, f, f.start_s, end))
    return windows


def by_kind(windows: Sequence[FaultWindow]) -> dict[str, list[FaultWindow]]:
    grouped: dict[str, list[FaultWindow]] = {}
    for w in windows:
        grouped.setdefault(w.kind, []).append(w)
    return grouped


@dataclass(frozen=True, slots=True)
class Boundary:
    """A fault starting or ending at ``t_s``."""

    t_s: float
    phase: Literal["start", "end"]
    window: FaultWindow


class FaultPlan:
    """The resolved plan; devices take the windows that concern them."""

    def __init__(self, faults: Sequence[FaultConfig] = ()):
        self.windows = resolve(faults)
        boundaries: list[Boundary] = []
        for w in self.windows:
            boundaries.append(Boundary(w.start_s, "start", w))
            # scan_overrun ends with its one scan: the scan side journals that end itself
            if w.end_s != math.inf and w.kind != "scan_overrun":
                boundaries.append(Boundary(w.end_s, "end", w))
        # ends before starts at the same instant, then plan order: a reader sees one fault go, the next come
        boundaries.sort(key=lambda b: (b.t_s, b.phase == "start", b.window.index))
        self._boundaries = boundaries
        self._times = [b.t_s for b in boundaries]

    def for_target(self, target: str, kinds: frozenset[str] | None = None) -> list[FaultWindow]:
        return [w for w in self.windows if w.config.target == target and (kinds is None or w.kind in kinds)]

    def of_kind(self, kind: str) -> list[FaultWindow]:
        return [w for w in self.windows if w.kind == kind]

    def active(self, t_s: float, kind: str | None = None) -> list[FaultWindow]:
        return [w for w in self.windows if w.active(t_s) and (kind is None or w.kind == kind)]

    def boundaries(self, after_s: float, up_to_s: float) -> list[Boundary]:
        """Boundaries with after_s < t <= up_to_s (after_s = -inf for the first scan)."""
        lo = bisect.bisect_right(self._times, after_s)
        hi = bisect.bisect_right(self._times, up_to_s)
        return self._boundaries[lo:hi]
