"""Journals the bad datagrams network devices counted: a ``device`` line per problem, at most 1 per second.

The receivers count on their own thread; this observer, after each scan, asks them for the
problems due a report (``PsenscanReceiver.due_reports``) and journals those, so a flood of bad
datagrams costs a counter increment each and never a journal flood or a crashed scan.
"""

from __future__ import annotations

from collections.abc import Sequence

from plc_runtime.io.psenscan.device import PsenscanReceiver
from plc_runtime.journal import JournalWriter, device_problem
from plc_runtime.scan.cycle import ScanObserver


class DeviceProblemJournal(ScanObserver):
    def __init__(self, receivers: Sequence[PsenscanReceiver], journal: JournalWriter):
        self.receivers = tuple(receivers)
        self.journal = journal

    def after_scan(self, scan: int, t_ns: int) -> None:
        t_s = t_ns / 1e9
        events = [
            device_problem(scan, t_s, r.device, r.problem, r.count, r.detail)
            for receiver in self.receivers
            for r in receiver.due_reports(t_s)
        ]
        if events:
            self.journal.record(events)
