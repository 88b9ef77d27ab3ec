"""PLCopen Safety (TC5, v2.01) function blocks: each block's state is its DiagCode.

Every block is a plain class called once per scan with its inputs and the scan's ``dt``; it
returns its safety output, and ``ready``, ``error``, ``safety_demand``, ``reset_request`` and
``diag`` are read off the DiagCode afterwards (outputs derived from the state in a separate
step, as the reference models do). Each block's state machine is its module's ``TRANSITIONS``
table, evaluated by ``safety_block.StateTable`` (the rule is in safety_block.py).
``Activate`` = FALSE wins over everything; ``Reset`` acts on a FALSE -> TRUE edge only,
detected by the block itself before its table is evaluated.
"""

from plc_runtime.logic.plcopen.dual_channel import Antivalent, Equivalent, EquivalentDiag
from plc_runtime.logic.plcopen.emergency_stop import EmergencyStop, Espe, EStopDiag
from plc_runtime.logic.plcopen.out_control import OutControl, OutControlDiag
from plc_runtime.logic.plcopen.safety_block import SafetyBlock
from plc_runtime.logic.plcopen.safety_request import SafetyRequest, SafetyRequestDiag

__all__ = [
    "Antivalent",
    "EStopDiag",
    "EmergencyStop",
    "Equivalent",
    "EquivalentDiag",
    "Espe",
    "OutControl",
    "OutControlDiag",
    "SafetyBlock",
    "SafetyRequest",
    "SafetyRequestDiag",
]
