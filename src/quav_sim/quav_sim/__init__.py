"""Quadrotor fleet simulator (pure numpy plant and fault schedule) and the in-process engine."""
