"""Fault injection on the scan side: the journal lines of the plan, long scans, a lost robot link.

Device faults happen inside the devices (they read the plan themselves). What is left is done
around the scan, the same way in the daemon and in ``plc-runtime simulate``:

- every plan entry is journalled as a ``fault`` line at the scan where it starts and the scan
  where it ends, before that scan's own transitions (the cause first, then what the program
  detected);
- ``scan_overrun`` makes its scan execute ``overrun_s`` long: ``stall`` is ``time.sleep`` in
  the daemon and ``VirtualClock.advance`` in a simulation, so the executor's watchdog sees it;
- ``robot_link_loss`` stops the robot side's heartbeat. In the daemon the robot is an RTDE
  client elsewhere, so ``LinkLossController`` freezes the heartbeat the scan reads (as if the
  client's packets stopped arriving); in a simulation the robot stand-in stops writing it.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import replace
from typing import Any, Protocol

from plc_runtime import journal
from plc_runtime.image import InputImage, OutputImage
from plc_runtime.io.faults import FaultPlan
from plc_runtime.journal import Event, JournalWriter
from plc_runtime.rtde.controller import ControllerState, RtdeInputs


class SimCycle(Protocol):
    """A ScanCycle whose last images can be read (CellCycle, and whatever wraps it)."""

    @property
    def latest(self) -> OutputImage | None: ...

    @property
    def latest_input(self) -> InputImage | None: ...

    def run_scan(self, scan: int, t_ns: int, dt_ns: int, watchdog_tripped: bool) -> None: ...

    def force_safe(self, scan: int, t_ns: int, cause: str) -> None: ...


class LinkLossController(ControllerState):
    """ControllerState whose ``scan_inputs`` keep the heartbeat of the moment the link was lost.

    The RTDE side keeps writing ``scan_inputs`` as usual; only what the scan reads is filtered.
    """

    def __init__(self, constants: Mapping[str, Any] | None = None) -> None:
        self._inputs = RtdeInputs()
        self._frozen: RtdeInputs | None = None
        self.link_lost = False
        super().__init__(constants)

    @property
    def scan_inputs(self) -> RtdeInputs:
        if not self.link_lost:
            self._frozen = None
            return self._inputs
        if self._frozen is None:
            self._frozen = self._inputs
        return replace(
            self._inputs, heartbeat=self._frozen.heartbeat, heartbeat_changes=self._frozen.heartbeat_changes
        )

    @scan_inputs.setter
    def scan_inputs(self, value: RtdeInputs) -> None:
        self._inputs = value

    def set_link_lost(self, lost: bool) -> None:
        self.link_lost = lost


class FaultInjector:
    """The scan-side half of a fault plan; call ``before_scan`` and ``after_scan`` around each scan."""

    def __init__(
        self,
        plan: FaultPlan,
        journal_writer: JournalWriter | None,
        stall: Callable[[float], None],
        on_link: Callable[[bool], None] | None = None,
    ):
        self.plan = plan
        self.journal = journal_writer
        self.stall = stall
        self.on_link = on_link
        self.injected = 0
        self._last_t_s = -math.inf
        self._overrun_ends: list[Event] = []
        self._overrun_now: list[float] = []
        self._link_windows = plan.of_kind("robot_link_loss")

    def link_lost(self, t_s: float) -> bool:
        return any(w.active(t_s) for w in self._link_windows)

    def before_scan(self, scan: int, t_s: float) -> None:
        events: list[Event] = []
        for pending in self._overrun_ends:  # an overrun ends with the scan after it
            events.append(journal.fault_at(scan, t_s, pending["kind"], "end", **pending["details"]))
        self._overrun_ends = []
        self._overrun_now = []
        for boundary in self.plan.boundaries(self._last_t_s, t_s):
            window = boundary.window
            details = window.details()
            events.append(journal.fault_at(scan, t_s, window.kind, boundary.phase, **details))
            if boundary.phase == "start":
                self.injected += 1
                if window.kind == "scan_overrun":
                    self._overrun_now.append(window.config.overrun_s)
                    self._overrun_ends.append({"kind": window.kind, "details": details})
        if self.on_link is not None:
            self.on_link(self.link_lost(t_s))
        self._last_t_s = t_s
        if events and self.journal is not None:
            self.journal.record(events)

    def after_scan(self) -> None:
        for overrun_s in self._overrun_now:
            self.stall(overrun_s)
        self._overrun_now = []

    def active(self, t_s: float) -> list[str]:
        """The injected faults active at ``t_s`` as ``kind@target`` (scan_overrun: in its scan)."""
        names = [f"{w.kind}@{w.config.target}" for w in self.plan.active(t_s)]
        names += ["scan_overrun@scan" for _ in self._overrun_now]
        return sorted(names)


class CycleWrapper:
    """A cycle around another one: the images and ``force_safe`` are the inner cycle's."""

    def __init__(self, inner: SimCycle):
        self.inner = inner

    @property
    def latest(self) -> OutputImage | None:
        return self.inner.latest

    @property
    def latest_input(self) -> InputImage | None:
        return self.inner.latest_input

    def run_scan(self, scan: int, t_ns: int, dt_ns: int, watchdog_tripped: bool) -> None:
        self.inner.run_scan(scan, t_ns, dt_ns, watchdog_tripped)

    def force_safe(self, scan: int, t_ns: int, cause: str) -> None:
        self.inner.force_safe(scan, t_ns, cause)


class InjectingCycle(CycleWrapper):
    """Wraps a cycle with a FaultInjector; the daemon's and the simulator's scan with a fault plan."""

    def __init__(self, inner: SimCycle, injector: FaultInjector):
        super().__init__(inner)
        self.injector = injector

    def run_scan(self, scan: int, t_ns: int, dt_ns: int, watchdog_tripped: bool) -> None:
        self.injector.before_scan(scan, t_ns / 1e9)
        self.inner.run_scan(scan, t_ns, dt_ns, watchdog_tripped)
        self.injector.after_scan()
