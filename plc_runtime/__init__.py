"""plc_runtime: a soft-PLC style cyclic safety runtime for a human-robot collaboration cell.

Not safety-rated: it mirrors the logic of the certified chain (scanner OSSDs -> safety PLC ->
robot safety inputs) for simulation, commissioning, fault injection and productivity.
"""

__version__ = "0.1.0"
