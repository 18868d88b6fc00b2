"""The simulated world: the plant and every model of it (rotors, turbulence, sensors, faults, guard) and the simulator role that composes them. Imports nothing else of quav_sim."""
