"""Simulated devices of the cell and the people in it (pure functions of time and world)."""
