"""Sets of runs and their reports: campaigns, the batched engine, the scenario maker, calibrations and soak analysis. Imports quav_sim.world, run and record."""
