"""The scan: the executor (deadlines, overrun, watchdog), clocks, the cell's cycle, statistics."""
