"""Lockstep closed-loop simulation, KPIs and reports."""
