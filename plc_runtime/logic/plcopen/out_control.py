"""SF_OutControl: a safe output = the standard program's ProcessControl AND the safety chain.

The safety chain (S_SafeControl, from the upstream safety blocks) can always switch the output
off; ProcessControl (the task's run command, a plain BOOL) can only switch it on while the chain
allows it. The start-up inhibit (no S_StartReset) and the restart inhibit (no S_AutoReset) wait
for a Reset edge; a Reset edge in the same scan as a rising ProcessControl is an error (it is how
a standard program that "auto-resets" by wiring its start to Reset is caught).

Transitions (v2.01 codes of reference/safety.md 4.3; the transitions are this module's reading of
them; R_TRIG on Reset and ProcessControl first, Activate FALSE -> 0000 anywhere):
  0000 -> 8401 on Activate
  8401 Init (start-up inhibit): S_StartReset -> 8006 if S_SafeControl else 8802;
                                Reset AND NOT edge -> C001; edge AND ProcessControl edge -> C020;
                                edge AND S_SafeControl -> 8006
  8802 safety function triggered: S_SafeControl -> 8006 if S_AutoReset else 8404
  8404 restart inhibit: NOT S_SafeControl -> 8802; Reset AND NOT edge -> C011;
                        edge AND ProcessControl edge -> C030; edge -> 8006
  8006 process control inactive: NOT S_SafeControl -> 8802;
                        StaticControl AND ProcessControl -> 8000;
                        NOT StaticControl: ProcessControl edge -> 8000, ProcessControl static TRUE -> C010
  8000 enabled: NOT S_SafeControl -> 8802; NOT ProcessControl -> 8006
  C001: NOT Reset -> 8401    C011: NOT Reset -> 8404    C010: NOT ProcessControl -> 8006
  C020: NOT Reset AND NOT ProcessControl -> 8401    C030: NOT Reset AND NOT ProcessControl -> 8404
"""

from __future__ import annotations

from enum import IntEnum

from plc_runtime.logic.plcopen.safety_block import ENABLED, IDLE, SafetyBlock


class OutControlDiag(IntEnum):
    IDLE = 0x0000
    INIT = 0x8401
    SAFETY_TRIGGERED = 0x8802
    RESTART_INHIBIT = 0x8404
    PROCESS_INACTIVE = 0x8006
    ENABLED = 0x8000
    STATIC_RESET_INIT = 0xC001
    STATIC_RESET_LOCK = 0xC011
    STATIC_PROCESS_CONTROL = 0xC010
    RESET_WITH_PROCESS_INIT = 0xC020
    RESET_WITH_PROCESS_LOCK = 0xC030


_INIT = 0x8401
_TRIGGERED = 0x8802
_LOCK = 0x8404
_INACTIVE = 0x8006
_STATIC_RESET_INIT = 0xC001
_STATIC_RESET_LOCK = 0xC011
_STATIC_PROCESS = 0xC010
_TOGETHER_INIT = 0xC020
_TOGETHER_LOCK = 0xC030


class OutControl(SafetyBlock):
    """SF_OutControl: S_OutControl TRUE = the actuator (the robot's motion) is enabled."""

    TYPE_NAME = "SF_OutControl"
    __slots__ = ("_last_process", "static_control")

    def __init__(self, static_control: bool):
        super().__init__()
        self.static_control = static_control
        self._last_process = False

    def __call__(
        self,
        activate: bool,
        safe_control: bool,
        process_control: bool,
        start_reset: bool,
        auto_reset: bool,
        reset: bool,
    ) -> bool:
        reset_edge = self._reset_edge(reset)
        process_edge = process_control and not self._last_process
        self._last_process = process_control
        state = self.state
        if not activate:
            self.state = IDLE
        elif state == ENABLED:
            if not safe_control:
                self.state = _TRIGGERED
            elif not process_control:
                self.state = _INACTIVE
        elif state == _INACTIVE:
            if not safe_control:
                self.state = _TRIGGERED
            elif self.static_control:
                if process_control:
                    self.state = ENABLED
            elif process_edge:
                self.state = ENABLED
            elif process_control:
                self.state = _STATIC_PROCESS
        elif state == _TRIGGERED:
            if safe_control:
                self.state = _INACTIVE if auto_reset else _LOCK
        elif state == _LOCK:
            if not safe_control:
                self.state = _TRIGGERED
            elif reset and not reset_edge:
                self.state = _STATIC_RESET_LOCK
            elif reset_edge and process_edge:
                self.state = _TOGETHER_LOCK
            elif reset_edge:
                self.state = _INACTIVE
        elif state == IDLE:
            self.state = _INIT
        elif state == _INIT:
            if start_reset:
                self.state = _INACTIVE if safe_control else _TRIGGERED
            elif reset and not reset_edge:
                self.state = _STATIC_RESET_INIT
            elif reset_edge and process_edge:
                self.state = _TOGETHER_INIT
            elif reset_edge and safe_control:
                self.state = _INACTIVE
        elif state == _STATIC_RESET_INIT:
            if not reset:
                self.state = _INIT
        elif state == _STATIC_RESET_LOCK:
            if not reset:
                self.state = _LOCK
        elif state == _STATIC_PROCESS:
            if not process_control:
                self.state = _INACTIVE
        elif state == _TOGETHER_INIT:
            if not reset and not process_control:
                self.state = _INIT
        elif state == _TOGETHER_LOCK and not reset and not process_control:
            self.state = _LOCK
        return self.state == ENABLED
