"""Fault injection around the scan: the plan's journal lines, long scans, a lost robot link."""
