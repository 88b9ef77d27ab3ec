"""A lost robot link, on the controller side: the scan reads a heartbeat frozen at the loss.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import replace
from typing import Any

from plc_runtime.rtde.controller import ControllerState, RtdeInputs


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
