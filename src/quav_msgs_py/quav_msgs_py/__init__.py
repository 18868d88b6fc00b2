"""Interface of quav-ftc: the scenario schema, frame conventions and the communication graph.

Everything the simulator, controller and detector packages agree on lives here, so that each
concept has one source of truth.
"""
