"""Function blocks and the cell program (pure: no clock, no socket, no logging)."""
