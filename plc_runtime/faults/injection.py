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
from collections.abc import Callable

from plc_runtime import journal
from plc_runtime.config.faults import FaultPlan
from plc_runtime.journal import Event, JournalWriter
from plc_runtime.scan.cycle import ScanObserver


class FaultInjector(ScanObserver):
    """The scan-side half of a fault plan, as the first observer of a scan (``scan/cycle.py``)."""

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

    def before_scan(self, scan: int, t_ns: int) -> None:
        t_s = t_ns / 1e9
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

    def after_scan(self, scan: int, t_ns: int) -> None:
        for overrun_s in self._overrun_now:
            self.stall(overrun_s)
        self._overrun_now = []

    def active(self, t_s: float) -> list[str]:
        """The injected faults active at ``t_s`` as ``kind@target`` (scan_overrun: in its scan)."""
        names = [f"{w.kind}@{w.config.target}" for w in self.plan.active(t_s)]
        names += ["scan_overrun@scan" for _ in self._overrun_now]
        return sorted(names)
