"""Distributed consensus formation controllers (pure numpy): Nussbaum FTC, PID and AFO."""
