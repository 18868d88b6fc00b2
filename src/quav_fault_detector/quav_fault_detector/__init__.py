"""Actuator fault detection (pure numpy): auxiliary state observer, Theorem 1 threshold, latch."""
