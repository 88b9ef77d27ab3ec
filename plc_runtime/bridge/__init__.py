"""The runtime as an RTDE client of a real UR controller: the scan regulates its speed slider."""
